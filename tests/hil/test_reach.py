"""Shortest collision-free paths and reachability on true world geometry (hil.reach)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.reach import goal_field, goal_reachable
from hil.world import World


def _world(obstacles, goal=(4.0, 0.0, 0.3), bounds=(-1.0, 5.0, -2.0, 2.0), walled=True):
    return World.from_mapping({
        "robot": {"x_m": 0.0, "y_m": 0.0},
        "goal": {"x_m": goal[0], "y_m": goal[1], "radius_m": goal[2]},
        "bounds": {"x_min_m": bounds[0], "x_max_m": bounds[1], "y_min_m": bounds[2], "y_max_m": bounds[3],
                   "walled": walled},
        "obstacles": obstacles,
    })


def test_open_room_shortest_path_is_the_straight_line_to_the_disc():
    f = goal_field(_world([]))
    # 4 m to the centre minus the 0.3 m goal radius, within a cell
    assert f.shortest_path_m(0.0, 0.0) == pytest.approx(3.7, abs=0.06)
    # the raw 16-connected field is never shorter than the true distance
    assert f.distance_at(0.0, 0.0) >= 3.7 - 0.06
    # off-axis: string pulling removes most of the grid's excess
    d = math.hypot(3.0, 1.5) - 0.3
    f2 = goal_field(_world([], goal=(3.0, 1.5, 0.3)))
    assert f2.shortest_path_m(0.0, 0.0) == pytest.approx(d, abs=0.06)
    assert d - 0.06 <= f2.distance_at(0.0, 0.0) <= 1.03 * d + 0.06   # 16-connected: <= 2.7 % excess


def test_wall_with_gap_detour_length_matches_geometry():
    # wall across x = 2 from y = -2 to y = 1, free above (y > 1.05 + 0.26 for the disc centre)
    w = _world([{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": 1.0}}])
    f = goal_field(w)
    # the disc centre must round the corner of the inflated wall end, near (2, 1.05 + 0.26)
    cx, cy = 2.0, 1.05 + 0.26
    expect = math.hypot(cx, cy) + math.hypot(4.0 - cx, cy) - 0.3
    assert f.shortest_path_m(0.0, 0.0) == pytest.approx(expect, abs=0.12)
    assert f.reachable_from(0.0, 0.0)


def test_gap_narrower_than_the_disc_is_unreachable_and_wider_is_reachable():
    def gap_world(half_gap):
        return _world([{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": -half_gap - 0.05}},
                       {"wall": {"x1_m": 2.0, "y1_m": half_gap + 0.05, "x2_m": 2.0, "y2_m": 2.0}}])
    narrow = goal_field(gap_world(0.22))      # 0.44 m free < 0.52 m disc
    wide = goal_field(gap_world(0.40))        # 0.80 m free
    assert not narrow.reachable_from(0.0, 0.0)
    assert math.isinf(narrow.shortest_path_m(0.0, 0.0))
    assert wide.reachable_from(0.0, 0.0)
    assert wide.shortest_path_m(0.0, 0.0) == pytest.approx(3.7, abs=0.06)


def test_enclosed_goal_is_unreachable_and_radius_matters():
    box_room = [{"wall": {"x1_m": 3.2, "y1_m": -0.8, "x2_m": 4.8, "y2_m": -0.8}},
                {"wall": {"x1_m": 4.8, "y1_m": -0.8, "x2_m": 4.8, "y2_m": 0.8}},
                {"wall": {"x1_m": 4.8, "y1_m": 0.8, "x2_m": 3.2, "y2_m": 0.8}},
                {"wall": {"x1_m": 3.2, "y1_m": 0.8, "x2_m": 3.2, "y2_m": -0.8}}]
    f = goal_field(_world(box_room, bounds=(-1.0, 6.0, -2.0, 2.0)))
    assert not f.reachable_from(0.0, 0.0)
    # a 0.5 m gap between two posts: a 0.2 m disc passes, the 0.26 m one does not
    posts = [{"box": {"x_m": 2.0, "y_m": -1.25, "length_m": 0.2, "width_m": 2.0}},
             {"box": {"x_m": 2.0, "y_m": 1.25, "length_m": 0.2, "width_m": 2.0}}]
    w = _world(posts)
    assert not goal_field(w, radius_m=0.26).reachable_from(0.0, 0.0)
    assert goal_field(w, radius_m=0.2).reachable_from(0.0, 0.0)


def test_unwalled_bounds_confine_the_centre_and_no_goal_gives_none():
    # wall leaves a 0.6 m strip to an unwalled bound: the centre may use it (bounds are for the
    # centre, no wall to inflate), so the goal is reachable
    w = _world([{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": 1.4}}], walled=False)
    assert goal_field(w).reachable_from(0.0, 0.0)
    w2 = World.from_mapping({"robot": {"x_m": 0, "y_m": 0}})
    assert goal_field(w2) is None
    # without bounds the grid spans the obstacles + margin
    w3 = World.from_mapping({"robot": {"x_m": 0, "y_m": 0}, "goal": {"x_m": 3, "y_m": 0},
                             "obstacles": [{"cylinder": {"x_m": 1.5, "y_m": 0.0, "radius_m": 0.3}}]})
    f3 = goal_field(w3)
    assert f3.reachable_from(0.0, 0.0)
    assert f3.shortest_path_m(0.0, 0.0) > 2.7 + 0.05     # round the post, not through it


def test_distances_along_a_straight_approach_decrease_monotonically():
    f = goal_field(_world([]))
    xs = np.linspace(0.0, 3.5, 30)
    d = f.distances_along(xs, np.zeros_like(xs))
    assert (np.diff(d) < 0).all()
    assert f.distance_at(4.0, 0.0) == pytest.approx(0.0, abs=1e-9)


def test_fast_reachability_agrees_with_the_field():
    cases = [
        _world([{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": -0.27}},
                {"wall": {"x1_m": 2.0, "y1_m": 0.27, "x2_m": 2.0, "y2_m": 2.0}}]),     # 0.44 m gap
        _world([{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": 1.0}}]),
        # two boxes touching only diagonally at a corner: no squeezing between them
        _world([{"box": {"x_m": 2.0, "y_m": -1.0, "length_m": 0.6, "width_m": 2.0}},
                {"box": {"x_m": 2.6, "y_m": 1.0, "length_m": 0.6, "width_m": 2.0}}]),
    ]
    for w in cases:
        f = goal_field(w)
        for x, y in ((0.0, 0.0), (0.0, 1.5), (4.5, -1.5)):
            assert goal_reachable(w, x, y) == f.reachable_from(x, y)
    assert goal_reachable(World.from_mapping({"robot": {"x_m": 0, "y_m": 0}})) is None


def test_distances_along_equals_distance_at_point_by_point():
    """The trace form gives exactly (bit for bit) the per-point values on random traces: inside
    free space, touching obstacles, in enclosed (unreachable) pockets and off the grid."""
    rng = np.random.default_rng(7)
    box_room = [{"wall": {"x1_m": 3.2, "y1_m": -0.8, "x2_m": 3.9, "y2_m": -0.8}},
                {"wall": {"x1_m": 3.2, "y1_m": 0.8, "x2_m": 3.2, "y2_m": -0.8}},
                {"cylinder": {"x_m": 1.5, "y_m": 0.4, "radius_m": 0.3}},
                {"box": {"x_m": 2.2, "y_m": -1.2, "length_m": 0.4, "width_m": 0.6}},
                {"wall": {"x1_m": 0.5, "y1_m": 1.2, "x2_m": 0.5, "y2_m": 2.0}},
                {"wall": {"x1_m": 0.5, "y1_m": 1.2, "x2_m": -1.0, "y2_m": 1.2}}]  # an enclosed corner
    f = goal_field(_world(box_room, goal=(4.3, 0.0, 0.3)))
    kinds = set()
    for k in range(6):
        n = 400
        # a random walk, partly leaving the grid (bounds -1..5 x -2..2, margin beyond)
        steps = rng.normal(0.0, 0.08, size=(n, 2))
        xy = np.cumsum(steps, axis=0) + rng.uniform([-1.6, -2.6], [5.6, 2.6])
        xs, ys = xy[:, 0], xy[:, 1]
        if k % 2:          # float32 input and Python lists take the same path as float64
            xs = xs.astype(np.float32)
            ys = list(ys)
        d = f.distances_along(xs, ys)
        ref = np.array([f.distance_at(float(x), float(y)) for x, y in zip(xs, ys)], dtype=float)
        assert d.dtype == ref.dtype and d.shape == ref.shape
        assert np.array_equal(d.view(np.int64), ref.view(np.int64))    # bit-identical, inf included
        kinds |= {"finite" if np.isfinite(v) else "inf" for v in ref}
    assert kinds == {"finite", "inf"}
    assert f.distances_along([], []).shape == (0,)
