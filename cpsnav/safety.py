"""The robust mode's collision guard: obstacle memory + a stopping-distance speed governor.

Why (docs/scenarios.md): the depth camera sees nothing nearer than its minimum range (0.5 m
for a Kinect), nothing below the bottom image row (floor at ≈ 0.7 m ahead with the default
mount) and only ±31° around the heading, and the guidance has no memory. While the robot turns
or arcs past an obstacle, the obstacle leaves the view and the guidance drives into it; and under
command-link loss with ``hold`` the last command persists until the driver's lease expires.

What :class:`Guard` does, per loop tick (sans-I/O, odometry frame, SI units):

1. **Obstacle points.** Every valid depth pixel is back-projected with the camera mount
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cpsnav.config import CameraParams, SafetyParams

__all__ = ["Guard", "GuardDecision", "obstacle_points"]

_FRACTIONS = (1.0, 0.75, 0.55, 0.4, 0.28, 0.18, 0.1, 0.0)


@dataclass(frozen=True)
class GuardDecision:
    v_mps: float
    omega_radps: float
    limited: bool           # v was reduced
    escape: bool            # the turn was replaced by an escape turn
    n_points: int           # remembered obstacle points
    nearest_m: float | None  # nearest remembered point's clearance to the robot disc


def obstacle_points(depth_m: np.ndarray, intrinsics, camera: CameraParams, params: SafetyParams,
                    stride: int = 2) -> np.ndarray:
    """(N, 3) obstacle points (forward, left, height above floor) in the robot frame [m]."""
    d = np.asarray(depth_m, dtype=np.float32)[::stride, ::stride]
    h, w = d.shape
    u = np.arange(w) * stride
    v = np.arange(h) * stride
    xc = ((u - intrinsics.cx) / intrinsics.fx).astype(np.float32)
    yc = ((v - intrinsics.cy) / intrinsics.fy).astype(np.float32)
    t = math.radians(camera.tilt_deg)
    st, ct = np.float32(math.sin(t)), np.float32(math.cos(t))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(d) & (d > 0)
        height = camera.height_m - d * (st + yc[:, None] * ct)
        # the depth noise grows with Z² (Kinect: σ ≈ 3 mm·Z²/m² plus quantisation), and so does the
        # height error of a floor pixel seen at a grazing angle: raise the bar with Z²
        ok &= (height >= params.min_height_m + params.height_noise_per_m2 * d * d) & (height <= params.max_height_m)
    rr, cc = np.nonzero(ok)
    if rr.size == 0:
        return np.empty((0, 3))
    z = d[rr, cc].astype(np.float64)
    fwd = camera.forward_m + z * (ct - yc[rr] * st)
    left = -z * xc[cc]
    return np.column_stack([fwd, left, height[rr, cc].astype(np.float64)])


class Guard:
    """Obstacle memory and speed governor (module docstring). ``camera`` is the mount/range of
    the depth camera, ``lease_s`` the driver lease of every command."""

    def __init__(self, params: SafetyParams, camera: CameraParams, lease_s: float):
        self.params = params
        self.camera = camera
        self.lease_s = float(lease_s)
        self.reset()

    def reset(self) -> None:
        self._pts = np.empty((0, 3))   # odometry frame x, y, height
        self._seen = np.empty(0)       # last time each point was observed
        self._esc = 0                  # latched escape direction (+1 left, -1 right, 0 none)

    @property
    def points(self) -> np.ndarray:
        """Remembered obstacle points, (N, 3) odometry frame (x, y, height)."""
        return self._pts

    # ------------------------------------------------------------------ memory
    def observe(self, frame, pose: tuple[float, float, float], now: float) -> None:
        p = self.params
        cam = self.camera
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        depth = np.asarray(frame.depth_m, dtype=np.float32)
        K = frame.intrinsics
        old, seen = self._pts, self._seen
        if old.shape[0]:
            keep = (now - seen) <= p.memory_s
            dx, dy = old[:, 0] - x, old[:, 1] - y
            keep &= np.hypot(dx, dy) <= p.memory_range_m
            # into the camera frame
            fr = c * dx + s * dy - cam.forward_m
            lr = -s * dx + c * dy
            dz = old[:, 2] - cam.height_m
            t = math.radians(cam.tilt_deg)
            st, ct = math.sin(t), math.cos(t)
            zc = fr * ct - dz * st
            with np.errstate(divide="ignore", invalid="ignore"):
                uu = K.cx + K.fx * (-lr) / zc
                vv = K.cy + K.fy * (-fr * st - dz * ct) / zc
            H, W = depth.shape
            vis = (zc >= cam.min_range_m + 0.05) & (zc <= cam.max_range_m - 0.1)
            vis &= (uu >= 0.5) & (uu <= W - 1.5) & (vv >= 0.5) & (vv <= H - 1.5)
            idx = np.flatnonzero(vis & keep)
            if idx.size:
                ui = np.rint(uu[idx]).astype(np.intp)
                vi = np.rint(vv[idx]).astype(np.intp)
                dobs = depth[vi, ui].astype(np.float64)
                tol = 0.08 + 0.03 * zc[idx] ** 2
                through = np.isfinite(dobs) & (dobs > zc[idx] + tol)
                keep[idx[through]] = False
            old, seen = old[keep], seen[keep]
        new = obstacle_points(depth, K, cam, p)
        if new.shape[0]:
            wx = x + c * new[:, 0] - s * new[:, 1]
            wy = y + s * new[:, 0] + c * new[:, 1]
            near = np.hypot(wx - x, wy - y) <= p.memory_range_m
            neww = np.column_stack([wx, wy, new[:, 2]])[near]
            pts = np.concatenate([neww, old])
            tt = np.concatenate([np.full(neww.shape[0], float(now)), seen])
        else:
            pts, tt = old, seen
        if pts.shape[0]:
            key = np.floor(pts[:, :2] / p.cell_m).astype(np.int64)
            k1 = key[:, 0] * 1_000_003 + key[:, 1]
            _, first = np.unique(k1, return_index=True)  # the first = the newest (new come first)
            pts, tt = pts[first], tt[first]
        self._pts, self._seen = pts, tt

    # ------------------------------------------------------------------ governor
    def _local(self, pose, reach: float) -> np.ndarray:
        if not self._pts.shape[0]:
            return np.empty((0, 2))
        x, y, th = pose
        dx, dy = self._pts[:, 0] - x, self._pts[:, 1] - y
        sel = np.hypot(dx, dy) <= reach
        c, s = math.cos(th), math.sin(th)
        return np.column_stack([c * dx[sel] + s * dy[sel], -s * dx[sel] + c * dy[sel]])

    def _path(self, v: float, w: float, v0: float) -> np.ndarray:
        """Robot-frame positions along the predicted path for command (v, w) from speed v0."""
        p = self.params
        a = p.decel_mps2
        t_hold = self.lease_s + p.hold_s
        t_stop = t_hold + max(v, v0) / a + 0.05
        n = 24
        dt = t_stop / n
        xs = np.empty(n + 1)
        ys = np.empty(n + 1)
        xs[0] = ys[0] = 0.0
        px = py = th = 0.0
        sp = v0
        for i in range(1, n + 1):
            t = i * dt
            target = v if t <= t_hold else 0.0
            sp = min(sp + a * dt, target) if sp < target else max(sp - a * dt, target)
            wi = w if t <= t_hold else w * max(0.0, 1.0 - (t - t_hold) * a / max(v, 1e-3))
            th_mid = th + 0.5 * wi * dt
            px += sp * dt * math.cos(th_mid)
            py += sp * dt * math.sin(th_mid)
            th += wi * dt
            xs[i], ys[i] = px, py
        return np.column_stack([xs, ys])

    def admissible(self, v: float, w: float, v0: float, local: np.ndarray) -> bool:
        if local.shape[0] == 0:
            return True
        p = self.params
        path = self._path(v, w, v0)
        d = np.sqrt(((path[:, None, :] - local[None, :, :]) ** 2).sum(axis=-1)).min(axis=1) - p.radius_m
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
            nearest = float(np.hypot(local[:, 0], local[:, 1]).min()) - p.radius_m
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
