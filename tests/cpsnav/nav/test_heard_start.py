"""The start turn (issue 10: no stretch > 5 s without progress): the sonar's echoes where the
camera has not looked keep the robot from chasing a plan that leads through the unseen walls of
its start cell (:mod:`cpsnav.nav.heard`). Unit tests of the echo geometry, and lockstep runs
from a walled start cell open to one side (small images, a few seconds of simulated time)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from cpsnav.config import load_config
from cpsnav.nav import heard

_H = np.arange(72) * (2.0 * math.pi / 72)


def test_a_heading_is_walled_only_by_echoes_within_reach_of_the_disc_track():
    pts = np.array([[0.6, 0.0], [0.0, 1.6]])           # a wall 0.6 m east, something 1.6 m north
    closed = heard.heard_closed(pts, (0.0, 0.0, 0.0), np.cos(_H), np.sin(_H), 0.31, 0.5)
    deg = np.degrees(_H)
    assert closed[0] and closed[5] and closed[-5]        # east and ±25° of it: the disc meets the echo
    assert not closed[18]                                # north: 1.6 m is beyond 0.5 m of driving
    assert not closed[36] and not closed[54]             # west, south: nothing heard
    assert heard.heard_closed(pts, (0.0, 0.0, 0.0), np.cos(_H), np.sin(_H), 0.31, 1.5)[18]
    # the disc's half width: an echo 0.35 m beside the track does not close it
    side = heard.heard_closed(np.array([[0.5, 0.35]]), (0.0, 0.0, 0.0), np.cos(_H[:1]), np.sin(_H[:1]), 0.31, 1.0)
    assert not side[0]
    assert not heard.heard_closed(np.zeros((0, 3)), (0, 0, 0), np.cos(_H), np.sin(_H), 0.31, 1.0).any()
    assert deg[18] == pytest.approx(90.0)


def test_a_path_through_an_echo_is_heard_and_one_beside_it_is_not():
    path = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]])
    assert heard.path_heard(path, np.array([[1.0, 0.1, np.nan]]), 0.31, 2.0)
    assert not heard.path_heard(path, np.array([[1.0, 0.4]]), 0.31, 2.0)
    assert not heard.path_heard(path, np.array([[1.4, 0.0]]), 0.31, 1.0)   # beyond the length looked at
    assert not heard.path_heard(None, np.array([[1.0, 0.0]]), 0.31, 2.0)


def test_the_turn_instead_goes_to_the_best_heading_not_heard_walled():
    score = np.full(72, 10.0)
    score[0] = 5.0                                        # the plan's way (east) is the best ...
    score[18] = 8.0                                       # ... north next, west worse
    clear = np.full(72, 1.0)
    closed = np.zeros(72, dtype=bool)
    closed[60:] = closed[:12] = True                      # ... but the sonar hears east walled
    th = math.pi                                          # facing west: east needs a turn in place
    h = heard.open_turn(0.0, th, True, closed, _H, score, clear, 50.0, 0.5, 0.12)
    assert h == pytest.approx(math.pi / 2)
    assert heard.open_turn(0.0, th, False, closed, _H, score, clear, 50.0, 0.5, 0.12) is None   # not walled
    assert heard.open_turn(0.0, 0.3, True, closed, _H, score, clear, 50.0, 0.5, 0.12) is None   # no turn in place
    clear[18] = 0.2                                       # north blocked by a known obstacle: the next best
    h = heard.open_turn(0.0, th, True, closed, _H, score, clear, 50.0, 0.5, 0.12)
    assert h is not None and abs(math.degrees(h) - 90.0) > 1.0 and not closed[int(round(h / _H[1])) % 72]
    assert heard.open_turn(0.0, th, True, np.ones(72, bool), _H, score, clear, 50.0, 0.5, 0.12) is None


def test_heard_walls_are_remembered_until_the_camera_has_seen_their_cell():
    from cpsnav.config import CameraParams, NavParams, SafetyParams
    from cpsnav.nav.grid import LocalMap

    m = LocalMap(NavParams(), CameraParams(), SafetyParams())
    m._place(0.0, 0.0)
    hw = heard.HeardWalls(0.1, 10.0)
    hw.update(np.array([[0.63, 0.05, np.nan], [0.0, -0.75, np.nan], [0.67, 0.03, np.nan]]), m, 0.0)
    assert hw.points.shape == (2, 2)                     # one per cell, the newest
    assert any(np.allclose(q, [0.0, -0.75]) for q in hw.points)
    hw.update(None, m, 1.0)                              # lapsed in the guard: still remembered
    assert hw.points.shape[0] == 2
    hw.update(np.array([[0.3, 0.45, np.nan]]), m, 1.5)
    assert hw.heard_by(1.0).shape == (2, 2) and hw.heard_by(1.5).shape == (3, 2)   # what a plan at t has had
    ix, iy = m.cell_of(0.3, 0.45)
    m.free[iy, ix] = 1
    ix, iy = m.cell_of(0.0, -0.75)
    m.free[iy, ix] = 1
    m._seen = None
    hw.update(np.zeros((0, 3)), m, 2.0)                  # the camera has seen that cell: dropped
    assert hw.points.shape[0] == 1 and np.allclose(hw.points[0], [0.67, 0.03])
    hw.update(None, m, 10.5)                             # older than keep_s: dropped
    assert hw.points.shape[0] == 0


def _update_reference(p, live, m, now, cell, keep_s):
    """HeardWalls.update in numpy (its first form): the newest point per cell by np.unique."""
    if live is not None and live.shape[0]:
        p = np.concatenate([p, np.column_stack([live[:, 0], live[:, 1], np.full(live.shape[0], float(now))])])
    if p.shape[0] == 0:
        return p
    p = p[now - p[:, 2] <= keep_s]
    key = np.floor(p[:, :2] / cell).astype(np.int64)
    _, first = np.unique(key[::-1], axis=0, return_index=True)
    p = p[::-1][np.sort(first)]
    ix, iy = m.cell_of(p[:, 0], p[:, 1])
    ins = m.inside(ix, iy)
    keep = ins.copy()
    keep[ins] = ~m.seen()[iy[ins], ix[ins]]
    return p[keep]


def test_heard_walls_update_keeps_the_same_points_in_the_same_order_as_a_numpy_dedup():
    """The per-tick update in plain Python: the same rows (bit for bit, newest first) as numpy's
    unique over the cell keys, with points on cell edges, repeats, seen cells, points outside
    the map and ones too far off for a cell index (dropped)."""
    from cpsnav.config import CameraParams, NavParams, SafetyParams
    from cpsnav.nav.grid import LocalMap

    rng = np.random.default_rng(7)
    m = LocalMap(NavParams(), CameraParams(), SafetyParams())
    m._place(0.3, -0.2)
    hw = heard.HeardWalls(0.1, 3.0)
    ref = hw._p
    for k in range(200):
        now = 0.1 * k
        n = int(rng.integers(0, 12))
        live = np.column_stack([rng.integers(-90, 90, n) * 0.1 + rng.choice([0.0, 0.05, 1e-12], n),
                                rng.integers(-90, 90, n) * 0.1 + rng.choice([0.0, 0.05, -1e-12], n),
                                np.full(n, np.nan)])
        if k % 37 == 5:
            live = np.concatenate([live, [[1e300, 0.2, np.nan], [0.2, -np.inf, np.nan], [np.nan, 0.3, np.nan]]])
        if k % 10 == 0:           # the camera shows some cells
            m.free[rng.integers(0, m.n, 40), rng.integers(0, m.n, 40)] = 1
            m._seen = None
        ref = _update_reference(ref, live, m, now, 0.1, 3.0)
        hw.update(live if n or k % 37 == 5 else None, m, now)
        assert hw._p.shape == ref.shape and hw._p.tobytes() == ref.tobytes()
    assert ref.shape[0] > 10


def _cell_world(theta_deg: float):
    """A 1.3 m start cell (walls west, south and east, the east one 2.6 m long), open to the
    north; the goal is beyond the east wall, so the first plan leads east through it."""
    from hil.world import World

    data = {"robot": {"x_m": 0.65, "y_m": 0.65, "theta_deg": theta_deg},
            "obstacles": [{"wall": {"x1_m": 1.3, "y1_m": 0.0, "x2_m": 1.3, "y2_m": 2.6, "thickness_m": 0.1}}],
            "bounds": {"x_min_m": 0.0, "x_max_m": 3.9, "y_min_m": 0.0, "y_max_m": 3.9, "walled": True},
            "goal": {"x_m": 3.25, "y_m": 0.65, "radius_m": 0.4}, "time_limit_s": 40.0}
    return World.from_mapping(data, name=f"start_cell_{theta_deg:g}")


def _drive_off_s(theta_deg: float, seconds: float = 8.0) -> tuple[float | None, object]:
    from hil.lockstep import Lockstep

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=160, height=120))
    res = Lockstep(cfg, _cell_world(theta_deg), seconds=seconds).run()
    t, x, y = res.trace.t, res.trace.x, res.trace.y
    away = np.hypot(x - x[0], y - y[0]) > 0.3
    return (float(t[int(np.argmax(away))]) if away.any() else None), res.summary


@pytest.mark.parametrize("theta_deg, within_s", [(0.0, 4.7), (180.0, 5.5)],
                         ids=["facing-the-east-wall", "facing-the-west-wall"])
def test_the_robot_drives_out_of_its_start_cell_without_chasing_the_plan_round(theta_deg, within_s):
    """Measured (160x120), 0.3 m from the start with the heard turn / without it (the plan makes
    never-seen cells near echoes dear, but not lethal): facing the east wall 4.3 / 5.1 s; facing
    the west wall 4.9 / 7.1 s (without it a turn the long way round, after a plan that still led
    through the heard walls). Facing the open way north it is 3.7 / 4.0 s (not asserted)."""
    t, s = _drive_off_s(theta_deg)
    assert not s.collided and s.min_clearance_m >= 0.05
    assert t is not None and t <= within_s, f"0.3 m from the start only at {t} s"
