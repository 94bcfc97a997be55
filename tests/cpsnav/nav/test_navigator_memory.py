"""The navigator's own obstacle memory (issue 10): points the collision guard forgets for range
(``safety.memory_range_m``) stay in the map until the camera shows that place again."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams


def _nav(**kw):
    from cpsnav.nav import Navigator

    return Navigator(NavParams(**kw), SafetyParams(), CameraParams(), SimpleNamespace(points=np.zeros((0, 3))))


def test_points_the_guard_forgets_for_range_stay_in_the_map_until_seen_again():
    # gen_office_105 (tuning set): the robot drove east to a way closed 4-5 m ahead, turned back,
    # and 1.5 m on the guard forgot the closing wall (beyond safety.memory_range_m, 6 m): the
    # plan opened east again, every 16 s for 65 s. The navigator keeps such points.
    nav = _nav()
    r = SafetyParams().memory_range_m
    ys = np.arange(-1.0, 1.0, 0.05)
    wall = np.column_stack([np.full(ys.size, r - 0.3), ys, np.full(ys.size, 0.4)])
    near = np.array([[1.0, 1.0, 0.3]])
    nav.guard.points = np.concatenate([near, wall])
    pose = (0.0, 0.0, math.pi)                              # facing away from the wall
    pts = nav._obstacle_points(pose)
    assert np.unique(pts, axis=0).shape[0] == 1 + ys.size   # the guard's own points (the far ones archived too)
    nav.guard.points = near.copy()                          # the guard forgot the wall
    pts = nav._obstacle_points((-0.5, 0.0, math.pi))
    assert pts.shape[0] == 1 + ys.size
    assert np.allclose(np.sort(pts[1:, 1]), ys)             # the map still has the wall
    nav._drop_archived_in_view((-0.5, 0.0, math.pi))        # not in view: kept
    assert nav._archive.shape[0] == ys.size
    # back towards it, the wall in the camera's fan (and the guard's memory) again: dropped
    nav._drop_archived_in_view((r - 2.5, 0.0, 0.0))
    assert nav._archive.shape[0] == 0
    assert nav._obstacle_points((r - 2.5, 0.0, 0.0)).shape[0] == 1


def test_the_archive_keeps_only_points_inside_the_maps_window():
    # a long run must not grow it without bound: outside the window nothing is planned with it,
    # and the map's free space is dropped there too
    nav = _nav()
    nav.map._place(0.0, 0.0)                                # window 12.8 m square round the start
    r = SafetyParams().memory_range_m
    far = np.array([[r - 0.2, 0.0, 0.4], [-(r - 0.2), 1.0, 0.4], [30.0, 0.0, 0.4]])
    nav.guard.points = far
    pts = nav._obstacle_points((0.0, 0.0, 0.0))
    assert pts.shape[0] == 3 + 2                            # the guard's three, the two inside archived
    assert sorted(nav._archive[:, 0].tolist()) == [-(r - 0.2), r - 0.2]
