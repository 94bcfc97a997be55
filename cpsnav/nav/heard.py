"""Headings the sonar hears walled: the turn in place into space the camera has not seen.

The Kinect sees a ~57° fan and nothing nearer than 0.5 m, so at the start (and after any turn
into space it has not looked at) the plan, optimistic through unknown cells, can lead through
walls that are a few decimetres away. Turning to face such a heading shows the wall; the plan
moves on to the next unseen direction, the turn follows it, and the robot can chase the plan
round the start cell for 6-9 s before it drives (docs/scenarios.md, session 8).

The P3-DX's sonar ring hears all round from the first SIP. The collision guard keeps, per
transducer, the echoes nearer than ``safety.sonar_range_m`` that no remembered point explains and
that lie outside the camera's view (:attr:`cpsnav.safety.Guard.sonar_points`): walls the camera
has not shown. Here they only say which headings are walled *before a turn in place is
committed*; they never enter the plan's map (session 7: transient echo points there made the
plan change its mind as each transducer refreshed). Where the echo came from in its ~30° beam a
sonar does not say (the point is on the transducer's axis).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["HeardWalls", "heard_closed", "path_heard", "open_turn"]

_FLOOR_MAX = 2.0 ** 62   # below this, math.floor(v) is numpy's floor(v) cast to int64


class HeardWalls:
    """The guard's live echo points, remembered (one per ``cell_m`` cell, the newest) until the
    camera has shown their cell (then the map knows what is there), they leave the map, or they
    are older than ``keep_s``. An echo lapses in the guard after ``safety.sonar_max_age_s`` and
    is heard only within ``sonar_range_m``; the start cell's walls that the camera has not
    looked at are still there when the robot has driven on."""

    def __init__(self, cell_m: float, keep_s: float):
        self.cell = float(cell_m)
        self.keep_s = float(keep_s)
        self._p = np.zeros((0, 3))          # x, y, time heard

    @property
    def points(self) -> np.ndarray:
        """The remembered echo points, (M, 2) odometry frame."""
        return self._p[:, :2]

    def heard_by(self, t: float) -> np.ndarray:
        """The remembered echo points heard by time ``t``, (M, 2) odometry frame."""
        return self._p[self._p[:, 2] <= t, :2]

    def update(self, live: np.ndarray | None, lmap, now: float) -> None:
        """Add the ``live`` echo points ((M, >= 2), odometry frame) heard by ``now`` and drop the
        remembered ones in cells ``lmap`` (:class:`cpsnav.nav.grid.LocalMap`) has seen, outside
        it, or older than ``keep_s``. Per cell the newest is kept, in newest-first order.

        Plain Python over the points (a few tens: at most one per transducer per tick, kept per
        cell), every tick: numpy's unique over rows and a whole seen mask cost ~0.15 ms here.
        The same floats as numpy's ``floor(v / cell)`` cast to int64; a coordinate whose cell
        index is not finite or beyond 2**62 cells can only share a cell with another such one
        and lies outside the map, so it is dropped at once."""
        p = self._p
        rows = p.tolist()
        if live is not None and live.shape[0]:
            t = float(now)
            rows += [[x, y, t] for x, y in np.asarray(live, dtype=np.float64)[:, :2].tolist()]
        if not rows:
            return
        cell, keep_s = self.cell, self.keep_s
        x0, y0, n = lmap.x0, lmap.y0, lmap.n
        free, occ = lmap.free, lmap.occ
        cells, out = set(), []
        for r in reversed(rows):                  # newest first: the first of each cell is kept
            if not now - r[2] <= keep_s:
                continue
            fx, fy = r[0] / cell, r[1] / cell
            if not (-_FLOOR_MAX < fx < _FLOOR_MAX and -_FLOOR_MAX < fy < _FLOOR_MAX):
                continue
            k = (math.floor(fx), math.floor(fy))
            if k in cells:
                continue
            cells.add(k)
            ix, iy = math.floor((r[0] - x0) / cell), math.floor((r[1] - y0) / cell)
            # inside the map and not seen (LocalMap.seen: free or occupied)
            if 0 <= ix < n and 0 <= iy < n and not (free[iy, ix] > 0 or occ[iy, ix]):
                out.append(r)
        self._p = np.array(out, dtype=np.float64).reshape(-1, 3)


def heard_closed(points: np.ndarray, pose, cos: np.ndarray, sin: np.ndarray, width_m: float,
                 reach_m: float) -> np.ndarray:
    """Per heading (unit vectors ``cos``, ``sin``): True if a disc of radius ``width_m`` driven
    straight from ``pose`` for ``reach_m`` would meet one of the echo ``points`` ((M, >= 2),
    odometry frame; each on its transducer's axis, so one echo may be up to half a beam off
    its reflector, but the echoes of a wall heard as the robot turns lie along it)."""
    closed = np.zeros(cos.shape[0], dtype=bool)
    if points is None or points.shape[0] == 0:
        return closed
    ax, ay = points[:, 0] - float(pose[0]), points[:, 1] - float(pose[1])
    along = cos[:, None] * ax[None, :] + sin[:, None] * ay[None, :]
    across = -sin[:, None] * ax[None, :] + cos[:, None] * ay[None, :]
    # the disc meets the point within reach: ahead of the robot (or beside it) and within the
    # disc's half width of the track
    hit = (np.abs(across) < width_m) & (along > -width_m) & (along < reach_m + width_m)
    closed |= hit.any(axis=1)
    return closed


def path_heard(path: np.ndarray | None, points: np.ndarray, width_m: float, length_m: float) -> bool:
    """True if the first ``length_m`` of ``path`` ((k, 2) points, from the robot) passes within
    ``width_m`` of an echo point (on its transducer's axis): the plan leads through something
    the sonar hears and the camera has not shown."""
    if path is None or path.shape[0] < 2 or points is None or points.shape[0] == 0:
        return False
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0.0:
        return False
    s = np.arange(0.0, min(length_m, float(arc[-1])) + 1e-9, 0.05)
    qx, qy = np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])
    d2 = (qx[:, None] - points[None, :, 0]) ** 2 + (qy[:, None] - points[None, :, 1]) ** 2
    return bool((d2 < width_m * width_m).any())


def open_turn(target: float, th: float, walled: bool, closed: np.ndarray, headings: np.ndarray, score: np.ndarray,
              clear_len: np.ndarray, turn_deg: float, min_clear_m: float, turn_cost_m_per_rad: float) -> float | None:
    """The heading to take instead of a turn in place to ``target`` when the sonar hears that way
    walled (``walled``): of the headings it does not hear walled (``closed`` False), with a plan
    score and at least ``min_clear_m`` of run clear of the obstacles the map knows
    (``clear_len``; the camera may not have looked there yet: turning to it shows it), the best
    by score plus ``turn_cost_m_per_rad`` per radian of turn. None when ``target`` needs no turn
    in place (within ``turn_deg`` of ``th``), is not walled, or no heading qualifies (then the
    turn goes ahead as the plan says)."""
    if not walled or abs(_wrap(target - th)) <= math.radians(turn_deg):
        return None
    ok = ~closed & np.isfinite(score) & (clear_len >= min_clear_m)
    if not ok.any():
        return None
    tot = np.where(ok, score + turn_cost_m_per_rad * np.abs(_wrap(headings - th)), np.inf)
    return float(headings[int(np.argmin(tot))])


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi
