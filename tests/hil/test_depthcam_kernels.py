"""The numba kernels of the synthetic camera give bit-identical images to the numpy path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpsnav.depth import Intrinsics
from hil import _kernels
from hil.depthcam import KinectNoise, Mount, SimDepthCamera
from hil.paths import builtin_world_path
from hil.world import World

pytestmark = pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0): "
                                "only the numpy path exists here")

K160 = Intrinsics(580.0 / 4, 580.0 / 4, 319.5 / 4, 239.5 / 4, 160, 120)
K320 = Intrinsics(580.0 / 2, 580.0 / 2, 319.5 / 2, 239.5 / 2, 320, 240)
POSES = [(0.0, 0.0, 0.0), (0.7, 0.4, 0.5), (2.2, -0.8, -1.2), (1.45, -0.15, 0.0), (4.0, 1.2, 2.8)]


def _both(monkeypatch, make, poses, method="depth"):
    """Images from the kernel path and from the numpy path, each from a fresh camera."""
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        cam = make()
        out.append([getattr(cam, method)(p) for p in poses])
    monkeypatch.setattr(_kernels, "ENABLED", True)
    return out


def _same(a, b):
    for x, y in zip(a, b):
        assert x.dtype == y.dtype == np.float32
        assert np.array_equal(x, y, equal_nan=True)
        assert np.array_equal(np.isnan(x), np.isnan(y))


@pytest.mark.parametrize("name", ["two_boxes", "cluttered_room", "cylinder_forest", "l_turn", "wall"])
@pytest.mark.parametrize("noise", [None, KinectNoise(), KinectNoise(quantise=False, dropout=0.0),
                                   KinectNoise(sigma_raw=0.0, dropout=0.0), KinectNoise(shadows=False),
                                   KinectNoise(fresh_noise=True, shadow_min_px=0, shadow_max_px=5)],
                         ids=["exact", "default", "noquant", "nonoise", "noshadow", "fresh"])
def test_kernels_bit_identical_on_shipped_worlds(monkeypatch, name, noise):
    w = World.load(builtin_world_path(name))
    K = None if noise == KinectNoise() else K320     # the full 640x480 for the default model
    a, b = _both(monkeypatch, lambda: SimDepthCamera(w, K, noise=noise is not None, noise_model=noise, seed=5), POSES)
    _same(a, b)
    # the frames are not all alike: shadows, dropout and range limits did something
    assert any(np.isnan(x).any() for x in a) and any(np.isfinite(x).any() for x in a)


def test_inverse_depth_bit_identical_and_fresh(monkeypatch):
    w = World.load(builtin_world_path("cluttered_room"))
    a, b = _both(monkeypatch, lambda: SimDepthCamera(w, mount=Mount(height_m=1.1, tilt_rad=0.5)), POSES,
                 method="inverse_depth")
    _same(a, b)
    assert all(x is not y for x, y in zip(a, a[1:]))   # every call returns its own array


def test_depth_frames_are_not_reused_buffers():
    w = World.load(builtin_world_path("two_boxes"))
    cam = SimDepthCamera(w, K160)
    f1 = cam.depth(POSES[0])
    keep = f1.copy()
    cam.depth(POSES[1])
    assert np.array_equal(f1, keep, equal_nan=True)


_box = st.builds(lambda x, y, l, w_, yaw, h: {"box": {"x_m": x, "y_m": y, "length_m": l, "width_m": w_,
                                                       "yaw_rad": yaw, "height_m": h}},
                 st.floats(-4, 4), st.floats(-4, 4), st.floats(0.05, 3), st.floats(0.05, 3),
                 st.sampled_from([0.0, math.pi / 2, -math.pi]) | st.floats(-3.2, 3.2), st.floats(0.05, 2.0))


_cyl = st.builds(lambda x, y, r, h: {"cylinder": {"x_m": x, "y_m": y, "radius_m": r, "height_m": h}},
                 st.floats(-4, 4), st.floats(-4, 4), st.floats(0.03, 1.0), st.floats(0.05, 2.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(boxes=st.lists(st.one_of(_box, _cyl), min_size=1, max_size=6), floor=st.booleans(), x=st.floats(-2, 2), y=st.floats(-2, 2),
       th=st.sampled_from([0.0, math.pi / 2]) | st.floats(-3.2, 3.2), height=st.floats(0.2, 1.5),
       tilt=st.floats(-0.4, 1.2), seed=st.integers(0, 3))
def test_random_box_scenes_bit_identical(monkeypatch, boxes, floor, x, y, th, height, tilt, seed):
    """Random scenes incl. axis-aligned faces (zero slopes), cylinders (also seen from above and
    from below), a camera inside a box, no floor."""
    w = World.from_mapping({"floor": floor, "obstacles": boxes})
    mount = Mount(height_m=height, tilt_rad=tilt)
    a, b = _both(monkeypatch, lambda: SimDepthCamera(w, K160, mount, seed=seed), [(x, y, th)])
    _same(a, b)
    a, b = _both(monkeypatch, lambda: SimDepthCamera(w, K160, mount, noise=False), [(x, y, th)],
                 method="inverse_depth")
    _same(a, b)
