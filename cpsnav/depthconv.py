"""Conversions from what depth cameras deliver to float32 metres with NaN = no data."""

from __future__ import annotations

import numpy as np

__all__ = ["mm_to_m", "tum_to_m", "kinect_raw_to_m", "KINECT_RAW_INVALID"]

KINECT_RAW_INVALID = 2047  # libfreenect's 11-bit "no data" value

# 1 / (a*d + b) metres: the widely used linear-in-inverse-depth fit for Kinect v1 raw disparity.
_INV_A = -0.0030711016
_INV_B = 3.3309495161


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


def kinect_raw_to_m(raw: np.ndarray) -> np.ndarray:
    """Kinect v1 raw 11-bit disparity -> float32 metres via 1/(a*d + b); 2047 and
    non-physical values (denominator <= 0) become NaN."""
    raw = np.asarray(raw)
    den = raw.astype(np.float32) * np.float32(_INV_A) + np.float32(_INV_B)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.float32(1.0) / den
    out[(raw >= KINECT_RAW_INVALID) | (den <= 0)] = np.nan
    return out.astype(np.float32, copy=False)
