"""The navigator's turn rules without a simulator (issue 10: a stop must end, no chatter): a
held turn in place reverses at most once, and only when the heading jumped far behind it; the
blind-zone look turns towards never-seen cells outside the camera's fan, by no more than
``nav.look_max_deg``, and then accepts the cells it still could not see."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams


def _nav(**kw):
    from cpsnav.nav import Navigator

    nav = Navigator(NavParams(**kw), SafetyParams(), CameraParams(), SimpleNamespace(points=np.zeros((0, 3))))
    return nav


def _turn(nav, target_deg, th_deg=0.0):
    free = np.zeros(72)
    return nav._steer(math.radians(target_deg), (0.0, 0.0, math.radians(th_deg)), free, None, "track", None)


def test_a_held_turn_reverses_once_when_the_heading_jumps_far_behind():
    nav = _nav()
    assert _turn(nav, 100.0).omega_radps > 0            # a left turn in place is chosen ...
    assert _turn(nav, -170.0).omega_radps > 0           # ... and held: 190° on vs 170° back
    assert _turn(nav, -110.0).omega_radps < 0           # 250° on vs 110° back: reversed
    assert _turn(nav, 120.0).omega_radps < 0            # the once-reversed turn is held now (no rocking)
    nc = _turn(nav, 5.0)                                # aligned: the turn ends
    assert nc.state == "track" and nav._turn_dir == 0
    assert _turn(nav, -120.0).omega_radps < 0 and _turn(nav, 130.0).omega_radps > 0  # a new turn may reverse again


def test_a_small_jump_behind_the_turn_does_not_reverse_it():
    nav = _nav()
    assert _turn(nav, -90.0).omega_radps < 0
    for target in (166.0, 170.0, 178.0):                # less than 30° shorter the other way: held
        assert _turn(nav, target).omega_radps < 0


def test_the_look_turn_brings_unseen_cells_beside_the_way_into_the_fan():
    nav = _nav(look_max_deg=45.0)
    m = nav.map
    m._place(0.0, 0.0)
    pose = (0.0, 0.0, 0.0)
    # cells 0.35 m ahead, 0.25 m to the right: outside the ±29° fan from the camera 0.1 m ahead
    ix, iy = m.cell_of(np.array([0.35, 0.35]), np.array([-0.25, -0.32]))
    delta = nav._look_turn(pose, ix, iy)
    assert delta is not None and delta < 0                                  # towards them (right)
    half = nav._half_fov
    cx, cy = m.centre_of(ix, iy)
    cam = (0.1 * math.cos(delta), 0.1 * math.sin(delta))
    bearing = np.arctan2(cy - cam[1], cx - cam[0]) - delta
    assert np.all(np.abs(bearing) < half + math.radians(3.0))              # in the fan after the turn (nearly)
    # far round to the side: at most look_max_deg
    ix, iy = m.cell_of(np.array([0.2]), np.array([0.45]))
    delta = nav._look_turn(pose, ix, iy)
    assert delta is not None and 0 < delta <= math.radians(45.0) + 1e-12
    # straight ahead (already in the fan): no look
    ix, iy = m.cell_of(np.array([0.5]), np.array([0.0]))
    assert nav._look_turn(pose, ix, iy) is None
    # behind the camera: not worth a look
    ix, iy = m.cell_of(np.array([-0.3]), np.array([-0.3]))
    assert nav._look_turn(pose, ix, iy) is None


def test_accepted_cells_count_as_seen_and_follow_the_window():
    nav = _nav()
    m = nav.map
    m._place(0.0, 0.0)
    m.free[:] = 1
    ix, iy = m.cell_of(np.array([0.45]), np.array([-0.25]))
    m.free[iy, ix] = 0                               # one never-seen cell
    u0 = m.unknown_m()
    assert u0[m.cell_of(0.45, -0.05)[1], m.cell_of(0.45, -0.05)[0]] < 0.25
    nav._accept(ix, iy)
    u = nav._unknown()
    assert np.all(u > 5.0)                           # nothing unknown any more
    # the window moves: the accepted cell moves with it
    x0, y0 = m.x0, m.y0
    m._place(0.0, 0.0)
    m.x0, m.y0 = x0 + 3 * m.cell, y0 - 2 * m.cell
    a = nav._accepted_mask()
    jx, jy = m.cell_of(np.array([0.45]), np.array([-0.25]))
    assert a[jy, jx].all() and int(a.sum()) == 1


def _turn_in_place(target_deg, lag_ticks=2, accel=math.radians(100.0), dt=1.0 / 30.0, seconds=6.0):
    """A turn in place to ``target_deg`` by the navigator's own steering and ω_d rate limit, on a
    robot that follows ω_d ``lag_ticks`` late and accelerates at most ``accel`` (the P3-DX's
    100°/s²). Returns the robot's headings [deg] and the commands ω_d."""
    nav = _nav()
    free = np.zeros(72)
    h = math.radians(target_deg)
    nav._command = lambda pose, now, v_cap: nav._steer(h, pose, free, None, "track", None)
    th, w = 0.0, 0.0
    late = [0.0] * lag_ticks
    ths, cmds = [], []
    for k in range(int(seconds / dt)):
        nc = nav.command((0.0, 0.0, th), k * dt)
        late.append(nc.omega_radps)
        w += max(-accel * dt, min(accel * dt, late.pop(0) - w))
        th += w * dt
        ths.append(math.degrees(th))
        cmds.append(nc.omega_radps)
    return np.array(ths), np.array(cmds)


def test_a_turn_in_place_brakes_in_time_for_a_robot_that_lags():
    # braking at exactly the robot's rate left it turning past the heading by ~6° (its lag), and
    # law R's correction back was a reversal of ω at the end of every turn (eval M5)
    for target in (60.0, 90.0, 150.0):
        ths, cmds = _turn_in_place(target)
        assert ths.max() <= target + 0.5                       # no overshoot
        assert abs(ths[-1] - target) < 3.0                     # and it gets there (within the dead band)
        s = np.sign(cmds[np.abs(cmds) > 0.05])
        assert np.count_nonzero(s[1:] != s[:-1]) == 0          # ω_d never reverses
