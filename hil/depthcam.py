"""A synthetic Kinect-v1-like depth camera that ray-casts a :class:`hil.world.World`.

Conventions
-----------
* Depth is the optical-axis coordinate Z of the hit point (what Kinect/OpenNI/REP 118 deliver),
  float32 metres, NaN = no data. It is *not* the Euclidean range along the ray.
* The camera sits on the robot at ``mount.forward_m`` ahead of (and ``mount.lateral_m`` left of)
  the robot centre, ``mount.height_m`` above the floor, looking along the robot heading, pitched
  down by ``mount.tilt_rad``, zero roll. Pixel (u, v) has the ray
  ``((u - cx)/fx, (v - cy)/fy, 1)`` in the camera frame (x right, y down, z forward).

How it is fast
--------------
Every obstacle is a vertical prism on the floor and the camera has no roll, so for every planar
face the inverse depth is affine and separable in the pixel coordinates, 1/Z = A[v] + β·xc[u]
(xc = (u - cx)/fx), and the pixels that see a face form, in every image row, one contiguous run
of columns: the conditions "the ray passes between the face's two edges", "the hit is between
z = 0 and the face's height" and "the hit is within range" are all linear in xc per row. The
runs of all box/wall faces (back faces culled) and box tops are computed at once on small
[faces × rows] arrays; then each face is rasterised with a few numpy operations (inverse depth,
run mask, masked maximum into an inverse-depth buffer) inside its tight bounding rectangle.
The floor's inverse depth depends on the row only and is precomputed. Cylinders use the
analytic ray-circle solution in the same row/column-separable form (plus the top cap) inside
the projected bounding rectangle. With numba installed (a dependency), the span set-up, the
rasterisation and the sensor model run as fused one-pass kernels (:mod:`hil._kernels`, ~1 ms
per noisy 640x480 frame instead of ~4-9 ms); the numpy code below is their documented fallback
(no numba, or ``CPSNAV_NUMBA=0``) and gives bit-identical images (tested on every shipped
world and on random scenes). :func:`reference_depth` is a straightforward per-obstacle
3-D slab/quadratic ray caster used by the tests and the benchmark as an independent check.

Sensor model (``noise=True``)
-----------------------------
Kinect v1 measures disparity; docs/depth-sources.md gives the inverse-linear fit
1/Z = a·raw + b (a = -0.0030711016, b = 3.3309495161). The model converts the exact inverse depth to
raw disparity units, adds Gaussian disparity noise (``sigma_raw``, default 0.4 raw units), rounds
to an integer raw step and converts back. So σ_Z ≈ |a|·σ_raw·Z² (grows with Z²) and neighbouring
depth levels are |a|·Z² apart (3 / 12 / 28 / 49 mm at 1 / 2 / 3 / 4 m). Holes: seeded random
dropout, and projector shadows: left of every foreground edge (depth jump), ``f·b·Δ(1/Z)`` pixels
of background (b = 0.075 m baseline) get no data, as in real Kinect v1 frames. Finally depths
outside [min_range_m, max_range_m] (default 0.5–4.5 m) become NaN. The noise is drawn from a seeded
bank of samples, a few frames long, read at a random offset per frame (a cheap stand-in for fresh
i.i.d. noise; ``fresh_noise=True`` draws new samples every frame at ~4 ms extra per frame).
"""

from __future__ import annotations

import math
import time
import urllib.parse
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import ConfigError, SourceError

from . import _kernels
from .world import Pose2D, World

__all__ = [
    "Mount", "KinectNoise", "SimDepthCamera", "SimDepthSource", "open_url", "reference_depth",
    "load_world_spec", "KINECT_RAW_A", "KINECT_RAW_B",
]

#: Kinect v1 inverse-linear fit 1/Z[m] = A·raw + B (docs/depth-sources.md, Kinect v1 raw disparity).
KINECT_RAW_A = -0.0030711016
KINECT_RAW_B = 3.3309495161
#: Kinect v1 baseline between IR projector and IR camera [m].
KINECT_BASELINE_M = 0.075


_F32_MAX = float(np.finfo(np.float32).max)  # depth maps are float32


@dataclass(frozen=True)
class Mount:
    """Where the camera sits on the robot. Default: a Kinect on a P3-DX top plate mast.

    height 0.5 m, 0.1 m ahead of the robot centre, tilted 15° down: with Kinect v1 intrinsics
    the lower half of the image sees floor from Z ≈ 0.73 m (bottom row) to 1.93 m (centre row),
    all inside the 0.5–4.5 m range, and the upper half looks ahead to the range limit. The
    paper tilts its sensor 30° (:meth:`paper`): the lower half then covers only Z ≈ 0.57–1.0 m.
    """

    height_m: float = 0.5
    forward_m: float = 0.1
    lateral_m: float = 0.0
    tilt_rad: float = math.radians(15.0)

    def __post_init__(self) -> None:
        for k in ("height_m", "forward_m", "lateral_m", "tilt_rad"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"mount.{k}: must be a finite number, got {v!r}")
        if not self.height_m > 0.0:
            raise ConfigError(f"mount.height_m: must be > 0, got {self.height_m!r}")
        if not -math.pi / 2 < self.tilt_rad < math.pi / 2:
            raise ConfigError(f"mount.tilt_rad: must be within (-90°, 90°), got {self.tilt_rad!r}")

    @classmethod
    def p3dx(cls) -> "Mount":
        return cls()

    @classmethod
    def paper(cls) -> "Mount":
        """The paper's 30° downward tilt at the default height."""
        return cls(tilt_rad=math.radians(30.0))


@dataclass(frozen=True)
class KinectNoise:
    """Kinect v1 error model parameters (see the module docstring)."""

    sigma_raw: float = 0.4        # Gaussian disparity noise, raw units (≈1.5 mm at 1 m, 4 cm at 5 m)
    quantise: bool = True         # round to integer raw disparity steps
    dropout: float = 0.001        # fraction of pixels randomly without data
    shadows: bool = True          # projector shadows left of foreground edges
    shadow_min_px: int = 2        # shadows narrower than this are not drawn
    shadow_max_px: int = 64       # cap on the shadow width
    bank_frames: int = 3          # noise bank length in frames
    fresh_noise: bool = False     # draw new noise every frame instead of using the bank

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sigma_raw) and self.sigma_raw >= 0):
            raise ConfigError(f"noise.sigma_raw: must be >= 0, got {self.sigma_raw!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"noise.dropout: must be in [0, 1), got {self.dropout!r}")
        if self.bank_frames < 1:
            raise ConfigError(f"noise.bank_frames: must be >= 1, got {self.bank_frames!r}")


def _pose_tuple(pose: Any) -> tuple[float, float, float]:
    if hasattr(pose, "x_m"):
        return float(pose.x_m), float(pose.y_m), float(pose.theta_rad)
    x, y, th = pose
    return float(x), float(y), float(th)


# ---------------------------------------------------------------------------------------------
# The fast renderer
# ---------------------------------------------------------------------------------------------

_NEAR = 1e-3  # near clipping plane for bounding rectangles [m]
_NEXT = np.array([1, 2, 3, 0])


class SimDepthCamera:
    """Renders 640×480 (or any intrinsics) float32 depth images of a world from robot poses."""

    def __init__(self, world: World, intrinsics: Intrinsics | None = None, mount: Mount | None = None, *,
                 noise: bool = True, noise_model: KinectNoise | None = None,
                 min_range_m: float = 0.5, max_range_m: float = 4.5, seed: int | None = 0) -> None:
        self.world = world
        self.intrinsics = intrinsics or Intrinsics.kinect_v1()
        self.mount = mount or Mount()
        self.noise = bool(noise)
        self.noise_model = noise_model or KinectNoise()
        if not (0.0 <= min_range_m < max_range_m <= _F32_MAX):  # float32 depths: 1e300 overflowed
            raise ConfigError(f"range: need 0 <= min_range_m < max_range_m <= {_F32_MAX:.3g}, "
                              f"got {min_range_m!r}, {max_range_m!r}")
        self.min_range_m = float(min_range_m)
        self.max_range_m = float(max_range_m)
        self._rng = np.random.default_rng(seed)
        self._seed = seed

        K = self.intrinsics
        H, W = K.height, K.width
        t = self.mount.tilt_rad
        self._st, self._ct = math.sin(t), math.cos(t)
        self._hc = self.mount.height_m
        f32 = np.float32
        xc = ((np.arange(W, dtype=np.float64) - K.cx) / K.fx)
        yc = ((np.arange(H, dtype=np.float64) - K.cy) / K.fy)
        g = self._ct - yc * self._st            # horizontal forward component of each row's ray
        dz = -(self._st + yc * self._ct)        # vertical component (negative = down)
        self._xc64, self._g64, self._dz64 = xc, g, dz
        self._xc = xc.astype(f32)
        self._g = g.astype(f32)
        self._dz = dz.astype(f32)
        with np.errstate(divide="ignore"):
            wf = np.where(dz < 0.0, -dz / self._hc, 0.0)
        self._wfloor64 = wf
        self._wfloor = wf.astype(f32)           # inverse depth of the floor per row (0 = no floor)
        self._hh = (g[:, None] ** 2 + xc[None, :] ** 2).astype(f32)  # |horizontal ray|^2
        self._buf_shape = (H, W)
        self._s1 = np.empty((H, W), f32)
        self._s2 = np.empty((H, W), f32)
        self._m1 = np.empty((H, W), bool)
        self._m2 = np.empty((H, W), bool)
        self._bank: np.ndarray | None = None
        self._no_noise = np.zeros((0, 0), f32)
        # world geometry in a form cheap to transform per frame
        boxes = world.solid_boxes()
        self._nb = len(boxes)
        self._box_corners = np.array([b.corners() for b in boxes], dtype=float).reshape(-1, 4, 2)
        self._box_h = np.array([b.height_m for b in boxes], dtype=float)
        self._box_h4 = np.repeat(self._box_h[:, None], 4, axis=1)
        self._box_xy = np.array([(b.x_m, b.y_m) for b in boxes], dtype=float).reshape(-1, 2)
        self._box_yaw = np.array([b.yaw_rad for b in boxes], dtype=float)
        self._box_half = np.array([(b.length_m / 2, b.width_m / 2) for b in boxes], dtype=float).reshape(-1, 2)
        self._ucol = np.arange(W, dtype=np.int32)
        self._cyls = list(world.cylinders)
        self._no_spans = (np.zeros((0, H), f32), np.zeros(0, f32), np.zeros((0, H), np.int32),
                          np.zeros((0, H), np.int32))
        self._wbuf = np.empty((H, W), f32)      # inverse depth of the frame being rendered
        nprim = 6 * self._nb                    # 4 side faces, a top and a bottom per box
        self._span_bufs = (np.empty((nprim, H), f32), np.empty(nprim, f32), np.empty((nprim, H), np.int32),
                           np.empty((nprim, H), np.int32))

    # ---- public ---------------------------------------------------------------------------
    def camera_pose(self, pose: Any) -> tuple[float, float, float]:
        """World (x, y, heading) of the camera's horizontal position for a robot pose."""
        x, y, th = _pose_tuple(pose)
        c, s = math.cos(th), math.sin(th)
        m = self.mount
        return x + c * m.forward_m - s * m.lateral_m, y + s * m.forward_m + c * m.lateral_m, th

    def inverse_depth(self, pose: Any) -> np.ndarray:
        """Exact geometric inverse depth 1/Z [1/m] (0 = nothing hit), float32 [H, W]."""
        return self._inverse_depth_into(np.empty(self._buf_shape, np.float32), pose)

    def _inverse_depth_into(self, buf: np.ndarray, pose: Any) -> np.ndarray:
        cx_, cy_, th = self.camera_pose(pose)
        c, s = math.cos(th), math.sin(th)
        spans = self._box_spans(cx_, cy_, c, s, th) if self._nb else None
        if _kernels.ENABLED:
            if spans is None:
                spans = self._no_spans
            _kernels.fill_spans(buf, self._wfloor, bool(self.world.floor), *spans, self._xc)
        else:
            if self.world.floor:
                buf[...] = self._wfloor[:, None]
            else:
                buf.fill(0.0)
            if spans is not None:
                self._raster_spans(buf, *spans)
        for cyl in self._cyls:
            dx, dy = cyl.x_m - cx_, cyl.y_m - cy_
            self._cylinder(buf, dx * c + dy * s, -dx * s + dy * c, cyl.radius_m, cyl.height_m)
        return buf

    def _box_spans(self, cx_: float, cy_: float, c: float, s: float, th: float):
        """All box side faces and tops, vectorised: each primitive's hits form, in every image
        row, one contiguous run of columns where 1/Z = A[v] + beta·xc[u]. The runs come from
        linear inequalities in xc per row (wedge, height, range), computed for all primitives at
        once. Returns (A float32 [n, H], beta float32 [n], ulo, uhi int32 [n, H]: the run is
        ulo <= u < uhi) or None if no primitive is seen."""
        hc = self._hc
        wmin = 1.0 / (self.max_range_m * 1.05 + 0.05)
        cos_psi, sin_psi = np.cos(self._box_yaw - th), np.sin(self._box_yaw - th)
        if _kernels.ENABLED:
            K = self.intrinsics
            A, beta, ulo, uhi = self._span_bufs
            n = _kernels.box_spans(self._box_corners, self._box_h, self._box_xy, self._box_half, cos_psi, sin_psi,
                                   cx_, cy_, c, s, hc, wmin, bool(self.world.floor), self._g64, self._dz64,
                                   self._wfloor64, float(K.fx), float(K.cx), float(K.width), A, beta, ulo, uhi)
            return (A[:n], beta[:n], ulo[:n], uhi[:n]) if n else None
        g = self._g64[None, :]
        dz = self._dz64[None, :]
        wfloor = self._wfloor64[None, :]
        P = self._box_corners
        dx = P[..., 0] - cx_
        dy = P[..., 1] - cy_
        AX = dx * c + dy * s
        AY = -dx * s + dy * c
        BX = AX[:, _NEXT]
        BY = AY[:, _NEXT]
        vis = -((BY - AY) * AX - (BX - AX) * AY) > 0.0       # outward side faces the camera
        inside = ~vis.any(axis=1)
        vis[inside] = True                                    # camera inside: show inner walls
        hb = self._box_h4
        ax, ay, bx, by, h = AX[vis], AY[vis], BX[vis], BY[vis], hb[vis]
        cr = ax * by - ay * bx
        keep = np.abs(cr) > 1e-12                             # edge-on faces contribute nothing
        ax, ay, bx, by, h, cr = ax[keep], ay[keep], bx[keep], by[keep], h[keep], cr[keep]
        sw = cr < 0
        ax, bx = np.where(sw, bx, ax), np.where(sw, ax, bx)
        ay, by = np.where(sw, by, ay), np.where(sw, ay, by)
        cr = np.abs(cr)
        # plane n·p = cc, n = (-(by-ay), bx-ax), cc = -cr:  W = (nx g - ny xc) / cc
        nx, ny = -(by - ay), (bx - ax)
        A_f = (nx / -cr)[:, None] * g
        beta_f = ny / cr
        hcol = h[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            lo_h = np.maximum(wfloor, np.where(hcol > hc, dz / (hcol - hc), 0.0))
            hi_h = np.where(hcol < hc, -dz / (hc - hcol), np.where((hcol > hc) | (dz <= 0.0), np.inf, -1.0))
        conds = [
            (-ax, ay[:, None] * g),                           # cross(a, ray) >= 0
            (bx, -by[:, None] * g),                           # cross(ray, b) >= 0
            (beta_f, np.maximum(lo_h, wmin) - A_f),           # W >= lower height / range bound
            (-beta_f, A_f - hi_h),                            # W <= upper height bound
        ]
        xlo_f, xhi_f = _row_intervals(conds, A_f.shape)
        # tops of boxes below the camera (seen from above), and of a box the camera is inside
        # (its ceiling, seen from below): W = dz / (h - hc) per row where that is positive
        # (and, without a floor, its bottom): W = dz / (h - hc) per row where that is positive
        tb = ((self._box_h < hc) | inside) & (self._box_h != hc)
        sel = np.flatnonzero(tb)
        hts = self._box_h[sel]
        if not self.world.floor and inside.any():
            bottoms = np.flatnonzero(inside)
            sel = np.concatenate([sel, bottoms])
            hts = np.concatenate([hts, np.zeros(bottoms.size)])
        if sel.size:
            ht = hts[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                wt = dz / (ht - hc)
            wt = np.where(wt > 0.0, wt, 0.0)
            ox = self._box_xy[sel, 0] - cx_
            oy = self._box_xy[sel, 1] - cy_
            lx, ly = ox * c + oy * s, -ox * s + oy * c
            cp, sp = cos_psi[sel], sin_psi[sel]
            conds = []
            for (ex, ey), half in (((cp, sp), self._box_half[sel, 0]), ((-sp, cp), self._box_half[sel, 1])):
                ce = (lx * ex + ly * ey)[:, None]
                exc, hf = ex[:, None], half[:, None]
                conds.append((-ey, (ce - hf) * wt - g * exc))
                conds.append((ey, g * exc - (ce + hf) * wt))
            conds.append((np.zeros(wt.shape[0]), np.where(wt > wmin, -1.0, 1.0)))  # row has a hit in range
            xlo_t, xhi_t = _row_intervals(conds, wt.shape)
            A_all = np.concatenate([A_f, wt])
            beta_all = np.concatenate([beta_f, np.zeros(wt.shape[0])])
            xlo, xhi = np.concatenate([xlo_f, xlo_t]), np.concatenate([xhi_f, xhi_t])
        else:
            A_all, beta_all, xlo, xhi = A_f, beta_f, xlo_f, xhi_f
        if A_all.shape[0] == 0:
            return None
        # xc[u] = (u - cx)/fx is increasing: x >= xlo  <=>  u >= ceil(xlo fx + cx)
        K = self.intrinsics
        Wd = K.width
        with np.errstate(invalid="ignore"):
            ulo = np.clip(np.ceil((xlo - 1e-9) * K.fx + K.cx), 0, Wd)
            uhi = np.clip(np.floor((xhi + 1e-9) * K.fx + K.cx) + 1.0, 0, Wd)
        ulo = np.nan_to_num(ulo, nan=Wd).astype(np.int32)
        uhi = np.nan_to_num(uhi, nan=0).astype(np.int32)
        return (np.ascontiguousarray(A_all, dtype=np.float32), beta_all.astype(np.float32), ulo, uhi)

    def _raster_spans(self, buf: np.ndarray, A32: np.ndarray, beta32: np.ndarray, ulo: np.ndarray,
                      uhi: np.ndarray) -> None:
        """The numpy rasterisation of :meth:`_box_spans` (used without numba): per primitive, a
        run mask and a masked maximum inside the primitive's bounding rectangle."""
        Wd = self._buf_shape[1]
        valid = ulo < uhi
        any_rows = valid.any(axis=1)
        if not any_rows.any():
            return
        Hn = valid.shape[1]
        v0s = np.argmax(valid, axis=1)
        v1s = Hn - np.argmax(valid[:, ::-1], axis=1)
        u0s = np.where(valid, ulo, Wd).min(axis=1)
        u1s = np.where(valid, uhi, 0).max(axis=1)
        xc32, ucol = self._xc, self._ucol
        for i, v0, v1, u0, u1, b in zip(np.flatnonzero(any_rows).tolist(), v0s[any_rows].tolist(),
                                        v1s[any_rows].tolist(), u0s[any_rows].tolist(), u1s[any_rows].tolist(),
                                        beta32[any_rows].tolist()):
            lo_i, hi_i = ulo[i, v0:v1], uhi[i, v0:v1]
            m = self._m1[v0:v1, u0:u1]
            t = self._m2[v0:v1, u0:u1]
            np.greater_equal(ucol[None, u0:u1], lo_i[:, None], out=m)
            np.less(ucol[None, u0:u1], hi_i[:, None], out=t)
            m &= t
            sub = buf[v0:v1, u0:u1]
            if b == 0.0:
                W = np.broadcast_to(A32[i, v0:v1, None], sub.shape)
            else:
                W = self._s1[v0:v1, u0:u1]
                np.add(A32[i, v0:v1, None], (np.float32(b) * xc32[u0:u1])[None, :], out=W)
            np.maximum(sub, W, out=sub, where=m)

    def depth(self, pose: Any) -> np.ndarray:
        """One depth image [m], float32 [H, W], NaN = no data (noise per ``self.noise``)."""
        w = self._inverse_depth_into(self._wbuf, pose)
        if self.noise:
            return self._apply_noise(w)
        if _kernels.ENABLED:
            z = np.empty(self._buf_shape, np.float32)
            _kernels.exact_depth(w, np.float32(self.min_range_m), np.float32(self.max_range_m), z)
            return z
        with np.errstate(divide="ignore"):
            z = np.divide(np.float32(1.0), w)
        self._range_limit(z)
        return z

    def render(self, pose: Any, stamp_s: float = 0.0, seq: int = 0) -> DepthFrame:
        """A :class:`DepthFrame` for ``pose`` with the given stamp and sequence number."""
        return DepthFrame(stamp_s=float(stamp_s), depth_m=self.depth(pose), intrinsics=self.intrinsics, seq=int(seq))

    def floor_depth(self) -> np.ndarray:
        """The analytic floor depth per pixel (float64 [H, W], NaN where the ray misses the
        floor), without range limits or noise: Z = h / (sin t + yc·cos t)."""
        with np.errstate(divide="ignore"):
            z = np.where(self._wfloor64 > 0, 1.0 / np.where(self._wfloor64 > 0, self._wfloor64, 1.0), np.nan)
        return np.broadcast_to(z[:, None], self._buf_shape).copy()

    # ---- rasterisation helpers --------------------------------------------------------------
    def _rect(self, pts3: list[tuple[float, float, float]]) -> tuple[int, int, int, int] | None:
        """Bounding pixel rectangle (v0, v1, u0, u1) of a convex planar polygon given in the level
        frame (X forward, Y left, z up from the floor), clipped to the near plane and the image;
        None if it is invisible or entirely beyond the range limit."""
        st, ct, hc = self._st, self._ct, self._hc
        cam = []
        for X, Y, z in pts3:
            zr = z - hc
            cam.append((-Y, -X * st - zr * ct, X * ct - zr * st))
        zmin = min(p[2] for p in cam)
        if zmin > self.max_range_m * 1.05 + 0.05:
            return None
        if zmin < _NEAR:
            clipped = []
            n = len(cam)
            for i in range(n):
                a, b = cam[i], cam[(i + 1) % n]
                ain, bin_ = a[2] >= _NEAR, b[2] >= _NEAR
                if ain:
                    clipped.append(a)
                if ain != bin_:
                    t = (_NEAR - a[2]) / (b[2] - a[2])
                    clipped.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), _NEAR))
            cam = clipped
            if not cam:
                return None
        K = self.intrinsics
        us = [K.cx + K.fx * p[0] / p[2] for p in cam]
        vs = [K.cy + K.fy * p[1] / p[2] for p in cam]
        u0 = max(int(math.floor(min(us))) - 1, 0)
        u1 = min(int(math.ceil(max(us))) + 2, K.width)
        v0 = max(int(math.floor(min(vs))) - 1, 0)
        v1 = min(int(math.ceil(max(vs))) + 2, K.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1

    def _rect_points(self, pts3):
        """Bounding rectangle of points all in front of the camera; None if some point is behind
        the near plane (caller clips faces instead), () if invisible or beyond range."""
        st, ct, hc = self._st, self._ct, self._hc
        K = self.intrinsics
        umin = vmin = math.inf
        umax = vmax = -math.inf
        zmin = math.inf
        for X, Y, z in pts3:
            zr = z - hc
            zc = X * ct - zr * st
            if zc < _NEAR:
                return None
            u = K.cx - K.fx * Y / zc
            v = K.cy + K.fy * (-X * st - zr * ct) / zc
            umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
            zmin = min(zmin, zc)
        if zmin > self.max_range_m * 1.05 + 0.05:
            return ()
        u0 = max(int(math.floor(umin)) - 1, 0)
        u1 = min(int(math.ceil(umax)) + 2, K.width)
        v0 = max(int(math.floor(vmin)) - 1, 0)
        v1 = min(int(math.ceil(vmax)) + 2, K.height)
        if u0 >= u1 or v0 >= v1:
            return ()
        return v0, v1, u0, u1

    def _height_limits(self, h: float, v0: int, v1: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-row bounds on the inverse depth W for a hit at height 0 <= z <= h."""
        hc = self._hc
        dz = self._dz64[v0:v1]
        lo = self._wfloor64[v0:v1]
        if h > hc:
            lo = np.maximum(lo, dz / (h - hc))
            hi = np.full(dz.shape, np.inf)
        elif h < hc:
            hi = -dz / (hc - h)
        else:
            hi = np.where(dz <= 0.0, np.inf, -1.0)
        return lo.astype(np.float32), hi.astype(np.float32)

    def _cylinder(self, buf, lx: float, ly: float, r: float, h: float) -> None:
        k = lx * lx + ly * ly - r * r
        if k <= 1e-12:
            return  # camera inside the cylinder
        sq = [(lx + r, ly + r), (lx - r, ly + r), (lx - r, ly - r), (lx + r, ly - r)]
        hc = self._hc
        rect = self._rect_points([(X, Y, z) for X, Y in sq for z in (0.0, h)])
        if rect is None:  # some corner behind the near plane: clip the bounding prism's faces
            rects = []
            for i in range(4):
                (ax, ay), (bx, by) = sq[i], sq[(i + 1) % 4]
                rects.append(self._rect([(ax, ay, 0.0), (bx, by, 0.0), (bx, by, h), (ax, ay, h)]))
            # the camera may be inside the prism (in the square around the cylinder, outside the
            # cylinder): rays leave it through the top and the bottom too, so both caps count
            rects.append(self._rect([(X, Y, h) for X, Y in sq]))
            rects.append(self._rect([(X, Y, 0.0) for X, Y in sq]))
            rects = [q for q in rects if q is not None]
            if not rects:
                return
            rect = (min(q[0] for q in rects), max(q[1] for q in rects), min(q[2] for q in rects), max(q[3] for q in rects))
        elif rect == ():
            return
        v0, v1, u0, u1 = rect
        if _kernels.ENABLED:
            _kernels.cylinder(buf, v0, v1, u0, u1, float(lx), float(ly), float(k), float(h), float(hc), self._g,
                              self._xc, self._hh, self._dz64, self._wfloor64)
            return
        sub = buf[v0:v1, u0:u1]
        hC = self._s1[v0:v1, u0:u1]
        np.add((np.float32(lx) * self._g[v0:v1])[:, None], (np.float32(-ly) * self._xc[u0:u1])[None, :], out=hC)
        hh = self._hh[v0:v1, u0:u1]
        disc = self._s2[v0:v1, u0:u1]
        np.multiply(hC, hC, out=disc)
        disc -= np.float32(k) * hh
        m = self._m1[v0:v1, u0:u1]
        t = self._m2[v0:v1, u0:u1]
        np.greater_equal(disc, 0.0, out=m)
        np.greater(hC, 0.0, out=t)
        m &= t
        np.maximum(disc, 0.0, out=disc)
        np.sqrt(disc, out=disc)
        disc += hC
        disc *= np.float32(1.0 / k)          # W of the near intersection
        lo, hi = self._height_limits(h, v0, v1)
        np.greater_equal(disc, lo[:, None], out=t)
        m &= t
        np.less_equal(disc, hi[:, None], out=t)
        m &= t
        np.maximum(sub, disc, out=sub, where=m)
        if hc > h:  # top cap: inside the disc  <=>  hh - 2 hC W + k W^2 <= 0 with W = wt[v]
            wt = self._dz64[v0:v1] / (h - hc)
            tmp = self._s2[v0:v1, u0:u1]
            np.multiply(hC, (2.0 * wt).astype(np.float32)[:, None], out=tmp)
            np.subtract(hh, tmp, out=tmp)
            np.less_equal(tmp, (-k * wt * wt).astype(np.float32)[:, None], out=m)
            wt32 = np.broadcast_to(wt.astype(np.float32)[:, None], sub.shape)
            np.maximum(sub, wt32, out=sub, where=m)

    # ---- sensor model -----------------------------------------------------------------------
    def _range_limit(self, z: np.ndarray) -> None:
        bad = self._m1
        np.less(z, np.float32(self.min_range_m), out=bad)
        np.greater(z, np.float32(self.max_range_m), out=self._m2)
        bad |= self._m2
        np.copyto(z, np.float32(np.nan), where=bad)  # NaN inputs stay NaN

    def _noise_block(self) -> np.ndarray:
        nm = self.noise_model
        H, W = self._buf_shape
        n = H * W
        if nm.fresh_noise:
            blk = self._rng.standard_normal(n, dtype=np.float32)
            blk *= np.float32(nm.sigma_raw)
            if nm.dropout > 0:
                blk[self._rng.random(n, dtype=np.float32) < nm.dropout] = np.nan
            return blk.reshape(H, W)
        if self._bank is None:
            self._bank = _noise_bank(self._rng, n * nm.bank_frames + W + 1, nm.sigma_raw, nm.dropout)
        off = int(self._rng.integers(0, self._bank.size - n + 1))
        return self._bank[off:off + n].reshape(H, W)

    def _apply_noise(self, w: np.ndarray) -> np.ndarray:
        nm = self.noise_model
        a, b = np.float32(KINECT_RAW_A), np.float32(KINECT_RAW_B)
        use_noise = nm.sigma_raw > 0 or nm.dropout > 0
        if _kernels.ENABLED:
            z = np.empty(self._buf_shape, np.float32)
            noise = self._noise_block() if use_noise else self._no_noise
            _kernels.noisy_depth(w, noise, use_noise, bool(nm.quantise), np.float32(1.0 / KINECT_RAW_A), a, b,
                                 bool(nm.shadows), np.float32(self.intrinsics.fx * KINECT_BASELINE_M),
                                 np.float32(max(nm.shadow_min_px, 0.5)), np.int32(nm.shadow_max_px),
                                 np.float32(self.min_range_m), np.float32(self.max_range_m), z)
            return z
        raw = np.subtract(w, b)
        raw *= np.float32(1.0 / KINECT_RAW_A)            # raw disparity units
        if use_noise:
            raw += self._noise_block()
        if nm.quantise:
            np.rint(raw, out=raw)
        raw *= a
        raw += b                                         # measured inverse depth
        # no hit at all stays no data whatever the noise did (W' <= 0 is caught by the range limit)
        np.copyto(raw, np.float32(0.0), where=(w <= 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(np.float32(1.0), raw, out=raw)
        if nm.shadows:
            idx = self._shadow_index(w)
            if idx is not None:
                raw.reshape(-1)[idx] = np.nan
        self._range_limit(raw)
        return raw

    def _shadow_index(self, w: np.ndarray) -> np.ndarray | None:
        """Flat indices of projector-shadowed pixels: left of a foreground edge (the inverse
        depth jumps up going right) the ``f·b·ΔW`` pixels of background get no data (Kinect v1:
        IR projector b = 7.5 cm beside the IR camera). Cost grows with the shadow area only."""
        nm = self.noise_model
        H, Wd = self._buf_shape
        fb = np.float32(self.intrinsics.fx * KINECT_BASELINE_M)
        dw = np.subtract(w[:, 1:], w[:, :-1])          # > 0: the right pixel is nearer
        dw *= fb                                        # shadow width in pixels
        edges = np.flatnonzero(dw >= np.float32(max(nm.shadow_min_px, 0.5)))
        if edges.size == 0:
            return None
        rows, cols = np.divmod(edges, Wd - 1)
        length = np.minimum(np.rint(dw.reshape(-1)[edges]).astype(np.int64), nm.shadow_max_px)
        end = rows * Wd + cols + 1                      # flat index of the first foreground pixel
        start = np.maximum(end - length, rows * Wd)     # clipped at the row start
        length = end - start
        total = int(length.sum())
        offs = np.cumsum(length) - length
        idx = np.repeat(start - offs, length) + np.arange(total)
        return idx


#: noise banks by (generator state before, size, sigma, dropout): (bank, generator state after)
_BANKS: "OrderedDict[tuple, tuple[np.ndarray, dict]]" = OrderedDict()
_BANKS_MAX = 4


def _noise_bank(rng: np.random.Generator, m: int, sigma: float, dropout: float) -> np.ndarray:
    """``m`` noise samples (sigma·N(0, 1), NaN at a ``dropout`` fraction) drawn from ``rng``.
    A camera made again with the same seed (every run of a sweep or suite) draws the same bank:
    it comes from a small cache, read-only, and ``rng`` is left in the state the draws leave it
    in, so what follows is the same as after drawing (a few MB and ~30 ms at 640x480)."""
    bg = rng.bit_generator
    key = (repr(bg.state), m, float(sigma), float(dropout))
    hit = _BANKS.get(key)
    if hit is not None:
        _BANKS.move_to_end(key)
        bg.state = hit[1]
        return hit[0]
    bank = rng.standard_normal(m, dtype=np.float32)
    bank *= np.float32(sigma)
    if dropout > 0:
        bank[rng.random(m, dtype=np.float32) < dropout] = np.nan
    bank.flags.writeable = False
    _BANKS[key] = (bank, bg.state)
    while len(_BANKS) > _BANKS_MAX:
        _BANKS.popitem(last=False)
    return bank


def _row_intervals(conds, shape) -> tuple[np.ndarray, np.ndarray]:
    """Intersect per-row conditions ``alpha[i] * x >= r[i, v]`` into intervals [xlo, xhi]."""
    xlo = np.full(shape, -np.inf)
    xhi = np.full(shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # huge q: an empty or unbounded run
        for alpha, r in conds:
            a = np.asarray(alpha, dtype=float)
            q = r / a[:, None]
            pos, neg, zero = a > 0.0, a < 0.0, a == 0.0
            if pos.all():
                np.maximum(xlo, q, out=xlo)
            elif neg.all():
                np.minimum(xhi, q, out=xhi)
            else:
                np.maximum(xlo, q, out=xlo, where=pos[:, None])
                np.minimum(xhi, q, out=xhi, where=neg[:, None])
                if zero.any():  # 0 >= r must hold: otherwise the row is empty
                    np.copyto(xlo, np.inf, where=zero[:, None] & ~(r <= 0.0))
    return xlo, xhi


# ---------------------------------------------------------------------------------------------
# A straightforward reference renderer (for tests and the benchmark)
# ---------------------------------------------------------------------------------------------


def reference_depth(world: World, pose: Any, intrinsics: Intrinsics | None = None, mount: Mount | None = None,
                    rows: slice | None = None, min_range_m: float = 0.0, max_range_m: float = math.inf) -> np.ndarray:
    """Exact depth by brute force: every pixel's ray against the floor plane, every box (3-D slab
    method) and every cylinder (quadratic + caps), float64, NaN where nothing is hit or outside
    the range. ``rows`` restricts to some image rows (the result then has only those rows)."""
    K = intrinsics or Intrinsics.kinect_v1()
    m = mount or Mount()
    x, y, th = _pose_tuple(pose)
    c, s = math.cos(th), math.sin(th)
    ox, oy, oz = x + c * m.forward_m - s * m.lateral_m, y + s * m.forward_m + c * m.lateral_m, m.height_m
    v = np.arange(K.height, dtype=float)[rows if rows is not None else slice(None)]
    u = np.arange(K.width, dtype=float)
    xc = (u[None, :] - K.cx) / K.fx + 0 * v[:, None]
    yc = (v[:, None] - K.cy) / K.fy + 0 * u[None, :]
    st, ct = math.sin(m.tilt_rad), math.cos(m.tilt_rad)
    fwd = ct - yc * st
    left = -xc
    up = -(st + yc * ct)
    dx = fwd * c - left * s         # world direction (camera-z component is 1, so t = Z)
    dy = fwd * s + left * c
    dzv = up
    best = np.full(xc.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if world.floor:
            tf = np.where(dzv < 0, -oz / dzv, np.inf)
            best = np.minimum(best, tf)
        for b in world.solid_boxes():
            cb, sb = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
            px, py = ox - b.x_m, oy - b.y_m
            lox, loy = px * cb + py * sb, -px * sb + py * cb
            ldx, ldy = dx * cb + dy * sb, -dx * sb + dy * cb
            tmin = np.zeros_like(best)
            tmax = np.full_like(best, np.inf)
            for o, d, half_lo, half_hi in ((lox, ldx, -b.length_m / 2, b.length_m / 2),
                                           (loy, ldy, -b.width_m / 2, b.width_m / 2),
                                           (oz, dzv, 0.0, b.height_m)):
                t1 = (half_lo - o) / d
                t2 = (half_hi - o) / d
                par = d == 0
                inside = (o >= half_lo) & (o <= half_hi)
                t1 = np.where(par, np.where(inside, -np.inf, np.inf), t1)
                t2 = np.where(par, np.where(inside, np.inf, -np.inf), t2)
                tmin = np.maximum(tmin, np.minimum(t1, t2))
                tmax = np.minimum(tmax, np.maximum(t1, t2))
            # from outside: the entry point; from inside the box: the exit point (inner walls)
            th_ = np.where(tmin > 0, tmin, tmax)
            hit = (tmin <= tmax) & (tmax > 0)
            best = np.where(hit & (th_ < best), th_, best)
        for cy in world.cylinders:
            px, py = ox - cy.x_m, oy - cy.y_m
            A = dx * dx + dy * dy
            B = 2 * (px * dx + py * dy)
            C = px * px + py * py - cy.radius_m ** 2
            disc = B * B - 4 * A * C
            t_side = (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A)
            z_side = oz + t_side * dzv
            ok = (disc >= 0) & (t_side > 0) & (z_side >= 0) & (z_side <= cy.height_m)
            best = np.where(ok & (t_side < best), t_side, best)
            t_cap = (cy.height_m - oz) / dzv
            hx, hy = px + t_cap * dx, py + t_cap * dy
            okc = (t_cap > 0) & (hx * hx + hy * hy <= cy.radius_m ** 2)
            best = np.where(okc & (t_cap < best), t_cap, best)
    best = np.where(np.isfinite(best) & (best >= min_range_m) & (best <= max_range_m), best, np.nan)
    return best


# ---------------------------------------------------------------------------------------------
# The `sim:` depth source
# ---------------------------------------------------------------------------------------------


def load_world_spec(spec: str) -> World:
    """A world from a spec: '' or 'empty' -> floor only, 'builtin:NAME' -> config/worlds/NAME.yaml,
    anything else -> a YAML file path."""
    from .paths import builtin_world_path

    spec = spec.strip()
    if spec in ("", "empty"):
        return World.empty()
    if spec.startswith("builtin:"):
        return World.load(builtin_world_path(spec[len("builtin:"):]))
    return World.load(Path(spec).expanduser())


class SimDepthSource:
    """A :class:`cpsnav.depth.DepthSource` rendering a world from a (settable) robot pose."""

    def __init__(self, camera: SimDepthCamera, pose: Any, fps: float = 30.0, frames: int | None = None,
                 realtime: bool = False) -> None:
        if not fps > 0:
            raise SourceError(f"sim: fps must be > 0, got {fps!r}")
        self.camera = camera
        self.pose = Pose2D(*_pose_tuple(pose))
        self.fps = float(fps)
        self.frames = frames
        self.realtime = realtime
        self._seq = 0
        self._closed = False
        self._t0: float | None = None

    def read(self) -> DepthFrame | None:
        if self._closed or (self.frames is not None and self._seq >= self.frames):
            return None
        seq = self._seq
        stamp = seq / self.fps
        if self.realtime:
            now = time.monotonic()
            if self._t0 is None:
                self._t0 = now
            delay = self._t0 + stamp - now
            if delay > 0:
                time.sleep(delay)  # pacing a live-like stream, not test synchronisation
        self._seq += 1
        return self.camera.render(self.pose, stamp_s=stamp, seq=seq)

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> "SimDepthSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __iter__(self) -> Iterator[DepthFrame]:
        while True:
            f = self.read()
            if f is None:
                return
            yield f


_URL_KEYS = ("pose", "fps", "frames", "seed", "noise", "tilt_deg", "height_m", "forward_m",
             "min_range_m", "max_range_m", "dropout", "realtime")


def _url_float(url: str, key: str, val: str) -> float:
    try:
        f = float(val)
    except ValueError:
        raise SourceError(f"{url}: parameter {key}={val!r} is not a number") from None
    if not math.isfinite(f):
        raise SourceError(f"{url}: parameter {key}={val!r} must be finite")
    return f


def _url_int(url: str, key: str, val: str, lo: int = 0) -> int:
    try:
        i = int(val)
    except ValueError:
        raise SourceError(f"{url}: parameter {key}={val!r} is not an integer") from None
    if i < lo:
        raise SourceError(f"{url}: parameter {key}={val!r} must be >= {lo}")
    return i


def _url_bool(url: str, key: str, val: str) -> bool:
    v = val.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    raise SourceError(f"{url}: parameter {key}={val!r} must be 0 or 1")


def open_url(url: str) -> SimDepthSource:
    """``sim:WORLD.yaml?pose=x,y,theta&fps=30&frames=N&seed=S&noise=0|1&tilt_deg=..&height_m=..``

    ``sim:`` or ``sim:empty`` renders the floor only, ``sim:builtin:NAME`` a shipped world.
    Further parameters: ``forward_m``, ``min_range_m``, ``max_range_m``, ``dropout``,
    ``realtime=1`` (pace reads at ``fps``). The pose defaults to the world's ``robot:`` pose.
    """
    head, sep, rest = url.partition(":")
    if head.lower() != "sim" or not sep:
        raise SourceError(f"not a sim: URL: {url!r}")
    if rest.startswith("//"):
        rest = rest[2:]
    spec, _, query = rest.partition("?")
    params: dict[str, str] = {}
    for part in query.split("&") if query else []:
        if not part:
            continue
        k, eq, v = part.partition("=")
        k = urllib.parse.unquote(k)
        if not eq:
            raise SourceError(f"{url}: parameter {k!r} needs a value (key=value)")
        if k not in _URL_KEYS:
            raise SourceError(f"{url}: unknown parameter {k!r} (known: {', '.join(_URL_KEYS)})")
        if k in params:
            raise SourceError(f"{url}: parameter {k!r} given twice")
        params[k] = urllib.parse.unquote(v)
    world = load_world_spec(urllib.parse.unquote(spec))

    if "pose" in params:
        parts = params["pose"].split(",")
        if len(parts) != 3:
            raise SourceError(f"{url}: pose must be x,y,theta (metres, metres, radians), got {params['pose']!r}")
        pose = tuple(_url_float(url, "pose", p) for p in parts)
    elif world.robot is not None:
        pose = (world.robot.x_m, world.robot.y_m, world.robot.theta_rad)
    else:
        pose = (0.0, 0.0, 0.0)

    fps = _url_float(url, "fps", params["fps"]) if "fps" in params else 30.0
    if not fps > 0:
        raise SourceError(f"{url}: parameter fps must be > 0")
    frames = _url_int(url, "frames", params["frames"]) if "frames" in params else None
    seed = _url_int(url, "seed", params["seed"]) if "seed" in params else 0
    noise = _url_bool(url, "noise", params["noise"]) if "noise" in params else True
    realtime = _url_bool(url, "realtime", params["realtime"]) if "realtime" in params else False
    base = Mount()
    try:
        mount = Mount(
            height_m=_url_float(url, "height_m", params["height_m"]) if "height_m" in params else base.height_m,
            forward_m=_url_float(url, "forward_m", params["forward_m"]) if "forward_m" in params else base.forward_m,
            tilt_rad=math.radians(_url_float(url, "tilt_deg", params["tilt_deg"])) if "tilt_deg" in params else base.tilt_rad,
        )
        nm = KinectNoise(dropout=_url_float(url, "dropout", params["dropout"])) if "dropout" in params else KinectNoise()
        cam = SimDepthCamera(
            world, mount=mount, noise=noise, noise_model=nm, seed=seed,
            min_range_m=_url_float(url, "min_range_m", params["min_range_m"]) if "min_range_m" in params else 0.5,
            max_range_m=_url_float(url, "max_range_m", params["max_range_m"]) if "max_range_m" in params else 4.5,
        )
    except ConfigError as exc:
        raise SourceError(f"{url}: {exc}") from None
    return SimDepthSource(cam, pose, fps=fps, frames=frames, realtime=realtime)
