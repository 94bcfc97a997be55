"""Guidance: docs/paper.md §7.2 vectors (fuzzy, laws), §7.3 ray-cast centroid, the Guidance block."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from cpsnav.analysis import raycast_row
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.depthconv import Eq5Calibration, disparity_to_m, kinect_raw_to_m, kinect_tan_to_m, mm_to_m, tum_to_m
from cpsnav.errors import ConfigError
from cpsnav.fuzzy import fuzzy_speed, memberships
from cpsnav.guidance import (GroundModel, Guidance, centroid_px, column_x_px, law_facing, law_open, roi_bounds,
                             segment)
from cpsnav.params import FuzzyParams, GuidanceParams

# ---------------------------------------------------------------- fuzzy (§7.2)


def test_memberships_at_2m():
    assert memberships(2.0) == pytest.approx((0.0, 1 / 3, 2 / 3), abs=1e-6)


@pytest.mark.parametrize("d,v", [(0, 0), (0.5, 0.05), (0.75, 0.075), (1, 0.1), (1.5, 0.15), (2, 0.2),
                                 (2.0625, 0.20625), (2.25, 0.225), (2.5, 0.225), (3, 0.225), (3.5, 0.225)])
def test_fuzzy_shape_r(d, v):
    assert fuzzy_speed(d) == pytest.approx(v, abs=1e-9)


def test_fuzzy_pure_triangles():
    t = FuzzyParams(shape="triangles")
    assert fuzzy_speed(2.5, t) == pytest.approx(0.15, abs=1e-9)
    assert fuzzy_speed(3.0, t) == pytest.approx(0.0, abs=1e-9)


def test_fuzzy_paper_example_is_off():
    # erratum 7: the printed µ = (0, 0.25, 0.75) holds at 2.0625 m, not at 2 m
    assert memberships(2.0625) == pytest.approx((0, 0.25, 0.75), abs=1e-9)
    assert fuzzy_speed(2.0) != pytest.approx(0.20625, abs=1e-4)


def test_fuzzy_nonfinite_inputs():
    assert fuzzy_speed(float("nan")) == pytest.approx(0.225)  # open-space depth 3 m
    assert fuzzy_speed(float("inf")) == pytest.approx(0.225)
    assert fuzzy_speed(-1.0) == 0.0


@given(st.floats(-1, 10), st.floats(-1, 10))
def test_fuzzy_monotone(a, b):
    lo, hi = min(a, b), max(a, b)
    assert fuzzy_speed(lo) <= fuzzy_speed(hi) + 1e-12


# ---------------------------------------------------------------- laws (§7.2)


@pytest.mark.parametrize("x,w", [(0.1, 0.900332), (0.5, 0.537883), (1, 0.238406), (-0.5, -0.537883), (0, 0),
                                 (-1, -0.238406), (-0.1, -0.900332)])
def test_law_2(x, w):
    assert law_facing(x, 1.0) == pytest.approx(w, abs=1e-6)


@pytest.mark.parametrize("x,w", [(0.1, 0.099668), (0.5, 0.462117), (1, 0.761594), (-1, -0.761594),
                                 (-0.5, -0.462117), (-0.1, -0.099668)])
def test_law_3(x, w):
    assert law_open(x, 1.0) == pytest.approx(w, abs=1e-6)


# ---------------------------------------------------------------- centroid (§7.3)


@pytest.mark.parametrize("theta_deg,xn", [(2, 0.006324), (10, 0.032008), (30, 0.107440), (45, 0.198064)])
@pytest.mark.parametrize("x_rel", [1.5, 5.0])
def test_raycast_centroid(theta_deg, xn, x_rel):
    xc = centroid_px(raycast_row(math.radians(theta_deg), x_rel))
    assert xc / 314.9 == pytest.approx(xn, rel=0.02)


def test_centroid_empty_and_columns():
    assert centroid_px(np.zeros(10)) == 0.0
    x = column_x_px(630)
    assert x[0] == 314.5 and x[-1] == -314.5


# ---------------------------------------------------------------- Guidance block


def _frame(depth: np.ndarray, seq: int = 0) -> DepthFrame:
    h, w = depth.shape
    return DepthFrame(0.0, depth.astype(np.float32), Intrinsics(520.0, 520.0, (w - 1) / 2, (h - 1) / 2, w, h), seq)


def _scene(h=480, w=640, bg=np.nan):
    return np.full((h, w), bg, np.float32)


def test_obstacle_on_left_paper_turns_towards_robust_away():
    d = _scene(bg=6.0)  # beyond R_max: background
    d[240:, 170:300] = 1.2  # left part of the ROI, centre (col 320) free
    p = GuidanceParams(latch=False)
    out = Guidance(p).step(_frame(d))
    assert out.xc_n > 0 and not out.facing
    assert out.passage_width_m is not None
    rob = Guidance(p.with_(mode="robust")).step(_frame(d))
    assert np.sign(out.omega_d_radps) == -np.sign(rob.omega_d_radps) != 0


def test_facing_wall_speed_and_law2():
    d = _scene(bg=1.0)
    out = Guidance(GuidanceParams(latch=False)).step(_frame(d))
    assert out.facing and out.regime == "facing"
    assert out.v_d_mps == pytest.approx(0.1, abs=1e-6)  # 0.1 * 1 m
    assert out.omega_d_radps == 0.0  # symmetric head-on: sign(0) = 0 as printed
    lat = Guidance(GuidanceParams(latch=True, latch_default=-1)).step(_frame(d))
    assert lat.omega_d_radps == pytest.approx(-0.09)  # latch turns anyway (default direction)


def test_latch_holds_direction_until_released():
    p = GuidanceParams(latch=True, latch_release_frames=3)
    g = Guidance(p)
    left = _scene(bg=1.0)
    left[240:, 160:250] = 0.8          # nearer on the left -> depth-weighted centroid to the right
    right = left[:, ::-1].copy()
    a = g.step(_frame(left))
    b = g.step(_frame(right))
    assert a.facing and b.facing
    assert np.sign(a.omega_d_radps) == np.sign(b.omega_d_radps)  # latched
    free = _scene(bg=6.0)
    for _ in range(3):
        g.step(_frame(free))
    c = g.step(_frame(right))
    assert np.sign(c.omega_d_radps) == -np.sign(a.omega_d_radps)


def test_narrow_passage_uses_law_2():
    d = _scene(bg=6.0)
    d[240:, 160:300] = 2.0
    d[240:, 341:480] = 2.0  # 41 px gap at 2 m with fx 520 -> ~0.16 m < 0.575 m
    out = Guidance(GuidanceParams(latch=False)).step(_frame(d))
    assert out.regime == "narrow"
    assert out.passage_width_m == pytest.approx(41 * 2.0 / 520, rel=0.05)
    d2 = _scene(bg=6.0)
    d2[240:, 160:200] = 2.0
    d2[240:, 441:480] = 2.0
    out2 = Guidance(GuidanceParams(latch=False)).step(_frame(d2))
    assert out2.regime == "open" and out2.passage_width_m > 0.575


@pytest.mark.parametrize("fill", [np.nan, 0.0, np.inf, -1.0])
def test_all_invalid_frame_is_safe(fill):
    out = Guidance().step(_frame(_scene(bg=fill)))
    assert out.regime == "invalid" and out.v_d_mps == 0.0 and out.omega_d_radps == 0.0


def test_robust_stop_keeps_turning():
    d = _scene(bg=6.0)
    d[300:, 200:330] = 0.4
    out = Guidance(GuidanceParams(mode="robust", latch=False)).step(_frame(d))
    assert out.stopped and out.v_d_mps == 0.0 and out.omega_d_radps != 0.0
    assert out.min_obstacle_depth_m == pytest.approx(0.4, abs=1e-6)


def test_open_space_fuzzy_uses_raw_depth():
    # erratum 5: black centre -> raw depth (here floor at 2 m removed by the ground model)
    ground = GroundModel(np.full((480, 640), 2.0, np.float32))
    d = np.full((480, 640), 2.0, np.float32)
    out = Guidance(GuidanceParams(latch=False), ground=ground).step(_frame(d))
    assert not out.facing and out.obstacle_fraction == 0.0
    assert out.v_d_mps == pytest.approx(0.2, abs=1e-6)


def test_ground_model_segmentation_and_roundtrip(tmp_path):
    rng = np.random.default_rng(1)
    floor = np.linspace(4.0, 1.0, 480, dtype=np.float32)[:, None].repeat(640, axis=1)
    frames = []
    for _ in range(7):
        f = floor + rng.normal(0, 0.005, floor.shape).astype(np.float32)
        f[rng.random(floor.shape) < 0.1] = np.nan  # speckle
        frames.append(f)
    gm = GroundModel.from_frames(frames)
    assert np.nanmax(np.abs(gm.depth_m - floor)) < 0.02
    path = tmp_path / "ground.npz"
    gm.save(path)
    gm2 = GroundModel.load(path)
    np.testing.assert_array_equal(gm2.depth_m, gm.depth_m)
    scene = floor.copy()
    scene[300:420, 350:420] -= 0.5  # a box standing on the floor, right of centre
    p = GuidanceParams(latch=False)
    m = segment(scene, gm2, p)
    assert m[300:420, 350:420].mean() > 0.99 and m[:, :300].mean() < 0.01
    out = Guidance(p, ground=gm2).step(_frame(scene))
    assert out.xc_n < 0 and out.omega_d_radps < 0  # paper mode turns towards the right-hand box
    with pytest.raises(ConfigError):
        Guidance(p, ground=gm2).step(_frame(floor[:240, :320]))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError):
        GroundModel.load(bad)
    with pytest.raises(ConfigError):
        GroundModel.load(tmp_path / "missing.npz")


def test_invalid_ground_pixels_are_background():
    g = np.full((480, 640), np.nan, np.float32)
    out = Guidance(GuidanceParams(latch=False), ground=GroundModel(g)).step(_frame(np.full((480, 640), 1.0)))
    assert out.obstacle_fraction == 0.0


def test_roi_bounds():
    assert roi_bounds(480, 640, GuidanceParams()) == (240, 480, 160, 480)
    assert roi_bounds(480, 640, GuidanceParams(roi_width_frac=1.0, roi_top_frac=0.25)) == (120, 480, 0, 640)


_depth = hnp.arrays(np.float32, (24, 65), elements=st.one_of(
    st.floats(0.25, 6.0, width=32), st.just(np.float32(np.nan)), st.just(np.float32(0.0))))


@settings(max_examples=60, deadline=None)
@given(_depth, st.sampled_from(["paper", "robust"]))
def test_mirror_flips_omega_and_outputs_are_finite(depth, mode):
    p = GuidanceParams(mode=mode, latch=False, roi_width_frac=33 / 65, min_valid_frac=0.0)
    a = Guidance(p).step(_frame(depth))
    b = Guidance(p).step(_frame(np.ascontiguousarray(depth[:, ::-1])))
    for o in (a, b):
        for v in (o.v_d_mps, o.omega_d_radps, o.xc_n, o.center_depth_m, o.obstacle_fraction):
            assert math.isfinite(v)
    assert b.omega_d_radps == pytest.approx(-a.omega_d_radps, abs=1e-9)
    assert b.v_d_mps == pytest.approx(a.v_d_mps, abs=1e-9)
    assert a.regime == b.regime


def test_params_from_mapping_errors():
    with pytest.raises(ConfigError, match="kappa3"):
        GuidanceParams.from_mapping({"kappa3": 1})
    with pytest.raises(ConfigError, match="fuzzy.v_peaks_mps"):
        GuidanceParams.from_mapping({"fuzzy": {"v_peaks_mps": [0.1]}})
    with pytest.raises(ConfigError, match="threshold_m"):
        GuidanceParams.from_mapping({"threshold_m": -0.1})
    with pytest.raises(ConfigError, match="mode"):
        GuidanceParams.from_mapping({"mode": "fast"})
    assert GuidanceParams.from_mapping({"kappa1_radps": 1}).kappa1_radps == 1.0


# ---------------------------------------------------------------- depth conversions


def test_depthconv_models():
    raw = np.array([0, 500, 800, 1000, 1085, 2047], np.uint16)
    inv = kinect_raw_to_m(raw)
    assert np.isnan(inv[-1]) and np.isnan(inv[-2])
    assert inv[3] == pytest.approx(1 / (-0.0030711016 * 1000 + 3.3309495161), rel=1e-5)
    tan = kinect_tan_to_m(raw)
    assert tan[3] == pytest.approx(0.1236 * math.tan(1000 / 2842.5 + 1.1863), rel=1e-5)
    assert np.isnan(tan[-1]) and np.isnan(kinect_raw_to_m(raw, "tan")[-1])
    eq5 = kinect_raw_to_m(raw, "paper")
    np.testing.assert_allclose(eq5[:4], inv[:4], rtol=1e-4)  # default calibration = inverse fit
    # eq. (5) itself: d = 0 is the reference plane, positive disparity is farther away in this form
    assert disparity_to_m(np.array([0.0]), x0_m=1.0)[0] == pytest.approx(1.0)
    assert disparity_to_m(np.array([-43.5]), x0_m=1.0)[0] != disparity_to_m(np.array([-43.5]), x0_m=1.0)[0]  # NaN
    c = Eq5Calibration(x0_m=2.0, f_px=580, b_m=0.075, m=-0.1, n=80.0)
    assert kinect_raw_to_m(np.array([500]), "paper", c)[0] == pytest.approx(2.0 / (1 + 2.0 / 43.5 * 30.0), rel=1e-5)
    with pytest.raises(ValueError):
        kinect_raw_to_m(raw, "cubic")
    assert np.isnan(mm_to_m(np.array([0, 1000], np.uint16))[0]) and tum_to_m(np.array([5000], np.uint16))[0] == 1.0
