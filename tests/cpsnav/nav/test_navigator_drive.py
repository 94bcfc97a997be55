"""The navigator's straight drive ahead (issue 10: a stop must end): beside an obstacle at about
the lethal radius, a drive that leads away from it is not stopped by the grid's conservative
clearance, whose error changes from one sample to the next."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams


def _nav(**kw):
    from cpsnav.nav import Navigator

    return Navigator(NavParams(**kw), SafetyParams(), CameraParams(), SimpleNamespace(points=np.zeros((0, 3))))


def _points(nav, pts, extent):
    """The map all seen free with obstacle points ``pts`` (as after a plan), the remembered
    points, or (``extent``) the never-seen cells ``nav.unseen_extent_m`` plans as occupied."""
    m = nav.map
    m._place(0.0, 0.0)
    m.free[:] = 1
    m.set_obstacles(pts)
    none = np.zeros((0, 2))
    nav._pts = (none, pts[:, :2].copy()) if extent else (pts[:, :2].copy(), none)


def _beside(nav, pose, pts, extent=True):
    """(v, free_len ahead on the grid) with obstacle points ``pts``."""
    m = nav.map
    _points(nav, pts, extent)
    nav._known = m.known_free()
    nav._unk = nav._unknown()
    score, free_len, _ = nav._rays(pose)
    nc = nav._steer(pose[2], pose, free_len, None, "track", None)
    k = int(round(pose[2] / (2 * math.pi / 72))) % 72
    return nc.v_mps, float(free_len[k])


def test_a_drive_away_from_an_obstacle_at_the_lethal_radius_is_not_stopped():
    # gen_maze_104 (tuning set): 0.337 m from the nearest point (lethal radius 0.31 m), aligned
    # with the plan, the drive leading away from it (0.347 m 7.5 cm on); the grid read 0.312 m
    # at the robot and 0.305 m ahead, and "no nearer than now" held the robot for 7 s
    nav = _nav()
    from cpsnav.nav.navigator import _LOOK_AHEAD_M

    stopped_by_grid = grid_short = 0
    for k, (dx, dy) in enumerate([(a, b) for a in np.arange(0.0, 0.1, 0.0125) for b in np.arange(0.0, 0.1, 0.025)]):
        x, y = 1.0 + dx, 0.5 + dy
        th = math.radians(20.0 + (7.0 * k) % 30)
        # a row of points 0.1 m apart (cell centres, as nav.unseen_extent_m adds them) on the
        # right, 0.335 m from the robot, turned 10 deg away from the heading: every step ahead
        # is farther from it
        a = th - math.radians(10.0)
        t = np.arange(-1.0, 1.01, 0.1)
        ox, oy = x + 0.335 * math.sin(a), y - 0.335 * math.cos(a)
        pts = np.column_stack([ox + t * math.cos(a), oy + t * math.sin(a), np.full(t.size, 0.3)])
        v, grid_len = _beside(nav, (x, y, th), pts)
        assert v > 0.05, (dx, dy, th, v, grid_len)
        stopped_by_grid += grid_len < 0.1
        # the blind-zone look's test of the way ahead (clear but for never-seen cells) agrees:
        # a stop beside such cells at a bend is one the look handles (gen_maze_110, 17.7 s)
        assert nav._clear_run((x, y, th)) >= _LOOK_AHEAD_M
        exact = nav._exact_clear
        nav._exact_clear = lambda pose: (np.zeros(nav._s.size, dtype=bool),) + exact(pose)[1:]
        grid_short += nav._clear_run((x, y, th)) < _LOOK_AHEAD_M
        del nav._exact_clear
    assert stopped_by_grid > 0 and grid_short > 0   # the grid alone stops the robot in some of these places


def _exact(nav, pose, pts, extent):
    _points(nav, pts, extent)
    nav._unk = nav._unknown()
    return nav._exact_run(pose)


def test_the_exact_drive_keeps_no_nearer_than_now_inside_the_lethal_radius():
    from cpsnav.nav.navigator import _EXACT_MARGIN_M

    assert 0.03 < _EXACT_MARGIN_M
    nav = _nav()
    for extent, d in ((True, nav._r_ray - 0.03), (False, nav._r_ray + 0.03)):
        # remembered points count nearer by _EXACT_MARGIN_M (the grid's margin): 0.03 m beyond
        # the lethal radius is inside it
        for ang in (0.0, 30.0, 60.0, 80.0):
            # a point ahead or to the right: every drive ahead gets nearer
            b = -math.radians(ang)
            pts = np.array([[1.0 + d * math.cos(b), 0.5 + d * math.sin(b), 0.3]])
            assert _exact(nav, (1.0, 0.5, 0.0), pts, extent) == 0.0, (extent, ang)
        # the same point behind on the right: the drive leads away from it
        b = -math.radians(120.0)
        pts = np.array([[1.0 + d * math.cos(b), 0.5 + d * math.sin(b), 0.3]])
        assert _exact(nav, (1.0, 0.5, 0.0), pts, extent) >= 0.5, extent
    # look before you go still holds: never-seen cells 0.6 m ahead end the drive before them
    m = nav.map
    ix, _ = m.cell_of(np.array([1.6]), np.array([0.5]))
    m.free[:, int(ix[0])] = 0
    m._seen = None                          # (the seen mask is cached until the obstacles change)
    nav._unk = nav._unknown()
    assert 0.1 < nav._exact_run((1.0, 0.5, 0.0)) < 0.45
