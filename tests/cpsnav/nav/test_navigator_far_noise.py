"""Points seen from far are uncertain along their rays (issue 10, gen_office_105): seen from the
corridor 4.4-5.3 m away, depth noise left points 7-9 cm in front of a door's jamb, and the
planner closed a door the robot fits through. The plan treats such points as where the surface
may be anywhere within the noise along the ray; near views make them sure."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from cpsnav.config import CameraParams, NavParams, SafetyParams, load_config

DOOR_X, WALL_Y = 5.0, 0.73


def _world(width_m: float):
    """A 1.46 m corridor along x with a door (free opening ``width_m``; 0 = none) in its north
    wall at x = 5 m, the goal in the room behind it: gen_office_105's goal room, seen along the
    corridor."""
    from hil.world import World

    def wall(x1, y1, x2, y2):
        return {"wall": {"x1_m": x1, "y1_m": y1, "x2_m": x2, "y2_m": y2, "thickness_m": 0.1, "height_m": 1.0}}

    h = 0.5 * width_m + 0.05      # a wall's box reaches half its thickness past its end
    obs = [wall(-1.0, WALL_Y, DOOR_X - h, WALL_Y), wall(DOOR_X + h, WALL_Y, 9.0, WALL_Y),
           wall(-1.0, -WALL_Y, 9.0, -WALL_Y)]
    return World.from_mapping({"robot": {"x_m": 0.0, "y_m": 0.0, "theta_deg": 0.0}, "obstacles": obs,
                               "goal": {"x_m": DOOR_X, "y_m": 2.5, "radius_m": 0.4},
                               "bounds": {"x_min_m": -1.0, "x_max_m": 9.0, "y_min_m": -0.8, "y_max_m": 4.0}},
                              name="far_door")


def _look_from_far(width_m: float, noise: bool = True, seed: int = 0):
    """The guard and the navigator after 2 s of frames (320x240) from 5 m down the corridor,
    turning slowly towards the door (as in gen_office_105), then one command (a plan)."""
    from cpsnav.nav import Navigator
    from cpsnav.safety import Guard
    from hil.lockstep import make_camera

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=320, height=240, noise=noise))
    world = _world(width_m)
    cam = make_camera(cfg, world, seed)
    guard = Guard(cfg.safety, cfg.camera, cfg.loop.lease_s)
    nav = Navigator(cfg.nav, cfg.safety, cfg.camera, guard)
    nav.set_goal((DOOR_X, 2.5))
    t, pose = 0.0, (0.0, 0.0, 0.0)
    for k in range(60):
        pose = (0.005 * k, 0.0, math.radians(-20.0 + 20.0 * k / 59))
        frame = cam.render(pose, stamp_s=t, seq=k)
        guard.observe(frame, pose, t)
        nav.observe(frame, pose, t)
        t += 1.0 / 30.0
    nav.command(pose, t)
    return world, guard, nav


def _door_cost(nav, width_m: float) -> np.ndarray:
    """The plan's cost-to-go along the door line (inf: closed)."""
    m = nav.map
    xs = np.arange(DOOR_X - 0.5 * width_m, DOOR_X + 0.5 * width_m + 1e-9, 0.025) if width_m else np.arange(4.6, 5.41, 0.025)
    ix, iy = m.cell_of(xs, np.full(xs.shape, WALL_Y))
    return nav.d[iy, ix]


def test_a_door_seen_from_far_and_closed_by_depth_noise_stays_open_in_the_plan(monkeypatch):
    import cpsnav.nav.navigator as navigator

    # without noise the door is open: no point inside its 0.82 m opening
    world, guard, nav = _look_from_far(0.82, noise=False)
    p = guard.points
    opening = (np.abs(p[:, 0] - DOOR_X) < 0.39) & (np.abs(p[:, 1] - WALL_Y) < 0.25)
    assert not opening.any()
    assert np.isfinite(_door_cost(nav, 0.82)).any()

    # with the camera's noise, points 4-9 cm in front of the jambs (seen from 4.5-5.3 m) leave
    # less than twice the lethal radius (0.62 m) between them ...
    monkeypatch.setattr(navigator, "_NOISE_M_PER_M2", 0.0)    # points as measured (the old rule)
    world, guard, nav = _look_from_far(0.82)
    p = guard.points
    opening = (np.abs(p[:, 0] - DOOR_X) < 0.39) & (np.abs(p[:, 1] - WALL_Y) < 0.25)
    assert opening.any()
    truth = np.array([world.clearance(float(x), float(y)) for x, y in p[opening, :2]])
    assert truth.max() > 0.06                                  # noise in front of a jamb, not a jamb
    assert np.hypot(p[opening, 0], p[opening, 1]).min() > 4.4  # seen from far only
    assert not np.isfinite(_door_cost(nav, 0.82)).any()        # ... and the door was closed

    # the same frames with the points' uncertainty along their rays: the door is open
    monkeypatch.undo()
    world, guard, nav = _look_from_far(0.82)
    assert np.isfinite(_door_cost(nav, 0.82)).any()


@pytest.mark.parametrize("width_m", [0.0, 0.45])
def test_a_wall_or_a_narrow_gap_seen_from_far_stays_closed(width_m):
    # the uncertainty is along the rays: a wall seen at a grazing angle keeps almost all of its
    # lethal band across it, and a gap 0.17 m narrower than the lethal diameter stays shut
    world, guard, nav = _look_from_far(width_m)
    assert not np.isfinite(_door_cost(nav, width_m)).any()


def test_a_point_is_uncertain_along_the_ray_it_was_seen_on_until_its_cell_is_seen_from_near():
    import cpsnav.nav.navigator as navigator
    from cpsnav.nav import Navigator

    guard = SimpleNamespace(points=np.zeros((0, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    f = CameraParams().forward_m
    guard.points = np.array([[5.0 + f, 0.01, 0.5], [1.0 + f, 1.5, 0.5]])
    nav._track_points((0.0, 0.0, 0.0))
    sh = nav._guard_shifts(guard.points)
    d = navigator._NOISE_M_PER_M2 * 5.0 ** 2                   # 5 m from the camera: 0.125 m
    assert math.hypot(*sh[0]) == pytest.approx(d, rel=1e-3)
    assert sh[0, 0] > 0.99 * d                                 # along the ray (here +x)
    assert not sh[1].any()                                     # 1.8 m: sure
    # the far point seen again (new coordinates, the same cell) from 1 m: its cell is sure now
    guard.points = np.array([[5.0 + f + 0.001, 0.011, 0.5], [1.0 + f, 1.5, 0.5]])
    nav._track_points((4.0, 0.0, 0.0))
    assert not nav._guard_shifts(guard.points).any()
    # and stays sure when the next view of it is from far again
    guard.points = np.array([[5.0 + f + 0.002, 0.012, 0.5], [1.0 + f, 1.5, 0.5]])
    nav._track_points((0.0, 0.0, 0.0))
    assert not nav._guard_shifts(guard.points).any()


def test_the_relief_is_the_lens_rule_on_every_cell():
    # the pruned computation (only cells whose centre can be within the radius, the cells surely
    # inside a lens skipped) gives what the rule says, cell by cell, on random points
    from cpsnav.nav import Navigator
    from cpsnav.nav.navigator import _cell_clearance

    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), SimpleNamespace(points=np.zeros((0, 3))))
    m = nav.map
    m._place(0.0, 0.0)
    rng = np.random.default_rng(7)
    r = nav._r_lethal
    for _ in range(5):
        pts = np.column_stack([rng.uniform(-1.5, 1.5, 160), rng.uniform(-1.5, 1.5, 160), np.full(160, 0.5)])
        ang = rng.uniform(-math.pi, math.pi, 160)
        d = np.where(rng.random(160) < 0.7, rng.uniform(0.025, 0.15, 160), 0.0)
        shifts = np.column_stack([d * np.cos(ang), d * np.sin(ang)])
        m.set_obstacles(pts)
        clear = m.clearance_m()
        ix0, iy0 = m.cell_of(-2.0, -2.0)
        ix1, iy1 = m.cell_of(2.0, 2.0)
        win = (slice(int(iy0), int(iy1)), slice(int(ix0), int(ix1)))
        got = nav._noise_relief(pts, shifts, np.zeros((0, 3)), clear[win], win)
        far = d > 0
        c_sure = _cell_clearance(m, pts[~far], 0, m.n, 0, m.n)[win]
        cand = (clear[win] < r) & (c_sure >= r)
        jy, jx = np.nonzero(cand)
        cx, cy = m.centre_of(jx + win[1].start, jy + win[0].start)
        b = pts[far, :2] - shifts[far]
        e = pts[far, :2] + shifts[far]
        held = (((cx[:, None] - b[None, :, 0]) ** 2 + (cy[:, None] - b[None, :, 1]) ** 2 < r * r)
                & ((cx[:, None] - e[None, :, 0]) ** 2 + (cy[:, None] - e[None, :, 1]) ** 2 < r * r)).any(axis=1)
        want = np.zeros_like(cand)
        want[jy[~held], jx[~held]] = True
        assert cand.any() and want.any() and (cand & ~want).any()
        assert np.array_equal(got, want)
