"""The compiled map kernels (:mod:`cpsnav.nav._kernels`) give bit-identical results to the numpy
fallback (``CPSNAV_NUMBA=0``); the planner's kernel is checked in ``test_planner.py``."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from cpsnav.config import CameraParams, NavParams, SafetyParams
from cpsnav.depth import Intrinsics
from cpsnav.nav import _kernels
from cpsnav.nav.grid import LocalMap

needs_numba = pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0): "
                                 "only the numpy path exists here")


def _both(monkeypatch, fn):
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        out.append(fn())
    return out


def _frames(seed: int, n: int, W: int = 160, H: int = 120):
    """Depth frames of floor, walls and boxes at random, with dropout (NaN) and zeros."""
    rng = np.random.default_rng(seed)
    K = Intrinsics(580.0 * W / 640, 580.0 * W / 640, (W - 1) / 2, (H - 1) / 2, W, H)
    out = []
    for _ in range(n):
        v = np.arange(H)[:, None]
        floor = np.where(v > H * 0.45, 0.5 / np.maximum(1e-3, (v - H * 0.4) / K.fy + 0.27), np.nan)
        d = np.broadcast_to(floor, (H, W)).astype(np.float32).copy()
        for _ in range(int(rng.integers(0, 4))):
            u0 = int(rng.integers(0, W - 4))
            u1 = int(rng.integers(u0 + 1, W))
            d[: int(rng.integers(H // 3, H)), u0:u1] = rng.uniform(0.4, 5.0)
        d[rng.random((H, W)) < 0.05] = np.nan
        d[rng.random((H, W)) < 0.02] = 0.0
        d += rng.normal(0.0, 0.01, (H, W)).astype(np.float32)
        out.append(SimpleNamespace(depth_m=d, intrinsics=K))
    return out


@needs_numba
@pytest.mark.parametrize("seed", range(3))
def test_free_space_kernel_bit_identical_to_numpy(monkeypatch, seed):
    nav, cam, sp = NavParams(), CameraParams(), SafetyParams()
    frames = _frames(seed, 12, *((160, 120) if seed else (640, 480)))
    rng = np.random.default_rng(seed)
    poses = [(float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))) for _ in frames]

    def run():
        m = LocalMap(nav, cam, sp)
        polys = []
        for fr, pose in zip(frames, poses):
            m.observe(fr, pose)
            polys.append(m._free_polygon(fr, pose))
        return m.free.copy(), polys

    (fa, pa), (fb, pb) = _both(monkeypatch, run)
    assert np.array_equal(fa, fb) and fa.any()
    assert any(p is not None for p in pa)
    for x, y in zip(pa, pb):
        assert (x is None and y is None) or np.array_equal(x, y)


def test_numba_switch_off_uses_numpy():
    env = dict(os.environ, CPSNAV_NUMBA="0")
    out = subprocess.run([sys.executable, "-c", "from cpsnav.nav import _kernels; print(_kernels.ENABLED)"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"

