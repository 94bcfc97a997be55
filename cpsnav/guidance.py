"""The paper's vision guidance (Sec. III), as printed and corrected (docs/paper.md §3.2, §5.2, §5.3).

Per depth frame (float32 metres, NaN = no data):

1. ground subtraction: ΔD = D_g − D with a ground model D_g recorded on empty floor
   (:class:`GroundModel`); without a ground model every valid pixel within range is a candidate;
2. threshold segmentation: obstacle if ΔD > τ (``threshold_m``) and 0 < D <= R_max (``max_range_m``);
   pixels invalid in either map are background;
3. ROI: rows [roi_top_frac·H, roi_bottom_frac·H) and a centred band of W_roi = roi_width_frac·W
   columns ("the centre portion of the lower half");
4. centroid, eqs. (11)/(12) with the double sum in the denominator, image x measured from the
   ROI's centre column and **positive to the left**; normalised ``xc_n = xc_px / (W_roi/2)``;
5. centre test on a small patch at the ROI (or image) centre: obstacle -> *facing*, law (2);
   open -> passage-width check (pinhole, from the intrinsics) against robot width + margin:
   wide -> law (3), narrow -> law (2);
6. laws (2) ω_d = κ1·(sign(xc_n) − tanh(xc_n)) and (3) ω_d = κ2·tanh(xc_n), with an optional
   turn-direction latch in facing mode (docs/paper.md §5.2);
7. fuzzy linear velocity (:mod:`cpsnav.fuzzy`) of the centre depth: the segmented centre if it
   is an obstacle, else the raw depth there, else ``fuzzy.open_space_depth_m``.

Two modes, never mixed silently: ``paper`` (depth weights, turns towards the centroid, as
printed) and ``robust`` (proximity weights 1/Z or R_max − Z, steers away, and stops (v_d = 0,
keeps turning, at least at κ1/2, in the direction chosen when the stop began) when an obstacle
in the ROI is nearer than ``stop_depth_m``; only obstacles within :attr:`Guidance.react_range_m`
make it "facing" or a passage "narrow").

Speed: with numba (a dependency) steps 1-4's per-pixel work (segmentation, per-column counts and
weights) is one fused pass (:func:`cpsnav._kernels.segment_roi`), and the regime's centre patch
and passage columns one more call (:func:`cpsnav._kernels.regime_stats`); the numpy code here is
their documented fallback (no numba, or ``CPSNAV_NUMBA=0``) with bit-identical outputs.

Guarantees: ``Guidance.step`` never returns NaN or inf; a frame with too few valid ROI pixels
(``min_valid_frac``) yields the safe output v_d = ω_d = 0 with ``regime == "invalid"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from cpsnav import _kernels
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import ConfigError, FrameError
from cpsnav.fuzzy import fuzzy_speed
from cpsnav.params import GuidanceParams

__all__ = [
    "Guidance",
    "GuidanceOutput",
    "PaperStrategy",
    "RobustStrategy",
    "GroundModel",
    "law_facing",
    "law_open",
    "centroid_px",
    "column_x_px",
    "roi_bounds",
    "segment",
    "debug_image",
]

_GROUND_FORMAT = "cpsnav-ground-1"


# --------------------------------------------------------------------------- pure laws


def law_facing(xc_n: float, kappa1: float) -> float:
    """Eq. (2): ω_d = κ1·(sign(xc) − tanh(xc)), sign(0) = 0 as printed. Odd in xc."""
    if xc_n > 0:
        s = 1.0
    elif xc_n < 0:
        s = -1.0
    else:
        s = 0.0
    return kappa1 * (s - math.tanh(xc_n))


def law_open(xc_n: float, kappa2: float) -> float:
    """Eq. (3): ω_d = κ2·tanh(xc)."""
    return kappa2 * math.tanh(xc_n)


def column_x_px(n_cols: int) -> np.ndarray:
    """Image x of column centres, from the band's centre, positive to the left:
    x_j = n/2 − j − 0.5 (630 columns: 314.5 … −314.5)."""
    return (n_cols / 2.0 - 0.5 - np.arange(n_cols, dtype=np.float64))


def centroid_px(col_weights: np.ndarray, x_px: np.ndarray | None = None) -> float:
    """Eqs. (11)/(12): Σ x·w / Σ w over columns (w = per-column sums of De); 0 if Σ w = 0."""
    w = np.asarray(col_weights, dtype=np.float64)
    x = column_x_px(w.shape[0]) if x_px is None else x_px
    tot = float(w.sum())
    if not (tot > 0.0) or not math.isfinite(tot):
        return 0.0
    val = float(np.dot(w, x)) / tot
    return val if math.isfinite(val) else 0.0


def roi_bounds(height: int, width: int, params: GuidanceParams) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of the ROI, half-open, never empty."""
    r0 = min(height - 1, int(round(params.roi_top_frac * height)))
    r1 = max(r0 + 1, min(height, int(round(params.roi_bottom_frac * height))))
    w_roi = max(1, min(width, int(round(params.roi_width_frac * width))))
    c0 = (width - w_roi) // 2
    return r0, r1, c0, c0 + w_roi


# --------------------------------------------------------------------------- ground model


class GroundModel:
    """Depth map of the empty floor (paper Sec. III-A), float32 metres, NaN = no data.

    Built from N frames by the per-pixel median of the valid samples (robust to speckle); a pixel
    valid in fewer than ``min_valid_frac`` of the frames is NaN (it then counts as background).
    Stored as ``.npz`` (``save``/``load``).
    """

    def __init__(self, depth_m: np.ndarray, n_frames: int = 1):
        d = np.asarray(depth_m, dtype=np.float32)
        if d.ndim != 2 or d.size == 0:
            raise FrameError(f"ground model: expected a 2-D depth map, got shape {d.shape}")
        d = d.copy()
        d[~(d > 0) | ~np.isfinite(d)] = np.nan
        self.depth_m = d
        self.n_frames = int(n_frames)

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth_m.shape  # type: ignore[return-value]

    @classmethod
    def from_frames(cls, frames: Iterable[np.ndarray | DepthFrame], min_valid_frac: float = 0.5) -> "GroundModel":
        """Per-pixel median of the frames' valid samples, in bounded memory (frames are taken
        one at a time: :class:`cpsnav.groundcal.GroundAccumulator`)."""
        from cpsnav.groundcal import GroundAccumulator

        acc = GroundAccumulator()
        for f in frames:
            acc.add(f)
        return cls(acc.median(min_valid_frac), acc.count)

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        with open(p, "wb") as fh:  # np.savez would append ".npz" to other names
            np.savez_compressed(fh, depth_m=self.depth_m, n_frames=np.int64(self.n_frames),
                                format=np.array(_GROUND_FORMAT))
        return p

    @classmethod
    def load(cls, path: str | Path) -> "GroundModel":
        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as z:
                if "format" not in z or str(z["format"]) != _GROUND_FORMAT or "depth_m" not in z:
                    raise ConfigError(f"{p}: not a cpsnav ground model (expected {_GROUND_FORMAT})")
                return cls(z["depth_m"], int(z["n_frames"]))
        except FrameError as exc:  # a stored map that is no 2-D image: a bad file, not a bad frame
            raise ConfigError(f"{p}: not a cpsnav ground model ({exc})") from None
        except (OSError, ValueError, EOFError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise ConfigError(f"{p}: ground model not found") from exc
            raise ConfigError(f"{p}: not a cpsnav ground model (not a readable .npz file)") from exc

    def limit(self, threshold_m: float, max_range_m: float) -> np.ndarray:
        """min(D_g − τ, R_max): a pixel is obstacle iff 0 < D < this (NaN ground -> never)."""
        return np.minimum(self.depth_m - np.float32(threshold_m), np.float32(max_range_m))


def segment(depth_m: np.ndarray, ground: GroundModel | None, params: GuidanceParams) -> np.ndarray:
    """Full-frame obstacle mask (Sec. III-B): ΔD = D_g − D > τ and 0 < D <= R_max."""
    d = np.asarray(depth_m, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        ok = (d > 0) & (d <= params.max_range_m)
        if ground is not None:
            _check_shape(ground, d.shape)
            ok &= (ground.depth_m - d) > params.threshold_m
    return ok


def _check_shape(ground: GroundModel, shape) -> None:
    if ground.shape != tuple(shape):
        raise ConfigError(f"ground model is {ground.shape[1]}x{ground.shape[0]} but the frame is {shape[1]}x{shape[0]}")


# --------------------------------------------------------------------------- output


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance decision. Every float is finite; ``None`` means "not applicable"."""

    v_d_mps: float
    omega_d_radps: float
    mode: str                   # "paper" | "robust"
    regime: str                 # "facing" | "open" | "narrow" | "invalid"
    facing: bool                # centre patch is obstacle
    xc_px: float                # centroid, px from the ROI centre, + = left
    xc_n: float                 # xc_px / (W_roi/2), in [-1, 1]
    center_depth_m: float       # the fuzzy input after clamping
    obstacle_fraction: float    # share of ROI pixels that are obstacle
    valid_fraction: float       # share of ROI pixels with valid depth
    passage_width_m: float | None  # None = not bounded on either side (or not evaluated)
    min_obstacle_depth_m: float | None
    stopped: bool               # robust minimum-depth stop fired
    latch: int                  # latched centroid side (+1 left, -1 right, 0 none)
    seq: int = -1
    stamp_s: float = 0.0

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


# --------------------------------------------------------------------------- guidance


@dataclass
class _Segmentation:
    """Step 1 of :meth:`Guidance.step`: the ROI, its obstacle mask and per-column counts."""

    D: np.ndarray          # contiguous ROI depth
    b1: np.ndarray         # bits(D) − 1 as uint32 (see _segment)
    mask: np.ndarray       # obstacle pixels
    wi: np.ndarray         # obstacle depth bits, 0 elsewhere (int32)
    counts: np.ndarray     # obstacle pixels per ROI column
    n_pix: int
    valid_frac: float
    n_obst: int
    min_bits: int          # bits of the smallest obstacle depth (0 if none)
    weights: np.ndarray | None = None      # the strategy's column weights (kernel path)
    counts_near: np.ndarray | None = None  # obstacle pixels within the reaction range per column (kernel path)


@dataclass
class _Regime:
    """Step 2: facing / open / narrow, the fuzzy input and the passage width."""

    regime: str
    facing: bool
    center_m: float
    width_m: float | None


class PaperStrategy:
    """The paper as printed: depth weights, turns towards the centroid, every obstacle up to
    R_max counts for facing/narrow, and no stop."""

    name = "paper"
    sign = 1.0             # law (2)/(3) turn towards the centroid
    limits_patch = False   # the centre patch is not limited to a reaction range

    def weight_kind(self, g: "Guidance") -> int | None:
        """The column weight as :func:`cpsnav._kernels.segment_roi` computes it (0 depth, 1
        inverse depth, 2 R_max − depth), or None: only :meth:`column_weights` knows it."""
        return 0 if type(self).column_weights is PaperStrategy.column_weights else None

    def column_weights(self, g: "Guidance", seg: _Segmentation) -> np.ndarray:
        return seg.wi.view(np.float32).sum(axis=0)

    def reaction_range(self, g: "Guidance") -> float:
        return g.params.max_range_m

    def steer(self, g: "Guidance", regime: str, xc_n: float) -> float:
        return g._steer(regime, xc_n, self.sign)

    def stop(self, g: "Guidance", v: float, omega: float, regime: str, xc_n: float,
             min_depth: float | None) -> tuple[float, float, bool]:
        return v, omega, False


class RobustStrategy(PaperStrategy):
    """Robust: proximity weights (1/Z or R_max − Z), steers away from the centroid, only
    obstacles within the reaction range count for facing/narrow, and stops (v = 0, turning at
    least at κ1/2 in a direction held until ``latch_release_frames`` frames without a stop)
    when an obstacle in the ROI is nearer than ``stop_depth_m``."""

    name = "robust"
    sign = -1.0
    limits_patch = True

    def weight_kind(self, g: "Guidance") -> int | None:
        if type(self).column_weights is not RobustStrategy.column_weights:
            return None
        return 1 if g.params.robust_weight == "inverse" else 2

    def column_weights(self, g: "Guidance", seg: _Segmentation) -> np.ndarray:
        p = g.params
        mask = seg.mask
        wd = seg.wi.view(np.float32)
        if p.robust_weight == "inverse":
            with np.errstate(divide="ignore"):
                inv = np.float32(1) / wd     # inf where not obstacle ...
            wgt = (inv.view(np.int32) * mask).view(np.float32)  # ... zeroed by the mask
        else:
            wgt = ((np.float32(p.max_range_m) - wd).view(np.int32) * mask).view(np.float32)
        return wgt.sum(axis=0)

    def reaction_range(self, g: "Guidance") -> float:
        return g.react_range_m

    def stop(self, g: "Guidance", v: float, omega: float, regime: str, xc_n: float,
             min_depth: float | None) -> tuple[float, float, bool]:
        p = g.params
        stopped = False
        if min_depth is not None and min_depth < p.stop_depth_m:
            v = 0.0
            stopped = True
            if regime == "facing" and omega == 0.0 and not g._stop_dir:
                pass  # law (2) without latch, exactly symmetric: sign(0) = 0 (as in paper mode)
            else:
                if not g._stop_dir:
                    if abs(omega) >= 0.5 * p.kappa1_radps or (regime == "facing" and omega != 0.0):
                        g._stop_dir = 1 if omega > 0 else -1
                    else:  # away from the centroid side
                        side = (1 if xc_n > 0 else -1) if xc_n != 0 else (
                            g._latch or int(p.latch_default * self.sign) or 1)
                        g._stop_dir = int(self.sign * side)
                # stopped, turn in place at >= kappa1/2 (turning slowly would never clear the
                # obstacle) in the direction chosen when the stop began: the centroid side flips
                # while the robot turns, and alternating turns would cancel out (a deadlock)
                mag = abs(omega) if omega * g._stop_dir > 0 else 0.0
                omega = g._stop_dir * max(mag, 0.5 * p.kappa1_radps)
            g._free = 0
        if not stopped:
            g._free += 1
            if g._free >= p.latch_release_frames:
                g._stop_dir = 0
        return v, omega, stopped


_STRATEGIES = {"paper": PaperStrategy, "robust": RobustStrategy}


class Guidance:
    """Stateful guidance block: ``step(frame) -> GuidanceOutput`` once per depth frame.

    ``intrinsics`` overrides the frame's (used only for the passage width); ``ground`` is an
    optional :class:`GroundModel` of the frame's size. The only state is the turn latch;
    ``reset()`` clears it.
    """

    def __init__(self, params: GuidanceParams | None = None, intrinsics: Intrinsics | None = None,
                 ground: GroundModel | None = None):
        self.params = params or GuidanceParams()
        self.intrinsics = intrinsics
        self.ground = ground
        self.strategy = _STRATEGIES[self.params.mode]()
        self._geom_key: tuple | None = None
        self._last_valid_frac = 0.0
        self.reset()

    @property
    def react_range_m(self) -> float:
        """Robust mode's reaction range [m]: ``react_range_m`` if set, else the stop depth plus
        the forward distance a turn at κ1 from the top speed v (radius r = v/κ1) needs to move the
        robot's half-width + passage margin h out of an obstacle's line, √(h² + 2rh); at most
        R_max. Obstacles beyond it do not make the robot "facing" (or a passage "narrow")."""
        p = self.params
        if p.react_range_m > 0:
            return min(p.react_range_m, p.max_range_m)
        v = max(p.fuzzy.v_peaks_mps)
        if p.kappa1_radps <= 0:
            return p.max_range_m
        r = v / p.kappa1_radps
        h = 0.5 * p.robot_width_m + p.passage_margin_m
        return min(p.max_range_m, p.stop_depth_m + math.sqrt(h * h + 2.0 * r * h))

    def reset(self) -> None:
        self._stop_dir = 0     # robust stop: latched turn direction (+1 left, -1 right)
        self._free = 0         # frames since the last robust stop
        self._latch = 0
        self._last_side = 0
        self._outside = 0

    # geometry/limit cache per frame shape
    def _prepare(self, shape: tuple[int, int]) -> None:
        key = (shape, id(self.ground))
        if key == self._geom_key:
            return
        p = self.params
        h, w = shape
        r0, r1, c0, c1 = roi_bounds(h, w, p)
        self._roi = (r0, r1, c0, c1)
        n = c1 - c0
        self._x = column_x_px(n)
        if self.ground is not None:
            _check_shape(self.ground, shape)
            lim = np.ascontiguousarray(self.ground.limit(p.threshold_m, p.max_range_m)[r0:r1, c0:c1])
            lim[~(lim > 0)] = 0  # NaN ground or ground nearer than tau: never obstacle
            bits = lim.view(np.uint32)
        else:
            lim = np.nextafter(np.float32(p.max_range_m), np.float32(np.inf))  # D <= R_max
            bits = np.array(lim, dtype=np.float32).view(np.uint32)
        # bits(L) - 1, with L <= 0 (bits 0) mapped to 0 so that nothing is below it
        self._limit_m1 = (np.maximum(bits, np.uint32(1)) - np.uint32(1)).astype(np.uint32)
        if self._limit_m1.ndim == 0:
            self._limit_m1 = self._limit_m1[()]
        self._limit2d = np.ascontiguousarray(np.broadcast_to(self._limit_m1, (r1 - r0, n)), dtype=np.uint32)
        self._kbufs = (np.empty(n, np.uint16), np.empty(n, np.uint16), np.empty(n, np.float32))
        self._react = self.strategy.reaction_range(self)   # from the params, as the ROI
        self._rb1 = np.uint32(int(np.array(self._react, dtype=np.float32).view(np.uint32)) - 1)
        if p.center_region == "roi":
            cr = (r0 + r1) // 2
        else:
            cr = h // 2
        cc = w // 2
        hp = p.center_patch_px // 2
        self._patch = (max(0, cr - hp), min(h, cr + hp + 1), max(0, cc - hp), min(w, cc + hp + 1))
        self._center_col_roi = min(max(cc - c0, 0), n - 1)
        self._min_block = max(1, int(math.ceil(p.column_blocked_frac * (r1 - r0))))
        # the regime kernel's float32 thresholds: numpy compares a float32 image with a Python
        # number in float32 (NEP 50); any other scalar type keeps the numpy code
        th = (_weak32(p.max_range_m), _weak32(p.threshold_m), _weak32(self._react))
        self._regime_k = None
        if all(t is not None for t in th):
            pr0, pr1, pc0, pc1 = self._patch
            g = self.ground.depth_m if self.ground is not None else np.zeros((1, 1), np.float32)
            self._regime_k = (np.ascontiguousarray(g, dtype=np.float32), self.ground is not None, *th,
                              np.empty(max(1, (pr1 - pr0) * (pc1 - pc0), r1 - r0), np.float32))
        self._geom_key = key

    def _patch_mask(self, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pr0, pr1, pc0, pc1 = self._patch
        d = depth[pr0:pr1, pc0:pc1]
        p = self.params
        with np.errstate(invalid="ignore"):
            m = (d > 0) & (d <= p.max_range_m)
            if self.ground is not None:
                m &= (self.ground.depth_m[pr0:pr1, pc0:pc1] - d) > p.threshold_m
        return d, m

    def step(self, frame: DepthFrame) -> GuidanceOutput:
        """One frame: segment → regime → steering → stop policy (the last three through the
        mode's strategy, :class:`PaperStrategy` or :class:`RobustStrategy`)."""
        depth = frame.depth_m
        if depth.ndim != 2:
            raise FrameError(f"guidance: expected a 2-D depth image, got shape {depth.shape}")
        if depth.dtype != np.float32:
            depth = depth.astype(np.float32)
        self._prepare(depth.shape)
        seg = self._segment(depth)
        if seg is None:
            return self._safe(frame, self._last_valid_frac)
        st = self.strategy
        xc_px = centroid_px(seg.weights if seg.weights is not None else st.column_weights(self, seg), self._x)
        r0, r1, c0, c1 = self._roi
        half = (c1 - c0) / 2.0
        xc_n = max(-1.0, min(1.0, xc_px / half))
        reg = self._regime(seg, depth, frame)
        omega = st.steer(self, reg.regime, xc_n)
        v = fuzzy_speed(reg.center_m, self.params.fuzzy)
        min_depth = None
        if seg.n_obst:
            min_depth = float(np.array(seg.min_bits, dtype=np.uint32).view(np.float32))
        v, omega, stopped = st.stop(self, v, omega, reg.regime, xc_n, min_depth)
        return GuidanceOutput(
            v_d_mps=_finite(v), omega_d_radps=_finite(omega), mode=self.params.mode, regime=reg.regime,
            facing=reg.facing, xc_px=_finite(xc_px), xc_n=_finite(xc_n), center_depth_m=_finite(reg.center_m),
            obstacle_fraction=seg.n_obst / seg.n_pix, valid_fraction=seg.valid_frac,
            passage_width_m=None if reg.width_m is None else _finite(reg.width_m),
            min_obstacle_depth_m=min_depth, stopped=stopped, latch=self._latch,
            seq=int(frame.seq), stamp_s=_finite(frame.stamp_s),
        )

    # ---------------------------------------------------------------- 1. segment
    def _segment(self, depth: np.ndarray) -> "_Segmentation | None":
        """Threshold segmentation of the ROI (Sec. III-B); None if too few pixels are valid."""
        p = self.params
        r0, r1, c0, c1 = self._roi
        kind = self.strategy.weight_kind(self) if _kernels.ENABLED else None
        if kind is not None:
            return self._segment_kernel(depth, kind)
        # Work on a contiguous copy and on the float32 bit patterns as int32: for IEEE floats,
        # 0 < D < L (L > 0) is exactly 0 < bits(D) < bits(L), and NaN/-x/+inf fall outside without
        # any NaN handling, which keeps every pass a plain SIMD integer loop.
        D = np.ascontiguousarray(depth[r0:r1, c0:c1])
        Di = D.view(np.int32)
        n_pix = D.size
        # as uint32, b - 1 wraps 0 and negatives (sign bit) above every positive float's bits:
        # valid (0 < D < inf) <=> b - 1 < bits(inf) - 1; obstacle (0 < D < L) <=> b - 1 < bits(L) - 1
        b1 = D.view(np.uint32) - np.uint32(1)
        mask = b1 < self._limit_m1
        n_valid = int(np.count_nonzero(b1 < np.uint32(0x7F7FFFFF)))
        valid_frac = n_valid / n_pix
        self._last_valid_frac = valid_frac
        if n_valid == 0 or valid_frac < p.min_valid_frac:
            return None
        wi = Di * mask                       # obstacle depth, exactly 0.0 elsewhere
        counts = np.add.reduce(mask.view(np.uint8), axis=0, dtype=np.uint16)
        n_obst = int(np.count_nonzero(mask))
        # smallest obstacle depth: zeros wrap to the largest uint32 when 1 is subtracted
        min_bits = int((wi.view(np.uint32) - np.uint32(1)).min()) + 1 if n_obst else 0
        return _Segmentation(D, b1, mask, wi, counts, n_pix, valid_frac, n_obst, min_bits)

    def _segment_kernel(self, depth: np.ndarray, kind: int) -> "_Segmentation | None":
        """:meth:`_segment`, the column weights and the near counts of :meth:`_regime` in one
        pass (:func:`cpsnav._kernels.segment_roi`), bit-identical to the numpy code; the ROI
        arrays are not built (``D``, ``b1``, ``mask``, ``wi`` are None)."""
        p = self.params
        r0, r1, c0, c1 = self._roi
        if not depth.flags.c_contiguous:
            depth = np.ascontiguousarray(depth)
        counts, near, wgt = self._kbufs       # reused: a segmentation lives for one step
        n_valid, n_obst, min_bits = _kernels.segment_roi(
            depth, depth.view(np.uint32), r0, r1, c0, c1, self._limit2d, kind, np.float32(p.max_range_m),
            self._react_b1(), counts, near, wgt)
        n_pix = (r1 - r0) * (c1 - c0)
        valid_frac = n_valid / n_pix
        self._last_valid_frac = valid_frac
        if n_valid == 0 or valid_frac < p.min_valid_frac:
            return None
        return _Segmentation(None, None, None, None, counts, n_pix, valid_frac, n_obst, int(min_bits), wgt, near)

    def _react_b1(self) -> np.uint32:
        """bits(reaction range as float32) − 1: an obstacle pixel is within it iff bits − 1 <= this."""
        return self._rb1

    def _column_depths(self, seg: "_Segmentation", depth: np.ndarray, j: int, near: bool) -> np.ndarray:
        """The obstacle depths of ROI column j in row order (within the reaction range if
        ``near``), from the ROI arrays or, on the kernel path, from the frame."""
        if seg.D is not None:
            m = seg.mask[:, j]
            if near:
                m = m & (seg.b1[:, j] <= self._react_b1())
            return seg.D[:, j][m]
        r0, r1, c0, _ = self._roi
        col = depth[r0:r1, c0 + j]
        b1 = col.view(np.uint32) - np.uint32(1)
        m = b1 < self._limit2d[:, j]
        if near:
            m &= b1 <= self._react_b1()
        return col[m]

    # ---------------------------------------------------------------- 2. regime
    def _regime(self, seg: "_Segmentation", depth: np.ndarray, frame: DepthFrame) -> "_Regime":
        """Centre test (facing), passage width (narrow/open) and the fuzzy input: only obstacles
        within the strategy's reaction range count for facing and narrow."""
        p = self.params
        if seg.D is None and self._regime_k is not None and _kernels.ENABLED:
            return self._regime_kernel(seg, depth, frame)
        pd, pm = self._patch_mask(depth)
        react = self._react
        counts, near = seg.counts, False
        if react < p.max_range_m or self.strategy.limits_patch:
            with np.errstate(invalid="ignore"):
                pm = pm & (pd <= react)
            if react < p.max_range_m:
                near = True
                if seg.counts_near is not None:
                    counts = seg.counts_near
                else:
                    nm = seg.mask & (seg.b1 <= self._react_b1())
                    counts = np.add.reduce(nm.view(np.uint8), axis=0, dtype=np.uint16)
        facing = bool(pm.size and np.count_nonzero(pm) * 2 >= pm.size)
        if facing:
            center = _median(pd[pm])
        else:
            vals = pd[(pd > 0) & np.isfinite(pd)]
            center = _median(vals) if vals.size else p.fuzzy.open_space_depth_m
        width = None if facing else self._passage_width(
            lambda j: _median(self._column_depths(seg, depth, j, near)), counts, frame)
        return self._decide(facing, center, width)

    def _decide(self, facing: bool, center: float, width: float | None) -> "_Regime":
        """The regime from the centre test, the patch's median depth (the fuzzy input, clamped;
        not finite: open space) and the passage width (None: unbounded or not measured)."""
        p = self.params
        if not math.isfinite(center):
            center = p.fuzzy.open_space_depth_m
        center = min(max(center, 0.0), p.fuzzy.max_input_m)
        if facing:
            return _Regime("facing", True, center, None)
        wide = width is None or width >= p.robot_width_m + p.passage_margin_m
        return _Regime("open" if wide else "narrow", False, center, width)

    def _regime_kernel(self, seg: "_Segmentation", depth: np.ndarray, frame: DepthFrame) -> "_Regime":
        """:meth:`_regime` after the segmentation kernel: the centre patch, its median and the
        passage's bounding columns with their median depths in one call
        (:func:`cpsnav._kernels.regime_stats`), the same numbers as the numpy code."""
        p = self.params
        ground, has_ground, maxr, thr, react, buf = self._regime_k
        near = self._react < p.max_range_m
        limit = near or self.strategy.limits_patch
        counts = seg.counts_near if near else seg.counts
        pr0, pr1, pc0, pc1 = self._patch
        r0, r1, c0, _ = self._roi
        if not depth.flags.c_contiguous:
            depth = np.ascontiguousarray(depth)
        facing, center, blocked, left, right, zl, zr = _kernels.regime_stats(
            depth, depth.view(np.uint32), ground, has_ground, pr0, pr1, pc0, pc1, maxr, thr, limit, react,
            counts, self._min_block, self._center_col_roi, r0, r1, c0, self._limit2d, near, self._rb1, buf)
        width = None
        if blocked:
            width = 0.0
        elif left >= 0 or right >= 0:
            width = self._width_between(left if left >= 0 else None, right if right >= 0 else None, zl, zr,
                                        counts.shape[0], frame)
        return self._decide(facing, center, width)

    # ---------------------------------------------------------------- 3. steering (shared)
    def _steer(self, regime: str, xc_n: float, sign_mode: float) -> float:
        """Law (3) in the open regime, else law (2) (with the turn latch if enabled); the sign
        of the turn relative to the centroid is the strategy's (+1 towards, −1 away)."""
        p = self.params
        if regime == "open":
            omega = sign_mode * law_open(xc_n, p.kappa2_radps)
            self._outside += 1
            if self._outside >= p.latch_release_frames:
                self._latch = 0
        elif p.latch:
            if self._latch == 0:
                if abs(xc_n) >= p.latch_deadband:
                    self._latch = 1 if xc_n > 0 else -1
                elif self._last_side:
                    self._latch = self._last_side
                else:  # latch_default is a turn direction; convert to the centroid side
                    self._latch = int(p.latch_default * sign_mode)
            self._last_side = self._latch
            self._outside = 0
            omega = sign_mode * p.kappa1_radps * self._latch * (1.0 - math.tanh(abs(xc_n)))
        else:
            omega = sign_mode * law_facing(xc_n, p.kappa1_radps)
        return omega

    def _safe(self, frame: DepthFrame, valid_frac: float) -> GuidanceOutput:
        p = self.params
        self._outside += 1
        if self._outside >= p.latch_release_frames:
            self._latch = 0
        omega = 0.0
        return GuidanceOutput(
            v_d_mps=0.0, omega_d_radps=omega, mode=self.params.mode, regime="invalid", facing=False,
            xc_px=0.0, xc_n=0.0, center_depth_m=0.0, obstacle_fraction=0.0, valid_fraction=float(valid_frac),
            passage_width_m=None, min_obstacle_depth_m=None, stopped=True, latch=self._latch,
            seq=int(frame.seq), stamp_s=_finite(frame.stamp_s),
        )

    def _passage_width(self, zcol, counts: np.ndarray, frame: DepthFrame) -> float | None:
        """Lateral gap [m] between the obstacles bounding the run of free ROI columns through the
        centre: x = (u − cx)·Z/fx at each bounding obstacle's inner edge, Z its median depth. A side
        without an obstacle uses the ROI edge at the other side's depth (a lower bound); None if
        neither side is bounded."""
        blocked = counts >= self._min_block
        jc = self._center_col_roi
        if blocked[jc]:
            return 0.0
        idx = np.flatnonzero(blocked)
        if idx.size == 0:
            return None
        k = int(np.searchsorted(idx, jc))
        left = int(idx[k - 1]) if k > 0 else None      # left in the array = image left (x > 0)
        right = int(idx[k]) if k < idx.size else None
        return self._width_between(left, right, zcol(left) if left is not None else None,
                                   zcol(right) if right is not None else None, counts.shape[0], frame)

    def _width_between(self, left: int | None, right: int | None, zl: float | None, zr: float | None, n: int,
                       frame: DepthFrame) -> float:
        """The gap between the bounding ROI columns ``left``/``right`` (None: that side is
        unbounded) at their median depths ``zl``/``zr`` (of :meth:`_passage_width`)."""
        intr = self.intrinsics or frame.intrinsics
        fx, cx = float(intr.fx), float(intr.cx)
        c0 = self._roi[2]
        if left is None:
            zl = None
        if right is None:
            zr = None
        if zl is None:
            zl = zr
        if zr is None:
            zr = zl
        # inner pixel edges (pixel u spans [u - 0.5, u + 0.5] around its centre)
        ul = c0 + (left if left is not None else -1) + 0.5
        ur = c0 + (right if right is not None else n) - 0.5
        w = ((ur - cx) * zr - (ul - cx) * zl) / fx
        return max(0.0, w)


def _weak32(x) -> np.float32 | None:
    """A Python number as numpy compares it with a float32 array (in float32, NEP 50), or None
    for any other scalar type or a number float32 cannot hold."""
    if type(x) not in (float, int):
        return None
    v = np.float32(x) if abs(x) <= _F32_MAX else None
    return v


_F32_MAX = float(np.finfo(np.float32).max)


def _median(a: np.ndarray) -> float:
    """Median of a non-empty 1-D array without np.median's overhead (NaN-free input)."""
    n = a.size
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    part = np.partition(a, (k - 1, k))
    return 0.5 * (float(part[k - 1]) + float(part[k]))


def _finite(x: float) -> float:
    x = float(x)
    return x if math.isfinite(x) else 0.0


def debug_image(frame: DepthFrame, out: GuidanceOutput, params: GuidanceParams | None = None,
                ground: GroundModel | None = None) -> np.ndarray:
    """BGR uint8 picture of what guidance saw: depth in grey (near = bright, no data = dark blue),
    obstacle pixels in red, the ROI in green, the centre patch in yellow, the centroid as a cyan
    line, and the decision as text. Needs OpenCV (a core dependency) for the drawing."""
    import cv2

    p = params or GuidanceParams()
    d = np.asarray(frame.depth_m, dtype=np.float32)
    h, w = d.shape
    with np.errstate(invalid="ignore"):
        ok = (d > 0) & np.isfinite(d)
        g = np.zeros((h, w), np.float32)
        g[ok] = 1.0 - np.clip(d[ok] / max(p.max_range_m, 1e-6), 0.0, 1.0)
    grey = (40 + 200 * g).astype(np.uint8)
    img = np.dstack([grey, grey, grey])
    img[~ok] = (60, 20, 20)
    mask = segment(d, ground, p)
    r0, r1, c0, c1 = roi_bounds(h, w, p)
    roi = np.zeros_like(mask)
    roi[r0:r1, c0:c1] = True
    red = np.array([40, 40, 255], np.float32)
    for sel, alpha in ((mask & roi, 0.65), (mask & ~roi, 0.3)):
        img[sel] = ((1 - alpha) * img[sel] + alpha * red).astype(np.uint8)
    cv2.rectangle(img, (c0, r0), (c1 - 1, r1 - 1), (0, 220, 0), 2)
    cr = (r0 + r1) // 2 if p.center_region == "roi" else h // 2
    hp = max(2, p.center_patch_px // 2)
    cv2.rectangle(img, (w // 2 - hp, cr - hp), (w // 2 + hp, cr + hp), (0, 230, 255), 2)
    xcol = int(round(c0 + (c1 - c0) / 2.0 - out.xc_px))
    cv2.line(img, (xcol, r0), (xcol, r1 - 1), (255, 255, 0), 2)
    lines = [f"{out.mode} / {out.regime}  xc_n {out.xc_n:+.3f}",
             f"omega_d {out.omega_d_radps:+.4f} rad/s  v_d {out.v_d_mps:.3f} m/s",
             f"centre {out.center_depth_m:.2f} m  obstacles {100 * out.obstacle_fraction:.0f}% of ROI"]
    for i, t in enumerate(lines):
        y = 18 + 18 * i
        cv2.putText(img, t, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, t, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img
