"""Conversions from what depth cameras deliver to float32 metres with NaN = no data.

- ``mm_to_m``: uint16 millimetres (16UC1, OpenNI/ROS ``image_raw``), 0 = no data.
- ``tum_to_m``: TUM-style 16-bit PNGs, 5000 units per metre, 0 = no data.
- ``kinect_raw_to_m``: Kinect v1 raw 11-bit disparity (2047 = no data) by one of three models:
  ``"inverse"`` (default) z = 1/(a·raw + b), the OpenKinect fit; ``"tan"`` z = 0.1236·tan(raw/2842.5
  + 1.1863) (S. Magnenat); ``"paper"`` the disparity geometry of the paper's eq. (5),
  z = x0 / (1 + (x0/(f·b))·d) with the disparity d [px] = m·raw + n (``kinect_eq5_to_m``).
- ``disparity_to_m``: eq. (5) itself on a disparity in pixels.

The default calibration of the eq. (5) model (f = 580 px, b = 0.075 m, x0 = 1 m, and m, n chosen
so that 1/z is the same affine function of raw as the inverse fit) makes ``"paper"`` agree with
``"inverse"``; pass a device's own constants to use it as a calibrated model.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "mm_to_m",
    "tum_to_m",
    "kinect_raw_to_m",
    "kinect_tan_to_m",
    "kinect_eq5_to_m",
    "disparity_to_m",
    "Eq5Calibration",
    "KINECT_RAW_INVALID",
    "KINECT_MODELS",
]

KINECT_RAW_INVALID = 2047  # libfreenect's 11-bit "no data" value
KINECT_MODELS = ("inverse", "tan", "paper")

# 1 / (a*d + b) metres: the widely used linear-in-inverse-depth fit for Kinect v1 raw disparity.
_INV_A = -0.0030711016
_INV_B = 3.3309495161
# z = K tan(raw / D + C): Magnenat's tan fit (OpenKinect wiki).
_TAN_K, _TAN_D, _TAN_C = 0.1236, 2842.5, 1.1863
_TAN_RAW_MAX = 1083  # tan's argument reaches pi/2 at raw ~ 1092; the model is unphysical past ~1080


class Eq5Calibration:
    """Constants of eq. (5): reference distance x0 [m], focal length f [px], baseline b [m], and the
    affine raw -> disparity map d = m·raw + n [px]. The defaults reproduce the inverse fit."""

    __slots__ = ("x0_m", "f_px", "b_m", "m", "n")

    def __init__(self, x0_m: float = 1.0, f_px: float = 580.0, b_m: float = 0.075,
                 m: float | None = None, n: float | None = None):
        if x0_m <= 0 or f_px <= 0 or b_m <= 0:
            raise ValueError("eq. (5) calibration: x0_m, f_px and b_m must be > 0")
        fb = f_px * b_m
        self.x0_m, self.f_px, self.b_m = float(x0_m), float(f_px), float(b_m)
        # 1/z = 1/x0 + d/(f b) = a raw + b  =>  m = a f b,  n = (b - 1/x0) f b
        self.m = float(_INV_A * fb if m is None else m)
        self.n = float((_INV_B - 1.0 / x0_m) * fb if n is None else n)

    def __repr__(self) -> str:
        return (f"Eq5Calibration(x0_m={self.x0_m}, f_px={self.f_px}, b_m={self.b_m}, "
                f"m={self.m:.6g}, n={self.n:.6g})")


def mm_to_m(raw: np.ndarray) -> np.ndarray:
    """uint16 millimetres (16UC1, 0 = no data) -> float32 metres, NaN = no data."""
    raw = np.asarray(raw)
    out = raw.astype(np.float32) * np.float32(0.001)
    out[raw == 0] = np.nan
    return out


def tum_to_m(raw: np.ndarray, units_per_m: float = 5000.0) -> np.ndarray:
    """TUM-style 16-bit PNG (5000 units per metre, 0 = no data) -> float32 metres."""
    raw = np.asarray(raw)
    out = raw.astype(np.float32) / np.float32(units_per_m)
    out[raw == 0] = np.nan
    return out


def disparity_to_m(d_px: np.ndarray, x0_m: float = 1.0, f_px: float = 580.0, b_m: float = 0.075) -> np.ndarray:
    """Eq. (5): z = x0 / (1 + (x0/(f·b))·d), d a disparity in pixels relative to the reference
    plane at x0 (positive = farther). Non-positive denominators (beyond infinity) become NaN."""
    d = np.asarray(d_px, dtype=np.float64)
    den = 1.0 + (x0_m / (f_px * b_m)) * d
    with np.errstate(divide="ignore", invalid="ignore"):
        out = x0_m / den
    out[~(den > 0)] = np.nan
    return out.astype(np.float32)


def kinect_eq5_to_m(raw: np.ndarray, calib: Eq5Calibration | None = None) -> np.ndarray:
    """Kinect v1 raw 11-bit values -> metres through eq. (5) with d = m·raw + n."""
    c = calib or Eq5Calibration()
    raw = np.asarray(raw)
    d = raw.astype(np.float64) * c.m + c.n
    out = disparity_to_m(d, c.x0_m, c.f_px, c.b_m)
    out[raw >= KINECT_RAW_INVALID] = np.nan
    return out


def kinect_tan_to_m(raw: np.ndarray) -> np.ndarray:
    """Kinect v1 raw 11-bit values -> metres by z = 0.1236·tan(raw/2842.5 + 1.1863); 2047 and
    raw > 1083 (where the model turns unphysical) become NaN."""
    raw = np.asarray(raw)
    out = (np.float32(_TAN_K) * np.tan(raw.astype(np.float32) / np.float32(_TAN_D) + np.float32(_TAN_C)))
    out = out.astype(np.float32, copy=False)
    out[(raw >= KINECT_RAW_INVALID) | (raw > _TAN_RAW_MAX) | ~(out > 0)] = np.nan
    return out


def kinect_raw_to_m(raw: np.ndarray, model: str = "inverse", calib: Eq5Calibration | None = None) -> np.ndarray:
    """Kinect v1 raw 11-bit disparity -> float32 metres. ``model`` is "inverse" (default:
    1/(a*d + b)), "tan" or "paper" (eq. 5 with ``calib``); 2047 and non-physical values become NaN."""
    if model == "tan":
        return kinect_tan_to_m(raw)
    if model == "paper":
        return kinect_eq5_to_m(raw, calib)
    if model != "inverse":
        raise ValueError(f"unknown Kinect raw model {model!r} (known: {', '.join(KINECT_MODELS)})")
    raw = np.asarray(raw)
    den = raw.astype(np.float32) * np.float32(_INV_A) + np.float32(_INV_B)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.float32(1.0) / den
    out[(raw >= KINECT_RAW_INVALID) | (den <= 0)] = np.nan
    return out.astype(np.float32, copy=False)
