"""Reading single depth images for the guidance commands (guide, calibrate-ground)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cpsnav.cli import CliError
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import SourceError

__all__ = ["read_image_frame", "unit_scale"]


MAX_MM_PER_UNIT = 100.0  # 16-bit images then reach 6.5 km: far beyond any depth camera


def unit_scale(args) -> float:
    """mm per raw unit from --scale / --tum (default 1: millimetres)."""
    if getattr(args, "tum", False) and getattr(args, "scale", None) is not None:
        raise CliError("give either --scale or --tum, not both")
    if getattr(args, "tum", False):
        return 0.2
    scale = getattr(args, "scale", None)
    if scale is None:
        return 1.0
    if not (scale > 0 and np.isfinite(scale)):
        raise CliError(f"--scale must be a positive number of millimetres per unit, got {scale}")
    if scale > MAX_MM_PER_UNIT:
        # 65535 units x 1e300 mm overflows float32 metres (inf depth, numpy warnings on stderr)
        raise CliError(f"--scale {scale:g} mm per unit is beyond {MAX_MM_PER_UNIT:g} (a 16-bit image "
                       f"would span {65535 * scale / 1e6:.3g} km)")
    return float(scale)


def _read_uint16(path: Path) -> np.ndarray:
    try:
        from cpsnav.sources.files import read_depth_image
    except ImportError:  # pragma: no cover - the file backend ships with cpsnav
        import cv2

        if not path.is_file():
            raise SourceError(f"{path}: no such file")
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 2 or img.dtype != np.uint16:
            raise SourceError(f"{path}: not a 16-bit single-channel PNG/PGM depth image")
        return img
    return read_depth_image(path)


def read_image_frame(path: str, mm_per_unit: float, seq: int = 0) -> DepthFrame:
    """One 16-bit PNG/PGM as a DepthFrame (0 = no data), Kinect v1 intrinsics scaled to its size."""
    raw = _read_uint16(Path(path))
    d = raw.astype(np.float32) * np.float32(mm_per_unit / 1000.0)
    d[raw == 0] = np.nan
    h, w = d.shape
    k = Intrinsics.kinect_v1()
    sx, sy = w / k.width, h / k.height
    intr = Intrinsics(k.fx * sx, k.fy * sy, k.cx * sx, k.cy * sy, w, h)
    return DepthFrame(0.0, d, intr, seq)
