"""The sonar ring's echoes beyond the guard's 1 m (issue 10, the start turn): the loop hands the
navigator every SIP's readings (:meth:`cpsnav.nav.Navigator.observe_sonar`); never-seen cells
near a far echo are dear in the plan, as near ones are, unless the echo lies in the core of a
beam that heard nothing there (an echo from the edge of its beam)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams


def _nav(layout):
    from cpsnav.nav import Navigator

    guard = SimpleNamespace(points=np.zeros((0, 3)), sonar_points=np.zeros((0, 3)))
    return Navigator(NavParams(), SafetyParams(), CameraParams(), guard, sonar_layout=layout)


def test_far_echoes_become_points_on_their_axis_and_the_guards_range_is_left_to_it():
    nav = _nav(((100, 0, 0), (0, 100, 90)))             # one transducer ahead, one to the left
    nav.observe_sonar([(0, 1.5), (1, 0.6)], (1.0, 2.0, math.pi / 2), 0.0)
    p = nav._far_points()
    assert p.shape == (1, 2) and np.allclose(p[0], [1.0, 2.0 + 0.1 + 1.5])   # 0.6 m is the guard's
    nav.observe_sonar([(0, 5.0)], (1.0, 2.0, math.pi / 2), 0.1)            # nothing heard: cleared
    assert nav._far_points().shape[0] == 0
    nav.observe_sonar([(0, 2.0)], (1.0, 2.0, math.pi / 2), 0.2)
    nav.observe_sonar([], (1.0, 2.0, math.pi / 2), 0.2 + SafetyParams().sonar_max_age_s + 0.1)
    assert nav._far_points().shape[0] == 0                                  # lapsed


def test_a_far_echo_in_the_core_of_a_beam_that_heard_farther_is_not_used():
    # transducer 0 on the axis (0 deg) hears 1.5 m: its point (1.5, 0); transducer 1, 5 deg off,
    # hears 3 m, so nothing is within 2.8 m in its core, (1.5, 0) included: an edge echo
    nav = _nav(((0, 0, 0), (0, 0, 5)))
    nav.observe_sonar([(0, 1.5), (1, 3.0)], (0.0, 0.0, 0.0), 0.0)
    assert nav._far_points().shape[0] == 0
    nav = _nav(((0, 0, 0), (0, 0, 5)))
    nav.observe_sonar([(0, 1.5), (1, 1.6)], (0.0, 0.0, 0.0), 0.0)        # the other beam heard it too
    assert _has(nav._far_points(), (1.5, 0.0))
    nav = _nav(((0, 0, 0), (0, 0, 20)))
    nav.observe_sonar([(0, 1.5), (1, 3.0)], (0.0, 0.0, 0.0), 0.0)        # 20 deg off: not its core
    assert _has(nav._far_points(), (1.5, 0.0))
    nav.observe_sonar([(1, 3.0)], (0.0, 0.0, -math.radians(15)), 0.1)    # ... turned onto it: now it is
    assert not _has(nav._far_points(), (1.5, 0.0))


def _has(p, q):
    return bool(p.shape[0]) and bool((np.hypot(p[:, 0] - q[0], p[:, 1] - q[1]) < 1e-9).any())


def test_gen_office_117_leaves_its_start_room_without_a_stall(office_117_run):
    """gen_office_117's start room (320x240, the suite's robust config, seed 0): its walls are
    1.2-1.8 m from the robot, beyond the guard's 1 m; the first plan led east through the unseen
    east wall and the robot turned after it, then back to the door: 6.4 s without progress
    (both seeds). With the far echoes: 4.7 s, and no longer stall in the run."""
    s = office_117_run[1].summary
    assert s.reached_goal and not s.collided and s.min_clearance_m >= 0.05
    assert s.max_stall_s <= 5.0, s.max_stall_s
