"""World format validation and 2-D clearance queries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpsnav.errors import ConfigError
from hil.world import Box, Cylinder, Wall, World


def _write(tmp_path, text: str, name: str = "w.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """
description: test
robot: {x_m: 0.5, y_m: -1.0, theta_deg: 90}
obstacles:
  - box: {x_m: 2.0, y_m: 0.0, length_m: 1.0, width_m: 0.5, yaw_deg: 0, height_m: 0.4}
  - wall: {x1_m: 0.0, y1_m: 2.0, x2_m: 4.0, y2_m: 2.0, thickness_m: 0.2}
  - cylinder: {x_m: -2.0, y_m: 0.0, radius_m: 0.3}
goal: {x_m: 3, y_m: 3}
bounds: {x_min_m: -5, x_max_m: 5, y_min_m: -4, y_max_m: 4}
time_limit_s: 30
"""


def test_load_good_world(tmp_path):
    w = World.load(_write(tmp_path, GOOD))
    assert w.name == "w"
    assert w.description == "test"
    assert w.floor is True
    assert w.robot.x_m == 0.5 and w.robot.theta_rad == pytest.approx(math.pi / 2)
    assert w.boxes == (Box(2.0, 0.0, 1.0, 0.5, 0.0, 0.4),)
    assert w.walls == (Wall(0.0, 2.0, 4.0, 2.0, 0.2, 1.0),)
    assert w.cylinders == (Cylinder(-2.0, 0.0, 0.3, 1.0),)
    assert w.goal.radius_m == 0.3
    assert w.time_limit_s == 30.0
    assert w.bounds.contains(0.0, 0.0) and not w.bounds.contains(6.0, 0.0)
    with pytest.raises(Exception):
        w.name = "x"  # frozen


@pytest.mark.parametrize("text, fragment", [
    ("obstacles:\n  - box: {x_m: 1, y_m: 0, lenght_m: 1, width_m: 1}\n", "obstacles[0].box.lenght_m: unknown key"),
    ("obstacles:\n  - box: {x_m: 1, y_m: 0, length_m: -1, width_m: 1}\n", "obstacles[0].box.length_m: must be > 0"),
    ("obstacles:\n  - box: {x_m: 1, y_m: 0, length_m: 0, width_m: 1}\n", "obstacles[0].box.length_m: must be > 0"),
    ("obstacles:\n  - box: {x_m: abc, y_m: 0, length_m: 1, width_m: 1}\n", "obstacles[0].box.x_m: must be a number"),
    ("obstacles:\n  - box: {x_m: true, y_m: 0, length_m: 1, width_m: 1}\n", "obstacles[0].box.x_m: must be a number"),
    ("obstacles:\n  - box: {x_m: .nan, y_m: 0, length_m: 1, width_m: 1}\n", "obstacles[0].box.x_m: must be finite"),
    ("obstacles:\n  - box: {y_m: 0, length_m: 1, width_m: 1}\n", "obstacles[0].box.x_m: missing required key"),
    ("obstacles:\n  - sphere: {x_m: 0}\n", "obstacles[0].sphere: unknown obstacle type"),
    ("obstacles:\n  - {box: {x_m: 0}, wall: {x1_m: 0}}\n", "obstacles[0]: must have exactly one key"),
    ("obstacles:\n  - cylinder: {x_m: 0, y_m: 0, radius_m: 1, height_m: -2}\n", "obstacles[0].cylinder.height_m: must be > 0"),
    ("obstacles:\n  - wall: {x1_m: 1, y1_m: 1, x2_m: 1, y2_m: 1}\n", "obstacles[0].wall: zero-length wall"),
    ("obstacles: {box: 1}\n", "obstacles: must be a list"),
    ("robto: {x_m: 0, y_m: 0}\n", "robto: unknown key"),
    ("robot: {x_m: 0, y_m: 0, theta_rad: 1, theta_deg: 2}\n", "robot.theta_deg: give either theta_rad or theta_deg"),
    ("robot: [0, 0, 0]\n", "robot: must be a mapping"),
    ("floor: maybe\n", "floor: must be true, false"),
    ("floor: {present: yes, friction: 1}\n", "floor.friction: unknown key"),
    ("bounds: {x_min_m: 1, x_max_m: 0, y_min_m: 0, y_max_m: 1}\n", "bounds.x_max_m: must be > x_min_m"),
    ("bounds: {x_min_m: 0, x_max_m: 1, y_min_m: 0, y_max_m: 1, wall_height_m: 2}\n", "need walled: true"),
    ("time_limit_s: 0\n", "time_limit_s: must be > 0"),
    ("goal: {x_m: 1, y_m: 1, radius_m: -1}\n", "goal.radius_m: must be > 0"),
    ("- 1\n- 2\n", "must be a mapping"),
    ("obstacles: [\n", "invalid YAML at line"),
])
def test_bad_worlds_raise_one_line_config_error(tmp_path, text, fragment):
    p = _write(tmp_path, text, "bad.yaml")
    with pytest.raises(ConfigError) as ei:
        World.load(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(str(p) + ": ")
    assert fragment in msg


def test_missing_file_is_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        World.load(tmp_path / "nope.yaml")


def test_from_mapping_names_the_source():
    with pytest.raises(ConfigError, match=r"^inline: obstacles\[0\]\.box\.width_m: missing required key$"):
        World.from_mapping({"obstacles": [{"box": {"x_m": 0, "y_m": 0, "length_m": 1}}]}, name="inline")


def test_empty_file_is_empty_world(tmp_path):
    w = World.load(_write(tmp_path, ""))
    assert w.n_obstacles == 0 and w.floor and w.robot is None
    assert w.clearance(0.0, 0.0) == math.inf
    assert not w.collides(0.0, 0.0, 0.26)


def test_floor_absent(tmp_path):
    assert World.load(_write(tmp_path, "floor: false\n")).floor is False
    assert World.load(_write(tmp_path, "floor: {present: false}\n")).floor is False


def test_walled_bounds_enclose_exactly_the_bounds():
    w = World.from_mapping({"bounds": {"x_min_m": -1, "x_max_m": 3, "y_min_m": -2, "y_max_m": 2, "walled": True}})
    assert len(w.walls) == 4
    assert w.clearance(1.0, 0.0) == pytest.approx(2.0)      # nearest: x = -1 and x = 3 are 2 m away
    assert w.clearance(-0.5, 0.0) == pytest.approx(0.5)
    assert w.clearance(-1.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert w.clearance(-1.05, 0.0) == pytest.approx(-0.05)   # inside the wall (0.1 m thick)
    assert w.clearance(3.5, 2.5) == pytest.approx(math.hypot(0.4, 0.4))  # outside, off the corner


# ---- clearance against hand-computed cases -----------------------------------------------------

BOX = {"box": {"x_m": 2.0, "y_m": 1.0, "length_m": 2.0, "width_m": 1.0}}           # x 1..3, y 0.5..1.5
ROT = {"box": {"x_m": 0.0, "y_m": 0.0, "length_m": 2.0, "width_m": 2.0, "yaw_deg": 45}}  # a diamond
CYL = {"cylinder": {"x_m": -3.0, "y_m": 0.0, "radius_m": 0.5}}


@pytest.mark.parametrize("obs, x, y, expected", [
    (BOX, 0.0, 1.0, 1.0),                      # left of the box, face distance
    (BOX, 2.0, 3.0, 1.5),                      # above
    (BOX, 4.0, 3.5, math.hypot(1.0, 2.0)),     # off the corner (3, 1.5)
    (BOX, 2.0, 1.0, -0.5),                     # centre: half the width inside
    (BOX, 2.9, 1.0, -0.1),                     # inside near the right face
    (BOX, 3.0, 1.2, 0.0),                      # on the surface
    (ROT, 2.0, 0.0, 2.0 - math.sqrt(2.0)),     # diamond vertex at (sqrt2, 0)
    (ROT, 1.0, 1.0, math.sqrt(2.0) - 1.0),     # face normal direction
    (ROT, 0.0, 0.0, -1.0),
    (CYL, -3.0, 2.0, 1.5),
    (CYL, -3.0, 0.0, -0.5),
    (CYL, 0.0, 4.0, 5.0 - 0.5),
])
def test_clearance_hand_computed(obs, x, y, expected):
    w = World.from_mapping({"obstacles": [obs]})
    assert w.clearance(x, y) == pytest.approx(expected, abs=1e-12)
    assert float(w.clearance(np.array([x]), np.array([y]))[0]) == pytest.approx(expected, abs=1e-12)


def test_wall_has_square_caps():
    w = World.from_mapping({"obstacles": [{"wall": {"x1_m": 0, "y1_m": 0, "x2_m": 4, "y2_m": 0, "thickness_m": 0.2}}]})
    assert w.clearance(2.0, 1.0) == pytest.approx(0.9)
    assert w.clearance(5.0, 0.0) == pytest.approx(0.9)     # cap reaches x = 4.1
    assert w.clearance(-0.05, 0.0) == pytest.approx(-0.05)


def test_min_over_obstacles_and_collides():
    w = World.from_mapping({"obstacles": [BOX, CYL]})
    assert w.clearance(-1.0, 0.0) == pytest.approx(1.5)        # the cylinder (1.5) beats the box
    assert w.collides(0.5, 1.0, 0.6) and not w.collides(0.5, 1.0, 0.4)
    got = w.collides(np.array([0.5, 0.5]), np.array([1.0, 1.0]), 0.5)
    assert got.tolist() == [False, False] and w.collides(0.75, 1.0, 0.26)


def test_vectorised_broadcasts():
    w = World.from_mapping({"obstacles": [BOX, ROT, CYL]})
    xs, ys = np.meshgrid(np.linspace(-5, 5, 7), np.linspace(-4, 4, 5))
    grid = w.clearance(xs, ys)
    assert grid.shape == (5, 7)
    for i in range(5):
        for j in range(7):
            assert grid[i, j] == pytest.approx(w.clearance(float(xs[i, j]), float(ys[i, j])), abs=1e-12)


def _poly_distance(poly: np.ndarray, x: float, y: float) -> float:
    """Unsigned distance to a polygon's boundary by point-to-segment distances."""
    best = math.inf
    p = np.array([x, y])
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        ab = b - a
        t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * ab))))
    return best


def _inside(poly: np.ndarray, x: float, y: float) -> bool:
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x - a[:, 0])
    return bool(np.all(cross >= 0))


@settings(max_examples=150, deadline=None)
@given(cx=st.floats(-3, 3), cy=st.floats(-3, 3), lx=st.floats(0.05, 3), ly=st.floats(0.05, 3),
       yaw=st.floats(-4, 4), px=st.floats(-6, 6), py=st.floats(-6, 6))
def test_clearance_matches_polygon_distance(cx, cy, lx, ly, yaw, px, py):
    b = Box(cx, cy, lx, ly, yaw)
    w = World(name="p", boxes=(b,))
    poly = np.array(b.corners())
    d = _poly_distance(poly, px, py)
    expected = -d if _inside(poly, px, py) else d
    assert w.clearance(px, py) == pytest.approx(expected, abs=1e-9)


def test_yaml12_exponent_numbers_are_floats(tmp_path):
    """`1e-3` is a float in YAML 1.2; PyYAML alone (YAML 1.1) would read a string."""
    from hil.world import World

    p = tmp_path / "w.yaml"
    p.write_text("robot: {x_m: 1e-3, y_m: 0, theta_rad: 0}\nobstacles:\n"
                 "  - cylinder: {x_m: 2e0, y_m: 0.0, radius_m: 25e-2, height_m: 1}\n")
    w = World.load(p)
    assert abs(w.clearance(2.0, 1.0) - 0.75) < 1e-9


# ------------------------------------------------------------------ sonar cone range
def _cone_brute(w: World, px: float, py: float, ang: float, half: float, max_m: float) -> float:
    """The first obstacle point along 601 rays spread over the cone, 1 mm steps."""
    ts = np.arange(0.0, max_m, 0.001)
    best = max_m
    for a in np.linspace(ang - half, ang + half, 601):
        c = w.clearance(px + ts * math.cos(a), py + ts * math.sin(a))
        hit = np.flatnonzero(c <= 0.0)
        if hit.size:
            best = min(best, float(ts[hit[0]]))
    return best


_coord = st.floats(-2.5, 2.5)


@settings(max_examples=25, deadline=None)
@given(boxes=st.lists(st.tuples(_coord, _coord, st.floats(0.05, 1.2), st.floats(0.02, 0.8), st.floats(-3.2, 3.2)),
                      max_size=3),
       cyls=st.lists(st.tuples(_coord, _coord, st.floats(0.01, 0.4)), max_size=3),
       apex=st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8)), ang=st.floats(-3.2, 3.2),
       half_deg=st.sampled_from([5.0, 15.0, 40.0]))
def test_cone_range_is_the_nearest_obstacle_point_in_the_beam(boxes, cyls, apex, ang, half_deg):
    w = World("t", boxes=tuple(Box(x, y, length, width, yaw_rad=yaw) for x, y, length, width, yaw in boxes),
              cylinders=tuple(Cylinder(x, y, r) for x, y, r in cyls))
    px, py = apex
    half = math.radians(half_deg)
    got = w.cone_range(px, py, ang, half, 3.0)
    if w.clearance(px, py) <= 0.0:
        assert got == 0.0
        return
    # the brute force's rays are up to half a step apart: a thin obstacle between them is missed
    # only if it pokes into the cone by less than that, so the exact range is never above it
    assert got <= _cone_brute(w, px, py, ang, half, 3.0) + 1e-3
    assert got >= min(w.clearance(px, py), 3.0) - 1e-9
    if got < 3.0:   # and an obstacle is there: on the arc of that radius in the cone
        a = np.linspace(ang - half, ang + half, 4001)
        assert float(np.min(w.clearance(px + got * np.cos(a), py + got * np.sin(a)))) <= 2e-3


def test_cone_range_hears_a_thin_leg_off_the_axis_the_axis_ray_misses():
    w = World("t", cylinders=(Cylinder(1.0, 0.2, 0.015),))     # 11.3 deg off the axis
    assert w.cone_range(0.0, 0.0, 0.0, math.radians(15.0), 5.0) == pytest.approx(math.hypot(1.0, 0.2) - 0.015)
    assert w.cone_range(0.0, 0.0, 0.0, math.radians(10.0), 5.0) == 5.0
    wall = World("t", walls=(Wall(2.0, -3.0, 2.0, 3.0, thickness_m=0.1),))
    # a wall met at 30 deg: the beam's nearer edge (15 deg) hears it first
    assert wall.cone_range(0.0, 0.0, math.radians(30.0), math.radians(15.0), 5.0) == pytest.approx(
        1.95 / math.cos(math.radians(15.0)))
    assert World("e").cone_range(0.0, 0.0, 0.0, 0.3, 4.0) == 4.0
