"""The local map marks free only space the camera saw (issue 10: maze_small at 320x240 collided
with a wall face no frame had shown, whose cells the free-space carve had marked free: OpenCV's
fill centred each map cell half a cell off and freed every cell the polygon's outline grazed)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from cpsnav.config import load_config
from cpsnav.nav.grid import LocalMap
from hil.lockstep import make_camera
from hil.world import World


def _setup(obstacles, width=320, height=240):
    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=width, height=height))
    world = World.from_mapping({"obstacles": obstacles, "floor": True})
    return LocalMap(cfg.nav, cfg.camera, cfg.safety), make_camera(cfg, world, 0), cfg


def _observe(m, camera, poses):
    for k, pose in enumerate(poses):
        m.observe(camera.render(pose, stamp_s=k / 30.0, seq=k), pose)


def _free_centres(m, pose, radius):
    """Centres of the free cells outside the robot's own disc (marked free without looking)."""
    iy, ix = np.nonzero(m.free)
    cx, cy = m.centre_of(ix, iy)
    far = np.hypot(cx - pose[0], cy - pose[1]) > radius + m.cell
    return cx[far], cy[far]


def _segment_hits_box(ax, ay, bx, by, box, shrink):
    """Whether the segments (ax, ay) -> (bx[i], by[i]) cross ``box`` shrunk by ``shrink`` (2-D slab)."""
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    ox, oy = ax - box.x_m, ay - box.y_m
    lox, loy = ox * c + oy * s, -ox * s + oy * c
    dx, dy = bx - ax, by - ay
    ldx, ldy = dx * c + dy * s, -dx * s + dy * c
    tmin, tmax = np.zeros(bx.shape), np.ones(bx.shape)
    for o, d, half in ((lox, ldx, box.length_m / 2 - shrink), (loy, ldy, box.width_m / 2 - shrink)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - o) / d, (half - o) / d
        par = d == 0
        inside = abs(o) <= half
        t1 = np.where(par, -np.inf if inside else np.inf, t1)
        t2 = np.where(par, np.inf if inside else -np.inf, t2)
        tmin = np.maximum(tmin, np.minimum(t1, t2))
        tmax = np.minimum(tmax, np.maximum(t1, t2))
    return tmin <= tmax


# maze_small's corner at (2.6, 3.9): the wall y = 3.9 (x 2.6-3.9) and the wall x = 2.6 (y 3.9-5.2),
# 0.1 m thick, seen from (0.46, 4.15) while turning from -39 to -11 deg (the frames of 65.2-65.6 s
# in which the run's map freed the wall's cells; 82 s later the robot drove into its south face)
_MAZE_CORNER = [{"wall": {"x1_m": 2.6, "y1_m": 3.9, "x2_m": 3.9, "y2_m": 3.9, "thickness_m": 0.1, "height_m": 1.0}},
                {"wall": {"x1_m": 2.6, "y1_m": 3.9, "x2_m": 2.6, "y2_m": 5.2, "thickness_m": 0.1, "height_m": 1.0}}]


@pytest.mark.parametrize("width,height", [(320, 240), (160, 120)])
def test_a_wall_face_hidden_behind_a_corner_is_not_carved_free(width, height):
    m, camera, cfg = _setup(_MAZE_CORNER, width, height)
    pose0 = (0.46, 4.15, math.radians(-39.0))
    poses = [(0.46, 4.15, math.radians(a)) for a in np.linspace(-39.0, -11.0, 12)]
    _observe(m, camera, poses)
    # the cells of the wall's south face (centres on the face, y = 3.85, x 2.75-3.85; the one at
    # x = 2.65 has its centre on the wall's corner edge, which a ray past the corner grazes)
    ix, iy = m.cell_of(np.arange(2.75, 3.9, 0.1), np.full(12, 3.85))
    assert not m.free[iy, ix].any()
    # and every free cell's centre is in sight of the camera (no wall between), to within 1.5 cm
    cx, cy = _free_centres(m, pose0, cfg.safety.radius_m)
    camx, camy, _ = camera.camera_pose(pose0)
    assert cx.size > 100
    for box in camera.world.solid_boxes():
        assert not _segment_hits_box(camx, camy, cx, cy, box, 0.015).any()


def test_free_stops_before_a_wall_ahead_whatever_its_offset_to_the_cells():
    # a wall across the view 2.03 m ahead: the cell [2.0, 2.1) has its centre behind the face
    for face in (2.03, 2.07, 2.11):
        m, camera, cfg = _setup([{"box": {"x_m": face + 0.1, "y_m": 0.0, "length_m": 0.2, "width_m": 3.0,
                                          "height_m": 1.0}}])
        pose = (0.0, 0.0, 0.0)
        _observe(m, camera, [pose])
        cx, cy = _free_centres(m, pose, cfg.safety.radius_m)
        assert cx.size > 50
        assert cx.max() < face
        # and the carve reaches the wall: the cells whose centre is 0.1 m or more before it are free
        ix, iy = m.cell_of(np.array([face - 0.16]), np.array([0.0]))
        assert m.free[iy, ix].all()
