"""The local map's clearance: on a grid 4x finer than the map's cells, so a gap barely wider
than the robot stays open to the planner (issue 10: bottleneck's 0.75 m opening was closed by
the 0.1 m cells); the conservative ``clearance_at`` is never above the true distance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.config import load_config
from cpsnav.nav.grid import LocalMap


def _map_with_posts(centres, r=0.02):
    cfg = load_config()
    m = LocalMap(cfg.nav, cfg.camera, cfg.safety)
    m._place(0.0, 0.0)
    th = np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False)
    pts = np.concatenate([np.c_[cx + r * np.cos(th), cy + r * np.sin(th)] for cx, cy in centres])
    m.set_obstacles(pts)
    return m, pts


def _true(pts, x, y):
    return np.hypot(pts[None, :, 0] - np.ravel(x)[:, None], pts[None, :, 1] - np.ravel(y)[:, None]).min(axis=1)


@pytest.mark.parametrize("offset", [0.0, 0.013, 0.037, 0.05])
def test_a_076_m_gap_between_two_legs_stays_open(offset):
    # legs of r = 2 cm at y = ±0.4 (0.76 m between surfaces), shifted against the cell grid
    m, pts = _map_with_posts([(1.4 + offset, -0.4 + offset), (1.4 + offset, 0.4 + offset)])
    cfg = load_config()
    r_lethal = cfg.safety.radius_m + cfg.nav.lethal_margin_m
    x, y = 1.4 + offset, offset
    c = float(m.clearance_at(x, y))
    assert c <= float(_true(pts, x, y)[0]) + 1e-9          # never optimistic
    assert c >= r_lethal                                   # the middle of the gap is passable
    assert c >= float(_true(pts, x, y)[0]) - 0.075         # within ~2 fine cells


def test_clearance_is_never_above_the_true_distance():
    rng = np.random.default_rng(3)
    m, pts = _map_with_posts([tuple(v) for v in rng.uniform(-2.0, 2.0, (12, 2))])
    qx, qy = rng.uniform(-2.5, 2.5, 400), rng.uniform(-2.5, 2.5, 400)
    c = m.clearance_at(qx, qy)
    t = _true(pts, qx, qy)
    assert (c <= t + 1e-9).all()
    assert (c >= t - 0.075).all()
    # the per-cell field of the planner (at the cell centres): within about a fine cell
    ix, iy = m.cell_of(qx, qy)
    cx, cy = m.centre_of(ix, iy)
    cc = m.clearance_m()[iy, ix]
    tc = _true(pts, cx, cy)
    assert (np.abs(cc - tc) <= 0.05).all()


def test_no_obstacles_is_large_clearance_and_outside_is_negative():
    cfg = load_config()
    m = LocalMap(cfg.nav, cfg.camera, cfg.safety)
    m._place(0.0, 0.0)
    m.set_obstacles(np.zeros((0, 2)))
    assert float(m.clearance_at(0.5, 0.5)) > 100.0
    assert float(m.clearance_at(1e3, 0.0)) < 0.0
