"""Fused per-pixel kernels of the synthetic camera (:mod:`hil.depthcam`), compiled by numba.

Each kernel is one pass over the image doing what the pure-numpy code in ``hil.depthcam`` does
with a dozen whole-image passes and temporaries, with the same float32 operations in the same
order (no fast-math, no fused multiply-add, numpy's error model), so both paths give
bit-identical images; ``tests/hil/test_depthcam_kernels.py`` checks that on every shipped world.

The numpy path is the fallback: it is used when numba cannot be imported, or when the
environment variable ``CPSNAV_NUMBA=0`` is set (read when this module is first imported).
Compiled code is cached on disk (numba's ``cache=True``), so only the first run on a machine
pays the ~2 s compile.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["ENABLED", "box_spans", "fill_spans", "cylinder", "noisy_depth", "exact_depth"]

ENABLED = False
box_spans = fill_spans = cylinder = noisy_depth = exact_depth = None

if os.environ.get("CPSNAV_NUMBA", "1").strip() not in ("0", "false", "no", "off"):
    try:
        import numba
    except ImportError:  # the documented fallback: the numpy path in hil.depthcam
        numba = None
    if numba is not None:
        ENABLED = True
        _jit = numba.njit(cache=True, error_model="numpy", nogil=True, fastmath=False)

        @_jit
        def _cond(alpha, r, xlo, xhi):
            """One per-row condition alpha·x >= r on the interval [xlo, xhi] (_row_intervals)."""
            if alpha > 0.0:
                q = r / alpha
                xlo = q if q > xlo else xlo
            elif alpha < 0.0:
                q = r / alpha
                xhi = q if q < xhi else xhi
            elif alpha == 0.0 and not r <= 0.0:
                xlo = np.inf
            return xlo, xhi

        @_jit
        def _to_cols(xlo, xhi, fx, cx, wd):
            """Column run [ulo, uhi) of the interval [xlo, xhi] (as SimDepthCamera._box_spans)."""
            lo = np.ceil((xlo - 1e-9) * fx + cx)
            hi = np.floor((xhi + 1e-9) * fx + cx) + 1.0
            lo = wd if np.isnan(lo) else min(max(lo, 0.0), wd)
            hi = 0.0 if np.isnan(hi) else min(max(hi, 0.0), wd)
            return np.int32(lo), np.int32(hi)

        @_jit
        def box_spans(corners, box_h, box_xy, half, cos_psi, sin_psi, cx_, cy_, c, s, hc, wmin, floor,
                      g, dz, wfloor, fx, cx, wd, A, beta, ulo, uhi):  # noqa: F811
            """``SimDepthCamera._box_spans`` in float64 scalars, operation for operation: side
            faces (back faces culled, edge-on dropped) and tops/bottoms of every box, each as
            1/Z = A[i, v] + beta[i]·xc over the column run ulo[i, v] <= u < uhi[i, v]. Fills the
            first n rows of the output arrays and returns n."""
            nb = corners.shape[0]
            H = g.shape[0]
            n = 0
            AX = np.empty(4)
            AY = np.empty(4)
            vis = np.empty(4, np.bool_)
            inside = np.empty(nb, np.bool_)
            for k in range(nb):
                for j in range(4):
                    dx = corners[k, j, 0] - cx_
                    dy = corners[k, j, 1] - cy_
                    AX[j] = dx * c + dy * s
                    AY[j] = -dx * s + dy * c
                anyvis = False
                for j in range(4):
                    jn = (j + 1) % 4
                    t = (AY[jn] - AY[j]) * AX[j] - (AX[jn] - AX[j]) * AY[j]
                    vis[j] = -t > 0.0
                    anyvis = anyvis or vis[j]
                inside[k] = not anyvis
                h = box_h[k]
                for j in range(4):
                    if anyvis and not vis[j]:
                        continue
                    jn = (j + 1) % 4
                    ax, ay, bx, by = AX[j], AY[j], AX[jn], AY[jn]
                    cr = ax * by - ay * bx
                    if not abs(cr) > 1e-12:
                        continue
                    if cr < 0:
                        ax, bx = bx, ax
                        ay, by = by, ay
                    cr = abs(cr)
                    nx = -(by - ay)
                    ny = bx - ax
                    qa = nx / -cr
                    bf = ny / cr
                    beta[n] = np.float32(bf)
                    for v in range(H):
                        gv = g[v]
                        dzv = dz[v]
                        af = qa * gv
                        lo_h = dzv / (h - hc) if h > hc else 0.0
                        lo_h = wfloor[v] if wfloor[v] >= lo_h else lo_h
                        if h < hc:
                            hi_h = -dzv / (hc - h)
                        elif h > hc or dzv <= 0.0:
                            hi_h = np.inf
                        else:
                            hi_h = -1.0
                        xlo, xhi = -np.inf, np.inf
                        xlo, xhi = _cond(-ax, ay * gv, xlo, xhi)
                        xlo, xhi = _cond(bx, -by * gv, xlo, xhi)
                        xlo, xhi = _cond(bf, (lo_h if lo_h >= wmin else wmin) - af, xlo, xhi)
                        xlo, xhi = _cond(-bf, af - hi_h, xlo, xhi)
                        A[n, v] = np.float32(af)
                        ulo[n, v], uhi[n, v] = _to_cols(xlo, xhi, fx, cx, wd)
                    n += 1
            # tops of boxes below the camera, ceilings of a box the camera is inside, and (no
            # floor) that box's bottom: W = dz / (h - hc) per row where that is positive
            for rep in range(2):
                for k in range(nb):
                    if rep == 0:
                        if not ((box_h[k] < hc or inside[k]) and box_h[k] != hc):
                            continue
                        ht = box_h[k]
                    else:
                        if floor or not inside[k]:
                            continue
                        ht = 0.0
                    ox = box_xy[k, 0] - cx_
                    oy = box_xy[k, 1] - cy_
                    lx = ox * c + oy * s
                    ly = -ox * s + oy * c
                    cp, sp = cos_psi[k], sin_psi[k]
                    ce1 = lx * cp + ly * sp
                    ce2 = lx * -sp + ly * cp
                    h1, h2 = half[k, 0], half[k, 1]
                    beta[n] = np.float32(0.0)
                    for v in range(H):
                        gv = g[v]
                        wt = dz[v] / (ht - hc)
                        wt = wt if wt > 0.0 else 0.0
                        xlo, xhi = -np.inf, np.inf
                        xlo, xhi = _cond(-sp, (ce1 - h1) * wt - gv * cp, xlo, xhi)
                        xlo, xhi = _cond(sp, gv * cp - (ce1 + h1) * wt, xlo, xhi)
                        xlo, xhi = _cond(-cp, (ce2 - h2) * wt - gv * -sp, xlo, xhi)
                        xlo, xhi = _cond(cp, gv * -sp - (ce2 + h2) * wt, xlo, xhi)
                        xlo, xhi = _cond(0.0, -1.0 if wt > wmin else 1.0, xlo, xhi)
                        A[n, v] = np.float32(wt)
                        ulo[n, v], uhi[n, v] = _to_cols(xlo, xhi, fx, cx, wd)
                    n += 1
            return n

        @_jit
        def fill_spans(buf, wfloor, floor, A, beta, ulo, uhi, xc):  # noqa: F811
            """buf[v, :] = floor inverse depth of row v (or 0); then for every primitive i and
            row v, buf[v, u] = max(buf[v, u], A[i, v] + beta[i]·xc[u]) for ulo[i, v] <= u <
            uhi[i, v] (beta[i] == 0: just A[i, v])."""
            H, W = buf.shape
            zero = np.float32(0.0)
            for v in range(H):
                f = wfloor[v] if floor else zero
                for u in range(W):
                    buf[v, u] = f
            for i in range(A.shape[0]):
                b = beta[i]
                for v in range(H):
                    lo = ulo[i, v]
                    hi = uhi[i, v]
                    if lo >= hi:
                        continue
                    a = A[i, v]
                    row = buf[v, lo:hi]
                    if b == 0.0:
                        for j in range(hi - lo):
                            cur = row[j]
                            row[j] = a if a > cur else cur
                    else:
                        xs = xc[lo:hi]
                        for j in range(hi - lo):
                            val = a + b * xs[j]
                            cur = row[j]
                            row[j] = val if val > cur else cur

        @_jit
        def cylinder(buf, v0, v1, u0, u1, lx, ly, k, h, hc, g, xc, hh, dz, wfloor):  # noqa: F811
            """``SimDepthCamera._cylinder`` inside its rectangle [v0, v1) x [u0, u1), operation for
            operation: the near side (ray-circle in the separable form), between the floor and
            the height h, then (camera above it) the top cap."""
            one = np.float32(1.0)
            zero = np.float32(0.0)
            lx32 = np.float32(lx)
            mly32 = np.float32(-ly)
            k32 = np.float32(k)
            ik32 = np.float32(1.0 / k)
            cap = hc > h
            for v in range(v0, v1):
                dzv = dz[v]
                lo = wfloor[v]
                if h > hc:
                    x = dzv / (h - hc)
                    lo = lo if lo >= x else x
                    hi = np.inf
                elif h < hc:
                    hi = -dzv / (hc - h)
                else:
                    hi = np.inf if dzv <= 0.0 else -1.0
                lo32 = np.float32(lo)
                hi32 = np.float32(hi)
                wt = dzv / (h - hc) if cap else 0.0
                wt2 = np.float32(2.0 * wt)
                kwt = np.float32(-k * wt * wt)
                wt32 = np.float32(wt)
                gv = lx32 * g[v]
                row = buf[v]
                hhr = hh[v]
                rw = row[u0:u1]
                hw = hhr[u0:u1]
                xw = xc[u0:u1]
                for j in range(u1 - u0):   # branch-free, so that it vectorises
                    hC = gv + mly32 * xw[j]
                    disc = hC * hC
                    disc = disc - k32 * hw[j]
                    d = np.sqrt(disc if disc >= zero else zero)   # np.maximum(disc, 0)
                    d = (d + hC) * ik32
                    ok = (disc >= zero) & (hC > zero) & (d >= lo32) & (d <= hi32)
                    cur = rw[j]
                    cur = d if (ok & (d > cur)) else cur
                    t = hw[j] - hC * wt2
                    cur = wt32 if (cap & (t <= kwt) & (wt32 > cur)) else cur
                    rw[j] = cur

        @_jit
        def _shadow_row(w, out, fb, thr, max_px):
            """Projector shadows of one row: left of every foreground edge (the inverse depth
            ``w`` jumps up going right by ΔW with f·b·ΔW >= ``thr``) the rint(f·b·ΔW) pixels
            ending at the edge (at most ``max_px``, clipped at the row start) get no data."""
            nan = np.float32(np.nan)
            for u in range(w.shape[0] - 1):
                d = (w[u + 1] - w[u]) * fb
                if d >= thr:     # rare (edge pixels): a branch, not a select
                    n = min(np.int32(np.rint(d)), max_px)
                    k = max(u + 1 - n, 0)
                    while k <= u:
                        out[k] = nan
                        k += 1

        @_jit
        def noisy_depth(w, noise, use_noise, quantise, inv_a, a, b, shadows, fb, thr, max_px,
                        zmin, zmax, out):  # noqa: F811
            """The Kinect model of ``SimDepthCamera._apply_noise`` in one pass per row: raw
            disparity (w - b)/a, plus noise (flat, row-major), rounded, back to 1/Z; no hit stays
            no data; range limits; then projector shadows left of foreground edges
            (:func:`_shadow_row`, only on rows that have an edge: a branch-free test first). The
            inner loops are branch-free so that they vectorise."""
            H, W = w.shape
            nan = np.float32(np.nan)
            one = np.float32(1.0)
            zero = np.float32(0.0)
            for v in range(H):
                if use_noise and quantise:
                    for u in range(W):
                        wi = w[v, u]
                        r = np.rint((wi - b) * inv_a + noise[v, u]) * a + b
                        z = one / (r if wi > zero else zero)
                        out[v, u] = nan if (z < zmin or z > zmax) else z
                elif use_noise:
                    for u in range(W):
                        wi = w[v, u]
                        r = ((wi - b) * inv_a + noise[v, u]) * a + b
                        z = one / (r if wi > zero else zero)
                        out[v, u] = nan if (z < zmin or z > zmax) else z
                elif quantise:
                    for u in range(W):
                        wi = w[v, u]
                        r = np.rint((wi - b) * inv_a) * a + b
                        z = one / (r if wi > zero else zero)
                        out[v, u] = nan if (z < zmin or z > zmax) else z
                else:
                    for u in range(W):
                        wi = w[v, u]
                        r = ((wi - b) * inv_a) * a + b
                        z = one / (r if wi > zero else zero)
                        out[v, u] = nan if (z < zmin or z > zmax) else z
                if not shadows:
                    continue
                wr = w[v]
                w1 = wr[1:]
                edge = False
                for u in range(W - 1):
                    edge |= (w1[u] - wr[u]) * fb >= thr
                if edge:
                    _shadow_row(wr, out[v], fb, thr, max_px)

        @_jit
        def exact_depth(w, zmin, zmax, out):  # noqa: F811
            """out = 1/w, NaN outside [zmin, zmax] (and where nothing was hit)."""
            H, W = w.shape
            nan = np.float32(np.nan)
            one = np.float32(1.0)
            for v in range(H):
                for u in range(W):
                    z = one / w[v, u]
                    if z < zmin or z > zmax:
                        z = nan
                    out[v, u] = z
