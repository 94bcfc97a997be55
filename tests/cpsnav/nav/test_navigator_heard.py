"""The sonar ring hears what the camera has not shown (issue 10, the maze starts): never-seen
cells near its echoes are dear in the plan, so the first plan does not lead through the start
cell's unseen walls."""

from __future__ import annotations

import math
from dataclasses import replace

from cpsnav.config import load_config


def _start_cell_heading(monkeypatch=None, heard_cost=None):
    """A maze's start cell (gen_maze_110's: 1.3 m pitch, walls west, south and east 0.65 m from
    the robot, the way open to the north, the goal east behind the east wall): the first
    command's heading after one frame and one SIP's sonar echoes (the model's ring, each the
    nearest surface in its 30° beam)."""
    import cpsnav.nav.navigator as navigator
    from cpsnav.nav import Navigator
    from cpsnav.safety import Guard
    from hil.lockstep import make_camera
    from hil.world import World
    from p2os.models import load_model

    if heard_cost is not None:
        monkeypatch.setattr(navigator, "_HEARD_COST", heard_cost)
        # and without the heard turn (cpsnav.nav.heard), which would keep the heading north too
        monkeypatch.setattr(navigator.Navigator, "_heard_turn", lambda self, *a: None)

    def wall(x1, y1, x2, y2):
        return {"wall": {"x1_m": x1, "y1_m": y1, "x2_m": x2, "y2_m": y2, "thickness_m": 0.1, "height_m": 1.0}}

    world = World.from_mapping({"robot": {"x_m": 0.65, "y_m": 0.65, "theta_deg": 90.0},
                                "obstacles": [wall(1.3, 0.0, 1.3, 1.3), wall(1.3, 2.6, 3.9, 2.6), wall(2.6, 1.3, 2.6, 2.6)],
                                "goal": {"x_m": 1.95, "y_m": 0.65, "radius_m": 0.4},
                                "bounds": {"x_min_m": 0.0, "x_max_m": 3.9, "y_min_m": 0.0, "y_max_m": 3.9, "walled": True}},
                               name="start_cell")
    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=160, height=120))
    model = load_model(cfg.robot_model)
    guard = Guard(cfg.safety, cfg.camera, cfg.loop.lease_s, sonar_layout=model.sonar_layout,
                  sonar_beam_deg=model.sonar_beam_deg)
    nav = Navigator(cfg.nav, cfg.safety, cfg.camera, guard)
    nav.set_goal((1.95, 0.65))
    pose = (0.65, 0.65, math.pi / 2)
    frame = make_camera(cfg, world, 0).render(pose, stamp_s=0.0, seq=0)
    x, y, th = pose
    readings = []
    for idx, (sx, sy, sh) in enumerate(model.sonar_layout):
        px = x + (math.cos(th) * sx - math.sin(th) * sy) / 1000.0
        py = y + (math.sin(th) * sx + math.cos(th) * sy) / 1000.0
        readings.append((idx, world.cone_range(px, py, th + math.radians(sh), math.radians(0.5 * model.sonar_beam_deg),
                                               model.sonar_max_range_mm / 1000.0)))
    guard.observe(frame, pose, 0.0)
    guard.observe_sonar(readings, pose, 0.0)
    nav.observe(frame, pose, 0.0)
    assert guard.sonar_points.shape[0] >= 6                   # the ring hears the three walls
    nc = nav.command(pose, 0.05)
    return math.degrees(nc.heading_rad)


def test_the_first_plan_keeps_out_of_unseen_walls_the_sonar_ring_hears(monkeypatch):
    # without the echoes the first plan leads east, through the east wall the camera has not
    # shown (never-seen cells are cheap: the plan explores); the robot turned after it
    h0 = _start_cell_heading(monkeypatch, heard_cost=0.0)
    monkeypatch.undo()
    # with them it leads north, the way the camera shows open, round the east wall's end: no
    # turn in place (nav.turn_in_place_deg 50°)
    h1 = _start_cell_heading()
    assert abs(h0) < 30.0, h0
    assert 90.0 - 50.0 < h1 < 90.0 + 50.0, h1
