"""cpsnav.safety: obstacle memory and the stopping-distance governor of the robust mode, and a
reduced scenario suite (the hardest worlds, robust, 30 % loss with bursts of 20) with zero
collisions."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cpsnav.config import CameraParams, CpsnavConfig, SafetyParams, load_config
from cpsnav.depth import DepthFrame
from cpsnav.safety import Guard, obstacle_points

ROOT = Path(__file__).resolve().parents[2]
CAM = CameraParams(width=160, height=120, noise=False)


def _frame(depth: np.ndarray) -> DepthFrame:
    return DepthFrame(0.0, depth.astype(np.float32), CAM.intrinsics(), 0)


def _box_frame(dist_m: float, half_width_m: float = 0.3, height_m: float = 0.6) -> np.ndarray:
    """Depth image of the floor plus a vertical box face dist_m ahead of the camera (exact)."""
    K = CAM.intrinsics()
    t = math.radians(CAM.tilt_deg)
    st, ct = math.sin(t), math.cos(t)
    u = np.arange(K.width)
    v = np.arange(K.height)
    xc = (u - K.cx) / K.fx
    yc = (v - K.cy) / K.fy
    g = ct - yc * st
    dz = -(st + yc * ct)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_floor = np.where(dz < 0, CAM.height_m / -dz, np.nan)[:, None] * np.ones((1, K.width))
        z_face = (dist_m / g)[:, None] * np.ones((1, K.width))
    hz = CAM.height_m + z_face * dz[:, None]
    lat = np.abs(z_face * xc[None, :])
    on_face = (hz >= 0) & (hz <= height_m) & (lat <= half_width_m) & (z_face > 0)
    d = np.where(on_face & ~(z_floor < z_face), z_face, z_floor)
    d[~((d >= CAM.min_range_m) & (d <= CAM.max_range_m))] = np.nan
    return d


def test_floor_is_not_an_obstacle_and_a_box_is():
    p = SafetyParams()
    floor = _box_frame(100.0)
    assert obstacle_points(floor, CAM.intrinsics(), CAM, p).shape[0] == 0
    pts = obstacle_points(_box_frame(1.5), CAM.intrinsics(), CAM, p)
    assert pts.shape[0] > 20
    assert np.allclose(pts[:, 0], 1.5 + CAM.forward_m, atol=1e-3)
    assert np.all(np.abs(pts[:, 1]) <= 0.31)


def test_memory_keeps_an_obstacle_that_left_the_view_and_governor_stops():
    g = Guard(SafetyParams(), CAM, lease_s=0.5)
    g.observe(_frame(_box_frame(1.0)), (0.0, 0.0, 0.0), 0.0)
    n = g.points.shape[0]
    assert n > 0
    # the robot drove 0.5 m: the face is now 0.5 m from the camera, inside the blind zone
    blind = np.full((CAM.height, CAM.width), np.nan, np.float32)
    g.observe(_frame(blind), (0.5, 0.0, 0.0), 1.0)
    assert g.points.shape[0] == n
    d = g.govern(0.3, 0.0, (0.5, 0.0, 0.0), v_meas=0.3)
    assert d.limited and d.v_mps < 0.3


def test_governor_uses_the_lease_and_braking_distance():
    p = SafetyParams(margin_m=0.05)
    g = Guard(p, CAM, lease_s=0.5)
    g.observe(_frame(_box_frame(1.2)), (0.0, 0.0, 0.0), 0.0)
    # face at 1.3 m from the centre; 0.3 m/s for 0.6 s then braking 0.15 m: 0.33 + 0.31 + margin fits
    assert not g.govern(0.3, 0.0, (0.0, 0.0, 0.0), v_meas=0.3).limited
    # 0.6 m nearer it does not; a longer lease makes it worse
    d1 = g.govern(0.3, 0.0, (0.75, 0.0, 0.0), v_meas=0.3)
    assert d1.limited
    g_long = Guard(p, CAM, lease_s=2.0)
    g_long.observe(_frame(_box_frame(1.2)), (0.0, 0.0, 0.0), 0.0)
    assert g_long.govern(0.3, 0.0, (0.3, 0.0, 0.0), v_meas=0.3).v_mps < g.govern(0.3, 0.0, (0.3, 0.0, 0.0), v_meas=0.3).v_mps
    # v = 0 is always admissible; a blocked straight request turns in place (escape)
    d = g.govern(0.3, 0.0, (1.0, 0.0, 0.0))
    assert d.v_mps == 0.0 and d.escape and abs(d.omega_radps) == pytest.approx(p.escape_omega_radps)


def test_loop_has_a_guard_only_in_robust_mode():
    from hil.lockstep import build_loop

    cfg = CpsnavConfig()
    assert build_loop(cfg.with_guidance_mode("robust")).guard is not None
    assert build_loop(cfg.with_guidance_mode("paper")).guard is None
    off = cfg.replace(safety=replace(cfg.safety, enabled=False))
    assert build_loop(off).guard is None


def test_safety_config_round_trip_and_errors():
    from cpsnav.errors import ConfigError

    cfg = CpsnavConfig.from_mapping({"safety": {"margin_m": 0.1}})
    assert cfg.safety.margin_m == 0.1
    assert CpsnavConfig.from_mapping(cfg.to_dict()).safety == cfg.safety
    with pytest.raises(ConfigError, match="safety.bogus"):
        CpsnavConfig.from_mapping({"safety": {"bogus": 1}})
    with pytest.raises(ConfigError, match="max_height_m"):
        CpsnavConfig.from_mapping({"safety": {"min_height_m": 0.5, "max_height_m": 0.4}})


def test_reduced_suite_robust_has_no_collisions():
    """The two hardest quick worlds at the suite's resolution, 30 % loss with mean bursts of 20
    packets (0.67 s of held command), robust mode: no collision (about 25 s on 2 cores)."""
    from hil.suite import LOSS_SETTINGS, run_suite

    cfg = load_config(ROOT / "config" / "cpsnav.yaml")
    worlds = [ROOT / "config" / "worlds" / f"{w}.yaml" for w in ("dead_end", "low_obstacles")]
    loss = [l for l in LOSS_SETTINGS if l[0] == "30%/b20"]
    rows = [r for r, _ in run_suite(cfg, worlds, modes=("robust",), losses=loss, seconds=45.0)]
    assert len(rows) == 2
    for r in rows:
        assert r.commands_lost > 0
        assert not r.collided, f"{r.world}: collision at {r.collision_time_s} s"
        assert r.min_clearance_m > 0.0
