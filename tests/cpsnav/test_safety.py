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


# ------------------------------------------------------------------ sonar
from p2os.models import RobotModel  # noqa: E402

_RING = RobotModel("p3dx").sonar_layout


def test_a_sonar_echo_is_a_point_on_its_transducer_axis_and_stops_the_robot():
    """What the camera cannot see (nearer than its minimum range): one echo of sonar 3 (10° left
    of the heading) is enough for the governor; a farther echo, or none, clears it; old ones lapse."""
    g = Guard(SafetyParams(), CAM, lease_s=0.5, sonar_layout=_RING)
    assert g.govern(0.3, 0.0, (0.0, 0.0, 0.0), 0.3).v_mps == 0.3          # nothing known
    sx, sy, sh = _RING[3]
    g.observe_sonar([(3, 0.25)], (1.0, 2.0, math.pi / 2), 10.0)
    pts = g.sonar_points
    a = math.pi / 2 + math.radians(sh)
    ex = 1.0 + (math.cos(math.pi / 2) * sx - math.sin(math.pi / 2) * sy) / 1000.0 + 0.25 * math.cos(a)
    ey = 2.0 + (math.sin(math.pi / 2) * sx + math.cos(math.pi / 2) * sy) / 1000.0 + 0.25 * math.sin(a)
    assert pts.shape == (1, 3) and pts[0, 0] == pytest.approx(ex) and pts[0, 1] == pytest.approx(ey)
    d = g.govern(0.3, 0.0, (1.0, 2.0, math.pi / 2), 0.3)
    assert d.v_mps < 0.1 and d.nearest_m == pytest.approx(math.hypot(ex - 1.0, ey - 2.0) - 0.26)
    assert g.points.shape[0] == 0                                          # not in the camera memory
    g.observe_sonar([(3, 1.5), (4, 0.4)], (1.0, 2.0, math.pi / 2), 10.1)  # far echo: 3 cleared
    assert g.sonar_points.shape == (1, 3)
    g.observe_sonar([(5, 5.0)], (1.0, 2.0, math.pi / 2), 11.2)            # 4 is 1.1 s old: lapsed
    assert g.sonar_points.shape == (0, 3)
    g.observe_sonar([(4, 0.4), (99, 0.3), (2, float("nan"))], (1.0, 2.0, math.pi / 2), 12.0)
    assert g.sonar_points.shape == (1, 3)                                  # bad index / range ignored
    g.reset()
    assert g.sonar_points.shape[0] == 0
    off = Guard(SafetyParams(sonar_range_m=0.0), CAM, lease_s=0.5, sonar_layout=_RING)
    off.observe_sonar([(3, 0.25)], (0.0, 0.0, 0.0), 0.0)
    assert off.sonar_points.shape[0] == 0
    assert Guard(SafetyParams(), CAM, lease_s=0.5).sonar_points.shape[0] == 0   # no ring: nothing


def test_sonar_echoes_the_camera_explains_or_could_see_are_not_taken():
    """Only the camera's blind zone: an echo from a surface the memory holds (a remembered point
    in the beam, no farther than the echo) or whose axis point lies in the camera's view is not
    a point (there the echo came from elsewhere in the 30° beam)."""
    g = Guard(SafetyParams(), CAM, lease_s=0.5, sonar_layout=_RING)
    g.observe(_frame(_box_frame(0.8)), (0.0, 0.0, 0.0), 0.0)       # a box face 0.9 m ahead
    assert g.points.shape[0] > 0
    sx = _RING[3][0] / 1000.0
    g.observe_sonar([(3, 0.9 - sx)], (0.0, 0.0, 0.0), 0.0)          # its echo: explained
    assert g.sonar_points.shape[0] == 0
    g.observe_sonar([(3, 0.6)], (0.0, 0.0, 0.0), 0.0)               # nearer, 0.66 m from the camera:
    assert g.sonar_points.shape[0] == 0                             # in its view, not in the image
    g.observe_sonar([(3, 0.35)], (0.0, 0.0, 0.0), 0.0)              # 0.41 m: inside its minimum
    assert g.sonar_points.shape[0] == 1                             # range -> a point
    g2 = Guard(SafetyParams(), CAM, lease_s=0.5, sonar_layout=_RING)
    g2.observe(_frame(_box_frame(100.0)), (0.0, 0.0, 0.0), 0.0)     # the camera sees open floor
    g2.observe_sonar([(3, 0.8)], (0.0, 0.0, 0.0), 0.0)              # in view, nothing there: not taken
    assert g2.sonar_points.shape[0] == 0
    g2.observe_sonar([(0, 0.8), (11, 0.8)], (0.0, 0.0, 0.0), 0.0)   # beside and behind: taken
    assert g2.sonar_points.shape[0] == 2


def test_the_loop_gives_the_guard_each_sips_echoes_once_at_the_sips_pose():
    from types import SimpleNamespace

    from cpsnav.runtime import build_stack

    cfg = load_config(None)
    loop = build_stack(cfg)
    seen = []
    loop.guard.observe_sonar = lambda r, pose, now: seen.append((tuple(r), pose, now))
    od = SimpleNamespace(stamp_s=0.0, x_m=0.5, y_m=0.0, theta_rad=0.1, v_mps=0.0, omega_radps=0.0, seq=7,
                         sonars=((3, 0.3),))
    loop.tick(0.0, None, od)
    loop.tick(0.033, None, od)                          # the same SIP again: not again
    loop.tick(0.066, None, SimpleNamespace(**{**vars(od), "seq": 8, "sonars": ()}))
    loop.tick(0.1, None, SimpleNamespace(**{**vars(od), "seq": 9, "sonars": [[4, 0.5]]}))
    assert seen == [(((3, 0.3),), (0.5, 0.0, 0.1), 0.0), (([4, 0.5],), (0.5, 0.0, 0.1), 0.1)]


def _office_7002(sonar_range_m: float, seconds: float):
    from hil.lockstep import Lockstep
    from hil.suite import LOSS_SETTINGS, suite_config
    from hil.worldgen import generate_world

    cfg = load_config(None)
    d = cfg.to_dict()
    d["camera"]["width"], d["camera"]["height"] = 320, 240
    d.setdefault("safety", {})["sonar_range_m"] = sonar_range_m
    cfg = CpsnavConfig.from_mapping(d, source="test")
    loss = next(s for s in LOSS_SETTINGS if s[0] == "30%/b20")
    world = generate_world("office", 7002)
    return Lockstep(suite_config(cfg, "robust", loss, 0), world, seed=0, seconds=seconds).run().summary


def test_sonar_keeps_clear_of_a_chair_leg_the_camera_never_measures():
    """gen_office_7002 (a fresh-judgement world, traced): a 1.5 cm chair leg 0.52 m from the
    start is nearer than the camera's 0.5 m minimum range at every heading, so neither the guard
    nor the map ever had a point on it, and under 30 %/b20 command loss the robot grazed it
    (-6 mm). The sonar ring hears it."""
    s = _office_7002(1.0, 10.0)
    assert not s.collided and s.min_clearance_m >= 0.05, s
    off = _office_7002(0.0, 10.0)
    assert off.min_clearance_m < 0.0, off            # the case does test the sonar
