"""A tracking stop short only of never-seen cells planned as occupied (issue 10: no stretch of
more than 5 s without progress): the robot creeps on when the points the guard remembers leave
the way clear (:meth:`cpsnav.nav.Navigator._squeeze`), and stays stopped when they do not."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams


def _stopped_navigator(real_points):
    """A navigator at (0, 0) facing east, every cell seen, the map's obstacles the guard's
    ``real_points`` plus one extent point 0.3 m ahead and 0.2 m to the left (a never-seen cell
    beside a seen obstacle, planned as occupied)."""
    from cpsnav.nav import Navigator

    guard = SimpleNamespace(points=np.asarray(real_points, dtype=np.float64).reshape(-1, 3),
                            sonar_points=np.zeros((0, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    m = nav.map
    m._place(0.0, 0.0)
    m.free[:] = 1
    m._seen = None
    m.set_obstacles(np.concatenate([guard.points, [[0.3, 0.2, 0.3]]]))
    nav._unk = np.full((m.n, m.n), 10.0)
    return nav


def _v(nav, now):
    from cpsnav.nav.navigator import NavCommand

    nc = NavCommand(0.0, 0.0, "track", 0.0, 3.0, 0.0)     # aligned with the path, stopped by the clear run
    return nav._blind(nc, (0.0, 0.0, 0.0), now, 3.0).v_mps


def test_a_stop_short_only_of_cells_planned_as_occupied_creeps_on_after_the_blind_wait():
    # a wall the guard remembers 0.45 m to the left of the way: the way keeps its clearance from it
    wall = [[x, 0.45, 0.3] for x in np.arange(-0.5, 1.5, 0.04)]
    nav = _stopped_navigator(wall)
    assert nav._clear_run((0.0, 0.0, 0.0)) < 0.6            # the map's drive ahead is short (the extent point)
    assert nav._real_run((0.0, 0.0, 0.0)) >= 0.6            # ... the guard's points leave it clear
    p = nav.params
    assert _v(nav, 0.0) == 0.0                              # waits blind_wait_s first
    assert _v(nav, 0.5 * p.blind_wait_s) == 0.0
    assert math.isclose(_v(nav, p.blind_wait_s + 0.01), p.creep_mps)
    assert math.isclose(_v(nav, p.blind_wait_s + 0.2), p.creep_mps)


def test_a_stop_short_of_a_remembered_point_stays_a_stop():
    # the guard remembers a point 0.5 m ahead on the way itself: no creeping into it
    nav = _stopped_navigator([[0.5, 0.0, 0.3], [0.0, 0.45, 0.3]])
    assert nav._real_run((0.0, 0.0, 0.0)) < 0.6
    for t in (0.0, 1.0, 2.0):
        assert _v(nav, t) == 0.0


def test_gen_office_117_passes_its_goal_room_door_without_waiting_for_the_stall_escape(office_117_run):
    """The run traced (320x240, the suite's robust config, seed 0): before, the robot stopped in
    the goal room's door at 40 s, aligned with the path, its straight drive short only of the
    extent cells 0.1-0.2 m in front of the door's jamb, until the stall escape (4 s) drove it
    away; back at 49 s the same: the goal at 71.2 s, a 25.2 s stall. With the squeeze: the goal
    at 47.5 s; the longest stall is the start turn's 6.4 s (the first 10 s are not asserted)."""
    from hil.metrics import no_progress_stretches, world_goal_field

    world, res = office_117_run
    s = res.summary
    assert s.reached_goal and not s.collided and s.min_clearance_m >= 0.05
    assert s.goal_time_s < 60.0
    tr = res.trace
    dist = world_goal_field(world, 0.26).distances_along(np.asarray(tr.x), np.asarray(tr.y))
    later = [(a, b) for a, b in no_progress_stretches(np.asarray(tr.t), dist, 0.10) if b > 10.0]
    assert all(b - max(a, 10.0) <= 5.0 for a, b in later), later
