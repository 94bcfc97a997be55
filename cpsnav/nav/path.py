"""Any-angle shortcuts of the planner's grid path (string pulling under the plan's own cost map).

The path :meth:`cpsnav.nav.navigator.Navigator._path` descends is 8-connected on 0.2 m blocks:
its segments run at multiples of 45°. A goal at 20° across open floor becomes a staircase
(straight on, then diagonal, then straight on ...), and where the cost-to-go has many near-equal
ways, the descent takes one that weaves from side to side. A robot tracking it turns one way at
each step and back at the next: a reversal of ω per step of the staircase, though the floor is
clear on the straight line (issue 10: most of the reversals in a clutter field).

:func:`shortcut` pulls the string: from each kept point, the farthest later point is joined
straight when the straight segment

- keeps ``r_min`` of clearance everywhere (the planner's lethal radius: never through a cell the
  plan would not enter),
- comes no nearer to anything than the part of the path it replaces did, up to ``r_keep`` (a
  path through a gap at 0.4 m keeps 0.4 m; one across open floor needs ``r_keep``, where the
  plan's clearance cost ends), less ``tol`` (the sampling of a curve against a chord), and
- costs no more under the plan's cost map than that part (the soft clearance cost, never-seen
  cells, the sonar's echoes: the shortcut is a path the planner itself prefers, which its
  8-connected moves could not make),
- replaces no part that passes nearer than ``r_tight`` to anything (a gap barely wider than the
  planner needs is crossed along the path centred in it, not entered at a slant), and
- (with ``unseen``) comes no nearer to never-seen cells than that part did, up to ``r_keep``: a
  corner is not cut closer to what the camera has not shown.

The kept points are joined again at ``step`` spacing, so the result is a polyline the carrot of
:meth:`Navigator._carrot` follows as before (the farthest point within the lookahead that the
robot can drive to straight), only with fewer and single-sided bends.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["shortcut", "resample"]


def _samples(a: np.ndarray, b: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The midpoints of the ``n = ceil(L / step)`` equal pieces of the segment a → b (x and y)
    and the pieces' length: the segment's cost is the sum of the cost at the midpoints times the
    piece length (the midpoint rule)."""
    L = float(math.hypot(b[0] - a[0], b[1] - a[1]))
    n = max(1, int(math.ceil(L / step)))
    f = (np.arange(n) + 0.5) / n
    return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), L / n


def _many(a: np.ndarray, ends: np.ndarray, step: float):
    """:func:`_samples` of the segments a[i] → ends[i], concatenated: x, y, per segment its
    piece length and the index of its first sample."""
    xs, ys, dls, starts = [], [], [], []
    n0 = 0
    for p, q in zip(a, ends):
        qx, qy, dl = _samples(p, q, step)
        xs.append(qx)
        ys.append(qy)
        dls.append(dl)
        starts.append(n0)
        n0 += qx.size
    return np.concatenate(xs), np.concatenate(ys), np.asarray(dls), np.asarray(starts)


def shortcut(path: np.ndarray, clearance, cost, r_min: float, r_keep: float, tol: float = 0.02,
             step: float = 0.05, unseen=None, r_tight: float = 0.0) -> np.ndarray:
    """The points of ``path`` ((k, 2) [m]) that the string pulled through it keeps, the first and
    the last among them (module docstring). ``clearance(x, y)`` and ``cost(x, y)``: per point
    (arrays) the distance [m] to the nearest obstacle and the plan's cost per metre (inf where
    the plan cannot go); ``unseen(x, y)`` (optional): the distance [m] to the nearest never-seen
    cell, kept like the clearance (no nearer than the part replaced, up to ``r_keep``; no floor);
    ``r_tight``: parts of the path nearer than this to an obstacle are not replaced."""
    path = np.asarray(path, dtype=np.float64)
    k = path.shape[0]
    if k < 3:
        return path.copy()
    # the path's own pieces: per segment its cost and its smallest clearance (its ends included)
    qx, qy, dls, starts = _many(path[:-1], path[1:], step)
    seg_cost = np.add.reduceat(cost(qx, qy), starts) * dls
    cv = clearance(path[:, 0], path[:, 1])
    seg_clear = np.minimum(np.minimum.reduceat(clearance(qx, qy), starts), np.minimum(cv[:-1], cv[1:]))
    if unseen is not None:
        uv = unseen(path[:, 0], path[:, 1])
        seg_unseen = np.minimum(np.minimum.reduceat(unseen(qx, qy), starts), np.minimum(uv[:-1], uv[1:]))
    acc = np.concatenate([[0.0], np.cumsum(seg_cost)])
    keep = [0]
    i = 0
    while i < k - 1:
        nxt = i + 1
        if i + 2 < k:
            # every later point at once: the segments' samples in one call of each sampler
            js = np.arange(i + 2, k)
            worst = np.minimum.accumulate(seg_clear[i:k - 1])[1:]
            lo = np.where(worst >= r_tight, np.minimum(worst, r_keep) - tol, np.inf)
            qx, qy, dls, starts = _many(np.broadcast_to(path[i], (js.size, 2)), path[js], step)
            cmin = np.minimum.reduceat(clearance(qx, qy), starts)
            csum = np.add.reduceat(cost(qx, qy), starts) * dls
            with np.errstate(invalid="ignore"):     # a piece of the path through an inf cell: no shortcut over it
                ok = ((cmin >= np.maximum(r_min, lo)) & np.isfinite(csum)
                      & (csum <= acc[js] - acc[i] + 1e-9))
            if unseen is not None and ok.any():
                ulo = np.minimum(np.minimum.accumulate(seg_unseen[i:k - 1])[1:], r_keep) - tol
                ok &= np.minimum.reduceat(unseen(qx, qy), starts) >= ulo
            if ok.any():
                nxt = int(js[np.flatnonzero(ok)[-1]])       # the farthest that passes
        keep.append(nxt)
        i = nxt
    return path[keep]


def resample(pts: np.ndarray, step: float) -> np.ndarray:
    """The polyline through ``pts`` ((k, 2)) with points added every ``step`` at most along each
    segment (the given ones kept, in order)."""
    pts = np.asarray(pts, dtype=np.float64)
    if pts.shape[0] < 2:
        return pts.copy()
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        L = float(math.hypot(b[0] - a[0], b[1] - a[1]))
        n = max(1, int(math.ceil(L / step - 1e-9)))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a[None, :] + f * (b - a)[None, :])
    return np.concatenate(out)
