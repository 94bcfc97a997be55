"""Compiled kernels of the navigation map and planner (:mod:`cpsnav.nav.planner`,
:mod:`cpsnav.nav.grid`), by numba.

Each kernel does what the pure-numpy code beside it does with whole-array passes and
temporaries, as one loop with the same float64 operations in the same order (no fast-math, no
fused multiply-add, numpy's error model), so both paths give bit-identical results;
``tests/cpsnav/nav/test_planner.py`` checks that on random grids and on recorded maps.

The numpy path is the fallback: it is used when numba cannot be imported, or when the
environment variable ``CPSNAV_NUMBA=0`` is set (the switch of :mod:`cpsnav._kernels`, read when
that module is first imported; the same as the synthetic camera's kernels in ``hil``).
Compiled code is cached on disk (numba's ``cache=True``), so only the first run on a machine
pays the compile (~1 s).
"""

from __future__ import annotations

import math

import numpy as np

from cpsnav import _kernels as _core

__all__ = ["ENABLED", "NEAR_TOL_M", "sweep_rounds", "column_ranges", "free_polygon", "sq_dist", "feature_cols", "col_dist", "row_dist", "block_centre_dist", "dist_at", "rasterise", "rasterise_fine", "rays", "staircase", "or_centres", "descend", "segment_ok", "centred", "path_points", "arc_lengths", "staircase_box", "plan_cost", "plan_field", "plan_fill", "rasterise_fine_cmp", "mask_bounds", "scaled", "noise_held", "track_points", "heard_mark", "warm"]

#: within 0.5 m of the robot a drive may get this much nearer to an obstacle than the robot is
#: (on the fine grid, which reads up to ~5 cm low next to obstacles); the guard keeps the margin
NEAR_TOL_M = 0.03

ENABLED = False
sweep_rounds = column_ranges = free_polygon = sq_dist = feature_cols = col_dist = row_dist = block_centre_dist = dist_at = rasterise = rasterise_fine = rays = staircase = or_centres = descend = segment_ok = centred = path_points = arc_lengths = staircase_box = plan_cost = plan_field = plan_fill = rasterise_fine_cmp = mask_bounds = scaled = noise_held = track_points = heard_mark = None
_warm = False


def warm() -> None:
    """Compile (or load from the cache) every kernel once, on tiny inputs, so that the first
    frame of a run does not pay it: called when a :class:`cpsnav.nav.grid.LocalMap` is made,
    before the control loop starts. A no-op on the numpy path and after the first call."""
    global _warm
    if not ENABLED or _warm:
        return
    _warm = True
    d = np.zeros((2, 2))
    sweep_rounds(d, np.ones((2, 2)), 1, 1.0, 1.0, 1.0, 1e-6)
    k, r = np.zeros(1, np.int64), np.zeros(1)
    one = np.ones(1)
    pts = np.zeros((2, 1, 2), np.int32)
    for depth in (np.ones((1, 1), np.float32), np.ones((2, 2), np.float32)[:, ::2]):
        column_ranges(depth, 1, one, np.ones((1, 1)), 0.0, 0.0, 0.0, 0.0, k, r, k, r)
        free_polygon(depth, 1, one, np.ones((1, 1)), 0.0, 0.0, 0.0, 0.0, one, one, 0.0, 0.0, 0.0,
                     (0.0, 0.0, 0.0, 1.0, 0.0), 0.0, 0.0, 1.0, k, r, k, r, pts)
    sq_dist(np.ones((2, 2), np.bool_), np.zeros((2, 2), np.float32))
    g2 = np.zeros((2, 2), np.int64)
    cols = np.zeros(2, np.int64)
    feature_cols(np.ones((2, 2), np.bool_), cols)
    col_dist(np.ones((2, 2), np.bool_), cols, g2)
    row_dist(g2, cols, np.zeros(1, np.int64), np.zeros((2, 2), np.float32))
    block_centre_dist(g2, cols, 2, 2, np.zeros((1, 1), np.float32))
    dist_at(one, one, 0.0, 0.0, 1.0, 0.0, g2, cols, np.zeros(2, np.bool_), np.zeros((2, 2), np.float32), one)
    rasterise(np.zeros((1, 3)), 0.0, 0.0, 1.0, np.zeros((2, 2), np.bool_), np.zeros((2, 2), np.bool_))
    rasterise_fine(np.zeros((1, 3)), 0.0, 0.0, 1.0, np.zeros((2, 2), np.bool_))
    g = np.zeros((2, 2))
    gi = np.zeros((2, 2), np.int64)
    fine = (np.zeros((2, 2), np.float32), np.zeros(2, np.bool_))
    for f in (True, False):
        rays(0.0, 0.0, one, one, np.ones(2), g, g, np.zeros((2, 2), np.bool_), True, True,
             (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0), f, g2, cols, fine[1], fine[0], one, one, one)
        segment_ok(0.0, 0.0, 1.0, 0.0, 1.0, (0.0, 0.0, 1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), g, True, f, g2, cols,
                   fine[1], fine[0])
        centred(np.zeros((3, 2)), one, 1.0, (0.0, 0.0, 1.0, 2.0, 1.0, 0.0), f, g2, cols, fine[1], fine[0],
                np.zeros((3, 2)))
        path_points(g, gi, gi, 0, 0, 1, 1e-9, one, 1.0, (0.0, 0.0, 1.0, 2.0, 1.0, 0.0), f, g2, cols, fine[1],
                    fine[0], np.zeros(2, np.int64), np.zeros(2, np.int64), np.zeros((2, 2)))
    arc_lengths(np.zeros((2, 2)), 1.0, one, np.zeros(2))
    staircase(np.zeros((3, 2), np.int32), np.zeros((3, 2), np.int32))
    staircase_box(np.zeros((3, 2), np.int32), np.zeros((3, 2), np.int32), 16, 2, 2)
    or_centres(np.zeros((4, 4), np.uint8), 4, np.zeros((2, 2), np.uint8), 0, 0)
    gi = np.zeros((2, 2), np.int64)
    descend(g, gi, gi, 0, 0, 1, 1e-9, np.zeros(2, np.int64), np.zeros(2, np.int64))
    lb, cb = np.zeros((2, 2), np.bool_), np.ones((2, 2))
    plan_cost(g, np.zeros((2, 2), np.uint8), 0, 2, 0, 2, 0.0, 1.0, 1.0, 1.0, 0.0, one, one, 0.0, 0.0, 1.0, 1.0, lb, cb,
              np.zeros((2, 2), np.uint8))
    b1, i1, f1 = np.zeros((1, 1)), np.zeros((1, 1), np.int64), np.zeros((1, 1), np.float32)
    plan_field(cb, lb, lb, cb, True, g, 0, 0, 2, 1, 1.0, 1.0, 1.0, 1e-6, 1.0, 1.0, b1, b1, i1, i1, f1)
    plan_fill(np.zeros((2, 2), np.float32), np.ones((2, 2), np.float32), b1, lb, 2, 1.0, 0, 0, g)
    rasterise_fine_cmp(np.zeros((1, 3)), 0.0, 0.0, 1.0, np.zeros((2, 2), np.bool_), np.zeros((2, 2), np.bool_), -1)
    mask_bounds(np.zeros((2, 2), np.bool_))
    scaled(np.zeros((2, 2), np.float32), 1.0, 0.0, g)
    noise_held(np.zeros((1, 2)), np.zeros((1, 2)), lb, 0.0, 0.0, 1.0, 0, 0, 1, 1.0, lb.copy())
    heard_mark(np.zeros((1, 3)), 0.0, 0.0, 1.0, 1, 1.0, lb.copy())
    g3, k1 = np.zeros((1, 3)), np.zeros(1, np.int64)
    track_points(g3, 1.0, 3, 0.0, 0.0, k1, one, np.zeros((1, 2)), np.zeros((1, 2)), 0.0, 0.0, 0.0, k1.copy(), one.copy(),
                 np.zeros((1, 2)))


if _core.ENABLED:  # the core's switch: numba importable and CPSNAV_NUMBA not 0
    import numba

    ENABLED = True
    _jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath=False)

    @_jit
    def _step(d, i, j, cij, off, run, k, lim):
        """One cell of a min-plus scan (``planner._Sweep.run``): the line's running offset
        ``off[k]`` gains the cell's entry cost, its running minimum ``run[k]`` of value − offset
        takes the cell's value from before the scan (numpy computes ``v = a − C`` first), and
        the cell keeps the smaller of its value and running minimum + offset (inf at or above
        ``lim``: the path crossed a lethal cell)."""
        o = off[k] + cij
        off[k] = o
        a = d[i, j]
        r = min(run[k], a - o)
        run[k] = r
        w = r + o
        w = np.inf if w >= lim else w
        d[i, j] = min(a, w)

    @_jit
    def _rows(d, c, lim, off, run):
        """Every row forwards, then backwards (each row is one line)."""
        n, m = d.shape
        for i in range(n):
            off[0], run[0] = 0.0, np.inf
            for j in range(m):
                _step(d, i, j, c[i, j], off, run, 0, lim)
            off[0], run[0] = 0.0, np.inf
            for j in range(m - 1, -1, -1):
                _step(d, i, j, c[i, j], off, run, 0, lim)

    @_jit
    def _cols(d, c, lim, off, run):
        """Every column forwards, then backwards, all columns at once row by row."""
        n, m = d.shape
        for rev in (False, True):
            off[:m] = 0.0
            run[:m] = np.inf
            for ii in range(n):
                i = n - 1 - ii if rev else ii
                for j in range(m):
                    _step(d, i, j, c[i, j], off, run, j, lim)

    @_jit
    def _diags(d, c, sign, lim, scale, padsum, off, run):
        """The diagonal sweeps of one skew (``planner._skewed``), all lines at once row by
        row. Line k (a column of the skewed buffer, n rows) holds the cells (i, k − i) for
        sign +1 (anti-diagonals) or (i, k − n + 1 + i) for sign −1; its rows outside the
        grid are padding cells of entry cost BIG·√2 that come before (forwards) or after
        its cells and only add to its offset: ``padsum[p]`` is p of them summed in order,
        as the cumulative sum over the buffer does."""
        n, m = d.shape
        for rev in (False, True):
            for k in range(n + m):
                if sign > 0:
                    lo, hi = max(0, k - m + 1), min(n - 1, k)
                else:
                    lo, hi = max(0, n - 1 - k), min(n - 1, m + n - 2 - k)
                off[k] = padsum[n - 1 - hi] if rev else padsum[lo]
                run[k] = np.inf
            for ii in range(n):
                i = n - 1 - ii if rev else ii
                for j in range(m):
                    k = i + j if sign > 0 else j - i + n - 1
                    _step(d, i, j, c[i, j] * scale, off, run, k, lim)

    @_jit
    def sweep_rounds(d, c, max_rounds, pad, scale, lim, tol):  # noqa: F811
        """The rounds of ``planner.cost_to_go`` in place on ``d`` (values) with entry costs
        ``c`` (lethal = BIG already; ``pad`` = BIG·√2, ``scale`` = √2): rows, columns,
        anti-diagonals, diagonals, until no cell improves by more than ``tol`` or
        ``max_rounds``; returns the rounds run."""
        n, m = d.shape
        before = np.empty_like(d)
        off = np.empty(n + m)
        run = np.empty(n + m)
        padsum = np.empty(n + 1)
        padsum[0] = 0.0
        for p in range(1, n + 1):
            padsum[p] = padsum[p - 1] + pad
        rounds = 0
        for r in range(1, max_rounds + 1):
            rounds = r
            before[:, :] = d
            _rows(d, c, lim, off, run)
            _cols(d, c, lim, off, run)
            _diags(d, c, 1, lim, scale, padsum, off, run)
            _diags(d, c, -1, lim, scale, padsum, off, run)
            better = False
            for i in range(n):
                for j in range(m):
                    if d[i, j] < before[i, j] - tol:
                        better = True
                if better:
                    break
            if not better:
                break
        return rounds

    @_jit
    def column_ranges(depth, s, a, hr, cam_h, min_h, noise, max_h, k_obs, r_obs, k_flo, r_flo):  # noqa: F811
        """Per subsampled column j (pixels ``depth[i·s, j·s]``): the nearest obstacle pixel
        (row k_obs[j], horizontal range r_obs[j], inf if none) and the farthest floor pixel
        (k_flo[j], r_flo[j], −1 if none), as ``LocalMap._free_polygon``'s numpy path
        classifies them: valid d > 0, height = cam_h − d·a[i] against the bar
        min_h + noise·d·d (floor below it, obstacle from it up to max_h), range d·hr[i, j].
        Ties keep the first row (``np.argmin``/``np.argmax``). Row by row (the image's memory
        order), each column's state updated in turn: the same rows in the same order per column."""
        ncol = k_obs.shape[0]
        for j in range(ncol):
            k_obs[j], r_obs[j], k_flo[j], r_flo[j] = 0, np.inf, 0, -1.0
        for i in range(a.shape[0]):
            row = depth[i * s]
            ai = a[i]
            hri = hr[i]
            for j in range(ncol):         # branch-free (selects): the compiler vectorises it
                d = np.float64(row[j * s])
                height = cam_h - d * ai
                bar = min_h + noise * d * d
                r = d * hri[j]
                valid = d > 0.0
                up = height >= bar
                ob = valid & up & (height <= max_h) & (r < r_obs[j])
                fl = valid & (not up) & (r > r_flo[j])
                k_obs[j] = i if ob else k_obs[j]
                r_obs[j] = r if ob else r_obs[j]
                k_flo[j] = i if fl else k_flo[j]
                r_flo[j] = r if fl else r_flo[j]

    @_jit
    def free_polygon(depth, s, a, hr, cam_h, min_h, noise, max_h, b, nx, half_cell, free_range,  # noqa: F811
                     forward, pose_cs, x0, y0, scale, k_obs, r_obs, k_flo, r_flo, pts):
        """``LocalMap._free_polygon`` after its ray tables, operation for operation: the
        column ranges (:func:`column_ranges`), each column's free range (to half a cell
        before the nearest obstacle, else to the farthest floor pixel, at most
        ``free_range``) along its floor direction (b[k], nx[j]) from the camera, in the
        odometry frame (``pose_cs`` = x, y, θ, cos θ, sin θ), in fixed-point cells from
        (x0, y0) (``scale``), camera point first, into ``pts`` ((ncol+1, 1, 2) int32).
        Returns False when no column is free beyond 0.3 m (no polygon)."""
        column_ranges(depth, s, a, hr, cam_h, min_h, noise, max_h, k_obs, r_obs, k_flo, r_flo)
        x, y, th, c, sn = pose_cs
        ncol = k_obs.shape[0]
        anyfree = False
        pts[0, 0, 0] = np.int32(np.rint(((x + c * forward) - x0) * scale))
        pts[0, 0, 1] = np.int32(np.rint(((y + sn * forward) - y0) * scale))
        for j in range(ncol):
            ro = r_obs[j]
            if np.isfinite(ro):
                k = k_obs[j]
                rng = ro - half_cell
            else:
                k = k_flo[j]
                rng = max(r_flo[j], 0.0)
            rng = min(rng, free_range)
            if rng > 0.3:
                anyfree = True
            bk = b[k]
            hn = hr[k, j]                # np.hypot(b[k], nx[j]), tabled by numpy: no libm call here
            ux = bk / hn
            uy = nx[j] / hn
            fx = forward + rng * ux
            fy = rng * uy
            px = x + c * fx - sn * fy
            py = y + sn * fx + c * fy
            pts[j + 1, 0, 0] = np.int32(np.rint((px - x0) * scale))
            pts[j + 1, 0, 1] = np.int32(np.rint((py - y0) * scale))
        return anyfree

    @_jit
    def feature_cols(feat, cols):
        """The columns of ``feat`` with at least one True cell, ascending, into ``cols``; returns
        how many. Only they take part in the row pass: a column without one gives every cell a
        squared distance of at least (n + m)², above any distance to a real feature."""
        n, m = feat.shape
        has = np.zeros(m, np.bool_)
        for y in range(n):
            for x in range(m):
                has[x] |= feat[y, x]
        k = 0
        for x in range(m):
            if has[x]:
                cols[k] = x
                k += 1
        return k

    @_jit
    def col_dist(feat, cols, g2):
        """First pass of the exact distance transform (Meijster, Roerdink and Hesselink): per
        cell of the feature columns ``cols`` (:func:`feature_cols`), the squared distance along
        its column to the nearest True cell of ``feat``, into ``g2`` (int64, n × len(cols))."""
        n = feat.shape[0]
        k = cols.shape[0]
        inf = n + feat.shape[1]
        g = g2                                   # distances first, squared at the end
        for c in range(k):
            g[0, c] = 0 if feat[0, cols[c]] else inf
        for y in range(1, n):
            for c in range(k):
                g[y, c] = 0 if feat[y, cols[c]] else g[y - 1, c] + 1
        for y in range(n - 2, -1, -1):
            for c in range(k):
                if g[y + 1, c] < g[y, c]:
                    g[y, c] = g[y + 1, c] + 1
        for y in range(n):
            for c in range(k):
                g[y, c] = g[y, c] * g[y, c]

    @_jit
    def _envelope(gy, cols, m, s, t):
        """Forward part of the second pass on one row of squared column distances ``gy`` (at the
        columns ``cols``): the lower envelope of the parabolas (x − cols[c])² + gy[c] as the
        parabolas q' = 0..q, each by its column s[0, q'] and height s[1, q'] (``s``: 2 × len(cols),
        stored by value: no indirection in the loop), and the x where each starts, t[0..q];
        returns q."""
        k = gy.shape[0]
        q = 0
        s[0, 0] = cols[0]
        s[1, 0] = gy[0]
        t[0] = 0
        for c in range(1, k):
            u = cols[c]
            gu = gy[c]
            while q >= 0:
                tq = t[q]
                a = tq - s[0, q]
                b = tq - u
                if a * a + s[1, q] <= b * b + gu:
                    break
                q -= 1
            if q < 0:
                q = 0
                s[0, 0] = u
                s[1, 0] = gu
            else:
                i = s[0, q]
                # floor((u² − i² + gu − g_i) / (2(u − i))) by a float64 division: the integers
                # are far below 2**53 (exact as floats) and a quotient that is not an integer is at
                # least 1/(2(u − i)) from one, far more than the division's rounding, so its floor is
                # the integer floor division's (which costs several times more)
                w = 1 + math.floor(np.float64(u * u - i * i + gu - s[1, q]) / np.float64(2 * (u - i)))
                if w < m:
                    q += 1
                    s[0, q] = u
                    s[1, q] = gu
                    t[q] = w
        return q

    @_jit
    def _row(g2, cols, y, out, s, t):
        """The second pass on row ``y``: the exact squared distance (an integer) along it from
        the envelope (:func:`_envelope`; scratch ``s`` 2 × len(cols), ``t``), written as its
        float32 square root into ``out[y]``."""
        m = out.shape[1]
        q = _envelope(g2[y], cols, m, s, t)
        row = out[y]
        end = m
        for p in range(q, -1, -1):       # parabola p holds on [t[p], end): one branch-free run each
            c = s[0, p]
            g = s[1, p]
            for u in range(t[p], end):
                a = u - c
                row[u] = np.sqrt(np.float32(a * a + g))
            end = t[p]

    @_jit
    def block_centre_dist(g2, cols, m, f, out):
        """Per block of f×f cells (``out`` is n/f × m/f): the smallest distance of :func:`_row`
        over the 2×2 cells at the block's centre (rows and columns f·i + f//2 − 1 and f·i + f//2),
        without the other rows: the two rows' column distances are merged first (the squared
        distance at a cell of either row is the envelope of their smaller one), then one row
        pass; the float32 square root of the smallest squared distance (the same value as the
        smallest of the square roots)."""
        nb, mb = out.shape
        k = cols.shape[0]
        h = f // 2
        s = np.empty((2, k), np.int64)
        t = np.empty(k, np.int64)
        gy = np.empty(k, np.int64)
        for i in range(nb):
            r0 = f * i + h - 1
            for c in range(k):
                a = g2[r0, c]
                b = g2[r0 + 1, c]
                gy[c] = a if a < b else b
            q = _envelope(gy, cols, m, s, t)
            # only the two centre columns of each block, right to left: parabola q holds from
            # column t[q] on (as :func:`_row` walks every column)
            for j in range(mb - 1, -1, -1):
                u = f * j + h
                while t[q] > u:
                    q -= 1
                a = u - s[0, q]
                b = a * a + s[1, q]
                u -= 1
                while t[q] > u:
                    q -= 1
                a = u - s[0, q]
                a = a * a + s[1, q]
                out[i, j] = np.sqrt(np.float32(a if a < b else b))

    @_jit
    def row_dist(g2, cols, rows, out):
        """:func:`_row` on the listed rows (the others of ``out`` are left alone)."""
        k = cols.shape[0]
        s = np.empty((2, k), np.int64)
        t = np.empty(k, np.int64)
        for r in range(rows.shape[0]):
            _row(g2, cols, rows[r], out, s, t)

    @_jit
    def dist_at(x, y, x0, y0, cell, off, g2, cols, done, dist, out):
        """Distances at odometry-frame points (1-D ``x``, ``y``) from a lazily computed
        distance transform ``dist`` (rows marked in ``done``; the others are computed here from
        ``g2`` when first read): ``dist[iy, ix]·cell − off`` at the point's cell
        floor((x − x0)/cell), floor((y − y0)/cell), −1 outside the grid."""
        n, m = dist.shape
        k = cols.shape[0]
        s = np.empty((2, k), np.int64)
        t = np.empty(k, np.int64)
        for j in range(x.shape[0]):
            ix = int(np.floor((x[j] - x0) / cell))
            iy = int(np.floor((y[j] - y0) / cell))
            if ix >= 0 and ix < m and iy >= 0 and iy < n:
                if not done[iy]:
                    _row(g2, cols, iy, dist, s, t)
                    done[iy] = True
                out[j] = np.float64(dist[iy, ix]) * cell - off
            else:
                out[j] = -1.0

    @_jit
    def _clear_idx(px, py, fine, x0, y0, cell, n, fc, nn, mm):
        """``LocalMap.clearance_at`` of one point, its cell: with the fine transform (``fine``,
        nn × mm cells of ``fc``) as :func:`dist_at`, (jy, jx, 0) of the fine cell to read
        (``dist[jy, jx]·fc − off``, its row computed first if not done) or (−1, −1, −1.0)
        outside; else (−1, −1, value): 1e3 in the map's n × n cells of ``cell`` from (x0, y0),
        −1 outside. (The callers read the row themselves: a helper that takes the arrays costs
        ~0.1 µs per call.)"""
        if fine:
            jx = int(np.floor((px - x0) / fc))
            jy = int(np.floor((py - y0) / fc))
            if jx >= 0 and jx < mm and jy >= 0 and jy < nn:
                return jy, jx, 0.0
            return -1, -1, -1.0
        ix = int(np.floor((px - x0) / cell))
        iy = int(np.floor((py - y0) / cell))
        return -1, -1, (1e3 if (ix >= 0 and ix < n and iy >= 0 and iy < n) else -1.0)

    @_jit
    def segment_ok(x, y, px, py, length, par, unk, has_unk, fine, g2, cols, done, dist):  # noqa: F811
        """``Navigator._segment_ok`` after its length (``length`` = math.hypot(px − x, py − y)
        > 1e-6, Python's), operation for operation: the points every half cell along the
        segment are all in the map, keep ``r_ray`` of clearance (or, within 0.5 m, no less than
        the robot's own) and, with the unknown distances, keep ``thr`` from never-seen cells or
        get no nearer to them than ``tol`` less than the robot, within ``look_ahead``. The
        clearance as ``LocalMap.clearance_at`` (:func:`_clear_idx`; ``fine``: the map's fine transform
        g2, cols, done, dist, its rows computed when first read).
        ``par`` = (x0, y0, cell, n, fc, off, r_ray, radius, look_ahead, tol)."""
        x0, y0, cell, nf, fc, off, r_ray, radius, look_ahead, tol = par
        n = int(nf)
        k = cols.shape[0]
        s = np.empty((2, k), np.int64)
        t = np.empty(k, np.int64)
        nn, mm = dist.shape
        kk = math.ceil(length / (0.5 * cell))
        step = length / kk
        dx = px - x
        dy = py - y
        for j in range(1, kk + 1):
            sj = np.float64(j) * step
            ix = int(np.floor((x + dx * sj / length - x0) / cell))
            iy = int(np.floor((y + dy * sj / length - y0) / cell))
            if not (ix >= 0 and ix < n and iy >= 0 and iy < n):
                return False
        jy, jx, c0 = _clear_idx(x, y, fine, x0, y0, cell, n, fc, nn, mm)
        if jy >= 0:
            if not done[jy]:
                _row(g2, cols, jy, dist, s, t)
                done[jy] = True
            c0 = np.float64(dist[jy, jx]) * fc - off
        thr = 0.0
        u0 = 0.0
        if has_unk:
            rx = int(np.floor((x - x0) / cell))
            ry = int(np.floor((y - y0) / cell))
            u0 = unk[ry, rx] if (rx >= 0 and rx < n and ry >= 0 and ry < n) else 0.0
            v = u0 - 0.15
            thr = radius if u0 >= radius else (v if v > 0.0 else 0.0)
        for j in range(1, kk + 1):
            sj = np.float64(j) * step
            qx = x + dx * sj / length
            qy = y + dy * sj / length
            jy, jx, c = _clear_idx(qx, qy, fine, x0, y0, cell, n, fc, nn, mm)
            if jy >= 0:
                if not done[jy]:
                    _row(g2, cols, jy, dist, s, t)
                    done[jy] = True
                c = np.float64(dist[jy, jx]) * fc - off
            if not (c >= r_ray or (c >= c0 - NEAR_TOL_M and sj <= 0.5)):
                return False
            if has_unk:
                u = unk[int(np.floor((qy - y0) / cell)), int(np.floor((qx - x0) / cell))]
                if not (u >= thr or u >= u0 - tol or sj > look_ahead):
                    return False
        return True

    @_jit
    def centred(path, offs, soft, par, fine, g2, cols, done, dist, out):  # noqa: F811
        """``Navigator._centred`` operation for operation on ``path`` ((k, 2), k >= 3) into
        ``out``: each point's normal from its neighbours' difference (``np.hypot``; 1 where
        0), the clearance (as :func:`segment_ok`) at the point moved along it by each of ``offs``
        (sorted by size: ties keep the smaller), and the point moved to the largest where its
        own is below ``soft`` and the largest is larger. ``par`` = (x0, y0, cell, n, fc, off)."""
        x0, y0, cell, nf, fc, off = par
        n = int(nf)
        k = cols.shape[0]
        s = np.empty((2, k), np.int64)
        t = np.empty(k, np.int64)
        nn, mm = dist.shape
        np_ = path.shape[0]
        no = offs.shape[0]
        for i in range(np_):
            if i == 0:
                d0 = path[1, 0] - path[0, 0]
                d1 = path[1, 1] - path[0, 1]
            elif i == np_ - 1:
                d0 = path[i, 0] - path[i - 1, 0]
                d1 = path[i, 1] - path[i - 1, 1]
            else:
                d0 = path[i + 1, 0] - path[i - 1, 0]
                d1 = path[i + 1, 1] - path[i - 1, 1]
            nrm = np.hypot(d0, d1)
            if nrm == 0:
                nrm = 1.0
            nx = -d1 / nrm
            ny = d0 / nrm
            px = path[i, 0]
            py = path[i, 1]
            out[i, 0] = px
            out[i, 1] = py
            qx = px + nx * offs[0]
            qy = py + ny * offs[0]
            jy, jx, c_first = _clear_idx(qx, qy, fine, x0, y0, cell, n, fc, nn, mm)
            if jy >= 0:
                if not done[jy]:
                    _row(g2, cols, jy, dist, s, t)
                    done[jy] = True
                c_first = np.float64(dist[jy, jx]) * fc - off
            if not c_first < soft:
                continue
            best = c_first
            bx = qx
            by = qy
            for j in range(1, no):
                qx = px + nx * offs[j]
                qy = py + ny * offs[j]
                jy, jx, c = _clear_idx(qx, qy, fine, x0, y0, cell, n, fc, nn, mm)
                if jy >= 0:
                    if not done[jy]:
                        _row(g2, cols, jy, dist, s, t)
                        done[jy] = True
                    c = np.float64(dist[jy, jx]) * fc - off
                if c > best:
                    best, bx, by = c, qx, qy
            if best > c_first:
                out[i, 0] = bx
                out[i, 1] = by

    @_jit
    def path_points(field, fy, fx, cx, cy, steps, tol, offs, soft, par, fine, g2, cols, done, dist, ix, iy, out):  # noqa: F811
        """``Navigator._path`` from its start block (cx, cy): :func:`descend` (into ``ix``, ``iy``,
        length steps + 1), the cells' centres (``LocalMap.centre_of``) and, from 3 points on,
        :func:`centred`, into ``out`` ((steps + 1, 2)); returns the number of points.
        ``par`` = (x0, y0, cell, n, fc, off)."""
        k = descend(field, fy, fx, cx, cy, steps, tol, ix, iy)
        x0, y0, cell = par[0], par[1], par[2]
        pts = np.empty((k, 2))
        for i in range(k):
            pts[i, 0] = x0 + (np.float64(ix[i]) + 0.5) * cell
            pts[i, 1] = y0 + (np.float64(iy[i]) + 0.5) * cell
        if k < 3:
            out[:k] = pts
        else:
            centred(pts, offs, soft, par, fine, g2, cols, done, dist, out[:k])
        return k

    @_jit
    def arc_lengths(path, lookahead, seg, arc):  # noqa: F811
        """``Navigator._carrot``'s segment lengths (``np.hypot`` of the differences) and arc
        lengths (their cumulative sum from 0, in order) of ``path`` ((k, 2), k >= 2) into ``seg``
        (k − 1) and ``arc`` (k); returns the last point within ``lookahead`` along the path
        (``np.searchsorted(arc, lookahead, side="right") − 1``) clamped to 1 .. k − 1."""
        k = path.shape[0]
        arc[0] = 0.0
        acc = 0.0
        for i in range(k - 1):
            v = np.hypot(path[i + 1, 0] - path[i, 0], path[i + 1, 1] - path[i, 1])
            seg[i] = v
            acc += v
            arc[i + 1] = acc
        hi = 0
        while hi < k and arc[hi] <= lookahead:
            hi += 1
        hi -= 1
        return max(1, min(hi, k - 1))

    @_jit
    def sq_dist(feat, out):  # noqa: F811
        """Euclidean distance (float32 ``out``, in cells) from every cell to the nearest True
        cell of ``feat`` (at least one): the exact squared distance in integers (:func:`col_dist`
        then :func:`row_dist` on every row), then one float32 square root.

        When every column holds a feature (the never-seen cells of the map: most of it), a row
        is 0 outside its first and last cell a, b of non-zero column distance, and inside them
        within b − a + 1 of a zero one (a − 1 or b + 1), so only the columns within that of
        [a, b] can be a cell's nearest: the envelope is made of those alone (the same exact
        minimum)."""
        n, m = feat.shape
        cols = np.empty(m, np.int64)
        k = feature_cols(feat, cols)
        cols = cols[:k]
        g2 = np.empty((n, k), np.int64)
        col_dist(feat, cols, g2)
        if k < m:
            row_dist(g2, cols, np.arange(n), out)
            return
        s = np.empty((2, m), np.int64)
        t = np.empty(m, np.int64)
        for y in range(n):
            gy = g2[y]
            a = 0
            while a < m and gy[a] == 0:
                a += 1
            if a == m:
                out[y, :] = 0.0
                continue
            b = m - 1
            while gy[b] == 0:
                b -= 1
            lo = max(0, 2 * a - b - 1)
            hi = min(m, 2 * b - a + 2)
            q = _envelope(gy[lo:hi], cols[lo:hi], m, s, t)
            out[y, b + 1:] = 0.0
            for u in range(b, a - 1, -1):
                while t[q] > u:
                    q -= 1
                d = u - s[0, q]
                out[y, u] = np.sqrt(np.float32(d * d + s[1, q]))
            out[y, :a] = 0.0

    @_jit
    def rasterise(points, x0, y0, cell, old, occ):  # noqa: F811
        """``LocalMap.set_obstacles``: ``occ`` (all False on entry) gets the cells
        floor((x − x0)/cell), floor((y − y0)/cell) of the points inside it; returns whether
        it differs from ``old``."""
        n, m = occ.shape
        for k in range(points.shape[0]):
            ix = int(np.floor((points[k, 0] - x0) / cell))
            iy = int(np.floor((points[k, 1] - y0) / cell))
            if ix >= 0 and ix < m and iy >= 0 and iy < n:
                occ[iy, ix] = True
        for i in range(n):
            for j in range(m):
                if occ[i, j] != old[i, j]:
                    return True
        return False

    @_jit
    def rasterise_fine(points, x0, y0, cell, occ):  # noqa: F811
        """``occ`` (all False on entry) gets the cells floor((x − x0)/cell), floor((y − y0)/cell)
        of the points inside it (the fine grid of ``LocalMap.set_obstacles``); returns whether
        any point was inside."""
        n, m = occ.shape
        anyin = False
        for k in range(points.shape[0]):
            ix = int(np.floor((points[k, 0] - x0) / cell))
            iy = int(np.floor((points[k, 1] - y0) / cell))
            if ix >= 0 and ix < m and iy >= 0 and iy < n:
                occ[iy, ix] = True
                anyin = True
        return anyin

    @_jit
    def rays(x, y, cos_h, sin_h, s, unk, d, known, has_unk, has_d, par, fine, g2, cols, done, dist, sc,  # noqa: F811
             free_len, known_len):
        """``Navigator._rays`` operation for operation: for every heading h the points
        (x + cos_h[h]·s[j], y + sin_h[h]·s[j]) with their clearance (:func:`_clear_idx`, as
        ``LocalMap.clearance_at``: the fine transform g2, cols, done, dist when ``fine``; only
        the points up to the first impassable one are read), in their map cells (outside the
        map: unknown-distance 0, cost-to-go inf, not known free). A point is passable if its
        clearance is at least ``r_ray`` (or, within 0.5 m, no less than the robot's own) and,
        with the unknown distances, it keeps ``thr`` from never-seen cells or gets no nearer to
        them than ``tol`` less than the robot, within ``look_ahead``. Per heading: the score
        (min over the passable run from the robot of cost-to-go + pw·s; inf if none or without
        a plan), the run's length × ``step_free`` and its known-free start × ``step_known``.
        ``par`` = (x0, y0, cell, r_ray, radius, look_ahead, tol, pw, step_free, step_known, n,
        fc, off)."""
        x0, y0, cell, r_ray, radius, look_ahead, tol, pw, step_free, step_known, nf, fc, off = par
        n = int(nf)
        kc = cols.shape[0]
        s_ = np.empty((2, kc), np.int64)
        t_ = np.empty(kc, np.int64)
        nn, mm = dist.shape
        jy, jx, c0 = _clear_idx(x, y, fine, x0, y0, cell, n, fc, nn, mm)
        if jy >= 0:
            if not done[jy]:
                _row(g2, cols, jy, dist, s_, t_)
                done[jy] = True
            c0 = np.float64(dist[jy, jx]) * fc - off
        rx = int(np.floor((x - x0) / cell))
        ry = int(np.floor((y - y0) / cell))
        inside0 = rx >= 0 and rx < n and ry >= 0 and ry < n
        thr = 0.0
        u0 = 0.0
        if has_unk:
            u0 = unk[ry, rx] if inside0 else 0.0
            thr = radius if u0 >= radius else max(0.0, u0 - 0.15)
        for h in range(cos_h.shape[0]):
            kn = True
            cnt = 0
            kcnt = 0
            best = np.inf
            for j in range(s.shape[0]):
                sj = s[j]
                qx = x + cos_h[h] * sj
                qy = y + sin_h[h] * sj
                ix = int(np.floor((qx - x0) / cell))
                iy = int(np.floor((qy - y0) / cell))
                ins = ix >= 0 and ix < n and iy >= 0 and iy < n
                jy, jx, cj = _clear_idx(qx, qy, fine, x0, y0, cell, n, fc, nn, mm)
                if jy >= 0:
                    if not done[jy]:
                        _row(g2, cols, jy, dist, s_, t_)
                        done[jy] = True
                    cj = np.float64(dist[jy, jx]) * fc - off
                good = cj >= r_ray or (cj >= c0 - NEAR_TOL_M and sj <= 0.5)
                if has_unk:
                    u = unk[iy, ix] if ins else 0.0
                    good = good and (u >= thr or u >= u0 - tol or sj > look_ahead)
                if not good:
                    break
                cnt += 1
                if has_d:
                    dv = d[iy, ix] if ins else np.inf
                    v = dv + pw * sj
                    if v < best:
                        best = v
                kn = kn and ins and known[iy, ix]
                if kn:
                    kcnt += 1
            sc[h] = best
            free_len[h] = cnt * step_free
            known_len[h] = kcnt * step_known

    @_jit
    def staircase(q, out):  # noqa: F811
        """``LocalMap._staircase`` operation for operation on the polygon ``q`` ((k, 2) int32,
        the camera point first, k >= 3): per wedge j between columns j and j+1 (ranges r from
        the camera, ``np.hypot``), both ends pulled in to the nearer range, rounded to int32
        into ``out`` ((2k − 3, 2): the camera point, then two vertices per wedge)."""
        k = q.shape[0]
        c0 = np.float64(q[0, 0])
        c1 = np.float64(q[0, 1])
        out[0, 0] = q[0, 0]
        out[0, 1] = q[0, 1]
        ra = np.hypot(np.float64(q[1, 0]) - c0, np.float64(q[1, 1]) - c1)
        for j in range(k - 2):
            ea0 = np.float64(q[j + 1, 0]) - c0
            ea1 = np.float64(q[j + 1, 1]) - c1
            eb0 = np.float64(q[j + 2, 0]) - c0
            eb1 = np.float64(q[j + 2, 1]) - c1
            rb = np.hypot(eb0, eb1)
            m = ra if ra < rb else rb
            fa = m / ra if ra > 0 else 0.0
            fb = m / rb if rb > 0 else 0.0
            out[1 + 2 * j, 0] = np.int32(np.rint(c0 + ea0 * fa))
            out[1 + 2 * j, 1] = np.int32(np.rint(c1 + ea1 * fa))
            out[2 + 2 * j, 0] = np.int32(np.rint(c0 + eb0 * fb))
            out[2 + 2 * j, 1] = np.int32(np.rint(c1 + eb1 * fb))
            ra = rb

    @_jit
    def staircase_box(q, out, one, n, half):  # noqa: F811
        """``LocalMap._fill_free`` before its fill: :func:`staircase` of ``q`` into ``out``, the
        polygon's cell box (its vertices' min // ``one`` and max // ``one`` + 1, in int32 as numpy,
        clipped to the n × n map) and, if the box is not empty, the polygon moved by
        (cx0·one + half, cy0·one + half) in place. Returns (cx0, cy0, cx1, cy1)."""
        staircase(q, out)
        k = out.shape[0]
        lx, ly = out[0, 0], out[0, 1]
        hx, hy = lx, ly
        for i in range(1, k):
            vx, vy = out[i, 0], out[i, 1]
            lx = vx if vx < lx else lx
            ly = vy if vy < ly else ly
            hx = vx if vx > hx else hx
            hy = vy if vy > hy else hy
        cx0 = max(np.int64(lx // one), 0)
        cy0 = max(np.int64(ly // one), 0)
        cx1 = min(np.int64(hx // one) + 1, n)
        cy1 = min(np.int64(hy // one) + 1, n)
        if cx0 < cx1 and cy0 < cy1:
            ox = np.int32(cx0 * one + half)
            oy = np.int32(cy0 * one + half)
            for i in range(k):
                out[i, 0] -= ox
                out[i, 1] -= oy
        return cx0, cy0, cx1, cy1

    @_jit
    def or_centres(mask, f, free, y0, x0):  # noqa: F811
        """``LocalMap._fill_free``'s centre rule: free[y0 + i, x0 + j] |= the OR of the 2x2 fine
        pixels of ``mask`` at the centre of cell (i, j) (rows and columns f·i + f//2 − 1, f·i + f//2)."""
        h = f // 2
        n = mask.shape[0] // f
        m = mask.shape[1] // f
        for i in range(n):
            r0 = mask[f * i + h - 1]
            r1 = mask[f * i + h]
            fr = free[y0 + i]
            for j in range(m):
                a = f * j + h - 1
                fr[x0 + j] |= r0[a] | r0[a + 1] | r1[a] | r1[a + 1]

    @_jit
    def descend(field, fy, fx, cx, cy, steps, tol, ix, iy):  # noqa: F811
        """``planner.descend`` into ``ix``, ``iy`` (length steps + 1); returns the cells visited."""
        nb, mb = field.shape
        ix[0] = fx[cy, cx]
        iy[0] = fy[cy, cx]
        k = 1
        for _ in range(steps):
            bv = field[cy, cx]
            bx = -1
            by = -1
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    if dy == 0 and dx == 0:
                        continue
                    ny = cy + dy
                    nx = cx + dx
                    if 0 <= ny < nb and 0 <= nx < mb:
                        v = field[ny, nx]
                        if v < bv - tol:
                            bx, by, bv = nx, ny, v
            if bx < 0:
                break
            cx, cy = bx, by
            ix[k] = fx[cy, cx]
            iy[k] = fy[cy, cx]
            k += 1
        return k

    @_jit
    def plan_cost(clear, free, y0, y1, x0, x1, r_lethal, soft_range, span, soft_cost, unk_add, px, py, mx0, my0,
                  cell, mul, lethal, cost, on):  # noqa: F811
        """``Navigator.plan``'s cost map over the window [y0, y1) × [x0, x1) of the map in one
        pass: lethal = clearance below ``r_lethal``; cost = 1 + soft_cost·soft² with soft the
        clipped (soft_range − clearance)/span, plus ``unk_add`` on never-free cells; then the
        cells of the previous path (``px``, ``py``, odometry frame; their map cells as
        ``LocalMap.cell_of``) and their 8 neighbours (``cv2.dilate`` by a 3×3 square) times
        ``mul``. ``on`` is scratch (h × w uint8)."""
        h, w = y1 - y0, x1 - x0
        for i in range(h):
            cr = clear[y0 + i]
            fr = free[y0 + i]
            for j in range(w):
                c = cr[x0 + j]
                lethal[i, j] = c < r_lethal
                s = (soft_range - c) / span
                s = 0.0 if s < 0.0 else s
                s = 1.0 if s > 1.0 else s
                v = 1.0 + soft_cost * s * s
                cost[i, j] = v + (unk_add if fr[x0 + j] == 0 else 0.0)
        if px.shape[0] == 0:
            return
        anyon = False
        for i in range(h):
            for j in range(w):
                on[i, j] = 0
        for q in range(px.shape[0]):
            ix = np.int64(np.floor((px[q] - mx0) / cell)) - x0
            iy = np.int64(np.floor((py[q] - my0) / cell)) - y0
            if ix >= 0 and ix < w and iy >= 0 and iy < h:
                anyon = True
                for a in range(max(iy - 1, 0), min(iy + 2, h)):
                    for b in range(max(ix - 1, 0), min(ix + 2, w)):
                        on[a, b] = 1
        if not anyon:
            return
        for i in range(h):
            for j in range(w):
                if on[i, j]:
                    cost[i, j] *= mul

    @_jit
    def plan_field(cost, lethal, src, val, has_val, clear, y0, x0, k, max_rounds, pad, scale, lim, tol, big, bcell,
                   d, dblk, fy, fx, dd):  # noqa: F811
        """``Navigator.plan`` on blocks of k × k cells in one call: per block (the window padded
        to whole blocks) the cheapest passable cell's cost (lethal: none passable), the sources'
        OR, their smallest start value / k; the cost-to-go (``planner.cost_to_go``, by
        :func:`sweep_rounds`) into ``d``; ``dblk`` = d·bcell; each block's clearest passable cell
        (``argmax`` over its cells in row-major order, the first of equal ones) as map cells
        ``fy``, ``fx``; ``dd`` = float32 of d·k where finite, else 0 (the bilinear read-back's
        input, ``navigator._read_back``). Returns the rounds run."""
        h, w = cost.shape
        nb, mb = d.shape
        c = np.empty((nb, mb))
        lc = np.empty((nb, mb), np.bool_)
        am = np.empty((nb, mb), np.int64)
        anysrc = False
        for bi in range(nb):
            for bj in range(mb):
                cmin = np.inf
                sor = False
                vmin = np.inf
                best = -np.inf
                arg = 0
                idx = 0
                for dy in range(k):
                    i = bi * k + dy
                    for dx in range(k):
                        j = bj * k + dx
                        if i < h and j < w:
                            le = lethal[i, j]
                            cf = np.inf if le else cost[i, j]
                            cl = -np.inf if le else clear[y0 + i, x0 + j]
                            s = src[i, j]
                            v = (val[i, j] if has_val else 0.0) if s else np.inf
                            cmin = cf if cf < cmin else cmin
                            sor = sor or s
                            vmin = v if v < vmin else vmin
                            if cl > best:
                                best = cl
                                arg = idx
                        idx += 1
                am[bi, bj] = arg
                le = not np.isfinite(cmin)
                lc[bi, bj] = le
                c[bi, bj] = big if le else cmin
                if sor and not le:
                    d[bi, bj] = vmin / k
                    anysrc = True
                else:
                    d[bi, bj] = np.inf
        rounds = 0
        if anysrc:
            rounds = sweep_rounds(d, c, max_rounds, pad, scale, lim, tol)
        for bi in range(nb):
            for bj in range(mb):
                if lc[bi, bj]:
                    d[bi, bj] = np.inf
                v = d[bi, bj]
                dblk[bi, bj] = v * bcell
                a = am[bi, bj]
                r = bi * k + a // k
                fy[bi, bj] = (r if r < h - 1 else h - 1) + y0
                q = bj * k + a % k
                fx[bi, bj] = (q if q < w - 1 else w - 1) + x0
                dd[bi, bj] = np.float32(v * k) if np.isfinite(v) else np.float32(0.0)
        return rounds

    @_jit
    def plan_fill(up, wt, d, lethal, k, cell, y0, x0, full):  # noqa: F811
        """``Navigator.plan``'s read-back: ``full`` (the map) inf, and over the window (lethal's
        shape) the bilinear field over the finite blocks, ``up`` / ``wt`` (float32 each, float64
        here; ``navigator._read_back``) · cell, inf where the cell is lethal or its block's field
        ``d`` is not finite (``cv2.INTER_NEAREST`` of the exact k-times upscale reads block
        (i // k, j // k))."""
        h, w = lethal.shape
        n, m = full.shape
        for i in range(n):
            for j in range(m):
                full[i, j] = np.inf
        for i in range(h):
            for j in range(w):
                if lethal[i, j] or not np.isfinite(d[i // k, j // k]):
                    v = np.inf
                else:
                    v = np.float64(up[i, j]) / np.float64(wt[i, j])
                full[y0 + i, x0 + j] = v * cell

    @_jit
    def rasterise_fine_cmp(points, x0, y0, cell, occ, old, old_n):  # noqa: F811
        """:func:`rasterise_fine` that also compares with the previous grid ``old`` holding
        ``old_n`` True cells (−1: there is none): returns (the number of cells set, whether one of
        them is not set in ``old``). The grids are equal iff none is new and the counts agree."""
        n, m = occ.shape
        cnt = 0
        new = False
        for k in range(points.shape[0]):
            ix = int(np.floor((points[k, 0] - x0) / cell))
            iy = int(np.floor((points[k, 1] - y0) / cell))
            if ix >= 0 and ix < m and iy >= 0 and iy < n and not occ[iy, ix]:
                occ[iy, ix] = True
                cnt += 1
                if old_n >= 0 and not old[iy, ix]:
                    new = True
        return cnt, new

    @_jit
    def mask_bounds(mask):  # noqa: F811
        """(first, last) column and (first, last) row of ``mask`` holding a True cell; all −1 if
        there is none."""
        n, m = mask.shape
        c0, c1, r0, r1 = m, -1, -1, -1
        for i in range(n):
            row = mask[i]
            lo = -1
            for j in range(m):
                if row[j]:
                    lo = j
                    break
            if lo < 0:
                continue
            if r0 < 0:
                r0 = i
            r1 = i
            hi = lo
            for j in range(m - 1, lo - 1, -1):
                if row[j]:
                    hi = j
                    break
            c0 = lo if lo < c0 else c0
            c1 = hi if hi > c1 else c1
        if r0 < 0:
            return -1, -1, -1, -1
        return c0, c1, r0, r1

    @_jit
    def scaled(src, scale, sub, out):  # noqa: F811
        """out = float64(src)·scale − sub (numpy's ``src.astype(np.float64) * scale - sub``)."""
        n, m = src.shape
        for i in range(n):
            for j in range(m):
                out[i, j] = np.float64(src[i, j]) * scale - sub

    @_jit
    def noise_held(fp, fs, cand, x0, y0, cell, sx0, sy0, k, r2, held):  # noqa: F811
        """``Navigator._noise_relief``'s lenses: for every far-seen point (``fp`` odometry frame,
        ``fs`` its ray shift) whose map cell (as ``LocalMap.cell_of``, less the window's origin
        sx0, sy0) is in the window (``cand``'s shape), the candidate cells within k cells of it
        whose centre (``LocalMap.centre_of``) is nearer than √r2 to both ends of its ray interval
        (fp − fs, fp + fs) are set in ``held``."""
        h, w = cand.shape
        for q in range(fp.shape[0]):
            px, py = fp[q, 0], fp[q, 1]
            ix = np.int64(np.floor((px - x0) / cell)) - sx0
            iy = np.int64(np.floor((py - y0) / cell)) - sy0
            if not (ix >= 0 and ix < w and iy >= 0 and iy < h):
                continue
            bx, by = px - fs[q, 0], py - fs[q, 1]
            ex, ey = px + fs[q, 0], py + fs[q, 1]
            for jy in range(max(iy - k, 0), min(iy + k + 1, h)):
                cy = y0 + (np.float64(jy + sy0) + 0.5) * cell
                row = cand[jy]
                for jx in range(max(ix - k, 0), min(ix + k + 1, w)):
                    if row[jx]:
                        cx = x0 + (np.float64(jx + sx0) + 0.5) * cell
                        a = cx - bx
                        b = cy - by
                        if a * a + b * b < r2:
                            a = cx - ex
                            b = cy - ey
                            if a * a + b * b < r2:
                                held[jy, jx] = True

    @_jit
    def track_points(g, cell, key_mul, cx, cy, pk, p_rmin, p_xy, p_shift, noise, dmax, dmin, key, rmin, shift):  # noqa: F811
        """``Navigator._track_points`` after its early returns, for the guard's points ``g``
        (n ≥ 1) from the camera at (cx, cy): each point's cell key, its range r (``np.hypot``),
        the nearest range rmin (the previous rmin of the first previous point with the same key,
        in the previous keys ``pk``'s stable sort order, min r; kept if that point did not move),
        and its shift (dx, dy)·δ/max(r, 1e-9) with δ = min(noise·rmin², dmax), 0 below dmin
        (kept if the point did not move) into ``key``, ``rmin``, ``shift``."""
        n = g.shape[0]
        m = pk.shape[0]
        srt = True
        for i in range(1, m):
            if pk[i] < pk[i - 1]:
                srt = False
                break
        if srt:                    # a stable sort of sorted keys is the identity
            order = np.arange(m)
        else:
            order = np.argsort(pk, kind="mergesort")
        spk = np.empty(m, np.int64)
        for i in range(m):
            spk[i] = pk[order[i]]
        walk = True                # the new keys in order too: one merge walk finds every position
        for i in range(n):
            kk = np.int64(np.floor(g[i, 0] / cell)) * key_mul + np.int64(np.floor(g[i, 1] / cell))
            key[i] = kk
            if i and kk < key[i - 1]:
                walk = False
        pos = 0
        for i in range(n):
            kk = key[i]
            dx = g[i, 0] - cx
            dy = g[i, 1] - cy
            r = np.hypot(dx, dy)
            rm = r
            keep = False
            jc = 0
            if m:
                if walk:                 # leftmost position of kk in spk (np.searchsorted, side left)
                    while pos < m and spk[pos] < kk:
                        pos += 1
                    lo = pos
                else:
                    lo, hi = 0, m
                    while lo < hi:
                        mid = (lo + hi) >> 1
                        if spk[mid] < kk:
                            lo = mid + 1
                        else:
                            hi = mid
                jc = order[lo if lo < m - 1 else m - 1]
                if lo < m and pk[jc] == kk:
                    pr = p_rmin[jc]
                    rm = pr if pr < r else r            # np.minimum
                    keep = p_xy[jc, 0] == g[i, 0] and p_xy[jc, 1] == g[i, 1]
                    if keep:
                        rm = pr
            rmin[i] = rm
            if keep:
                shift[i, 0] = p_shift[jc, 0]
                shift[i, 1] = p_shift[jc, 1]
            else:
                d = noise * rm * rm
                d = dmax if dmax < d else d
                d = 0.0 if d < dmin else d
                rs = r if r > 1e-9 else 1e-9
                shift[i, 0] = dx * d / rs
                shift[i, 1] = dy * d / rs

    @_jit
    def heard_mark(sp, x0, y0, cell, k, reach2, a):  # noqa: F811
        """``Navigator._note_heard``'s marks: for every sonar point (``sp`` rows x, y, ...) the
        cells of ``a`` (n × n) within k cells of its map cell (``LocalMap.cell_of``) whose centre
        (``LocalMap.centre_of``) is within √reach2 of it are set."""
        n = a.shape[0]
        for q in range(sp.shape[0]):
            px, py = sp[q, 0], sp[q, 1]
            ix = np.int64(np.floor((px - x0) / cell))
            iy = np.int64(np.floor((py - y0) / cell))
            for jy in range(max(iy - k, 0), min(iy + k + 1, n)):
                cy = y0 + (np.float64(jy) + 0.5) * cell
                b = cy - py
                for jx in range(max(ix - k, 0), min(ix + k + 1, n)):
                    cx = x0 + (np.float64(jx) + 0.5) * cell
                    c = cx - px
                    if c * c + b * b <= reach2:
                        a[jy, jx] = True
