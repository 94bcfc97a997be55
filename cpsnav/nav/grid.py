"""The rolling local map of the robust mode: occupied / free / unknown cells in the odometry frame.

- **Occupied** cells are the collision guard's obstacle memory (:class:`cpsnav.safety.Guard`):
  points above the floor from every depth frame (the same height test as the paper's ground
  subtraction, from the camera mount), kept while out of view — nearer than the camera's
  0.5 m minimum range, behind the robot, below the tilt — and dropped only when the camera sees
  through where they were. The map rasterises them (one memory, two uses).
- **Free** cells are carved from each frame: along every (subsampled) image column, from the
  camera to just before the first obstacle pixel, or to the farthest floor pixel if there is
  none (at most ``nav.free_range_m``), as one polygon per frame in which the wedge between two
  adjacent columns reaches only as far as the nearer of them; a cell is free when its centre
  is in the polygon (to within a fine cell); the robot's own disc is free. Free is
  sticky (the camera cannot see behind the robot, and the way just driven stays known free).
- **Unknown** is everything else.

The window is ``size_m`` square, ``cell_m`` cells, axis-aligned in the odometry frame and shifted
by whole cells (contents kept) when the robot comes within a quarter of the window of an edge.
Arrays are indexed ``[iy, ix]``; cell (ix, iy) covers ``[x0 + ix·cell, x0 + (ix+1)·cell)``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams
from cpsnav.nav import _kernels

__all__ = ["LocalMap"]

_SHIFT = 4   # fixed-point bits for cv2.fillPoly
_FINE = 4    # clearance is computed on cells this many times finer than the map's
_FINE_BITS = _FINE.bit_length() - 1   # _FINE = 2**_FINE_BITS: the polygon's fixed point on the fine grid
_SQRT2 = math.sqrt(2.0)
_FLOOR_MAX = 2.0 ** 62  # cell_of's scalar path: below this, math.floor is numpy's floor and int64 cast
_NO_G2, _NO_COLS = np.zeros((1, 0), np.int64), np.zeros(0, np.int64)   # fine_view without obstacles
_NO_DONE, _NO_DIST = np.zeros(1, np.bool_), np.zeros((1, 1), np.float32)


class LocalMap:
    """Rolling occupancy grid (module docstring). ``observe`` per frame, ``set_obstacles`` with
    the guard's points, ``clearance_m`` for the planner."""

    def __init__(self, nav: NavParams, camera: CameraParams, safety: SafetyParams):
        self.nav = nav
        self.camera = camera
        self.safety = safety
        self.cell = float(nav.cell_m)
        self.n = max(4, int(round(nav.size_m / self.cell)))
        self.fine_cell = self.cell / _FINE              # clearance_at's fine cell and its offset (the kernels')
        self.fine_off = _SQRT2 * (self.cell / _FINE)
        self.free = np.zeros((self.n, self.n), dtype=np.uint8)
        self.occ = np.zeros((self.n, self.n), dtype=bool)
        self.x0: float | None = None
        self.y0: float | None = None
        self._ray_key = None
        self._clear: np.ndarray | None = None
        self._seen: np.ndarray | None = None   # (free > 0) | occ, until either changes
        self._unk: np.ndarray | None = None    # unknown_m() and the seen mask it was made from
        self._unk_seen: np.ndarray | None = None
        self._focc: np.ndarray | None = None     # the obstacle points on the fine grid (clearance)
        self._focc_n: int | None = None          # ... its number of True cells (kernel path; None: not counted)
        self._seen_b: tuple | None = None        # (seen mask, its bounds): seen_bounds()
        self._fine: _LazyDistance | None = None  # their distance transform [fine cells]
        self.shifts = 0                       # window moves so far (a plan older than one is stale)
        _kernels.warm()                       # compile before the loop runs, not in its first frame

    # ------------------------------------------------------------------ geometry
    def _place(self, x: float, y: float) -> None:
        """Centre the window on (x, y) the first time; later shift it by whole cells once the
        robot is within a quarter window of an edge (free space is kept, shifted)."""
        half = 0.5 * self.n * self.cell
        if self.x0 is None:
            self.x0 = math.floor((x - half) / self.cell) * self.cell
            self.y0 = math.floor((y - half) / self.cell) * self.cell
            return
        q = 0.25 * self.n * self.cell
        lx, ly = x - self.x0, y - self.y0
        size = self.n * self.cell
        if q <= lx <= size - q and q <= ly <= size - q:
            return
        sx = int(round((lx - half) / self.cell))
        sy = int(round((ly - half) / self.cell))
        self.free = _shifted(self.free, sx, sy)
        self.occ = _shifted(self.occ, sx, sy)
        self.x0 += sx * self.cell
        self.y0 += sy * self.cell
        self._clear = self._seen = self._unk = self._focc = None
        self._focc_n = None
        self.shifts += 1

    def cell_of(self, x, y):
        """(ix, iy) integer cell indices of odometry-frame points (may be outside the window)."""
        if isinstance(x, float) and isinstance(y, float):   # one point (the per-tick callers): no numpy
            fx, fy = (x - self.x0) / self.cell, (y - self.y0) / self.cell
            if -_FLOOR_MAX < fx < _FLOOR_MAX and -_FLOOR_MAX < fy < _FLOOR_MAX:   # NaN and huge: numpy's cast
                return math.floor(fx), math.floor(fy)
        ix = np.floor((np.asarray(x) - self.x0) / self.cell).astype(np.int64)
        iy = np.floor((np.asarray(y) - self.y0) / self.cell).astype(np.int64)
        return ix, iy

    def centre_of(self, ix, iy):
        return self.x0 + (np.asarray(ix) + 0.5) * self.cell, self.y0 + (np.asarray(iy) + 0.5) * self.cell

    def inside(self, ix, iy):
        return (ix >= 0) & (ix < self.n) & (iy >= 0) & (iy < self.n)

    # ------------------------------------------------------------------ updates
    def observe(self, frame, pose: tuple[float, float, float]) -> None:
        """Carve the free space one depth frame shows from ``pose`` (odometry frame)."""
        x, y, th = pose
        self._place(x, y)
        poly = self._free_polygon(frame, pose)
        if poly is not None:
            self._fill_free(poly)
        # the robot stands on its own disc
        r = max(1, int(self.safety.radius_m / self.cell))
        cx, cy = (x - self.x0) / self.cell, (y - self.y0) / self.cell
        cv2.circle(self.free, (int(cx), int(cy)), r, 1, -1)
        self._seen = None

    def _pull_back(self) -> float:
        """How far before the nearest obstacle pixel a column's free range ends: half a fine
        cell. (Half a map cell while every cell the outline touched was freed; with the
        centre rule of :meth:`_fill_free` that left the truly free cell before a face unknown.)"""
        return 0.5 * self.cell / _FINE

    @staticmethod
    def _staircase(poly: np.ndarray) -> np.ndarray:
        """The free polygon with each wedge between two adjacent columns carved only to the
        nearer of their two ranges (camera point first, then one vertex per column, as
        :meth:`_free_polygon` returns it). A polygon edge straight from a near column's end to
        a far one's cuts through the space behind the near one's obstacle (behind a wall's end,
        which the next column passes); a lone column seeing far between two near ones is a
        spike whose grazed cells were freed."""
        if _kernels.ENABLED:
            q = np.ascontiguousarray(poly.reshape(-1, 2), dtype=np.int32)
            if q.shape[0] < 3:
                return poly
            out = np.empty((2 * q.shape[0] - 3, 2), np.int32)
            _kernels.staircase(q, out)
            return out.reshape(-1, 1, 2)
        q = poly.reshape(-1, 2).astype(np.float64)
        c, e = q[0], q[1:] - q[0]
        if e.shape[0] < 2:
            return poly
        r = np.hypot(e[:, 0], e[:, 1])
        m = np.minimum(r[:-1], r[1:])                   # per wedge j (columns j, j+1)
        with np.errstate(divide="ignore", invalid="ignore"):
            fa = np.where(r[:-1] > 0, m / r[:-1], 0.0)
            fb = np.where(r[1:] > 0, m / r[1:], 0.0)
        out = np.empty((2 * m.size + 1, 2))
        out[0] = c
        out[1::2] = c + e[:-1] * fa[:, None]
        out[2::2] = c + e[1:] * fb[:, None]
        return np.rint(out).astype(np.int32).reshape(-1, 1, 2)

    def _fill_free(self, poly: np.ndarray) -> None:
        """Mark free the cells whose centre the free polygon covers (``poly``: fixed-point cell
        coordinates, ``_SHIFT`` bits, x = (x - x0)/cell; :meth:`_staircase` first). OpenCV
        centres pixel i on coordinate i and also fills every pixel its outline touches; on the
        map's own cells that freed the cell half a cell towards +x/+y and any cell the outline
        grazed: in maze_small at 320x240 (docs/scenarios.md) the cells of a wall face no frame
        had shown, where a column's ray passed 1-4 cm in front of the face and a polygon edge cut
        behind the wall's end; 17 s later the robot drove into that face. So the polygon is
        filled on the ``_FINE`` times finer grid, shifted by half a fine cell (fine pixel j then
        covers [j, j+1)), and a cell is free if one of the 2x2 fine cells at its centre is
        filled: its centre is inside the polygon to within about a fine cell."""
        one = 1 << _SHIFT
        fbits = _SHIFT - _FINE_BITS             # the same integers, read as fine-grid fixed point
        f = _FINE
        if _kernels.ENABLED and poly.shape[0] >= 3:    # the staircase, its box and the shift in one call
            q = np.ascontiguousarray(poly.reshape(-1, 2), dtype=np.int32)
            out = np.empty((2 * q.shape[0] - 3, 2), np.int32)
            cx0, cy0, cx1, cy1 = _kernels.staircase_box(q, out, one, self.n, 1 << (fbits - 1))
            if cx0 >= cx1 or cy0 >= cy1:
                return
            mask = np.zeros(((cy1 - cy0) * f, (cx1 - cx0) * f), np.uint8)
            cv2.fillPoly(mask, [out.reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=fbits)
            _kernels.or_centres(mask, f, self.free, cy0, cx0)
            return
        q = self._staircase(poly).reshape(-1, 2)
        lo = q.min(axis=0) // one
        hi = q.max(axis=0) // one + 1
        cx0, cy0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        cx1, cy1 = min(int(hi[0]), self.n), min(int(hi[1]), self.n)
        if cx0 >= cx1 or cy0 >= cy1:
            return
        off = np.array([cx0 * one + (1 << (fbits - 1)), cy0 * one + (1 << (fbits - 1))], np.int32)
        mask = np.zeros(((cy1 - cy0) * f, (cx1 - cx0) * f), np.uint8)
        cv2.fillPoly(mask, [(q - off).reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=fbits)
        if _kernels.ENABLED:
            _kernels.or_centres(mask, f, self.free, cy0, cx0)
            return
        h = f // 2
        centre = mask[h - 1::f, h - 1::f] | mask[h - 1::f, h::f] | mask[h::f, h - 1::f] | mask[h::f, h::f]
        self.free[cy0:cy1, cx0:cx1] |= centre

    def set_obstacles(self, points: np.ndarray) -> None:
        """Occupied cells = the cells of the guard's remembered points ((N, >=2) x, y); the
        points are also rasterised on the fine grid of :meth:`clearance_m`. The clearance is
        kept if no fine cell changed, the seen mask if no cell did."""
        occ = np.zeros_like(self.occ)
        if not (points.shape[0] and self.x0 is not None):
            changed = bool(self.occ.any())
        elif _kernels.ENABLED and points.dtype == np.float64:
            changed = _kernels.rasterise(np.ascontiguousarray(points), float(self.x0), float(self.y0), self.cell,
                                         self.occ, occ)
        else:
            ix, iy = self.cell_of(points[:, 0], points[:, 1])
            ok = self.inside(ix, iy)
            occ[iy[ok], ix[ok]] = True
            changed = not np.array_equal(occ, self.occ)
        if changed:
            self._seen = None
        focc = None
        if points.shape[0] and self.x0 is not None:
            nf = self.n * _FINE
            fc = self.cell / _FINE
            if _kernels.ENABLED and points.dtype == np.float64:
                focc = np.zeros((nf, nf), dtype=bool)
                old = self._focc
                old_n = -1 if old is None else (self._focc_n if self._focc_n is not None else int(np.count_nonzero(old)))
                cnt, new = _kernels.rasterise_fine_cmp(np.ascontiguousarray(points), float(self.x0), float(self.y0), fc,
                                                       focc, old if old is not None else _NO_DONE.reshape(1, 1), old_n)
                if not cnt:
                    focc = None
                # equal grids: no cell that is not in the old one, and as many (no whole-grid compare)
                same = (focc is None and old is None) or (focc is not None and old is not None and not new
                                                          and cnt == old_n)
                if not same:
                    self._clear = None
                self.occ = occ
                self._focc, self._focc_n = focc, (cnt if focc is not None else None)
                return
            else:
                jx = np.floor((points[:, 0] - self.x0) / fc).astype(np.int64)
                jy = np.floor((points[:, 1] - self.y0) / fc).astype(np.int64)
                good = (jx >= 0) & (jx < nf) & (jy >= 0) & (jy < nf)
                if good.any():
                    focc = np.zeros((nf, nf), dtype=bool)
                    focc[jy[good], jx[good]] = True
        same = (focc is None and self._focc is None) or (
            focc is not None and self._focc is not None and np.array_equal(focc, self._focc))
        if not same:
            self._clear = None
        self.occ = occ
        self._focc, self._focc_n = focc, None

    def clearance_m(self) -> np.ndarray:
        """Per cell: distance [m] from the cell centre to the nearest obstacle point, to within
        a fine cell (``cell/_FINE``): the points are rasterised on that finer grid, whose distance
        transform is read at the fine cells around each cell centre (the smallest of the four
        there, each half a fine cell off it), less half a fine cell: within about a fine cell
        of the true distance (a planner's estimate; :meth:`clearance_at` is the conservative
        one). Large where nothing
        is occupied. (On the map's own cells a 0.75 m gap could lose 0.1 m and close.)"""
        if self._clear is None:
            if self._focc is not None:
                f = _FINE
                fc = self.cell / f
                self._fine = _LazyDistance(self._focc)     # rows computed when read (clearance_at)
                # the smallest of the 2x2 fine cells at each cell centre
                d4 = self._fine.block_centre(f)
                self._clear = _metres(d4, fc, 0.5 * fc)
            else:
                self._clear = np.full(self.occ.shape, 1e3)
                self._fine = None
        return self._clear

    def clearance_at(self, x, y) -> np.ndarray:
        """Distance [m] from odometry-frame points to the nearest obstacle point, from the fine
        distance transform of :meth:`clearance_m`, less a fine cell's diagonal (the point and the
        obstacle lie anywhere in theirs): never above the true distance, at most ~2 fine cells
        below it. -1 outside the window, large where nothing is occupied."""
        if self._clear is None:
            self.clearance_m()
        if isinstance(x, float) and isinstance(y, float) and self._fine is not None:
            return self._fine.at_point(float(x), float(y), self.x0, self.y0, self.cell / _FINE, _SQRT2 * (self.cell / _FINE))
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self._fine is None:
            ix, iy = self.cell_of(x, y)
            return np.where(self.inside(ix, iy), 1e3, -1.0)
        fc = self.cell / _FINE
        return self._fine.at(x, y, self.x0, self.y0, fc, _SQRT2 * fc)

    def fine_view(self) -> tuple:
        """The fine distance transform as the kernels read it (:func:`cpsnav.nav._kernels._clear_at`):
        (fine, g2, cols, done, dist) after :meth:`clearance_m`; ``fine`` False (and empty arrays)
        where nothing is occupied. Kernel path only."""
        if self._clear is None:
            self.clearance_m()
        f = self._fine
        if f is None:
            return False, _NO_G2, _NO_COLS, _NO_DONE, _NO_DIST
        if f.g2 is None:          # made on the numpy path: every row is done
            return True, _NO_G2, _NO_COLS, f.done, f.dist
        return True, f.g2, f.cols, f.done, f.dist

    def known_free(self) -> np.ndarray:
        return (self.free > 0) & ~self.occ

    def seen(self) -> np.ndarray:
        """Cells ever seen: free or occupied (bool; do not modify, it is cached)."""
        if self._seen is None:
            self._seen = (self.free > 0) | self.occ
        return self._seen

    def seen_bounds(self) -> tuple[int, int, int, int] | None:
        """(first, last) column and (first, last) row holding a seen cell, None if none is seen
        (cached with :meth:`seen`)."""
        seen = self.seen()
        if self._seen_b is None or self._seen_b[0] is not seen:
            if _kernels.ENABLED:
                c0, c1, r0, r1 = _kernels.mask_bounds(seen)
                b = None if r0 < 0 else (int(c0), int(c1), int(r0), int(r1))
            else:
                cols = np.flatnonzero(seen.any(axis=0))
                rows = np.flatnonzero(seen.any(axis=1))
                b = None if not cols.size else (int(cols[0]), int(cols[-1]), int(rows[0]), int(rows[-1]))
            self._seen_b = (seen, b)
        return self._seen_b[1]

    def unknown_m(self) -> np.ndarray:
        """Per cell: distance [m] from the cell centre to the nearest never-seen cell, minus half a
        cell (do not modify; recomputed only when the seen cells changed)."""
        seen = self.seen()
        if self._unk is None or not np.array_equal(seen, self._unk_seen):
            if seen.all():      # nothing unknown: OpenCV's "no zero pixel" value, as before
                dist = cv2.distanceTransform(seen.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            else:
                dist = _distance(~seen)
            self._unk = _metres(dist, self.cell, 0.5 * self.cell)
            self._unk_seen = seen
        return self._unk

    # ------------------------------------------------------------------ free space
    def _free_polygon(self, frame, pose) -> np.ndarray | None:
        cam, sp = self.camera, self.safety
        depth = np.asarray(frame.depth_m, dtype=np.float32)
        H, W = depth.shape
        K = frame.intrinsics
        s = max(1, int(round(W / 80)))           # ~80 columns and 60 rows whatever the size
        key = (H, W, float(K.fx), float(K.fy), float(K.cx), float(K.cy), float(cam.tilt_deg), s)
        if key != self._ray_key:
            xc = ((np.arange(0, W, s) - K.cx) / K.fx)
            yc = ((np.arange(0, H, s) - K.cy) / K.fy)
            t = math.radians(cam.tilt_deg)
            st, ct = math.sin(t), math.cos(t)
            self._a = (st + yc * ct)[:, None]                 # height drop per metre of depth
            self._b = (ct - yc * st)[:, None]                 # forward per metre of depth
            self._nx = -xc[None, :]                           # left per metre of depth
            self._hr = np.hypot(self._b, self._nx)            # horizontal range per metre of depth
            self._ray_key = key
        x, y, th = (float(v) for v in pose)
        c, sn = math.cos(th), math.sin(th)
        scale = (1 << _SHIFT) / self.cell
        if _kernels.ENABLED:
            ncol = -(-W // s)
            pts = np.empty((ncol + 1, 1, 2), np.int32)
            k_obs, ro, k_flo, rf = np.empty(ncol, np.int64), np.empty(ncol), np.empty(ncol, np.int64), np.empty(ncol)
            ok = _kernels.free_polygon(depth, s, self._a.ravel(), self._hr, float(cam.height_m),
                                       float(sp.min_height_m), float(sp.height_noise_per_m2), float(sp.max_height_m),
                                       self._b.ravel(), self._nx.ravel(), self._pull_back(), float(self.nav.free_range_m),
                                       float(cam.forward_m), (x, y, th, c, sn), float(self.x0), float(self.y0), scale,
                                       k_obs, ro, k_flo, rf, pts)
            return pts if ok else None
        d = depth[::s, ::s].astype(np.float64)
        with np.errstate(invalid="ignore"):
            valid = d > 0                                      # NaN compares false
            height = cam.height_m - d * self._a
            bar = sp.min_height_m + sp.height_noise_per_m2 * d * d
            obst = valid & (height >= bar) & (height <= sp.max_height_m)
            floor = valid & (height < bar)
            r = d * self._hr
        r_obs = np.where(obst, r, np.inf)
        k_obs = np.argmin(r_obs, axis=0)
        r_flo = np.where(floor, r, -1.0)
        k_flo = np.argmax(r_flo, axis=0)
        cols = np.arange(d.shape[1])
        ro = r_obs[k_obs, cols]
        rf = r_flo[k_flo, cols]
        has_o = np.isfinite(ro)
        k = np.where(has_o, k_obs, k_flo)
        rng = np.where(has_o, ro - self._pull_back(), np.maximum(rf, 0.0))
        rng = np.minimum(rng, self.nav.free_range_m)
        if not (rng > 0.3).any():
            return None
        b = self._b[k, 0]
        nx = self._nx[0, cols]
        hn = np.hypot(b, nx)
        ux, uy = b / hn, nx / hn                               # unit direction in the robot frame
        fx = cam.forward_m + rng * ux
        fy = rng * uy
        px = np.concatenate([[x + c * cam.forward_m], x + c * fx - sn * fy])
        py = np.concatenate([[y + sn * cam.forward_m], y + sn * fx + c * fy])
        pts = np.column_stack([(px - self.x0) * scale, (py - self.y0) * scale])
        return np.rint(pts).astype(np.int32).reshape(-1, 1, 2)


def _metres(d: np.ndarray, scale: float, sub: float) -> np.ndarray:
    """``d.astype(np.float64) * scale - sub`` (a distance transform in cells to metres)."""
    if _kernels.ENABLED and d.ndim == 2:
        out = np.empty(d.shape)
        _kernels.scaled(d, float(scale), float(sub), out)
        return out
    return d.astype(np.float64) * scale - sub


def _distance(features: np.ndarray) -> np.ndarray:
    """float32 Euclidean distance [cells] from every cell to the nearest True cell of
    ``features`` (at least one): the exact squared distance (an integer), rounded once by a
    float32 square root. Deterministic, unlike OpenCV's precise distance transform, whose last
    bits (up to ~4 ulp) vary with its threads and with what its buffers held before (it reads
    memory it did not write; measured with opencv 5.1.0 on grids whose width is not a multiple
    of its vector size). The numpy path rounds OpenCV's distance squared to the integer, which
    its error (< 1e-5 of the distance) cannot cross; the kernel computes it exactly."""
    if _kernels.ENABLED:
        out = np.empty(features.shape, np.float32)
        _kernels.sq_dist(np.ascontiguousarray(features), out)
        return out
    dist = cv2.distanceTransform((~features).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.sqrt(np.rint(dist.astype(np.float64) ** 2).astype(np.float32))


class _LazyDistance:
    """The distance transform of :func:`_distance` for a large grid of which only some rows are
    read: with the kernels, the column pass is done at once and each row's pass when the row is
    first read (:meth:`rows`, :meth:`at`), both over the columns that hold a feature only (a
    column without one is never a cell's nearest: the guard's points fill a few of the fine grid's
    columns); on the numpy path every row at once. The same values either way."""

    def __init__(self, features: np.ndarray):
        n = features.shape[0]
        if _kernels.ENABLED:
            feat = np.ascontiguousarray(features)
            cols = np.empty(feat.shape[1], np.int64)
            self.cols = cols[:_kernels.feature_cols(feat, cols)]     # only these take part
            self.g2 = np.empty((feat.shape[0], self.cols.size), np.int64)
            _kernels.col_dist(feat, self.cols, self.g2)
            self.dist = np.empty(features.shape, np.float32)
            self.done = np.zeros(n, dtype=bool)
        else:
            self.g2 = None
            self.dist = _distance(features)
            self.done = np.ones(n, dtype=bool)

    def rows(self, rows: np.ndarray) -> np.ndarray:
        """``dist`` with at least these rows computed."""
        if self.g2 is not None:
            todo = rows[~self.done[rows]]
            if todo.size:
                _kernels.row_dist(self.g2, self.cols, np.ascontiguousarray(todo, dtype=np.int64), self.dist)
                self.done[todo] = True
        return self.dist

    def block_centre(self, f: int) -> np.ndarray:
        """Per block of f×f cells: the smallest distance over the 2×2 cells at its centre (rows
        and columns f·i + f//2 − 1, f·i + f//2), float32; the kernel needs no row of ``dist``."""
        h = f // 2
        if self.g2 is not None:
            n, m = self.dist.shape
            out = np.empty((n // f, m // f), np.float32)
            _kernels.block_centre_dist(self.g2, self.cols, m, f, out)
            return out
        d = self.dist
        return np.minimum(np.minimum(d[h - 1::f, h - 1::f], d[h - 1::f, h::f]), np.minimum(d[h::f, h - 1::f], d[h::f, h::f]))

    def at_point(self, x: float, y: float, x0: float, y0: float, cell: float, off: float) -> float:
        """:meth:`at` of one point, as a float (the same value)."""
        n, m = self.dist.shape
        fx, fy = (x - x0) / cell, (y - y0) / cell
        if not (-_FLOOR_MAX < fx < _FLOOR_MAX and -_FLOOR_MAX < fy < _FLOOR_MAX):
            return float(self.at(np.float64(x), np.float64(y), x0, y0, cell, off))
        jx, jy = math.floor(fx), math.floor(fy)
        if not (0 <= jx < m and 0 <= jy < n):
            return -1.0
        if not self.done[jy]:
            self.rows(np.array([jy], dtype=np.int64))
        return float(self.dist[jy, jx]) * cell - off

    def at(self, x, y, x0: float, y0: float, cell: float, off: float) -> np.ndarray:
        """``dist[iy, ix]·cell − off`` at the cells (floor((x − x0)/cell), floor((y − y0)/cell)) of
        the points (any shape, float64), −1 outside the grid."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.g2 is not None:
            out = np.empty(x.size)
            _kernels.dist_at(np.ascontiguousarray(x).ravel(), np.ascontiguousarray(y).ravel(), float(x0),
                             float(y0), float(cell), float(off), self.g2, self.cols, self.done, self.dist, out)
            return out.reshape(x.shape)
        n, m = self.dist.shape
        jx = np.floor((x - x0) / cell).astype(np.int64)
        jy = np.floor((y - y0) / cell).astype(np.int64)
        ok = (jx >= 0) & (jx < m) & (jy >= 0) & (jy < n)
        v = self.dist[np.clip(jy, 0, n - 1), np.clip(jx, 0, m - 1)].astype(np.float64) * cell - off
        return np.where(ok, v, -1.0)


def _shifted(a: np.ndarray, sx: int, sy: int) -> np.ndarray:
    """``a`` moved so that new[iy, ix] = old[iy + sy, ix + sx] (zeros where nothing was)."""
    out = np.zeros_like(a)
    n, m = a.shape
    if abs(sx) >= m or abs(sy) >= n:
        return out
    src_y = slice(max(0, sy), n + min(0, sy))
    dst_y = slice(max(0, -sy), n - max(0, sy))
    src_x = slice(max(0, sx), m + min(0, sx))
    dst_x = slice(max(0, -sx), m - max(0, sx))
    out[dst_y, dst_x] = a[src_y, src_x]
    return out
