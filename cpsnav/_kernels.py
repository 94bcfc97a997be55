"""Fused per-tick kernels of the cpsnav core (the guidance's ROI segmentation,
:mod:`cpsnav.guidance`; the guard's obstacle memory, :mod:`cpsnav.safety`), compiled by numba.

Each kernel does in one pass what the numpy code in its module does with many whole-array
passes and temporaries, with the same floating-point operations in the same order and the same
types (float32 where numpy computes in float32, float64 elsewhere; no fast-math, no fused
multiply-add, numpy's error model), so both paths give bit-identical results;
``tests/cpsnav/test_kernels.py`` checks that. Where numpy calls a libm function whose result
numba need not reproduce to the last bit (``np.hypot`` near a threshold), the kernel reports the
case and the caller takes the numpy path for that call.

The numpy code is the fallback: it is used when numba cannot be imported, or when the
environment variable ``CPSNAV_NUMBA=0`` is set (read when this module is first imported; the
same switch as the synthetic camera's kernels, :mod:`hil._kernels`). Compiled code is cached on
disk (numba's ``cache=True``).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["ENABLED", "path_steps", "segment_roi", "regime_stats", "guard_points", "guard_cells", "guard_merge", "guard_keep",
           "guard_local", "guard_nearest", "guard_path", "guard_admissible"]



def path_steps(v, w, v0, decel, t_hold, xs, ys):
    """The guard's predicted path (``Guard._path``) into xs, ys (n + 1 points, robot frame):
    speed from v0 towards v at ``decel`` while the command holds (``t_hold``), then braking to
    rest with the turn fading out. Plain Python, so that it is both the numpy path's code and,
    compiled, the kernels' (:func:`guard_path`); min/max are written out as Python's builtins
    pick (the first of equal values)."""
    n = xs.shape[0] - 1
    t_stop = t_hold + (v0 if v0 > v else v) / decel + 0.05
    dt = t_stop / n
    adt = decel * dt
    v_fade = 1e-3 if 1e-3 > v else v
    cos, sin = math.cos, math.sin
    px = py = th = 0.0
    sp = v0
    xs[0] = 0.0
    ys[0] = 0.0
    for i in range(1, n + 1):
        t = i * dt
        if t <= t_hold:
            target = v
            wi = w
        else:
            target = 0.0
            f = 1.0 - (t - t_hold) * decel / v_fade
            wi = w * (f if f > 0.0 else 0.0)          # max(0.0, f)
        if sp < target:
            q = sp + adt
            sp = target if target < q else q          # min(sp + adt, target)
        else:
            q = sp - adt
            sp = target if target > q else q          # max(sp - adt, target)
        th_mid = th + 0.5 * wi * dt
        px += sp * dt * cos(th_mid)
        py += sp * dt * sin(th_mid)
        th += wi * dt
        xs[i] = px
        ys[i] = py


ENABLED = False
segment_roi = regime_stats = guard_points = guard_cells = guard_merge = guard_keep = guard_local = guard_nearest = guard_path = guard_admissible = None

if os.environ.get("CPSNAV_NUMBA", "1").strip() not in ("0", "false", "no", "off"):
    try:
        import numba
    except ImportError:  # the documented fallback: the numpy code of each module
        numba = None
    if numba is not None:
        ENABLED = True
        _jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath=False)

        @_jit
        def segment_roi(depth, bits, r0, r1, c0, c1, lim, kind, rmax, rb1, counts, counts_near, weights):  # noqa: F811
            """``Guidance._segment`` plus the strategy's column weights and the near-obstacle
            column counts of ``_regime`` in one pass over the ROI rows r0:r1, columns c0:c1 of
            the depth image ``depth`` (float32) and its bit patterns ``bits`` (its uint32 view): valid pixel <=> bits - 1 <
            bits(inf) - 1; obstacle <=> bits - 1 < lim[r, c] (lim = bits(limit) - 1). Per ROI
            column: obstacle pixels (``counts``), those with bits - 1 <= rb1 (``counts_near``),
            and the float32 sum in row order of the weight of each obstacle pixel: its depth
            (kind 0), 1/depth (1) or rmax - depth (2). Returns (valid, obstacles, smallest
            obstacle depth's bits or 0). Adding +0.0 for a pixel that is no obstacle
            leaves a column sum (>= +0) unchanged, as the zeros in numpy's masked sum do."""
            nc = c1 - c0
            for j in range(nc):
                counts[j] = 0
                counts_near[j] = 0
                weights[j] = np.float32(0.0)
            n_valid = 0
            top = np.uint32(0x7F7FFFFF)
            one = np.uint32(1)
            big = np.uint32(0xFFFFFFFF)
            zero = np.float32(0.0)
            minb = big
            for r in range(r0, r1):   # a branch-free inner loop (kind is loop-invariant), so that it vectorises
                brow = bits[r, c0:c1]
                lrow = lim[r - r0]
                drow = depth[r, c0:c1]
                for j in range(nc):
                    b1 = brow[j] - one
                    m = b1 < lrow[j]
                    n_valid += b1 < top
                    counts[j] += m
                    counts_near[j] += m & (b1 <= rb1)
                    minb = min(minb, b1 if m else big)
                    d = drow[j]
                    w = d if kind == 0 else ((np.float32(1.0) / d) if kind == 1 else rmax - d)
                    weights[j] += w if m else zero
            n_obst = 0
            for j in range(nc):
                n_obst += counts[j]
            return n_valid, n_obst, (np.int64(minb) + 1) if n_obst else np.int64(0)

        @_jit
        def _median(buf, n):
            """``guidance._median`` of buf[:n] (float32): the middle value, or the float64 mean of
            the two middle ones (the order statistics do not depend on how they are found)."""
            s = np.sort(buf[:n])
            k = n // 2
            if n % 2:
                return np.float64(s[k])
            return 0.5 * (np.float64(s[k - 1]) + np.float64(s[k]))

        @_jit
        def _column_median(depth, bits, r0, r1, col, lim, j, near, rb1, buf):
            """The median of ROI column j's obstacle depths in row order (within the reaction
            range if ``near``): ``Guidance._column_depths`` then ``_median``."""
            one = np.uint32(1)
            m = 0
            for r in range(r0, r1):
                b1 = bits[r, col] - one
                if b1 < lim[r - r0, j] and (not near or b1 <= rb1):
                    buf[m] = depth[r, col]
                    m += 1
            return _median(buf, m) if m else np.nan

        @_jit
        def regime_stats(depth, bits, ground, has_ground, pr0, pr1, pc0, pc1, maxr, thr, limit_react, react,
                         counts, min_block, jc, r0, r1, c0, lim, near, rb1, buf):  # noqa: F811
            """``Guidance._regime``'s inputs from the frame in one call: the centre patch test
            (``_patch_mask``: 0 < d <= maxr, ground − d > thr, d <= react if ``limit_react``;
            float32 comparisons, as numpy's with a Python float) and its median depth (of the
            obstacle pixels if facing, else of every positive finite pixel; NaN if none); if not
            facing, the passage's bounding columns (the nearest ROI columns left and right of
            ``jc`` with counts >= min_block, -1 if none; ``jc`` itself blocked: 1 in the third
            field) and their median obstacle depths (NaN for none). ``buf``: float32 scratch of
            at least max(patch size, r1 - r0)."""
            zero = np.float32(0.0)
            npm = 0
            for r in range(pr0, pr1):
                for c in range(pc0, pc1):
                    d = depth[r, c]
                    ok = (d > zero) and (d <= maxr)
                    if has_ground:
                        ok = ok and (ground[r, c] - d) > thr
                    if limit_react:
                        ok = ok and d <= react
                    npm += ok
            size = (pr1 - pr0) * (pc1 - pc0)
            facing = size > 0 and npm * 2 >= size
            m = 0
            for r in range(pr0, pr1):
                for c in range(pc0, pc1):
                    d = depth[r, c]
                    if facing:
                        ok = (d > zero) and (d <= maxr)
                        if has_ground:
                            ok = ok and (ground[r, c] - d) > thr
                        if limit_react:
                            ok = ok and d <= react
                    else:
                        ok = (d > zero) and np.isfinite(d)
                    if ok:
                        buf[m] = d
                        m += 1
            center = _median(buf, m) if m else np.nan
            left = -1
            right = -1
            zl = np.nan
            zr = np.nan
            blocked = 0
            if not facing:
                if counts[jc] >= min_block:
                    blocked = 1
                else:
                    for j in range(jc - 1, -1, -1):
                        if counts[j] >= min_block:
                            left = j
                            break
                    for j in range(jc + 1, counts.shape[0]):
                        if counts[j] >= min_block:
                            right = j
                            break
                    if left >= 0:
                        zl = _column_median(depth, bits, r0, r1, c0 + left, lim, left, near, rb1, buf)
                    if right >= 0:
                        zr = _column_median(depth, bits, r0, r1, c0 + right, lim, right, near, rb1, buf)
            return facing, center, blocked, left, right, zl, zr

        @_jit
        def guard_points(d, stride, arow, brow, ncol, hc, minh, noise, maxh, fwd_m, x, y, c, s, r2lo, r2hi,
                         cell, owx, owy, ohz, okx, oky):  # noqa: F811
            """``safety._points_robot`` and the memory-range/cell part of ``Guard.observe`` in one
            call over the subsampled pixels (row-major): the obstacle pixels within the memory
            range, as odometry-frame x, y, the height, and the grid cell. float32 as numpy for
            the height test, float64 after. Returns (n, ambiguous, the cells' bounding box kx0, kx1,
            ky0, ky1): ``ambiguous`` > 0 if some point lies within the hypot band of the range
            (the caller then uses numpy). Per subsampled row: its pixels copied contiguous, the
            height test, and (if any pixel passes) the odometry-frame position and cell of every
            pixel, each a branch-free loop (they vectorise); then the passing pixels in order."""
            H, W = d.shape
            ws = ncol.shape[0]
            n = 0
            amb = 0
            zero = np.float32(0.0)
            kx0 = ky0 = np.iinfo(np.int64).max
            kx1 = ky1 = np.iinfo(np.int64).min
            tz = np.empty(ws, np.float32)     # the row's subsampled depths
            tok = np.empty(ws, np.bool_)      # ... that pass the height test
            th = np.empty(ws, np.float32)     # their height
            tx = np.empty(ws)                 # odometry-frame x, y, squared range, floor(x|y / cell)
            ty = np.empty(ws)
            tq = np.empty(ws)
            fx = np.empty(ws)
            fy = np.empty(ws)
            nc = np.empty(ws)
            for j in range(ws):
                nc[j] = np.float64(ncol[j])
            i = 0
            for r in range(0, H, stride):
                a = arow[i]
                b = np.float64(brow[i])
                row = d[r]
                for j in range(ws):
                    tz[j] = row[j * stride]
                anyok = False
                for j in range(ws):
                    z32 = tz[j]
                    h = hc - z32 * a
                    ok = (h >= minh + noise * z32 * z32) & (h <= maxh) & (z32 > zero)
                    tok[j] = ok
                    th[j] = h
                    anyok |= ok
                if anyok:
                    for j in range(ws):
                        z = np.float64(tz[j])
                        f = fwd_m + z * b
                        le = z * nc[j]
                        wx = x + c * f - s * le
                        wy = y + s * f + c * le
                        dx = wx - x
                        dy = wy - y
                        tq[j] = dx * dx + dy * dy
                        tx[j] = wx
                        ty[j] = wy
                        fx[j] = np.floor(wx / cell)
                        fy[j] = np.floor(wy / cell)
                    for j in range(ws):
                        if tok[j]:
                            q = tq[j]
                            if q <= r2lo:
                                owx[n] = tx[j]
                                owy[n] = ty[j]
                                ohz[n] = np.float64(th[j])
                                kx = np.int64(fx[j])
                                ky = np.int64(fy[j])
                                okx[n] = kx
                                oky[n] = ky
                                kx0 = min(kx0, kx)
                                kx1 = max(kx1, kx)
                                ky0 = min(ky0, ky)
                                ky1 = max(ky1, ky)
                                n += 1
                            elif not q >= r2hi:
                                amb += 1
                i += 1
            return n, amb, kx0, kx1, ky0, ky1

        @_jit
        def guard_cells(kx, ky, n, kx0, ky0, nxg, nyg, okx, oky, grid, first, dup):  # noqa: F811
            """``safety._first_per_cell`` on its dense grid: the index of the first point in every
            cell the frame touches, in the grid's (kx, ky) order, into ``first`` (returns their
            number m); ``dup[k]``: remembered cell k is touched (returns whether any is)."""
            ng = nxg * nyg
            for g in range(ng):
                grid[g] = n
            for i in range(n):
                lin = (kx[i] - kx0) * nyg + (ky[i] - ky0)
                if grid[lin] == n:
                    grid[lin] = i
            m = 0
            for g in range(ng):
                if grid[g] < n:
                    first[m] = grid[g]
                    m += 1
            anydup = False
            for k in range(okx.size):
                ix = okx[k] - kx0
                iy = oky[k] - ky0
                t = False
                if ix >= 0 and ix < nxg and iy >= 0 and iy < nyg:
                    t = grid[ix * nyg + iy] < n
                dup[k] = t
                anydup = anydup or t
            return m, anydup

        @_jit
        def guard_merge(pts, seen, okx, oky, live, wx, wy, hz, kx, ky, first, m, mul, now,
                        opts, oseen, onkx, onky):  # noqa: F811
            """The memory after a frame: the surviving remembered points (``live``) and the new
            ones (``first[:m]``, whose keys kx·mul + ky increase), merged by key, as the sorted
            memory that ``Guard.observe`` builds with np.insert. Returns the count."""
            no = pts.shape[0]
            i = 0
            j = 0
            o = 0
            while True:
                while i < no and not live[i]:
                    i += 1
                if i < no and j < m:
                    take_old = okx[i] * mul + oky[i] < kx[first[j]] * mul + ky[first[j]]
                elif i < no:
                    take_old = True
                elif j < m:
                    take_old = False
                else:
                    break
                if take_old:
                    opts[o, 0] = pts[i, 0]
                    opts[o, 1] = pts[i, 1]
                    opts[o, 2] = pts[i, 2]
                    oseen[o] = seen[i]
                    onkx[o] = okx[i]
                    onky[o] = oky[i]
                    i += 1
                else:
                    f = first[j]
                    opts[o, 0] = wx[f]
                    opts[o, 1] = wy[f]
                    opts[o, 2] = hz[f]
                    oseen[o] = now
                    onkx[o] = kx[f]
                    onky[o] = ky[f]
                    j += 1
                o += 1
            return o

        @_jit
        def guard_keep(pts, seen, depth, now, memory_s, x, y, r2lo, r2hi, c, s, fwd_m, hc, st, ct, fx, fy, cx, cy,
                       zlo, zhi, keep):  # noqa: F811
            """``Guard._keep`` per remembered point: age, memory range and seen-through. Returns
            the number of points within the hypot band of the range (then the caller uses
            numpy). A branch-free pass computes every point's age and range test and its
            projection into the image (it vectorises); a second one reads the depth image at
            the points in view."""
            H, W = depth.shape
            ulim = W - 1.5
            vlim = H - 1.5
            amb = 0
            n = pts.shape[0]
            vis = np.empty(n, np.bool_)     # kept so far and in view: read the image there
            tz = np.empty(n)                # camera-frame depth and image position
            tu = np.empty(n)
            tv = np.empty(n)
            for k in range(n):
                kp = (now - seen[k]) <= memory_s
                dx = pts[k, 0] - x
                dy = pts[k, 1] - y
                q = dx * dx + dy * dy
                inr = q <= r2lo
                amb += (not inr) & (not q >= r2hi)
                kp = kp & inr
                fr = c * dx + s * dy - fwd_m
                lr = -s * dx + c * dy
                dz = pts[k, 2] - hc
                zc = fr * ct - dz * st
                uu = cx + fx * (-lr) / zc
                vv = cy + fy * (-fr * st - dz * ct) / zc
                keep[k] = kp
                vis[k] = kp & (zc >= zlo) & (zc <= zhi) & (uu >= 0.5) & (uu <= ulim) & (vv >= 0.5) & (vv <= vlim)
                tz[k] = zc
                tu[k] = uu
                tv[k] = vv
            for k in range(n):
                if vis[k]:
                    zc = tz[k]
                    dobs = np.float64(depth[np.intp(np.rint(tv[k])), np.intp(np.rint(tu[k]))])
                    tol = 0.08 + 0.03 * (zc * zc)
                    if np.isfinite(dobs) and dobs > zc + tol:
                        keep[k] = False
            return amb

        guard_path = _jit(path_steps)  # noqa: F811

        @_jit
        def guard_admissible(v, w, v0, local, decel, t_hold, radius, margin, xs, ys):  # noqa: F811
            """``Guard.admissible``: the path of :func:`guard_path` (into xs, ys) and, per path
            point, the nearest of the ``local`` points (min of squared distances, then sqrt)."""
            guard_path(v, w, v0, decel, t_hold, xs, ys)
            m = local.shape[0]
            c0 = 0.0
            for i in range(xs.shape[0]):
                best = np.inf
                for k in range(m):
                    dx = xs[i] - local[k, 0]
                    dy = ys[i] - local[k, 1]
                    dd = dx * dx + dy * dy
                    best = dd if dd < best else best
                d = np.sqrt(best) - radius
                if i == 0:
                    c0 = d
                elif d < margin and d < c0 - 1e-3:
                    return False
            return True

        @_jit
        def guard_local(pts, x, y, c, s, r2lo, r2hi, out):  # noqa: F811
            """``Guard._local``: the remembered points within the reach (squared bounds r2lo/r2hi
            of its hypot band) in the robot frame, in memory order, into ``out``. Returns (n,
            ambiguous): ``ambiguous`` > 0 if a point lies in the band (the caller uses numpy)."""
            n = 0
            amb = 0
            for k in range(pts.shape[0]):
                dx = pts[k, 0] - x
                dy = pts[k, 1] - y
                q = dx * dx + dy * dy
                if q <= r2lo:
                    out[n, 0] = c * dx + s * dy
                    out[n, 1] = -s * dx + c * dy
                    n += 1
                elif not q >= r2hi:
                    amb += 1
            return n, amb

        @_jit
        def guard_nearest(local, band):  # noqa: F811
            """For ``safety._hypot_min``: the smallest x² + y² of the points, how many points lie
            within its relative ``band`` (the candidates for the smallest hypot) and the first."""
            qmin = np.inf
            for k in range(local.shape[0]):
                q = local[k, 0] * local[k, 0] + local[k, 1] * local[k, 1]
                qmin = q if q < qmin else qmin
            lim = qmin * (1.0 + band)
            ncand = 0
            first = -1
            for k in range(local.shape[0]):
                q = local[k, 0] * local[k, 0] + local[k, 1] * local[k, 1]
                if q <= lim:
                    ncand += 1
                    first = k if first < 0 else first
            return qmin, ncand, first
