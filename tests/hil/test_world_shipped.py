"""Every shipped world loads, is well-formed for the scenario suite, and renders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.errors import ConfigError
from hil.paths import CONFIG_ENV, builtin_world_names, builtin_world_path, config_dir, worlds_dir
from hil.world import P3DX_RADIUS_M, World

REQUIRED = {"wall", "two_boxes", "corridor", "narrow_passage", "wide_passage", "cluttered_room", "dead_end",
            "cylinder_forest", "slalom", "empty", "single_box", "l_turn"}


def test_required_worlds_are_shipped():
    names = set(builtin_world_names())
    assert REQUIRED <= names
    assert len(names) >= 12


@pytest.mark.parametrize("name", builtin_world_names())
def test_shipped_world_is_complete(name):
    w = World.load(builtin_world_path(name))
    assert w.description, "every world has a description"
    assert w.robot is not None, "every world has a start pose"
    assert w.time_limit_s is not None or w.goal is not None, "a run must be finite"
    assert w.bounds is not None
    assert w.bounds.contains(w.robot.x_m, w.robot.y_m)
    assert not w.collides(w.robot.x_m, w.robot.y_m, P3DX_RADIUS_M), "robot starts in free space"
    if w.goal is not None:
        assert w.bounds.contains(w.goal.x_m, w.goal.y_m)
        assert w.clearance(w.goal.x_m, w.goal.y_m) > P3DX_RADIUS_M, "goal reachable by the disc"


def test_wall_world_matches_fig11():
    w = World.load(builtin_world_path("wall"))
    assert w.robot.theta_rad == pytest.approx(math.radians(2.0))
    assert w.clearance(w.robot.x_m, w.robot.y_m) == pytest.approx(5.0)   # x_rel(0) = 5 m
    (wall,) = w.walls
    assert abs(wall.y2_m - wall.y1_m) > 2 * 4.5 * 5                       # "infinite" at 4.5 m range


def test_narrow_passage_is_impassable_and_wide_passable():
    narrow = World.load(builtin_world_path("narrow_passage"))
    wide = World.load(builtin_world_path("wide_passage"))
    # free width of the gap, measured at its centre (x = 3.05)
    gap_n = 2 * narrow.clearance(3.05, 0.0)
    gap_w = 2 * wide.clearance(3.05, 0.0)
    assert gap_n < 0.425 + 0.1 and narrow.collides(3.05, 0.0, P3DX_RADIUS_M)
    assert gap_w > 0.425 + 0.3 and not wide.collides(3.05, 0.0, P3DX_RADIUS_M)


def test_two_boxes_blocks_the_straight_path():
    w = World.load(builtin_world_path("two_boxes"))
    xs = np.linspace(0.0, 5.0, 501)
    assert w.collides(xs, np.zeros_like(xs), P3DX_RADIUS_M).any()
    assert len(w.boxes) == 2


def test_config_dir_override(tmp_path, monkeypatch):
    (tmp_path / "worlds").mkdir()
    (tmp_path / "worlds" / "mine.yaml").write_text("description: x\n")
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path))
    assert config_dir() == tmp_path and worlds_dir() == tmp_path / "worlds"
    assert builtin_world_names() == ["mine"]
    with pytest.raises(ConfigError, match="no built-in world 'two_boxes'.*known: mine"):
        builtin_world_path("two_boxes")
    with pytest.raises(ConfigError, match="bad built-in world name"):
        builtin_world_path("../x")


@pytest.mark.parametrize("name", builtin_world_names())
def test_shipped_world_renders(name):
    from hil.depthcam import SimDepthCamera

    w = World.load(builtin_world_path(name))
    cam = SimDepthCamera(w, noise=False)
    z = cam.depth(w.robot)
    assert z.shape == (480, 640) and z.dtype == np.float32
    assert np.isfinite(z).mean() > 0.3


#: shipped worlds whose goal is deliberately unreachable for the P3-DX disc
UNREACHABLE = {"narrow_passage", "unreachable_goal"}


@pytest.mark.parametrize("name", builtin_world_names())
def test_shipped_goal_reachability_is_as_intended(name):
    from hil.reach import goal_reachable

    w = World.load(builtin_world_path(name))
    r = goal_reachable(w, radius_m=P3DX_RADIUS_M)
    assert r is None if w.goal is None else r == (name not in UNREACHABLE)


def test_at_least_30_shipped_worlds_with_the_issue_10_kinds():
    names = set(builtin_world_names())
    assert len(names) >= 30
    assert {"thin_legs", "low_step", "zigzag_corridor", "close_wall_start", "u_trap", "clutter_field",
            "pillared_hall", "funnel", "thin_partitions", "box_row_gap"} <= names
