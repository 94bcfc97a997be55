"""The robust mode's navigation fixes: reaction range for the facing/passage tests, latched stop
and escape turns, the blind-view turn, the open-space goal bias, and the default demo run
(``cpsnav sim``: two_boxes) getting past both boxes without a collision."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from cpsnav.config import CameraParams, CpsnavConfig, LoopParams, SafetyParams, load_config
from cpsnav.control import SlidingModeController
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.guidance import Guidance
from cpsnav.loop import Loop
from cpsnav.params import ControlParams, FuzzyParams, GuidanceParams
from cpsnav.safety import Guard

ROOT = Path(__file__).resolve().parents[2]
ROBUST = GuidanceParams(mode="robust", kappa1_radps=0.8, stop_depth_m=0.7, roi_top_frac=0.25, roi_bottom_frac=0.75,
                        roi_width_frac=0.8, fuzzy=FuzzyParams(v_peaks_mps=(0.1, 0.2, 0.3)))


def _frame(depth: np.ndarray, seq: int = 0) -> DepthFrame:
    h, w = depth.shape
    return DepthFrame(0.0, depth.astype(np.float32), Intrinsics(520.0, 520.0, (w - 1) / 2, (h - 1) / 2, w, h), seq)


def _scene(bg=np.nan, h=240, w=320):
    return np.full((h, w), bg, np.float32)


def test_react_range_is_stop_depth_plus_the_turn_away_distance():
    r = 0.3 / 0.8
    h = 0.425 / 2 + 0.15
    assert Guidance(ROBUST).react_range_m == pytest.approx(0.7 + math.sqrt(h * h + 2 * r * h))
    assert 1.2 < Guidance(ROBUST).react_range_m < 1.5
    assert Guidance(ROBUST.with_(react_range_m=2.0)).react_range_m == 2.0
    assert Guidance(ROBUST.with_(react_range_m=9.0)).react_range_m == ROBUST.max_range_m
    # a gentler turn needs more room
    assert Guidance(ROBUST.with_(kappa1_radps=0.2)).react_range_m > Guidance(ROBUST).react_range_m


def test_far_obstacle_is_not_facing_in_robust_but_is_in_paper():
    wall = _scene(2.0)  # a wall 2 m ahead filling the view: beyond the 1.33 m reaction range
    paper = Guidance(ROBUST.with_(mode="paper")).step(_frame(wall))
    rob = Guidance(ROBUST).step(_frame(wall))
    assert paper.facing and paper.regime == "facing"
    assert not rob.facing and rob.regime == "open" and not rob.stopped and rob.v_d_mps > 0
    near = Guidance(ROBUST).step(_frame(_scene(1.0)))
    assert near.facing and near.regime == "facing" and near.omega_d_radps != 0.0


def test_far_obstacles_do_not_make_a_passage_narrow_in_robust():
    d = _scene(6.0)
    d[120:, 60:150] = 2.5
    d[120:, 171:260] = 2.5   # 21 px gap at 2.5 m ~ 0.1 m: narrow, but 2.5 m away
    assert Guidance(ROBUST.with_(mode="paper")).step(_frame(d)).regime == "narrow"
    assert Guidance(ROBUST).step(_frame(d)).regime == "open"
    d[120:, 60:150] = 1.0
    d[120:, 171:260] = 1.0
    assert Guidance(ROBUST).step(_frame(d)).regime == "narrow"


def test_robust_stop_turn_direction_is_latched_until_released():
    p = ROBUST.with_(latch=False, latch_release_frames=3)
    g = Guidance(p)
    left = _scene(6.0)
    left[150:, 60:150] = 0.6     # near obstacle on the left, centre clear
    right = left[:, ::-1].copy()
    a = g.step(_frame(left))
    b = g.step(_frame(right))
    assert a.stopped and b.stopped and a.v_d_mps == 0.0
    assert a.omega_d_radps < 0  # away from the left obstacle
    assert np.sign(b.omega_d_radps) == np.sign(a.omega_d_radps)
    assert abs(b.omega_d_radps) >= 0.5 * p.kappa1_radps - 1e-12
    for _ in range(3):
        g.step(_frame(_scene(6.0)))
    c = g.step(_frame(right))
    assert c.stopped and c.omega_d_radps > 0


# ------------------------------------------------------------------ guard: escape and blind turn
CAM = CameraParams(width=160, height=120, noise=False)


def _box_frame(dist_m: float, half_width_m: float = 0.3, height_m: float = 0.6) -> np.ndarray:
    """Depth image of the floor plus a vertical box face dist_m ahead of the camera (exact)."""
    K = CAM.intrinsics()
    t = math.radians(CAM.tilt_deg)
    st, ct = math.sin(t), math.cos(t)
    xc = (np.arange(K.width) - K.cx) / K.fx
    yc = (np.arange(K.height) - K.cy) / K.fy
    g = ct - yc * st
    dz = -(st + yc * ct)
    with np.errstate(divide="ignore", invalid="ignore"):
        z_floor = np.where(dz < 0, CAM.height_m / -dz, np.nan)[:, None] * np.ones((1, K.width))
        z_face = (dist_m / g)[:, None] * np.ones((1, K.width))
    hz = CAM.height_m + z_face * dz[:, None]
    on_face = (hz >= 0) & (hz <= height_m) & (np.abs(z_face * xc[None, :]) <= half_width_m) & (z_face > 0)
    d = np.where(on_face & ~(z_floor < z_face), z_face, z_floor)
    d[~((d >= CAM.min_range_m) & (d <= CAM.max_range_m))] = np.nan
    return d.astype(np.float32)


@pytest.fixture
def guard():
    g = Guard(SafetyParams(), CAM, lease_s=0.5)
    g.observe(DepthFrame(0.0, _box_frame(1.2), CAM.intrinsics(), 0), (0.0, 0.0, 0.0), 0.0)
    return g


def test_escape_direction_is_latched_over_opposite_guidance_turns(guard):
    pose = (1.0, 0.0, 0.0)
    d0 = guard.govern(0.3, 0.0, pose)
    assert d0.escape and d0.v_mps == 0.0
    s = math.copysign(1.0, d0.omega_radps)
    # the guidance now asks for a (small or hard) turn the other way: the escape keeps its direction
    for w in (-0.1 * s, -0.5 * s, -0.8 * s):
        d = guard.govern(0.3, w, pose)
        assert d.escape and math.copysign(1.0, d.omega_radps) == s
    # an admissible request releases the latch
    far = guard.govern(0.3, 0.0, (-5.0, 0.0, 0.0))
    assert not far.limited and not far.escape and guard._esc == 0


def test_blind_turn_only_near_a_remembered_obstacle(guard):
    assert guard.blind_turn((1.0, 0.0, 0.0)) != 0.0      # face 0.3 m ahead of the centre
    assert guard.blind_turn((-3.0, 0.0, 0.0)) == 0.0     # nothing near: a blind camera stops


# ------------------------------------------------------------------ loop: goal bias
@dataclass(frozen=True)
class _G:
    v_d_mps: float
    omega_d_radps: float
    seq: int = 0
    regime: str = "open"
    stopped: bool = False
    min_obstacle_depth_m: float | None = None


class _Guid:
    def __init__(self, mode, regime="open", md=None):
        self.params = GuidanceParams(mode=mode)
        self.regime, self.md = regime, md
        self.react_range_m = 1.3

    def step(self, frame):
        return _G(0.2, 0.1, 0, self.regime, False, self.md)


@dataclass(frozen=True)
class _Od:
    stamp_s: float
    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    v_mps: float = 0.0
    omega_radps: float = 0.0


@dataclass(frozen=True)
class _F:
    seq: int


def _omega_d(mode, regime="open", md=None, goal=(0.0, 5.0)):
    lp = LoopParams(predict_odometry=False, goal_gain_radps=0.3)
    loop = Loop(lp, _Guid(mode, regime, md), SlidingModeController(ControlParams()))
    loop.set_goal(goal)
    d = loop.tick(0.0, _F(0), _Od(0.0))
    return d.diagnostics.track.omega_d_radps


def test_goal_bias_only_in_robust_open_space():
    assert _omega_d("robust") == pytest.approx(0.1 + 0.3 * math.tanh(math.pi))   # goal 90° left
    assert _omega_d("robust", goal=(0.0, -5.0)) == pytest.approx(0.1 - 0.3 * math.tanh(math.pi))
    assert _omega_d("paper") == pytest.approx(0.1)                  # the paper's law untouched
    assert _omega_d("robust", regime="facing") == pytest.approx(0.1)
    assert _omega_d("robust", regime="narrow") == pytest.approx(0.1)
    assert _omega_d("robust", md=1.0) == pytest.approx(0.1)         # obstacle within reaction range
    assert _omega_d("robust", md=2.0) == pytest.approx(0.1 + 0.3 * math.tanh(math.pi))
    with pytest.raises(ValueError):
        Loop(LoopParams(), _Guid("robust"), SlidingModeController(ControlParams())).set_goal((math.nan, 0.0))


def test_goal_gain_config_key():
    assert CpsnavConfig.from_mapping({"loop": {"goal_gain_radps": 0.2}}).loop.goal_gain_radps == 0.2
    from cpsnav.errors import ConfigError

    with pytest.raises(ConfigError, match="goal_gain_radps"):
        CpsnavConfig.from_mapping({"loop": {"goal_gain_radps": -1}})


# ------------------------------------------------------------------ the README's demo
def test_default_demo_passes_both_boxes_without_collision():
    """`cpsnav sim` with the shipped config and world (two_boxes), at 160×120 to keep it cheap:
    the robot gets past both boxes (x > 3.3 m; the second box ends at 3.1 m) without a collision."""
    from hil.lockstep import Lockstep

    cfg = load_config(ROOT / "config" / "cpsnav.yaml")
    assert cfg.guidance.mode == "robust" and cfg.sim.world == "two_boxes"
    cfg = cfg.replace(camera=replace(cfg.camera, width=160, height=120))
    res = Lockstep(cfg, ROOT / "config" / "worlds" / "two_boxes.yaml", seconds=40.0).run()
    s = res.summary
    assert not s.collided, f"collision at {s.collision_time_s} s"
    assert float(np.max(res.trace.x)) > 3.3
    assert s.min_clearance_m > 0.0
