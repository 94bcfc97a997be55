"""Narrow gaps (issue 10): a gap the planner's map leaves open is planned through, and the plan's
field has a cost-to-go in it (at the robot, when the robot stands in it)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cpsnav.config import CameraParams, NavParams, SafetyParams
from cpsnav.nav import _kernels


def _wall_points(x: float, y_lo: float, y_hi: float, gap_lo: float, gap_hi: float) -> np.ndarray:
    """Points 2 cm apart filling a 0.2 m thick wall along y at ``x`` from ``y_lo`` to ``y_hi``,
    except for the opening (gap_lo, gap_hi)."""
    ys = np.arange(y_lo, y_hi + 1e-9, 0.02)
    ys = ys[(ys <= gap_lo) | (ys >= gap_hi)]
    xs = np.arange(x - 0.1, x + 0.1 + 1e-9, 0.02)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.5)])


@pytest.mark.parametrize("enabled", [True, False], ids=["kernels", "numpy"])
@pytest.mark.parametrize("robot_x", [1.0, 3.0])
def test_a_passage_one_cell_wide_has_a_cost_to_go(monkeypatch, enabled, robot_x):
    # the opening leaves one column of map cells (centres at y = 0.05) outside the lethal radius;
    # its 2x2 block is passable, its neighbours' blocks are not. Before, the read-back of the block
    # field counted those as 1e6 and the passage's cells (and the robot standing in it) had none.
    if enabled and not _kernels.ENABLED:
        pytest.skip("numba not importable")
    monkeypatch.setattr(_kernels, "ENABLED", enabled)
    from cpsnav.nav import Navigator

    yc = 0.05
    pts = _wall_points(3.0, -4.0, 4.0, yc - 0.355, yc + 0.355)
    guard = SimpleNamespace(points=pts)
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    m = nav.map
    m._place(0.0, 0.0)
    m.free[...] = 1             # all seen (no never-seen cell next to the wall is filled in)
    nav.set_goal((5.0, yc))
    pose = (robot_x, yc, 0.0)
    nav.plan(pose)
    clear = m.clearance_m()
    xs = np.arange(2.85, 3.16, 0.1)
    ix, iy = m.cell_of(xs, np.full(xs.shape, yc))
    assert (clear[iy, ix] >= nav._r_lethal).all()                       # open on the map ...
    assert (clear[iy - 1, ix] < nav._r_lethal).all() and (clear[iy + 1, ix] < nav._r_lethal).all()  # one cell wide
    assert np.isfinite(nav.d[iy, ix]).all()                             # ... and in the field
    rx, ry = m.cell_of(pose[0], pose[1])
    assert math.isfinite(nav.d[ry, rx])
    # the field falls along the passage towards the goal
    assert (np.diff(nav.d[iy, ix]) < 0).all()
