"""Bounded-memory ground calibration: the per-pixel median of N depth frames, whatever N is.

:class:`GroundAccumulator` takes frames one at a time. Up to ``base`` frames (31 by default, so
the CLI's default of 30 frames is exact) it keeps them and the result is the exact per-pixel
median of the valid samples. Beyond that it is a *remedian* (Rousseeuw & Bassett, JASA 1990):
every ``base`` frames collapse into their median, which goes one level up; the top level rolls
(when full, it collapses into its own median and goes on from there). So memory is at most
``levels * base`` frames plus one per-pixel valid count, for any N (2 x 31 frames of 640x480:
~80 MB), where stacking all frames took ~9 MB per frame (4.8 GB for 500).

Validity is counted exactly: a pixel valid in fewer than ``min_valid_frac`` of all N frames is
NaN ("no ground"), as with the full stack.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from cpsnav.errors import FrameError

__all__ = ["GroundAccumulator"]


def _nanmedian(a: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():  # a pixel without one valid sample is NaN, which is the answer
        warnings.filterwarnings("ignore", "All-NaN slice encountered", RuntimeWarning)
        return np.nanmedian(a, axis=0).astype(np.float32, copy=False)


class GroundAccumulator:
    """Per-pixel median of depth frames (metres; NaN, 0, negative, inf = no data), streamed."""

    def __init__(self, base: int = 31, levels: int = 2) -> None:
        if base < 2 or levels < 1:
            raise ValueError(f"base must be >= 2 and levels >= 1, got {base}, {levels}")
        self.base = int(base)
        self.levels = int(levels)
        self.count = 0
        self.shape: tuple[int, int] | None = None
        self._nvalid: np.ndarray | None = None
        self._buf: list[np.ndarray] = []
        self._fill: list[int] = []

    def add(self, depth_m) -> None:
        d = np.array(getattr(depth_m, "depth_m", depth_m), dtype=np.float32, copy=True)
        if d.ndim != 2 or d.size == 0:
            raise FrameError(f"ground model: frame {self.count} is not a 2-D depth map (shape {d.shape})")
        if self.shape is None:
            self.shape = d.shape  # type: ignore[assignment]
            self._nvalid = np.zeros(d.shape, np.int64)
        elif d.shape != self.shape:
            raise FrameError(f"ground model: frame {self.count} is {d.shape}, the first was {self.shape}")
        bad = ~(d > 0) | ~np.isfinite(d)
        d[bad] = np.nan
        self._nvalid += ~bad
        self.count += 1
        self._push(0, d)

    def _push(self, level: int, d: np.ndarray) -> None:
        if level == len(self._buf):
            self._buf.append(np.empty((self.base, *self.shape), np.float32))
            self._fill.append(0)
        buf = self._buf[level]
        buf[self._fill[level]] = d
        self._fill[level] += 1
        if self._fill[level] < self.base:
            return
        med = _nanmedian(buf)
        if level + 1 < self.levels:
            self._fill[level] = 0
            self._push(level + 1, med)
        else:  # the top level rolls: its median is its first element from now on
            buf[0] = med
            self._fill[level] = 1

    def median(self, min_valid_frac: float = 0.5) -> np.ndarray:
        """The ground depth map: float32 metres, NaN where a pixel was valid in fewer than
        ``min_valid_frac`` of the frames."""
        if self.count == 0:
            raise FrameError("ground model: no frames")
        parts = [self._buf[k][: self._fill[k]] for k in range(len(self._buf)) if self._fill[k]]
        med = _nanmedian(parts[0] if len(parts) == 1 else np.concatenate(parts))
        med = np.array(med, dtype=np.float32, copy=True)
        med[self._nvalid < max(1, math.ceil(min_valid_frac * self.count))] = np.nan
        return med
