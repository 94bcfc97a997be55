"""The planner path's any-angle shortcuts (cpsnav.nav.path): a staircase across open floor becomes
one straight segment; a shortcut never comes nearer to an obstacle than the path it replaces (up
to the cap), never crosses the lethal radius, and is not taken where it costs more."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.nav.path import resample, shortcut


def _staircase(n_steps: int, run: int, cell: float = 0.2) -> np.ndarray:
    """An 8-connected path towards ~20°: ``run`` straight cells, one diagonal, repeated."""
    pts = [(0.0, 0.0)]
    x = y = 0.0
    for _ in range(n_steps):
        for _ in range(run):
            x += cell
            pts.append((x, y))
        x += cell
        y += cell
        pts.append((x, y))
    return np.array(pts)


def _discs(centres, radii):
    c = np.asarray(centres, dtype=float)
    r = np.asarray(radii, dtype=float)

    def clearance(x, y):
        x = np.asarray(x, dtype=float)[..., None]
        y = np.asarray(y, dtype=float)[..., None]
        return np.min(np.hypot(x - c[:, 0], y - c[:, 1]) - r, axis=-1)
    return clearance


def _flat(x, y):
    return np.ones(np.shape(x))


def _turns(path: np.ndarray) -> int:
    """Direction changes of more than 1° along the polyline."""
    d = np.diff(path, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    da = np.abs((np.diff(a) + math.pi) % (2 * math.pi) - math.pi)
    return int(np.count_nonzero(da > math.radians(1.0)))


def test_staircase_in_open_floor_is_straight():
    p = _staircase(5, 2)
    far = _discs([(100.0, 100.0)], [0.1])
    out = shortcut(p, far, _flat, r_min=0.31, r_keep=0.75)
    assert out.shape == (2, 2)
    assert np.allclose(out[0], p[0]) and np.allclose(out[-1], p[-1])
    assert _turns(p) == 9 and _turns(resample(out, 0.2)) == 0


def test_shortcut_keeps_the_clearance_of_the_part_it_replaces():
    # a path round a post at 0.5 m: the chord would pass it at ~0.2 m
    post = (1.0, 0.0)
    a = np.linspace(math.pi, 0.0, 15)
    p = np.column_stack([1.0 + 0.6 * np.cos(a), 0.6 * np.sin(a)])
    clr = _discs([post], [0.1])
    out = shortcut(p, clr, _flat, r_min=0.31, r_keep=0.75)
    dense = resample(out, 0.01)
    c_path = float(clr(p[:, 0], p[:, 1]).min())
    assert float(clr(dense[:, 0], dense[:, 1]).min()) >= c_path - 0.02 - 1e-9
    assert out.shape[0] > 2          # the bend stays
    # the chord alone would have been taken without the clearance rule
    loose = shortcut(p, clr, _flat, r_min=0.0, r_keep=0.0, tol=0.0)
    assert loose.shape[0] < out.shape[0]


def test_never_within_the_lethal_radius():
    # round a post at 0.5 m with the clearance rule off (r_keep 0): the chords still keep r_min
    a = np.linspace(math.pi, 0.0, 15)
    p = np.column_stack([1.0 + 0.6 * np.cos(a), 0.6 * np.sin(a)])
    clr = _discs([(1.0, 0.0)], [0.1])
    out = shortcut(p, clr, _flat, r_min=0.31, r_keep=0.0)
    dense = resample(out, 0.005)
    assert float(clr(dense[:, 0], dense[:, 1]).min()) >= 0.31 - 0.005
    assert 3 <= out.shape[0] < p.shape[0]


def test_dearer_shortcut_is_not_taken():
    # a band of dear cells (never seen) across the chord: the path goes round it, and stays so
    p = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    far = _discs([(100.0, 100.0)], [0.1])

    def dear(x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return np.where((y < 0.5) & (x > 0.2) & (x < 0.8), 10.0, 1.0)
    out = shortcut(p, far, dear, r_min=0.31, r_keep=0.75)
    assert np.array_equal(out, p)
    cheap = shortcut(p, far, _flat, r_min=0.31, r_keep=0.75)
    assert cheap.shape[0] == 2


def test_impassable_cost_blocks():
    p = _staircase(3, 1)
    far = _discs([(100.0, 100.0)], [0.1])

    def wall(x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        # the cells below the path's middle are not for the plan (inf), the path's own are
        return np.where((y < 0.15) & (x > 0.5), np.inf, 1.0)
    out = shortcut(p, far, wall, r_min=0.31, r_keep=0.75)
    dense = resample(out, 0.02)
    assert np.isfinite(wall(dense[:, 0], dense[:, 1])).all()


def test_shortcut_keeps_its_distance_from_never_seen_cells():
    # an L round a corner whose far side the camera has not shown (x > 1, y < 0.6): the chord
    # would cut the corner 0.1 m from it, the path keeps 0.4 m
    p = np.array([[0.0, 0.0], [0.0, 0.5], [0.0, 1.0], [0.3, 1.0], [0.6, 1.0], [1.0, 1.0]])
    far = _discs([(100.0, 100.0)], [0.1])

    def unseen(x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        dx = np.maximum(0.6 - x, 0.0)           # the region x >= 0.6, y <= 0.6 (a corner's far side)
        dy = np.maximum(y - 0.6, 0.0)
        return np.hypot(dx, dy)
    blind = shortcut(p, far, _flat, r_min=0.31, r_keep=0.75)
    assert blind.shape[0] == 2
    out = shortcut(p, far, _flat, r_min=0.31, r_keep=0.75, unseen=unseen)
    dense = resample(out, 0.01)
    path_min = float(unseen(resample(p, 0.01)[:, 0], resample(p, 0.01)[:, 1]).min())
    assert float(unseen(dense[:, 0], dense[:, 1]).min()) >= path_min - 0.02 - 1e-9
    assert out.shape[0] > 2


def test_a_tight_gap_keeps_its_centred_path():
    # a zigzag through a gap between two posts 0.84 m apart (0.32 m clear of each at the middle):
    # with r_tight above that the points in the gap stay, below it the whole thing is one chord
    p = np.array([[-1.0, -0.2], [-0.5, 0.05], [0.0, 0.0], [0.5, -0.05], [1.0, 0.2]])
    posts = _discs([(0.0, 0.42), (0.0, -0.42)], [0.1])
    loose = shortcut(p, posts, _flat, r_min=0.2, r_keep=0.75, r_tight=0.0)
    assert loose.shape[0] == 2
    tight = shortcut(p, posts, _flat, r_min=0.2, r_keep=0.75, r_tight=0.41)
    assert any(np.allclose(q, [0.0, 0.0]) for q in tight)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_short_paths_unchanged(k):
    p = np.arange(2 * k, dtype=float).reshape(k, 2)
    assert np.array_equal(shortcut(p, _flat, _flat, 0.3, 0.7), p)


def test_resample_spacing_keeps_the_points():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.45]])
    r = resample(pts, 0.2)
    d = np.hypot(*np.diff(r, axis=0).T)
    assert d.max() <= 0.2 + 1e-12
    for q in pts:
        assert np.min(np.hypot(r[:, 0] - q[0], r[:, 1] - q[1])) < 1e-12


def _posts_world():
    """Open floor with posts off the straight line from the start to a goal at 21.5°: the grid path
    is a staircase between them (a tuning clutter world's posts, gen_clutter_103)."""
    from hil.world import World

    posts = [(3.66, 3.38, 0.15), (4.7, 1.93, 0.15), (1.9, 2.55, 0.15), (3.0, 1.26, 0.02), (3.63, 2.87, 0.02),
             (5.78, 2.42, 0.02), (6.96, 2.93, 0.05)]
    data = {"robot": {"x_m": 0.6, "y_m": 1.5, "theta_deg": 21.5},
            "obstacles": [{"cylinder": {"x_m": x, "y_m": y, "radius_m": r, "height_m": 0.6}} for x, y, r in posts],
            "bounds": {"x_min_m": 0.0, "x_max_m": 8.0, "y_min_m": 0.0, "y_max_m": 5.5, "walled": True},
            "time_limit_s": 60.0, "goal": {"x_m": 7.2, "y_m": 4.1, "radius_m": 0.4}}
    return World.from_mapping(data, name="staircase_posts")


def test_posts_off_the_line_few_reversals_in_closed_loop():
    """Lockstep (160x120): the robot follows the shortcut path across the posts' field with at
    most 2 reversals of ω in ~26 s (4 when it tracks the grid staircase), safely."""
    from dataclasses import replace

    from cpsnav.config import load_config
    from hil.lockstep import Lockstep

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=160, height=120))
    s = Lockstep(cfg, _posts_world()).run().summary
    assert s.reached_goal and not s.collided
    assert s.min_clearance_m >= 0.05
    assert s.omega_reversals <= 2, s
    assert s.spl >= 0.97, s
