"""The robust mode's collision guard: obstacle memory + a stopping-distance speed governor.

Why (docs/scenarios.md): the depth camera sees nothing nearer than its minimum range (0.5 m
for a Kinect), nothing below the bottom image row (floor at ≈ 0.7 m ahead with the default
mount) and only ±31° around the heading, and the guidance has no memory. While the robot turns
or arcs past an obstacle, the obstacle leaves the view and the guidance drives into it; and under
command-link loss with ``hold`` the last command persists until the driver's lease expires.

What :class:`Guard` does, per loop tick (sans-I/O, odometry frame, SI units):

1. **Obstacle points.** A fixed subsample of the depth pixels (every ``stride``-th pixel of
   every ``stride``-th row, :meth:`Guard.stride`: the spacing at the maximum range stays within
   one memory cell, so 2 up to 320x240 and 4 at 640x480) is back-projected with the camera mount
   (``camera.height_m``, ``tilt_deg``, ``forward_m``) and the frame's intrinsics; a point whose
   height above the floor is within [``min_height_m``, ``max_height_m``] is an obstacle point.
   Points are transformed into the odometry frame with the pose at the tick and thinned to a
   ``cell_m`` grid.
2. **Memory.** A remembered point is kept until it is older than ``memory_s``, farther than
   ``memory_range_m`` from the robot, or *seen through*: it projects into the current image
   inside the depth range, and the pixel there has a valid depth clearly beyond the point (the
   ray passes through empty space where it was). A pixel with no data, the same surface again,
   or an occluding nearer surface keeps the point. So obstacles that left the field of view or entered the blind zone
   still block.
3. **Governor.** For a candidate command (v, ω) the robot's path is predicted from its measured
   speed: it reaches v at ``decel_mps2``, the command persists for ``loop.lease_s + hold_s``
   (lost packets under ``hold`` keep it until the driver's lease stops the robot), then it brakes
   at ``decel_mps2`` to rest, all on the command's turn rate. The command is admissible if along
   that path the robot disc (``radius_m``) keeps ``margin_m`` from every remembered point, or at
   least does not get nearer than it is now. :meth:`Guard.govern` returns the largest admissible
   v among a few fractions of the requested one (0 is always admissible: a disc turning in place
   cannot hit anything it does not already touch). Hard turns sweep wider arcs and so are
   slowed more.
4. **Escape.** When the governor holds the robot back while the requested turn is small (the
   obstacle is in the blind zone, the camera sees "open"), it turns in place at
   ``escape_omega_radps`` away from the nearer remembered points. The direction is latched
   until a request is admissible again (also over the guidance's own turns, which would
   otherwise alternate with it and cancel out).

5. **Sonar.** The echoes of the robot's sonar ring (:meth:`Guard.observe_sonar`, each SIP's once)
   nearer than ``sonar_range_m`` that no remembered point explains (one in the beam, no
   farther than the echo) are points on their transducers' axes, the newest per transducer,
   none older than ``sonar_max_age_s``, unless the axis point is in the camera's view (the
   echo came from elsewhere in the beam). They are not part of the memory (no cells, no
   seen-through test, not in :attr:`Guard.points`, so not in the navigator's map) but count
   for the governor, the escape and :meth:`Guard.side_clear` like remembered points: what the
   camera never measures (a chair leg nearer than its 0.5 m minimum range) still stops the
   robot.

Speed: with numba (a dependency) the memory update of step 1-2 runs as fused kernels
(:mod:`cpsnav._kernels`: points, cells, merge, seen-through in four passes); the numpy code
here is their documented fallback (no numba, or ``CPSNAV_NUMBA=0``) and gives bit-identical
memories (``tests/cpsnav/test_kernels.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from cpsnav import _kernels
from cpsnav.config import CameraParams, SafetyParams

__all__ = ["Guard", "GuardDecision", "obstacle_points"]

#: a remembered point in a sonar beam no farther than the echo's range + this explains the echo
_SONAR_EXPLAINED_M = 0.05
#: an echo's axis point this high above ``min_height_m`` in the camera's view is not taken
_SONAR_VIEW_HEIGHT_M = 0.05
_FRACTIONS = (1.0, 0.75, 0.55, 0.4, 0.28, 0.18, 0.1, 0.0)
_PATH_STEPS = 24   # steps of the predicted path (Guard._path)


@dataclass(frozen=True)
class GuardDecision:
    v_mps: float
    omega_radps: float
    limited: bool           # v was reduced
    escape: bool            # the turn was replaced by an escape turn
    n_points: int           # remembered obstacle points
    nearest_m: float | None  # nearest remembered point's clearance to the robot disc


_GRID_MAX_CELLS = 1 << 20   # a denser dedup grid than this falls back to a sort (np.unique)


@lru_cache(maxsize=16)
def _rays(h: int, w: int, fx: float, fy: float, cx: float, cy: float, tilt_deg: float, stride: int):
    """Per-pixel ray coefficients of the ``stride``-subsampled image (float32, read-only):
    ``a`` (rows, 1): height drop per metre of depth; ``b``: forward per metre of depth of each
    subsampled pixel; ``nx``: left per metre of depth; plus the subsampled shape."""
    hs, ws = -(-h // stride), -(-w // stride)
    xc = ((np.arange(ws) * stride - cx) / fx).astype(np.float32)
    yc = ((np.arange(hs) * stride - cy) / fy).astype(np.float32)
    t = math.radians(tilt_deg)
    st, ct = np.float32(math.sin(t)), np.float32(math.cos(t))
    a = (st + yc[:, None] * ct)
    b = np.repeat((ct - yc * st), ws)                  # per subsampled pixel, row-major
    nx = np.tile(-xc, hs)                              # -x/z per subsampled pixel
    for arr in (a, b, nx):
        arr.flags.writeable = False
    return a, b, nx, hs, ws


@lru_cache(maxsize=16)
def _ray_rows(h: int, w: int, fx: float, fy: float, cx: float, cy: float, tilt_deg: float, stride: int):
    """:func:`_rays` per row and column (the kernel path): ``a`` and ``b`` of each subsampled row,
    ``nx`` of each subsampled column (contiguous float32), and the number of subsampled pixels."""
    a, b, nx, hs, ws = _rays(h, w, fx, fy, cx, cy, tilt_deg, stride)
    return (np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(b[::ws]), np.ascontiguousarray(nx[:ws]), hs * ws)


def _points_robot(depth: np.ndarray, intrinsics, camera: CameraParams, params: SafetyParams,
                  stride: int):
    """(fwd, left, height) float64 arrays of the obstacle pixels, in row-major pixel order."""
    d = np.ascontiguousarray(np.asarray(depth, dtype=np.float32)[::stride, ::stride])
    H, W = depth.shape
    K = intrinsics
    a, b, nx, hs, ws = _rays(H, W, float(K.fx), float(K.fy), float(K.cx), float(K.cy),
                             float(camera.tilt_deg), int(stride))
    with np.errstate(invalid="ignore"):
        height = camera.height_m - d * a
        # the depth noise grows with Z² (Kinect: σ ≈ 3 mm·Z²/m² plus quantisation), and so does the
        # height error of a floor pixel seen at a grazing angle: raise the bar with Z².
        # (NaN/inf depths fail these comparisons: no separate isfinite pass is needed)
        ok = height >= params.min_height_m + params.height_noise_per_m2 * d * d
        ok &= height <= params.max_height_m
        ok &= d > 0
    idx = np.flatnonzero(ok)
    z = d.ravel()[idx].astype(np.float64)
    fwd = camera.forward_m + z * b[idx]
    left = z * nx[idx]
    return fwd, left, height.ravel()[idx].astype(np.float64)


def obstacle_points(depth_m: np.ndarray, intrinsics, camera: CameraParams, params: SafetyParams,
                    stride: int = 2) -> np.ndarray:
    """(N, 3) obstacle points (forward, left, height above floor) in the robot frame [m], from
    every ``stride``-th pixel of every ``stride``-th row, in row-major pixel order."""
    fwd, left, hz = _points_robot(depth_m, intrinsics, camera, params, stride)
    if fwd.size == 0:
        return np.empty((0, 3))
    return np.column_stack([fwd, left, hz])


_HYPOT_BAND = 1e-12   # relative band around a threshold in which x² + y² cannot decide for hypot


def _hypot_le(dx: np.ndarray, dy: np.ndarray, r: float) -> np.ndarray:
    """``np.hypot(dx, dy) <= r`` bit for bit: numpy's hypot is a slow libm call per element
    (~25 ns), so decide on dx² + dy² (rel. error < 1e-15) and call hypot only for the elements
    within ``_HYPOT_BAND`` of the threshold (and NaNs)."""
    q = dx * dx + dy * dy
    r2 = float(r) * float(r)
    out = q <= r2 * (1.0 - _HYPOT_BAND)
    amb = ~(out | (q >= r2 * (1.0 + _HYPOT_BAND)))
    if amb.any():
        i = np.flatnonzero(amb)
        out[i] = np.hypot(dx[i], dy[i]) <= r
    return out


def _nearest(local: np.ndarray) -> float:
    """``np.hypot`` of the nearest of the (n, 2) ``local`` points, bit for bit: one kernel pass
    finds the candidates (:func:`cpsnav._kernels.guard_nearest`); one candidate is the common
    case, else :func:`_hypot_min`."""
    if _kernels.ENABLED:
        qmin, ncand, i = _kernels.guard_nearest(local, _HYPOT_BAND)
        if ncand == 1 and math.isfinite(qmin):
            return float(np.hypot(local[i, 0], local[i, 1]))
    return _hypot_min(local[:, 0], local[:, 1])


def _hypot_min(x: np.ndarray, y: np.ndarray) -> float:
    """``np.hypot(x, y).min()`` bit for bit (hypot only on the candidates for the minimum)."""
    q = x * x + y * y
    qmin = float(q.min())
    if not math.isfinite(qmin):
        return float(np.hypot(x, y).min())
    i = np.flatnonzero(q <= qmin * (1.0 + _HYPOT_BAND))
    return float(np.hypot(x[i], y[i]).min())


_KEY_MUL = 1_000_003   # cell key kx * _KEY_MUL + ky: the memory's order (unique for |ky| < 500001 cells)


def _first_per_cell(kx: np.ndarray, ky: np.ndarray, okx: np.ndarray, oky: np.ndarray):
    """For the cells (kx, ky) of this frame's points: the index of the first point in each
    distinct cell (in any order), and a mask of the remembered cells (okx, oky) that the frame
    touches (None if it touches none). A dense grid over the frame's bounding box of cells keeps
    the minimum point index per cell (``np.minimum.at``); a huge box falls back to a sort."""
    kx0, ky0 = int(kx.min()), int(ky.min())
    nx, ny = int(kx.max()) - kx0 + 1, int(ky.max()) - ky0 + 1
    n = kx.size
    if nx * ny > max(_GRID_MAX_CELLS, 4 * n):
        k1 = kx * _KEY_MUL + ky
        _, first = np.unique(k1, return_index=True)
        dup = np.isin(okx * _KEY_MUL + oky, k1[first]) if okx.size else None
        return first, dup
    lin = (kx - kx0) * ny + (ky - ky0)
    grid = np.full(nx * ny, n, np.intp)
    np.minimum.at(grid, lin, np.arange(n, dtype=np.intp))
    first = grid[grid < n]
    dup = None
    if okx.size:
        ix, iy = okx - kx0, oky - ky0
        inb = np.flatnonzero((ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny))
        if inb.size:
            dup = np.zeros(okx.size, dtype=bool)
            dup[inb] = grid[ix[inb] * ny + iy[inb]] < n
    return first, dup


def _view(cam: CameraParams, K, W: int, H: int, c: float, s: float, dx: np.ndarray, dy: np.ndarray,
          hz: np.ndarray):
    """Points at (dx, dy) from the robot (odometry frame axes, heading (c, s)), ``hz`` above the
    floor, in the camera: (visible, depth zc, column u, row v). Visible: inside the W x H image
    and the depth range in which a frame can show them (``min_range_m`` + 0.05 to
    ``max_range_m`` − 0.1); the test of the memory's seen-through rule (``guard_keep`` in
    :mod:`cpsnav._kernels` is its compiled twin)."""
    fr = c * dx + s * dy - cam.forward_m
    lr = -s * dx + c * dy
    dz = hz - cam.height_m
    t = math.radians(cam.tilt_deg)
    st, ct = math.sin(t), math.cos(t)
    zc = fr * ct - dz * st
    with np.errstate(divide="ignore", invalid="ignore"):
        uu = K.cx + K.fx * (-lr) / zc
        vv = K.cy + K.fy * (-fr * st - dz * ct) / zc
    vis = (zc >= cam.min_range_m + 0.05) & (zc <= cam.max_range_m - 0.1)
    vis &= (uu >= 0.5) & (uu <= W - 1.5) & (vv >= 0.5) & (vv <= H - 1.5)
    return vis, zc, uu, vv


class Guard:
    """Obstacle memory and speed governor (module docstring). ``camera`` is the mount/range of
    the depth camera, ``lease_s`` the driver lease of every command."""

    def __init__(self, params: SafetyParams, camera: CameraParams, lease_s: float,
                 sonar_layout: tuple[tuple[int, int, int], ...] = (), sonar_beam_deg: float = 30.0):
        self.params = params
        self.camera = camera
        self.lease_s = float(lease_s)
        self._son_cos_half = math.cos(math.radians(0.5 * float(sonar_beam_deg)))
        # transducer (x, y, cos, sin) in the robot frame [m], index = SIP sonar number
        self._son_geo = tuple((sx / 1000.0, sy / 1000.0, math.cos(math.radians(sh)), math.sin(math.radians(sh)))
                              for sx, sy, sh in sonar_layout)
        self.reset()

    def reset(self) -> None:
        self._pts = np.empty((0, 3))      # odometry frame x, y, height
        self._seen = np.empty(0)          # last time each point was observed
        self._kx = np.empty(0, np.int64)  # grid cell of each point: floor(x / cell_m), floor(y / cell_m)
        self._ky = np.empty(0, np.int64)
        self._esc = 0                     # latched escape direction (+1 left, -1 right, 0 none)
        self._bufs: tuple | None = None   # per-frame point buffers of the kernel path
        self._grid = np.empty(0, np.intp)  # its dense cell grid
        self._path_bufs = (np.empty(_PATH_STEPS + 1), np.empty(_PATH_STEPS + 1))  # the kernel's path
        n = len(self._son_geo)
        self._son = np.full((n, 3), np.nan)  # newest echo point per transducer (odometry x, y, height)
        self._son_t = np.full(n, -np.inf)    # ... and when it was heard
        self._son_pts = np.empty((0, 3))     # the live ones (not NaN, not older than sonar_max_age_s)
        self._K = None                       # the last frame's intrinsics (what the camera sees)

    @property
    def points(self) -> np.ndarray:
        """Remembered obstacle points, (N, 3) odometry frame (x, y, height), one per ``cell_m``
        grid cell (the newest observed there), ordered by cell key."""
        return self._pts

    @property
    def sonar_points(self) -> np.ndarray:
        """The live sonar echo points, (M, 3) odometry frame (x, y, height = NaN: a sonar does not
        say), at most one per transducer (:meth:`observe_sonar`)."""
        return self._son_pts

    def observe_sonar(self, readings, pose: tuple[float, float, float], now: float) -> None:
        """Take the sonar readings ``(index, range_m)`` of one SIP, heard at ``pose`` (odometry
        frame, the SIP's own) at ``now``. An echo nearer than ``sonar_range_m`` to its transducer
        that the memory does not explain becomes that transducer's point, on its axis at the
        range (where in the beam the echo came from a sonar does not say; the beam is about 30°
        wide). An echo is explained when a remembered point lies in the beam no farther than
        the range + ``_SONAR_EXPLAINED_M``: the camera has shown that surface, more exactly
        than the sonar can. A farther echo, none, or an explained one clears the transducer's
        point; points older than ``sonar_max_age_s`` lapse."""
        p = self.params
        if p.sonar_range_m <= 0.0 or not self._son_geo:
            return
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        n = len(self._son_geo)
        near = None
        for idx, rng in readings:
            idx = int(idx)
            if not 0 <= idx < n:
                continue
            rng = float(rng)
            if not (math.isfinite(rng) and 0.0 <= rng < p.sonar_range_m):
                self._son[idx] = np.nan
                continue
            sx, sy, uc, us = self._son_geo[idx]
            tx, ty = x + c * sx - s * sy, y + s * sx + c * sy      # the transducer, odometry frame
            ux, uy = c * uc - s * us, s * uc + c * us              # its axis
            if near is None:   # the remembered points that could explain an echo of this SIP
                reach = p.sonar_range_m + _SONAR_EXPLAINED_M + 0.3
                m = self._pts
                sel = np.flatnonzero(np.abs(m[:, 0] - x) + np.abs(m[:, 1] - y) <= 1.5 * reach) \
                    if m.shape[0] else np.empty(0, np.intp)
                near = (m[sel, 0], m[sel, 1])
            dx, dy = near[0] - tx, near[1] - ty
            d = np.sqrt(dx * dx + dy * dy)
            if bool(((d <= rng + _SONAR_EXPLAINED_M) & (dx * ux + dy * uy >= self._son_cos_half * d)).any()):
                self._son[idx] = np.nan
                continue
            px, py = tx + rng * ux, ty + rng * uy
            if self._in_view(px - x, py - y, c, s):
                # the camera sees that place (a low obstacle there would be in its image) and has
                # no point on it: the echo came from elsewhere in the beam, not from the axis
                self._son[idx] = np.nan
                continue
            self._son[idx, 0] = px
            self._son[idx, 1] = py
            self._son_t[idx] = now
        self._expire_sonar(now)

    def _in_view(self, dx: float, dy: float, c: float, s: float) -> bool:
        """True if a point ``_SONAR_VIEW_HEIGHT_M`` above ``min_height_m`` at (dx, dy) from the
        robot (odometry frame axes, heading (c, s)) is where the last frame could show it
        (:func:`_view`; False before the first frame)."""
        K = self._K
        if K is None:
            return False
        hz = np.array([self.params.min_height_m + _SONAR_VIEW_HEIGHT_M])
        vis = _view(self.camera, K, K.width, K.height, c, s, np.array([dx]), np.array([dy]), hz)[0]
        return bool(vis[0])

    def _expire_sonar(self, now: float) -> None:
        if not self._son_geo:
            return
        live = (now - self._son_t <= self.params.sonar_max_age_s) & ~np.isnan(self._son[:, 0])
        self._son_pts = self._son[live].copy()

    def stride(self, intrinsics) -> int:
        """Pixel step of the obstacle-point sample: every ``stride``-th pixel of every
        ``stride``-th row, the largest step whose spacing at ``camera.max_range_m`` is within one
        memory cell (``fx·cell_m/max_range_m``), at least 2. A finer sample only adds points to
        the same cells: 2 at 160x120 and 320x240, 4 at 640x480 (3.5 cm at 4.5 m for 4 cm cells)."""
        k = int(math.floor(float(intrinsics.fx) * self.params.cell_m / self.camera.max_range_m))
        return max(2, k)

    # ------------------------------------------------------------------ memory
    def _keep(self, depth: np.ndarray, K, x: float, y: float, c: float, s: float, now: float) -> np.ndarray:
        """Which remembered points survive this tick (age, range, seen through)."""
        p = self.params
        cam = self.camera
        old, seen = self._pts, self._seen
        keep = (now - seen) <= p.memory_s
        dx, dy = old[:, 0] - x, old[:, 1] - y
        keep &= _hypot_le(dx, dy, p.memory_range_m)
        H, W = depth.shape
        vis, zc, uu, vv = _view(cam, K, W, H, c, s, dx, dy, old[:, 2])
        idx = np.flatnonzero(vis & keep)
        if idx.size:
            ui = np.rint(uu[idx]).astype(np.intp)
            vi = np.rint(vv[idx]).astype(np.intp)
            dobs = depth[vi, ui].astype(np.float64)
            tol = 0.08 + 0.03 * zc[idx] ** 2
            through = np.isfinite(dobs) & (dobs > zc[idx] + tol)
            keep[idx[through]] = False
        return keep

    def observe(self, frame, pose: tuple[float, float, float], now: float) -> None:
        """Update the memory with one depth frame taken at ``pose`` (odometry frame) at ``now``.

        Per grid cell the memory holds one point: the first obstacle pixel (row-major) of this
        frame that falls into the cell, else the remembered one. The cells the frame touches are
        found on a dense local grid (``np.minimum.at`` of the pixel order) rather than by sorting
        every pixel's key; the result equals a stable sort-based dedup of [new, old]."""
        p = self.params
        self._K = frame.intrinsics
        if self._son_pts.shape[0]:
            self._expire_sonar(now)
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        depth = np.asarray(frame.depth_m, dtype=np.float32)
        if _kernels.ENABLED and self._observe_kernels(depth, frame.intrinsics, x, y, c, s, now):
            return
        old, seen, okx, oky = self._pts, self._seen, self._kx, self._ky
        live = self._keep(depth, frame.intrinsics, x, y, c, s, now) if old.shape[0] else None
        fwd, left, hz = _points_robot(depth, frame.intrinsics, self.camera, p, self.stride(frame.intrinsics))
        wx = x + c * fwd - s * left
        wy = y + s * fwd + c * left
        near = _hypot_le(wx - x, wy - y, p.memory_range_m)
        if not near.all():
            wx, wy, hz = wx[near], wy[near], hz[near]
        first = None
        if wx.size:
            kx = np.floor(wx / p.cell_m).astype(np.int64)
            ky = np.floor(wy / p.cell_m).astype(np.int64)
            first, dup = _first_per_cell(kx, ky, okx, oky)
            if dup is not None:  # a remembered cell the frame saw again takes the new point
                live = ~dup if live is None else live & ~dup
        if live is not None and not live.all():  # one filtering pass for age, range, seen-through, replaced
            old, seen, okx, oky = old[live], seen[live], okx[live], oky[live]
        if first is None:
            self._pts, self._seen, self._kx, self._ky = old, seen, okx, oky
            return
        nkx, nky = kx[first], ky[first]
        new = np.column_stack([wx[first], wy[first], hz[first]])
        nk1 = nkx * _KEY_MUL + nky
        if not old.shape[0]:
            order = np.argsort(nk1)
            self._pts, self._kx, self._ky = new[order], nkx[order], nky[order]
            self._seen = np.full(first.size, float(now))
            return
        if nk1.size > 1 and not bool((nk1[1:] > nk1[:-1]).all()):
            order = np.argsort(nk1)
            new, nkx, nky, nk1 = new[order], nkx[order], nky[order], nk1[order]
        # both sorted by key and disjoint: merge (np.insert) instead of sorting the whole memory
        pos = np.searchsorted(okx * _KEY_MUL + oky, nk1)
        self._pts = np.insert(old, pos, new, axis=0)
        self._seen = np.insert(seen, pos, float(now))
        self._kx = np.insert(okx, pos, nkx)
        self._ky = np.insert(oky, pos, nky)

    def _observe_kernels(self, depth: np.ndarray, K, x: float, y: float, c: float, s: float, now: float) -> bool:
        """:meth:`observe` through the fused kernels (:mod:`cpsnav._kernels`), with the same
        result. False (nothing changed) where a kernel cannot decide a case bit for bit (a point
        within the hypot band of the memory range) or the cell grid is too large: then the numpy
        code does the whole update."""
        p, cam = self.params, self.camera
        old, seen, okx, oky = self._pts, self._seen, self._kx, self._ky
        r2 = float(p.memory_range_m) * float(p.memory_range_m)
        r2lo, r2hi = r2 * (1.0 - _HYPOT_BAND), r2 * (1.0 + _HYPOT_BAND)
        n_old = old.shape[0]
        live = np.empty(n_old, dtype=bool)
        if n_old:
            t = math.radians(cam.tilt_deg)
            if _kernels.guard_keep(old, seen, depth, float(now), float(p.memory_s), x, y, r2lo, r2hi, c, s,
                                   float(cam.forward_m), float(cam.height_m), math.sin(t), math.cos(t),
                                   float(K.fx), float(K.fy), float(K.cx), float(K.cy), cam.min_range_m + 0.05,
                                   cam.max_range_m - 0.1, live):
                return False
        H, W = depth.shape
        stride = self.stride(K)
        arow, brow, ncol, npx = _ray_rows(H, W, float(K.fx), float(K.fy), float(K.cx), float(K.cy),
                                          float(cam.tilt_deg), int(stride))
        if self._bufs is None or self._bufs[0].size < npx:
            self._bufs = (np.empty(npx), np.empty(npx), np.empty(npx), np.empty(npx, np.int64),
                          np.empty(npx, np.int64), np.empty(npx, np.intp))
        wx, wy, hz, kx, ky, first = self._bufs
        f32 = np.float32
        n, amb, kx0, kx1, ky0, ky1 = _kernels.guard_points(
            depth, stride, arow, brow, ncol, f32(cam.height_m), f32(p.min_height_m), f32(p.height_noise_per_m2),
            f32(p.max_height_m), float(cam.forward_m), x, y, c, s, r2lo, r2hi, float(p.cell_m), wx, wy, hz, kx, ky)
        if amb:
            return False
        m = 0
        if n:
            kxn, kyn = kx[:n], ky[:n]
            nxg, nyg = kx1 - kx0 + 1, ky1 - ky0 + 1
            # the grid's (kx, ky) order is the key order while a grid column is shorter than _KEY_MUL
            if nxg * nyg > max(_GRID_MAX_CELLS, 4 * n) or nyg > _KEY_MUL:
                return False
            if self._grid.size < nxg * nyg:
                self._grid = np.empty(nxg * nyg, np.intp)
            dup = np.empty(n_old, dtype=bool)
            m, anydup = _kernels.guard_cells(kxn, kyn, n, kx0, ky0, nxg, nyg, okx, oky, self._grid, first, dup)
            if anydup:   # a remembered cell the frame saw again takes the new point
                live &= ~dup
        total = n_old + m
        pts, sn = np.empty((total, 3)), np.empty(total)
        nkx, nky = np.empty(total, np.int64), np.empty(total, np.int64)
        o = _kernels.guard_merge(old, seen, okx, oky, live, wx, wy, hz, kx, ky, first, m, _KEY_MUL, float(now),
                                 pts, sn, nkx, nky)
        self._pts, self._seen, self._kx, self._ky = pts[:o], sn[:o], nkx[:o], nky[:o]
        return True

    # ------------------------------------------------------------------ governor
    def _local(self, pose, reach: float) -> np.ndarray:
        """The remembered and the sonar points within ``reach`` of the robot, robot frame (n, 2)."""
        pts = self._pts
        if self._son_pts.shape[0]:
            pts = np.concatenate([pts, self._son_pts])
        if not pts.shape[0]:
            return np.empty((0, 2))
        x, y, th = pose
        if _kernels.ENABLED:
            r2 = float(reach) * float(reach)
            out = np.empty((pts.shape[0], 2))
            c, s = math.cos(th), math.sin(th)
            n, amb = _kernels.guard_local(pts, float(x), float(y), c, s, r2 * (1.0 - _HYPOT_BAND),
                                          r2 * (1.0 + _HYPOT_BAND), out)
            if not amb:
                return out[:n]
        dx, dy = pts[:, 0] - x, pts[:, 1] - y
        sel = _hypot_le(dx, dy, reach)
        c, s = math.cos(th), math.sin(th)
        return np.column_stack([c * dx[sel] + s * dy[sel], -s * dx[sel] + c * dy[sel]])

    def _path(self, v: float, w: float, v0: float) -> tuple[np.ndarray, np.ndarray]:
        """Robot-frame positions (xs, ys) along the predicted path for command (v, w) from speed
        v0 (:func:`cpsnav._kernels.path_steps`, in plain Python here)."""
        p = self.params
        xs, ys = np.empty(_PATH_STEPS + 1), np.empty(_PATH_STEPS + 1)
        _kernels.path_steps(v, w, v0, p.decel_mps2, self.lease_s + p.hold_s, xs, ys)
        return xs, ys

    def admissible(self, v: float, w: float, v0: float, local: np.ndarray) -> bool:
        if local.shape[0] == 0:
            return True
        p = self.params
        if _kernels.ENABLED:
            return _kernels.guard_admissible(float(v), float(w), float(v0), local, float(p.decel_mps2),
                                             self.lease_s + p.hold_s, float(p.radius_m), float(p.margin_m),
                                             *self._path_bufs)
        xs, ys = self._path(v, w, v0)
        # min over points of the squared distance, then sqrt (monotonic, correctly rounded: the
        # same numbers as sqrt then min, without a sqrt per point pair)
        dx = xs[:, None] - local[None, :, 0]
        dy = ys[:, None] - local[None, :, 1]
        dx *= dx
        dy *= dy
        dx += dy
        d = np.sqrt(dx.min(axis=1)) - p.radius_m
        c0 = d[0]
        bad = (d[1:] < p.margin_m) & (d[1:] < c0 - 1e-3)
        return not bool(bad.any())

    def side_clear(self, pose: tuple[float, float, float], side: int, reach_m: float) -> bool:
        """True if no remembered obstacle point lies ahead (forward of −``radius_m``) on the
        ``side`` (+1 left, −1 right) of the robot within ``reach_m``: a turn that way does not
        head back towards an obstacle the camera no longer sees."""
        local = self._local(pose, reach_m)
        if not local.shape[0]:
            return True
        sel = (local[:, 0] > -self.params.radius_m) & (local[:, 1] * side > 0.0)
        return not bool(sel.any())

    def blind_turn(self, pose: tuple[float, float, float]) -> float:
        """Turn rate for a tick without a usable depth view (an invalid frame): if a remembered
        obstacle is within the camera's blind zone of the robot disc (``camera.min_range_m``
        + ``margin_m``), the view is most likely filled by it inside the minimum range: turn in
        place at ``escape_omega_radps`` (latched direction, else away from the nearer points).
        Otherwise 0: a failed camera in the open stops the robot."""
        p = self.params
        local = self._local(pose, p.radius_m + self.camera.min_range_m + p.margin_m)
        if not local.shape[0]:
            return 0.0
        if not self._esc:
            lx, ly = local[:, 0], local[:, 1]
            r2 = np.maximum(lx ** 2 + ly ** 2, 1e-4)
            self._esc = -1 if float((ly / r2).sum()) > 0.0 else 1
        return self._esc * p.escape_omega_radps

    def govern(self, v: float, w: float, pose: tuple[float, float, float], v_meas: float = 0.0,
               escape: bool = True) -> GuardDecision:
        """The largest admissible v <= the requested one (and an escape turn, see the module)."""
        p = self.params
        v_meas = max(0.0, float(v_meas))
        reach = p.radius_m + p.margin_m + 0.1 + max(v, v_meas) * (self.lease_s + p.hold_s) \
            + max(v, v_meas) ** 2 / p.decel_mps2 + 0.3
        local = self._local(pose, reach)
        nearest = None
        if local.shape[0]:
            nearest = _nearest(local) - p.radius_m
        if v <= 0.0:
            return GuardDecision(v, w, False, False, int(self._pts.shape[0]), nearest)
        out = 0.0
        for f in _FRACTIONS:
            if f == 0.0 or self.admissible(v * f, w, v_meas, local):
                out = v * f
                break
        limited = out < v - 1e-9
        esc = False
        if escape and not limited:
            self._esc = 0
        if escape and limited and out < 0.5 * v and local.shape[0] and (
                self._esc or abs(w) < 0.5 * p.escape_omega_radps):
            if not self._esc:
                lx, ly = local[:, 0], local[:, 1]
                r2 = np.maximum(lx ** 2 + ly ** 2, 1e-4)
                front = lx > -0.1
                side = float((ly[front] / r2[front]).sum()) if front.any() else 0.0
                # obstacles to the left -> turn right; dead ahead -> left
                self._esc = -1 if side > 0.0 else 1
            # the direction is latched until the guard releases the robot: alternating between
            # the guidance's turn and an opposite escape would cancel out (a deadlock)
            w = self._esc * p.escape_omega_radps
            esc = True
            if out > 0.0 and not self.admissible(out, w, v_meas, local):
                out = 0.0
        return GuardDecision(out, w, limited, esc, int(self._pts.shape[0]), nearest)
