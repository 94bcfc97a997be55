"""The ``sim:`` depth source URL."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.depth import DepthSource, open_source
from cpsnav.errors import ConfigError, SourceError
from hil.depthcam import Mount, SimDepthCamera, open_url
from hil.paths import builtin_world_path
from hil.world import World


def test_sim_empty_is_floor_only():
    for url in ("sim:", "sim:empty", "sim:?noise=0", "sim:empty?noise=0&frames=1"):
        with open_url(url) as src:
            f = src.read()
        cam = SimDepthCamera(World.empty(), noise=False)
        if "noise=0" in url:
            np.testing.assert_array_equal(f.depth_m, cam.depth((0, 0, 0)), err_msg=url)
        assert np.isnan(f.depth_m[:150]).all()          # above the floor's 4.5 m row: nothing
        assert np.isfinite(f.depth_m[300:]).mean() > 0.95


def test_frames_fps_stamps_and_iteration():
    src = open_url("sim:?frames=4&fps=20&noise=0")
    assert isinstance(src, DepthSource)
    frames = list(src)
    assert [f.seq for f in frames] == [0, 1, 2, 3]
    assert [f.stamp_s for f in frames] == pytest.approx([0.0, 0.05, 0.1, 0.15])
    assert src.read() is None


def test_close_ends_the_stream():
    src = open_url("sim:")
    assert src.read() is not None
    src.close()
    assert src.read() is None


def test_builtin_world_uses_its_start_pose(tmp_path):
    w = World.load(builtin_world_path("two_boxes"))
    f = open_url("sim:builtin:two_boxes?noise=0&frames=1").read()
    expected = SimDepthCamera(w, noise=False).depth(w.robot)
    np.testing.assert_array_equal(f.depth_m, expected)


def test_path_pose_and_mount_parameters(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("obstacles:\n  - box: {x_m: 2, y_m: 0, length_m: 0.5, width_m: 0.5}\n")
    f = open_url(f"sim:{p}?pose=0.5,0.1,0.2&noise=0&tilt_deg=20&height_m=0.6&forward_m=0.05&max_range_m=4").read()
    cam = SimDepthCamera(World.load(p), mount=Mount(height_m=0.6, forward_m=0.05, tilt_rad=math.radians(20)),
                         noise=False, max_range_m=4.0)
    np.testing.assert_array_equal(f.depth_m, cam.depth((0.5, 0.1, 0.2)))


def test_seed_parameter_reproducible():
    a = open_url("sim:builtin:single_box?seed=5").read().depth_m
    b = open_url("sim:builtin:single_box?seed=5").read().depth_m
    c = open_url("sim:builtin:single_box?seed=6").read().depth_m
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c, equal_nan=True)


def test_registry_opens_sim():
    with open_source("sim:builtin:wall?frames=2&noise=0") as src:
        frames = list(src)
    assert len(frames) == 2
    assert frames[0].depth_m.shape == (480, 640)


@pytest.mark.parametrize("url, fragment", [
    ("sim:?bogus=1", "unknown parameter 'bogus'"),
    ("sim:?pose=1,2", "pose must be x,y,theta"),
    ("sim:?pose=1,2,x", "pose='x' is not a number"),
    ("sim:?fps=0", "fps must be > 0"),
    ("sim:?frames=-1", "must be >= 0"),
    ("sim:?frames=2.5", "is not an integer"),
    ("sim:?noise=maybe", "must be 0 or 1"),
    ("sim:?noise", "needs a value"),
    ("sim:?fps=1&fps=2", "given twice"),
    ("sim:?height_m=-1", "height_m"),
    ("sim:?min_range_m=5&max_range_m=1", "min_range_m < max_range_m"),
    ("sim:?tilt_deg=inf", "must be finite"),
])
def test_bad_urls_raise_source_error(url, fragment):
    with pytest.raises(SourceError) as ei:
        open_url(url)
    assert fragment in str(ei.value) and "\n" not in str(ei.value)


def test_bad_world_paths_raise_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        open_url(f"sim:{tmp_path / 'missing.yaml'}")
    with pytest.raises(ConfigError, match="no built-in world 'nope'"):
        open_url("sim:builtin:nope")
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles:\n  - box: {x_m: 1}\n")
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.box\.y_m: missing required key"):
        open_url(f"sim:{bad}")
