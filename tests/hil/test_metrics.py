"""Navigation metrics over hand-made tick traces (hil.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.metrics import nav_metrics, no_progress_stretches, omega_chatter, omega_reversals, path_length, spl, still_stretches
from hil.reach import goal_field
from hil.world import World


def test_path_length_of_a_known_polyline():
    assert path_length([0, 3, 3], [0, 4, 0]) == pytest.approx(9.0)
    assert path_length([1.0], [2.0]) == 0.0
    assert path_length([], []) == 0.0


def test_omega_reversals_count_sign_changes_outside_the_dead_band():
    w = [0.3, 0.3, -0.3, 0.02, -0.01, 0.4, math.nan, -0.4]
    # + + - (dead band) (dead band) + (missing) -  ->  +/-, -/+, +/-
    assert omega_reversals(w) == 3
    assert omega_reversals([0.04, -0.04, 0.04, -0.04]) == 0          # chatter inside the dead band
    assert omega_reversals([0.04, -0.04], deadband=0.01) == 1
    assert omega_reversals([0.8, -0.4] * 30) == 59                   # the jitter of issue 10
    assert omega_reversals([]) == 0


def test_omega_chatter_counts_reversals_soon_after_the_previous_one():
    t = np.arange(0.0, 20.0, 1.0 / 30.0)
    jitter = np.where(np.floor(t) % 2 == 0, 0.8, -0.4)       # flips once a second: every reversal but the first
    assert omega_reversals(jitter) == 19 and omega_chatter(t, jitter) == 18
    # an S-bend: 3 s left, 4 s straight (inside the dead band), 3 s right, 4 s straight, 3 s left
    bend = np.select([t < 3.0, t < 7.0, t < 10.0, t < 14.0, t < 17.0], [0.3, 0.01, -0.3, -0.02, 0.3], 0.0)
    assert omega_reversals(bend) == 2 and omega_chatter(t, bend) == 0
    fast = np.select([t < 3.0, t < 4.5], [0.3, -0.3], 0.3)    # left, right for 1.5 s, left again
    assert omega_chatter(t, fast) == 1
    gaps = np.where(np.isin(np.arange(t.size) % 30, (0, 1)), np.nan, jitter)   # missing ticks are skipped
    assert omega_chatter(t, gaps) == 18
    assert omega_chatter([], []) == 0
    with pytest.raises(ValueError):
        omega_chatter([0.0, 1.0], [0.3])


def test_still_stretches_count_turning_in_place_as_standing():
    t = np.arange(0.0, 12.0, 0.1)
    x = np.where(t < 6.0, 0.02 * np.sin(t), 0.25 * (t - 6.0))       # 6 s wobbling on the spot, then 0.25 m/s
    y = np.zeros_like(t)
    st = still_stretches(t, x, y)
    assert st[0][0] == 0.0 and st[0][1] == pytest.approx(6.4, abs=0.051)   # 0.1 m away at 6.4 s
    assert all(b - a <= 0.5 + 1e-9 for a, b in st[1:])     # 0.1 m at 0.25 m/s, on 0.1 s samples
    assert still_stretches([0.0, 1.0], [0.0, 0.0], [0.0, 0.0]) == [(0.0, 1.0)]
    assert still_stretches([], [], []) == []
    m = nav_metrics(t, x, y, np.zeros_like(t))
    assert m.max_still_s == pytest.approx(6.4, abs=0.051) and m.omega_chatter_per_min == 0.0


def test_spl():
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 3.95) == 1.0        # never above 1 (grid shortest path slightly long)
    assert spl(False, 4.0, 4.0) == 0.0
    with pytest.raises(ValueError):
        spl(True, math.inf, 3.0)


def test_no_progress_stretches_definition():
    t = np.arange(0.0, 10.01, 0.1)
    # standing still for 6 s, then 0.3 m/s straight at the goal
    d = np.where(t < 6.0, 5.0, 5.0 - 0.3 * (t - 6.0))
    st = no_progress_stretches(t, d)
    assert st[0][0] == 0.0 and st[0][1] == pytest.approx(6.4)       # first 0.1 m gained at 6.4 s
    assert all(b - a == pytest.approx(0.4) for a, b in st[1:-1])      # then 0.12 m per 0.4 s
    assert st[-1][1] == pytest.approx(10.0)
    # rocking back and forth by 5 cm is never progress
    rock = 5.0 - 0.05 * (np.arange(t.size) % 2)
    assert no_progress_stretches(t, rock) == [(0.0, 10.0)]
    # wandering 1 m away and back: progress only once below the old best - 0.1 m
    away = np.concatenate([np.linspace(5.0, 6.0, 40), np.linspace(6.0, 4.0, 61)])
    st = no_progress_stretches(t, away)
    first = st[0][1]
    assert away[int(round(first / 0.1))] <= 4.9 and away[int(round(first / 0.1)) - 1] > 4.9
    # non-finite distances (a touch) are never progress and never a reference
    d = np.array([math.inf, 5.0, math.inf, 4.8, 4.75])
    assert no_progress_stretches([0, 1, 2, 3, 4], d) == [(0.0, 3.0), (3.0, 4.0)]


def _room():
    return World.from_mapping({"robot": {"x_m": 0.0, "y_m": 0.0}, "goal": {"x_m": 4.0, "y_m": 0.0, "radius_m": 0.3},
                               "bounds": {"x_min_m": -1, "x_max_m": 5, "y_min_m": -2, "y_max_m": 2, "walled": True}})


def test_nav_metrics_straight_run_to_the_goal():
    f = goal_field(_room())
    t = np.arange(0.0, 12.45, 0.1)
    x = np.minimum(0.3 * t, 3.7)
    m = nav_metrics(t, x, 0 * t, 0 * t + 0.1, field=f, start=(0.0, 0.0), reached_goal=True, goal_time_s=12.3)
    assert m.goal_reachable is True
    assert m.shortest_path_m == pytest.approx(3.7, abs=0.06)
    assert m.path_length_m == pytest.approx(3.7, abs=1e-6)
    assert m.spl == pytest.approx(1.0, abs=0.02)
    assert m.time_to_goal_s == pytest.approx(12.3)
    assert m.stalled_s == 0.0 and m.max_stall_s < 0.6
    assert m.omega_reversals == 0 and m.min_clearance_m == math.inf


def test_nav_metrics_stall_then_jitter_and_detour():
    f = goal_field(_room())
    t = np.arange(0.0, 30.0, 0.1)
    # 8 s jittering in place (ω +0.8/-0.4 once a second), then a 1 m sideways detour, then to 2 m short of the goal
    x = np.where(t < 8.0, 0.0, np.clip(0.3 * (t - 18.0), 0.0, 1.7))
    y = np.where(t < 8.0, 0.0, np.where(t < 18.0, np.minimum(0.3 * (t - 8.0), 1.0), 1.0))
    w = np.where(t < 8.0, np.where(np.floor(t) % 2 == 0, 0.8, -0.4), 0.0)
    m = nav_metrics(t, x, y, w, field=f, start=(0.0, 0.0), reached_goal=False,
                    clearance=np.full(t.size, 0.3))
    assert m.spl == 0.0 and m.time_to_goal_s is None
    # no progress from 0 s until the path via (x, 1) is 0.1 m shorter than from the start: the
    # whole jitter, the sideways leg, part of the way forward
    assert m.max_stall_s > 8.0 + 10.0 / 3.0
    assert m.stalled_s >= m.max_stall_s
    assert m.omega_reversals == 7
    assert m.omega_reversals_per_min == pytest.approx(7 / (29.9 / 60.0), rel=1e-3)
    assert m.omega_chatter_per_min == pytest.approx(6 / (29.9 / 60.0), rel=1e-3)   # all but the first: 1 s apart
    assert m.max_still_s == pytest.approx(8.0 + 0.4, abs=0.051)    # the jitter, until 0.1 m up the detour
    assert m.min_clearance_m == pytest.approx(0.3)


def test_nav_metrics_collision_at_the_goal_is_no_success_and_unreachable_is_counted_apart():
    f = goal_field(_room())
    t = np.arange(0.0, 13.0, 0.1)
    x = np.minimum(0.3 * t, 3.75)
    m = nav_metrics(t, x, 0 * t, 0 * t, field=f, reached_goal=True, goal_time_s=12.4, collided=True)
    assert m.spl == 0.0
    closed = World.from_mapping({"robot": {"x_m": 0.0, "y_m": 0.0}, "goal": {"x_m": 4.0, "y_m": 0.0},
                                 "bounds": {"x_min_m": -1, "x_max_m": 5, "y_min_m": -2, "y_max_m": 2, "walled": True},
                                 "obstacles": [{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": 2.0}}]})
    m = nav_metrics(t, 0 * t, 0 * t, 0 * t, field=goal_field(closed))
    assert m.goal_reachable is False and m.shortest_path_m == math.inf
    assert m.spl is None and m.stalled_s is None and m.max_stall_s is None
    m = nav_metrics(t, 0 * t, 0 * t, 0 * t, field=None)
    assert m.goal_reachable is None and m.spl is None and m.stalled_s is None
    assert m.path_length_m == 0.0


def test_goal_reachable_clear_needs_the_clearance_target_on_both_sides():
    """A door 0.56 m wide (0.66 m between the 0.1 m thick walls' centre lines): a 0.26 m disc
    passes it (2 cm to spare), one 0.05 m larger does not."""
    def door(gap):
        half = gap / 2.0
        return World.from_mapping({
            "robot": {"x_m": 0.0, "y_m": 0.0}, "goal": {"x_m": 4.0, "y_m": 0.0, "radius_m": 0.3},
            "bounds": {"x_min_m": -1, "x_max_m": 5, "y_min_m": -2, "y_max_m": 2, "walled": True},
            "obstacles": [{"wall": {"x1_m": 2.0, "y1_m": -2.0, "x2_m": 2.0, "y2_m": -half}},
                          {"wall": {"x1_m": 2.0, "y1_m": half, "x2_m": 2.0, "y2_m": 2.0}}]})
    t = np.arange(0.0, 5.0, 0.1)
    for gap, clear in ((0.66, False), (0.80, True)):
        w = door(gap)
        m = nav_metrics(t, 0 * t, 0 * t, 0 * t, field=goal_field(w), field_clear=goal_field(w, radius_m=0.31))
        assert m.goal_reachable is True and m.goal_reachable_clear is clear, gap
    m = nav_metrics(t, 0 * t, 0 * t, 0 * t, field=goal_field(door(0.66)))
    assert m.goal_reachable_clear is None        # not judged without the second field


def _small():
    from cpsnav.config import CameraParams, load_config

    return load_config().replace(camera=CameraParams(width=160, height=120, noise=True))


def test_sim_summary_carries_the_metrics_of_its_own_trace():
    from hil.lockstep import simulate
    from hil.metrics import nav_metrics, world_goal_field

    r = simulate(_small(), "two_boxes", seconds=5.0, seed=1)
    s, tr = r.summary, r.trace
    assert s.goal_reachable is True and s.shortest_path_m == pytest.approx(4.71, abs=0.05)
    assert s.path_length_m == pytest.approx(s.distance_m, abs=1e-3)     # the same true path
    assert s.spl == 0.0 and s.time_to_goal_s is None                     # 5 s: not there yet
    assert s.stalled_s == 0.0 and 0.0 < s.max_stall_s < 2.0
    # recomputed from the kept trace (plus the start pose) it is the same
    x0, y0 = r.world.robot.x_m, r.world.robot.y_m
    m = nav_metrics(np.r_[0.0, tr.t], np.r_[x0, tr.x], np.r_[y0, tr.y], np.r_[math.nan, tr.omega_cmd],
                    field=world_goal_field(r.world, 0.26), start=(x0, y0))
    assert (m.omega_reversals, m.max_stall_s, m.stalled_s) == (s.omega_reversals, s.max_stall_s, s.stalled_s)


def test_a_robot_that_never_gets_a_frame_is_stalled_the_whole_run():
    from hil.lockstep import simulate

    r = simulate(_small(), "two_boxes", seconds=4.0, seed=1, frame_filter=lambda t, f: None)
    s = r.summary
    assert s.path_length_m < 0.05
    assert s.max_stall_s == pytest.approx(4.0, abs=0.05) and s.stalled_s == s.max_stall_s
    assert s.omega_reversals == 0


def test_metrics_sink_over_runner_style_records():
    from types import SimpleNamespace as NS

    from hil.metrics import MetricsSink

    w = _room()
    sink = MetricsSink(w, 0.26)
    sink.on_start(NS(start_pose=(0.0, 0.0, 0.0)))
    for k in range(1, 125):
        t = k / 10.0
        sink.on_tick(NS(t_rel=t, truth=NS(x_m=min(0.3 * t, 3.7), y_m=0.0), odometry=None,
                        decision=NS(omega_radps=0.2 if k % 20 < 10 else -0.2)))
    sink.on_tick(NS(t_rel=12.5, truth=None, odometry=None, decision=None))   # nothing to learn
    m = sink.on_end(NS(referee=NS(reached=True, goal_t=12.4, collided=False)))
    assert m is sink.metrics
    assert m.spl == pytest.approx(1.0, abs=0.02) and m.time_to_goal_s == pytest.approx(12.4)
    assert m.path_length_m == pytest.approx(3.7) and m.omega_reversals == 12
    # odometry instead of truth, no world: path and reversals only
    s2 = MetricsSink(None)
    for k in range(3):
        s2.on_tick(NS(t_rel=k, truth=None, odometry=NS(x_m=float(k), y_m=0.0), decision=NS(omega_radps=0.0)))
    m2 = s2.on_end(None)
    assert m2.path_length_m == pytest.approx(2.0) and m2.goal_reachable is None and m2.spl is None
