"""Ground calibration in bounded memory: exact median up to the base, remedian beyond, memory
flat in N (tracemalloc peak)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from cpsnav.errors import FrameError
from cpsnav.groundcal import GroundAccumulator
from cpsnav.guidance import GroundModel


def _frames(n: int, shape=(48, 64), seed=0):
    rng = np.random.default_rng(seed)
    for i in range(n):
        d = (2.0 + 0.01 * rng.standard_normal(shape)).astype(np.float32)
        d[rng.random(shape) < 0.1] = 0.0       # Kinect dropouts
        d[0, :4] = (np.nan, np.inf, -1.0, 0.0)  # never valid
        yield d


def test_exact_median_up_to_the_base_and_valid_fraction():
    frames = list(_frames(30))
    acc = GroundAccumulator()
    for f in frames:
        acc.add(f)
    a = np.stack(frames).astype(np.float32)
    a[~(a > 0) | ~np.isfinite(a)] = np.nan
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            want = np.nanmedian(a, axis=0)
    got = acc.median(0.5)
    assert np.isnan(got[0, :4]).all()
    ok = np.isfinite(want) & (np.isfinite(a).sum(axis=0) >= 15)
    assert np.array_equal(np.isfinite(got), ok)
    assert np.allclose(got[ok], want[ok], atol=0, rtol=0)
    assert np.array_equal(GroundModel.from_frames(frames).depth_m, got, equal_nan=True)


def test_remedian_beyond_the_base_stays_close():
    acc = GroundAccumulator(base=7, levels=2)
    for f in _frames(500):
        acc.add(f)
    got = acc.median()
    assert acc.count == 500 and np.nanmax(np.abs(got - 2.0)) < 0.01  # noise sigma 1 cm, median of many


def _peak(n: int) -> int:
    tracemalloc.start()
    try:
        acc = GroundAccumulator()
        for f in _frames(n):
            acc.add(f)
        acc.median()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_is_flat_in_the_number_of_frames():
    small, big = _peak(100), _peak(1000)
    frame = 48 * 64 * 4
    assert big < 1.2 * small, (small, big)         # 10x the frames, the same memory
    assert big < 1000 * frame / 4, (big, frame)     # stacking them all took more than 1000 frames


def test_mismatched_frames_are_config_errors():
    acc = GroundAccumulator()
    acc.add(np.ones((4, 4), np.float32))
    with pytest.raises(FrameError, match="frame 1 is"):
        acc.add(np.ones((4, 5), np.float32))
    with pytest.raises(FrameError, match="no frames"):
        GroundAccumulator().median()
