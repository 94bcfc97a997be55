"""The synthetic depth camera: geometry against analytic values and a brute-force reference,
range limits, and the Kinect v1 noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import ConfigError
from hil.depthcam import (KINECT_RAW_A, KINECT_RAW_B, KinectNoise, Mount, SimDepthCamera, reference_depth)
from hil.paths import builtin_world_path
from hil.world import World

K0 = Intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)   # integer principal point: pixel (240, 320) is the axis
EXACT = dict(noise=False, min_range_m=0.0, max_range_m=1e9)


def _wall_world(x_m: float, height_m: float = 3.0, floor: bool = True) -> World:
    """A wall whose near face is the plane x = x_m."""
    return World.from_mapping({"floor": floor, "obstacles": [
        {"wall": {"x1_m": x_m + 0.05, "y1_m": -50, "x2_m": x_m + 0.05, "y2_m": 50, "thickness_m": 0.1, "height_m": height_m}}]})


@pytest.mark.parametrize("mount", [Mount(), Mount.paper(), Mount(height_m=0.8, tilt_rad=math.radians(5)),
                                   Mount(height_m=0.35, tilt_rad=math.radians(45), forward_m=0.0)])
@pytest.mark.parametrize("K", [Intrinsics.kinect_v1(), K0])
def test_empty_world_renders_the_analytic_floor(mount, K):
    cam = SimDepthCamera(World.empty(), K, mount, **EXACT)
    z = cam.depth((1.0, -2.0, 0.7))              # the floor looks the same from any pose
    v = np.arange(K.height, dtype=float)
    yc = (v - K.cy) / K.fy
    den = math.sin(mount.tilt_rad) + yc * math.cos(mount.tilt_rad)
    expected_row = np.where(den > 0, mount.height_m / np.where(den > 0, den, 1.0), np.nan)
    expected = np.broadcast_to(expected_row[:, None], z.shape)
    assert np.array_equal(np.isnan(z), np.isnan(expected))
    np.testing.assert_allclose(z[~np.isnan(z)], expected[~np.isnan(expected)], rtol=2e-6)
    np.testing.assert_allclose(cam.floor_depth(), expected, rtol=1e-12)


def test_default_mount_lower_half_sees_floor_in_range():
    cam = SimDepthCamera(World.empty(), noise=False)
    z = cam.depth((0, 0, 0))
    lower = z[240:]
    assert np.isfinite(lower).all()
    assert 0.5 < np.nanmin(lower) and np.nanmax(lower) < 2.5


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0])
@pytest.mark.parametrize("theta_deg", [0.0, 2.0, -20.0])
def test_wall_at_known_distance_centre_pixel(tilt_deg, theta_deg):
    mount = Mount(height_m=1.0, forward_m=0.12, tilt_rad=math.radians(tilt_deg))  # axis hits the wall above the floor
    cam = SimDepthCamera(_wall_world(3.0), K0, mount, **EXACT)
    th = math.radians(theta_deg)
    z = cam.depth((0.2, 0.4, th))
    x_cam = 0.2 + 0.12 * math.cos(th)
    # the optical axis hits x = 3 after a range (= Z on the axis) of dx / (cos th cos tilt)
    expected = (3.0 - x_cam) / (math.cos(th) * math.cos(math.radians(tilt_deg)))
    assert z[240, 320] == pytest.approx(expected, rel=1e-5)


def test_wall_depth_is_planar_per_pixel():
    """Every pixel that sees a frontal wall (tilt 0) has Z = distance: depth is Z, not range."""
    cam = SimDepthCamera(_wall_world(2.0, height_m=10.0, floor=False), K0, Mount(tilt_rad=0.0, forward_m=0.0), **EXACT)
    z = cam.depth((0, 0, 0))
    above = z[:240]                              # rays going up all hit the (10 m tall) wall
    np.testing.assert_allclose(above, 2.0, rtol=1e-5)


def test_range_limits_give_nan():
    cam = SimDepthCamera(_wall_world(5.0), K0, Mount(tilt_rad=0.0, forward_m=0.0), noise=False)
    z = cam.depth((0, 0, 0))
    assert np.isnan(z[240, 320])                 # 5 m > 4.5 m
    assert np.isnan(z[:200]).all()
    near = SimDepthCamera(_wall_world(0.45), K0, Mount(tilt_rad=0.0, forward_m=0.0), noise=False)
    assert np.isnan(near.depth((0, 0, 0))[240, 320])   # 0.45 m < 0.5 m
    ok = SimDepthCamera(_wall_world(4.0), K0, Mount(tilt_rad=0.0, forward_m=0.0), noise=False,
                        min_range_m=0.5, max_range_m=4.5)
    assert ok.depth((0, 0, 0))[240, 320] == pytest.approx(4.0, rel=1e-5)
    limited = SimDepthCamera(_wall_world(4.0), K0, Mount(tilt_rad=0.0, forward_m=0.0), noise=False, max_range_m=3.0)
    assert np.isnan(limited.depth((0, 0, 0))[240, 320])
    with pytest.raises(ConfigError):
        SimDepthCamera(World.empty(), min_range_m=2.0, max_range_m=1.0)


def test_nothing_hit_is_nan_without_floor():
    cam = SimDepthCamera(World.from_mapping({"floor": False}), **EXACT)
    assert np.isnan(cam.depth((0, 0, 0))).all()


# ---- against the brute-force reference -----------------------------------------------------------

POSES = [(0.0, 0.0, 0.0), (0.7, 0.4, 0.5), (2.2, -0.8, -1.2), (4.0, 1.2, 2.8), (1.0, 1.5, -2.0)]


@pytest.mark.parametrize("name", ["two_boxes", "cluttered_room", "cylinder_forest", "low_obstacles", "l_turn"])
@pytest.mark.parametrize("mount", [Mount(), Mount(height_m=1.1, tilt_rad=0.5), Mount(tilt_rad=-0.05)],
                         ids=["default", "high", "up"])
def test_fast_renderer_matches_reference(name, mount):
    w = World.load(builtin_world_path(name))
    cam = SimDepthCamera(w, mount=mount, **EXACT)
    for pose in POSES[:3]:
        z = cam.depth(pose).astype(float)
        r = reference_depth(w, pose, mount=mount)
        nan_mismatch = np.isnan(z) != np.isnan(r)
        both = ~np.isnan(z) & ~np.isnan(r)
        rel = np.abs(z[both] - r[both]) / r[both]
        # float32 arithmetic: a handful of exactly-grazing silhouette pixels may differ
        assert nan_mismatch.sum() + (rel > 1e-3).sum() <= 20, (pose, nan_mismatch.sum(), (rel > 1e-3).sum())
        assert np.median(rel) < 1e-6


def test_reference_rows_subset():
    w = World.load(builtin_world_path("two_boxes"))
    full = reference_depth(w, (0, 0, 0))
    part = reference_depth(w, (0, 0, 0), rows=slice(100, 110))
    np.testing.assert_array_equal(part, full[100:110])


def test_box_top_is_seen_from_above():
    w = World.from_mapping({"floor": True, "obstacles": [{"box": {"x_m": 1.5, "y_m": 0, "length_m": 1.0, "width_m": 1.0, "height_m": 0.2}}]})
    mount = Mount(height_m=1.0, forward_m=0.0, tilt_rad=math.radians(90 - 1e-6))   # looking straight down
    cam = SimDepthCamera(w, K0, mount, **EXACT)
    z = cam.depth((1.5, 0.0, 0.0))
    assert z[240, 320] == pytest.approx(0.8, rel=1e-5)            # 1.0 m camera - 0.2 m top
    assert z[0, 0] == pytest.approx(1.0, rel=1e-4)                # corner pixel: beyond the box, floor


def test_camera_inside_obstacle_sees_inner_walls():
    w = World.from_mapping({"obstacles": [{"box": {"x_m": 0, "y_m": 0, "length_m": 4, "width_m": 4, "height_m": 3}}]})
    cam = SimDepthCamera(w, K0, Mount(tilt_rad=0.0, forward_m=0.0), **EXACT)
    assert cam.depth((0, 0, 0))[240, 320] == pytest.approx(2.0, rel=1e-5)


# ---- noise model -----------------------------------------------------------------------------

def test_noise_is_seeded():
    w = World.load(builtin_world_path("two_boxes"))
    a = SimDepthCamera(w, seed=7)
    b = SimDepthCamera(w, seed=7)
    c = SimDepthCamera(w, seed=8)
    fa = [a.depth(w.robot) for _ in range(3)]
    fb = [b.depth(w.robot) for _ in range(3)]
    fc = c.depth(w.robot)
    for x, y in zip(fa, fb):
        np.testing.assert_array_equal(x, y)          # NaN positions included
    assert not np.array_equal(fa[0], fa[1], equal_nan=True)   # frames differ
    assert not np.array_equal(fa[0], fc, equal_nan=True)      # seeds differ


def test_noise_bank_cache_gives_the_frames_of_a_fresh_draw(monkeypatch):
    """A camera made again with the same seed takes its noise bank from the cache (read-only, the
    generator left where the draws leave it): the same frames as drawing it afresh."""
    from hil import depthcam

    w = World.load(builtin_world_path("two_boxes"))
    K = Intrinsics(580.0 / 4, 580.0 / 4, 319.5 / 4, 239.5 / 4, 160, 120)
    poses = [(0.1 * i, 0.05 * i, 0.02 * i) for i in range(6)]
    monkeypatch.setattr(depthcam, "_BANKS", depthcam.OrderedDict())
    fresh = SimDepthCamera(w, K, seed=4)
    a = [fresh.depth(p) for p in poses]
    assert len(depthcam._BANKS) == 1
    again = SimDepthCamera(w, K, seed=4)
    b = [again.depth(p) for p in poses]
    assert again._bank is fresh._bank and not again._bank.flags.writeable
    other = SimDepthCamera(w, K, seed=5)
    c = [other.depth(p) for p in poses]
    assert len(depthcam._BANKS) == 2
    for x, y, z in zip(a, b, c):
        assert np.array_equal(x, y, equal_nan=True)
    assert not all(np.array_equal(x, z, equal_nan=True) for x, z in zip(a, c))
    assert fresh._rng.bit_generator.state == again._rng.bit_generator.state


def test_noise_false_is_exact_geometry():
    w = World.load(builtin_world_path("two_boxes"))
    cam = SimDepthCamera(w, noise=False)
    z = cam.depth(w.robot).astype(float)
    r = reference_depth(w, w.robot, min_range_m=0.5, max_range_m=4.5)
    assert (np.isnan(z) != np.isnan(r)).sum() <= 5
    both = ~np.isnan(z) & ~np.isnan(r)
    np.testing.assert_allclose(z[both], r[both], rtol=1e-3)


def _wall_patch_std(z_m: float, noise: KinectNoise, seed: int = 0) -> tuple[float, float]:
    cam = SimDepthCamera(_wall_world(z_m), K0, Mount(tilt_rad=0.0, forward_m=0.0), noise=True, noise_model=noise,
                         seed=seed, min_range_m=0.0, max_range_m=100.0)
    z = cam.depth((0, 0, 0))[60:200, 100:540]
    return float(np.nanstd(z)), float(np.nanmean(z))


def test_sigma_grows_with_z_squared():
    nm = KinectNoise(sigma_raw=0.5, quantise=False, dropout=0.0, shadows=False, fresh_noise=True)
    for z_m in (1.0, 2.0, 3.0, 4.0):
        std, mean = _wall_patch_std(z_m, nm)
        assert mean == pytest.approx(z_m, rel=2e-3)
        # first-order: sigma_Z = |a| sigma_raw Z^2
        assert std == pytest.approx(abs(KINECT_RAW_A) * 0.5 * z_m ** 2, rel=0.05)


def test_sigma_with_quantisation_scales_like_z_squared():
    nm = KinectNoise(dropout=0.0, shadows=False)       # the default model: noise + rounding
    s1, _ = _wall_patch_std(1.0, nm)
    s4, _ = _wall_patch_std(4.0, nm)
    assert 10.0 < s4 / s1 < 22.0                        # ~16 = (4/1)^2
    assert 0.5e-3 < s1 < 4e-3                           # a few mm at 1 m (Khoshelham & Elberink)


def test_quantisation_lands_on_raw_disparity_steps():
    nm = KinectNoise(sigma_raw=0.0, quantise=True, dropout=0.0, shadows=False)
    w = World.load(builtin_world_path("two_boxes"))
    cam = SimDepthCamera(w, noise=True, noise_model=nm)
    z = cam.depth(w.robot).astype(float)
    raw = (1.0 / z[np.isfinite(z)] - KINECT_RAW_B) / KINECT_RAW_A
    assert np.abs(raw - np.rint(raw)).max() < 2e-2
    # one raw step spans |a| Z^2: at 2 m about 12 mm
    levels = np.unique(np.round(z[np.isfinite(z)], 6))
    near2 = levels[(levels > 1.9) & (levels < 2.1)]
    assert np.median(np.diff(near2)) == pytest.approx(abs(KINECT_RAW_A) * 4.0, rel=0.1)


def test_dropout_fraction():
    nm = KinectNoise(dropout=0.05, shadows=False)
    cam = SimDepthCamera(World.empty(), noise=True, noise_model=nm, seed=3)
    z = cam.depth((0, 0, 0))
    lower = z[240:]                                     # all floor, all in range
    assert np.isnan(lower).mean() == pytest.approx(0.05, abs=0.01)


def test_projector_shadow_left_of_foreground_edge():
    # a tall box 1.5 m ahead, right of the axis, in front of a wall 3 m ahead
    w = World.from_mapping({"floor": True, "obstacles": [
        {"wall": {"x1_m": 3.05, "y1_m": -10, "x2_m": 3.05, "y2_m": 10, "height_m": 3}},
        {"box": {"x_m": 1.7, "y_m": -0.5, "length_m": 0.4, "width_m": 0.6, "height_m": 3}}]})
    mount = Mount(tilt_rad=0.0, forward_m=0.0)
    nm = KinectNoise(sigma_raw=0.0, quantise=False, dropout=0.0, shadows=True)
    exact = SimDepthCamera(w, K0, mount, **EXACT).depth((0, 0, 0))
    noisy = SimDepthCamera(w, K0, mount, noise=True, noise_model=nm).depth((0, 0, 0))
    row = 150
    fg_cols = np.flatnonzero(exact[row] < 2.0)
    left_edge = int(fg_cols.min())
    z_fg, z_bg = float(exact[row, left_edge]), float(exact[row, left_edge - 1])
    assert z_bg == pytest.approx(3.0, rel=1e-4)
    expected_w = 500.0 * 0.075 * (1 / z_fg - 1 / z_bg)   # f·b·Δ(1/Z) ≈ 7 px (edge at Z = 1.9 m)
    shadow = np.isnan(noisy[row, :left_edge])
    assert shadow.sum() == pytest.approx(expected_w, abs=1.0)
    assert shadow[-int(expected_w):].all()               # contiguous, ending at the edge
    assert not np.isnan(noisy[row, left_edge:fg_cols.max() + 1]).any()   # the foreground keeps its data


def test_render_returns_depth_frame():
    cam = SimDepthCamera(World.empty(), noise=False)
    f = cam.render((0, 0, 0), stamp_s=1.5, seq=45)
    assert isinstance(f, DepthFrame)
    assert f.stamp_s == 1.5 and f.seq == 45 and f.intrinsics == Intrinsics.kinect_v1()
    assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (480, 640)
    assert (f.width, f.height) == (640, 480)


def test_pose_objects_accepted():
    w = World.load(builtin_world_path("two_boxes"))
    cam = SimDepthCamera(w, noise=False)
    np.testing.assert_array_equal(cam.depth(w.robot), cam.depth((w.robot.x_m, w.robot.y_m, w.robot.theta_rad)))


def test_mount_validation():
    with pytest.raises(ConfigError, match="height_m"):
        Mount(height_m=-0.1)
    with pytest.raises(ConfigError, match="tilt_rad"):
        Mount(tilt_rad=2.0)
    with pytest.raises(ConfigError, match="dropout"):
        KinectNoise(dropout=1.5)


# ---- property: random scenes agree with the brute-force reference --------------------------------

from hypothesis import HealthCheck, assume, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_box = st.builds(lambda x, y, l, w_, yaw, h: {"box": {"x_m": x, "y_m": y, "length_m": l, "width_m": w_, "yaw_rad": yaw, "height_m": h}},
                 st.floats(-4, 4), st.floats(-4, 4), st.floats(0.05, 3), st.floats(0.05, 3), st.floats(-3.2, 3.2),
                 st.floats(0.05, 2.0))
_cyl = st.builds(lambda x, y, r, h: {"cylinder": {"x_m": x, "y_m": y, "radius_m": r, "height_m": h}},
                 st.floats(-4, 4), st.floats(-4, 4), st.floats(0.03, 1.0), st.floats(0.05, 2.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(st.one_of(_box, _cyl), min_size=1, max_size=6), floor=st.booleans(),
       x=st.floats(-2, 2), y=st.floats(-2, 2), th=st.floats(-3.2, 3.2),
       height=st.floats(0.2, 1.5), tilt=st.floats(-0.4, 1.2), row0=st.integers(0, 440))
# found with a fresh seed: the camera inside the square around the big cylinder (outside the
# cylinder), looking down; the rays that leave that prism through its bottom saw nothing
@example(obstacles=[{"cylinder": {"x_m": 0.0, "y_m": 0.0, "radius_m": 0.0625, "height_m": 1.0}},
                    {"cylinder": {"x_m": 0.0, "y_m": 0.6875, "radius_m": 0.625, "height_m": 1.0}}],
         floor=False, x=0.0, y=0.0, th=0.5, height=0.5, tilt=1.0, row0=0)
def test_random_scenes_match_reference(obstacles, floor, x, y, th, height, tilt, row0):
    w = World.from_mapping({"floor": floor, "obstacles": obstacles})
    mount = Mount(height_m=height, tilt_rad=tilt)
    cam = SimDepthCamera(w, mount=mount, **EXACT)
    cx, cy, _ = cam.camera_pose((x, y, th))
    # a camera inside a cylinder renders nothing of it (documented); the robot cannot get there
    assume(all(math.hypot(cx - c.x_m, cy - c.y_m) > c.radius_m + 1e-3 for c in w.cylinders))
    z = cam.depth((x, y, th))[row0:row0 + 40].astype(float)
    r = reference_depth(w, (x, y, th), mount=mount, rows=slice(row0, row0 + 40))
    nan_mismatch = np.isnan(z) != np.isnan(r)
    both = ~np.isnan(z) & ~np.isnan(r)
    rel = np.abs(z[both] - r[both]) / r[both]
    # only exactly-grazing pixels (silhouettes, edges seen edge-on) may differ in float32
    assert nan_mismatch.sum() + (rel > 1e-3).sum() <= 8


def test_camera_inside_box_sees_its_ceiling():
    w = World.from_mapping({"obstacles": [{"box": {"x_m": 0, "y_m": 0, "length_m": 4, "width_m": 4, "height_m": 1.5}}]})
    mount = Mount(height_m=0.5, forward_m=0.0, tilt_rad=-math.radians(60))   # looking steeply up
    cam = SimDepthCamera(w, K0, mount, **EXACT)
    # the optical axis rises 1 m to the ceiling at z = 1.5 m: range 1 / sin 60°
    assert cam.depth((0, 0, 0))[240, 320] == pytest.approx(1.0 / math.sin(math.radians(60)), rel=1e-5)
