"""Worlds for hardware-free runs: a floor, boxes, walls and cylinders, loaded from YAML.

World frame: x, y on the floor (metres), z up with the floor at z = 0, angles in radians,
counter-clockwise positive. Every obstacle is a vertical prism standing on the floor (z from 0
to ``height_m``). Walls are boxes built from a centre-line segment (square caps, extending
``thickness_m / 2`` beyond each endpoint so walls sharing an endpoint close the corner).

The file format is described in ``docs/worlds.md``. Loading is strict: an unknown key, a
missing key or a bad value raises :class:`cpsnav.errors.ConfigError` with one line naming the
file, the key path and the problem.

2-D collision queries for a disc robot: :meth:`World.clearance` (signed distance from a point
to the nearest obstacle surface, negative inside) and :meth:`World.collides`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cpsnav.errors import ConfigError
from cpsnav.schema import build, describe, load_yaml_file, spec

__all__ = ["Pose2D", "Box", "Wall", "Cylinder", "Goal", "Bounds", "World", "P3DX_RADIUS_M"]

_POS = {"lo": 0.0, "open_lo": True}   # validator rule: > 0

#: Radius of the disc that covers a Pioneer 3-DX body (455 x 381 mm footprint, 425 mm with wheels).
P3DX_RADIUS_M = 0.26


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world frame."""

    x_m: float
    y_m: float
    theta_rad: float


@dataclass(frozen=True)
class Box:
    """A (possibly rotated) box on the floor: centre, size along its own x (length) and y (width)."""

    x_m: float
    y_m: float
    length_m: float = spec(**_POS)
    width_m: float = spec(**_POS)
    yaw_rad: float = 0.0
    height_m: float = spec(1.0, **_POS)

    def corners(self) -> list[tuple[float, float]]:
        """The four footprint corners, counter-clockwise."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        hx, hy = self.length_m / 2.0, self.width_m / 2.0
        out = []
        for ax, ay in ((hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)):
            out.append((self.x_m + c * ax - s * ay, self.y_m + s * ax + c * ay))
        return out


@dataclass(frozen=True)
class Wall:
    """A wall along the segment (x1, y1)-(x2, y2), ``thickness_m`` thick, with square caps."""

    x1_m: float
    y1_m: float
    x2_m: float
    y2_m: float
    thickness_m: float = spec(0.1, **_POS)
    height_m: float = spec(1.0, **_POS)

    def _validate(self, prefix: str) -> None:
        if self.x1_m == self.x2_m and self.y1_m == self.y2_m:
            raise ConfigError(f"{prefix.rstrip('.')}: zero-length wall (both endpoints equal); use a box")

    def as_box(self) -> Box:
        dx, dy = self.x2_m - self.x1_m, self.y2_m - self.y1_m
        return Box(
            x_m=(self.x1_m + self.x2_m) / 2.0,
            y_m=(self.y1_m + self.y2_m) / 2.0,
            length_m=math.hypot(dx, dy) + self.thickness_m,
            width_m=self.thickness_m,
            yaw_rad=math.atan2(dy, dx),
            height_m=self.height_m,
        )


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder on the floor."""

    x_m: float
    y_m: float
    radius_m: float = spec(**_POS)
    height_m: float = spec(1.0, **_POS)


@dataclass(frozen=True)
class Goal:
    """A goal disc: a run may end successfully when the robot centre enters it."""

    x_m: float
    y_m: float
    radius_m: float = spec(0.3, **_POS)


@dataclass(frozen=True)
class Bounds:
    """The arena rectangle; a run may end when the robot centre leaves it."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    def contains(self, x, y):
        """True where (x, y) lies inside (vectorised)."""
        return (x >= self.x_min_m) & (x <= self.x_max_m) & (y >= self.y_min_m) & (y <= self.y_max_m)


@dataclass(frozen=True)
class World:
    """A world: floor flag, obstacles, optional start pose, goal, bounds and time limit."""

    name: str
    description: str = ""
    floor: bool = True
    boxes: tuple[Box, ...] = ()
    walls: tuple[Wall, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    robot: Pose2D | None = None
    goal: Goal | None = None
    bounds: Bounds | None = None
    time_limit_s: float | None = None
    source: str | None = None
    _geo: "_Geometry" = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "boxes", tuple(self.boxes))
        object.__setattr__(self, "walls", tuple(self.walls))
        object.__setattr__(self, "cylinders", tuple(self.cylinders))
        object.__setattr__(self, "_geo", _Geometry(self.solid_boxes(), self.cylinders))

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> "World":
        """Load and validate a YAML world file."""
        p = Path(path)
        label = str(p)
        data = load_yaml_file(p, "world")
        if data is None:
            data = {}
        return cls.from_mapping(data, name=p.stem, source=label)

    @classmethod
    def from_mapping(cls, d: Any, name: str = "world", source: str | None = None) -> "World":
        """Build a world from an already-parsed mapping (same schema as the YAML file)."""
        return _parse_world(d, name=name, label=source or name)

    @classmethod
    def empty(cls, name: str = "empty") -> "World":
        """A floor and nothing else (ground-plane calibration)."""
        return cls(name=name, description="floor only")

    # ---- geometry -----------------------------------------------------------------------
    def solid_boxes(self) -> tuple[Box, ...]:
        """Boxes plus walls converted to boxes: every rectangular obstacle."""
        return tuple(self.boxes) + tuple(w.as_box() for w in self.walls)

    def obstacle_extent_points(self) -> tuple[list[float], list[float]]:
        """x and y coordinates that span every obstacle: box and wall corners, cylinder extremes
        (plot limits, the reachability grid of worlds without bounds)."""
        xs: list[float] = []
        ys: list[float] = []
        for b in self.solid_boxes():
            for x, y in b.corners():
                xs.append(x)
                ys.append(y)
        for c in self.cylinders:
            xs += [c.x_m - c.radius_m, c.x_m + c.radius_m]
            ys += [c.y_m - c.radius_m, c.y_m + c.radius_m]
        return xs, ys

    @property
    def n_obstacles(self) -> int:
        return len(self.boxes) + len(self.walls) + len(self.cylinders)

    def clearance(self, x, y):
        """Signed distance [m] from (x, y) to the nearest obstacle surface: positive outside,
        negative inside, +inf in a world without obstacles. Scalars give a float; arrays
        broadcast and give an array."""
        if x.__class__ is float and y.__class__ is float:   # the per-tick callers: skip np.ndim
            return self._geo.clearance_scalar(x, y)
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return self._geo.clearance_scalar(float(x), float(y))
        return self._geo.clearance_array(np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def collides(self, x, y, radius_m: float = P3DX_RADIUS_M):
        """True where a disc of ``radius_m`` centred at (x, y) overlaps an obstacle."""
        return self.clearance(x, y) < radius_m

    def cone_range(self, x: float, y: float, heading_rad: float, half_angle_rad: float,
                   max_m: float) -> float:
        """Distance [m] from (x, y) to the nearest obstacle point inside the planar cone of
        half-angle ``half_angle_rad`` (< 90°) about ``heading_rad``, at most ``max_m``: what a
        sonar transducer with that beam hears first (heights and specular reflection are not
        modelled). Exact for boxes, walls and cylinders: for a convex obstacle the nearest point
        of obstacle ∩ cone is its nearest point overall if that lies in the cone, else the entry
        point of one of the cone's two edge rays."""
        return self._geo.cone_range(float(x), float(y), float(heading_rad), float(half_angle_rad), float(max_m))


class _Geometry:
    """Precomputed obstacle parameters for fast clearance queries."""

    __slots__ = ("box_rows", "cyl_rows", "bx", "by", "bc", "bs", "bhx", "bhy", "cx", "cy", "cr")

    def __init__(self, boxes: tuple[Box, ...], cylinders: tuple[Cylinder, ...]) -> None:
        self.box_rows = tuple(
            (b.x_m, b.y_m, math.cos(b.yaw_rad), math.sin(b.yaw_rad), b.length_m / 2.0, b.width_m / 2.0)
            for b in boxes
        )
        self.cyl_rows = tuple((c.x_m, c.y_m, c.radius_m) for c in cylinders)
        ba = np.array(self.box_rows, dtype=float).reshape(-1, 6)
        self.bx, self.by, self.bc, self.bs, self.bhx, self.bhy = (ba[:, i].copy() for i in range(6))
        ca = np.array(self.cyl_rows, dtype=float).reshape(-1, 3)
        self.cx, self.cy, self.cr = (ca[:, i].copy() for i in range(3))

    def clearance_scalar(self, x: float, y: float) -> float:
        best = math.inf
        for bx, by, c, s, hx, hy in self.box_rows:
            dx, dy = x - bx, y - by
            qx = abs(dx * c + dy * s) - hx
            qy = abs(dy * c - dx * s) - hy
            if qx > 0.0:
                d = math.hypot(qx, qy) if qy > 0.0 else qx
            elif qy > 0.0:
                d = qy
            else:
                d = qx if qx > qy else qy
            if d < best:
                best = d
        for cx, cy, r in self.cyl_rows:
            d = math.hypot(x - cx, y - cy) - r
            if d < best:
                best = d
        return best

    def cone_range(self, px: float, py: float, ang: float, half: float, max_m: float) -> float:
        """:meth:`World.cone_range`. Obstacles are visited nearest first (by their clearance from
        the apex, a lower bound of their cone range) and the visit stops once that bound exceeds
        the best range so far."""
        ux, uy = math.cos(ang), math.sin(ang)
        cos_half = math.cos(half)
        edges = ((math.cos(ang - half), math.sin(ang - half)), (math.cos(ang + half), math.sin(ang + half)))
        cands = []
        hypot = math.hypot
        for row in self.box_rows:
            bx, by, c, s, hx, hy = row
            dx, dy = px - bx, py - by
            qx = abs(dx * c + dy * s) - hx
            qy = abs(dy * c - dx * s) - hy
            # hypot(max(qx, 0), max(qy, 0)) + min(max(qx, qy), 0), each pick as the builtins make it
            # (the first of equal values), without their calls
            m = qy if qy > qx else qx
            d = hypot(0.0 if 0.0 > qx else qx, 0.0 if 0.0 > qy else qy) + (0.0 if 0.0 < m else m)
            if d < max_m:       # one at or beyond max_m is never visited (the visit stops there)
                cands.append((d, 0, row))
        for row in self.cyl_rows:
            d = hypot(px - row[0], py - row[1]) - row[2]
            if d < max_m:
                cands.append((d, 1, row))
        if len(cands) > 1:
            cands.sort(key=_first)
        best = max_m
        for d, kind, row in cands:
            if d >= best:
                break
            if d <= 0.0:
                return 0.0
            r = _box_cone(px, py, ux, uy, cos_half, edges, row) if kind == 0 else \
                _cyl_cone(px, py, ux, uy, cos_half, edges, row, d)
            if r < best:
                best = r
        return best

    def clearance_array(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(x, y)
        best = np.full(x.shape, np.inf)
        if self.bx.size:
            dx = x[..., None] - self.bx
            dy = y[..., None] - self.by
            qx = np.abs(dx * self.bc + dy * self.bs) - self.bhx
            qy = np.abs(dy * self.bc - dx * self.bs) - self.bhy
            outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
            inside = np.minimum(np.maximum(qx, qy), 0.0)
            best = np.minimum(best, (outside + inside).min(axis=-1))
        if self.cx.size:
            d = np.hypot(x[..., None] - self.cx, y[..., None] - self.cy) - self.cr
            best = np.minimum(best, d.min(axis=-1))
        return best


def _box_cone(px, py, ux, uy, cos_half, edges, row) -> float:
    """Cone range of one box row (apex outside the box)."""
    bx, by, c, s, hx, hy = row
    # the apex in the box frame, and the box's nearest point to it
    lx, ly = (px - bx) * c + (py - by) * s, (py - by) * c - (px - bx) * s
    # min(max(l, -h), h) per axis, as the builtins pick (the first of equal values), without their calls
    nx = -hx if -hx > lx else lx
    nx = hx if hx < nx else nx
    ny = -hy if -hy > ly else ly
    ny = hy if hy < ny else ny
    vx, vy = nx - lx, ny - ly                      # apex -> nearest point, box frame
    d = math.hypot(vx, vy)
    wx, wy = vx * c - vy * s, vx * s + vy * c      # ... world frame
    if wx * ux + wy * uy >= cos_half * d:
        return d
    best = math.inf
    for ex, ey in edges:                           # slab entry of each edge ray
        dx, dy = ex * c + ey * s, ey * c - ex * s
        t0, t1 = _slab(0.0, math.inf, lx, dx, hx)     # the x slab, then the y slab
        t0, t1 = _slab(t0, t1, ly, dy, hy)
        if t0 <= t1 and t0 < best:
            best = t0
    return best


def _first(t):
    return t[0]


def _slab(t0: float, t1: float, o: float, d: float, h: float) -> tuple[float, float]:
    """The ray interval (t0, t1) cut to the slab |o + t·d| <= h (t0 = inf if it misses)."""
    if abs(d) < 1e-12:
        return (math.inf if abs(o) > h else t0), t1
    a, b = (-h - o) / d, (h - o) / d
    if a > b:
        a, b = b, a
    return (a if a > t0 else t0), (b if b < t1 else t1)   # max(t0, a), min(t1, b)


def _cyl_cone(px, py, ux, uy, cos_half, edges, row, d) -> float:
    """Cone range of one cylinder row (apex outside it, ``d`` its clearance from the apex)."""
    cx, cy, r = row
    vx, vy = cx - px, cy - py
    dc = d + r                                     # apex to centre
    if vx * ux + vy * uy >= cos_half * dc:
        return d
    best = math.inf
    for ex, ey in edges:
        t = vx * ex + vy * ey                      # along the ray to the centre's foot
        q = dc * dc - t * t                        # squared distance of the centre from the ray
        if t > 0.0 and q <= r * r:
            t0 = t - math.sqrt(r * r - q)
            if t0 < best:
                best = t0
    return best


# ---------------------------------------------------------------------------------------------
# Parsing and validation: the file layout as specs for the one validator (cpsnav.schema)
# ---------------------------------------------------------------------------------------------

#: Longest ``time_limit_s`` a world may set, as for ``--seconds`` of ``cpsnav sim`` (config ``sim.seconds``).
MAX_TIME_LIMIT_S = 3600.0


def _either(prefix: str, rad: float | None, deg: float | None, base: str, default: float = 0.0) -> float:
    if rad is not None and deg is not None:
        raise ConfigError(f"{prefix}{base}_deg: give either {base}_rad or {base}_deg, not both")
    if deg is not None:
        return math.radians(deg)
    return default if rad is None else rad


class _AngleEither:
    """A spec whose angle ``<_angle>_rad`` may also be given as ``<_angle>_deg`` (not both)."""

    _angle = ""

    def _validate(self, prefix: str) -> None:
        a = self._angle
        _either(prefix, getattr(self, f"{a}_rad"), getattr(self, f"{a}_deg"), a)


def _angle_spec(base: type, angle: str, doc: str) -> type:
    """``base`` as a file spec whose angle ``<angle>_rad`` may also be given as ``<angle>_deg``."""
    ns = {"__annotations__": {f"{angle}_rad": "float | None", f"{angle}_deg": "float | None"},
          f"{angle}_rad": None, f"{angle}_deg": None, "_angle": angle, "__doc__": doc, "__module__": __name__}
    return dataclass(frozen=True)(type(f"_{base.__name__}Spec", (_AngleEither, base), ns))


_RobotSpec = _angle_spec(Pose2D, "theta", "``robot:``: a pose with the heading in radians or degrees.")


@dataclass(frozen=True)
class _BoundsSpec(Bounds):
    """``bounds:``: the rectangle, optionally walled."""

    walled: bool = False
    wall_thickness_m: float | None = spec(None, **_POS)
    wall_height_m: float | None = spec(None, **_POS)

    def _validate(self, prefix: str) -> None:
        if not self.x_max_m > self.x_min_m:
            raise ConfigError(f"{prefix}x_max_m: must be > x_min_m ({self.x_min_m:g}), got {self.x_max_m:g}")
        if not self.y_max_m > self.y_min_m:
            raise ConfigError(f"{prefix}y_max_m: must be > y_min_m ({self.y_min_m:g}), got {self.y_max_m:g}")
        if not self.walled and (self.wall_thickness_m is not None or self.wall_height_m is not None):
            raise ConfigError(f"{prefix.rstrip('.')}: wall_thickness_m/wall_height_m need walled: true")


_BoxSpec = _angle_spec(Box, "yaw", "``box:``: the yaw in radians or degrees.")


@dataclass(frozen=True)
class _ObstacleSpec:
    box: _BoxSpec | None = None
    wall: Wall | None = None
    cylinder: Cylinder | None = None


@dataclass(frozen=True)
class _FloorSpec:
    present: bool = True


@dataclass(frozen=True)
class _WorldSpec:
    name: str | None = None
    description: str = ""
    floor: bool | _FloorSpec = True
    robot: _RobotSpec | None = None
    goal: Goal | None = None
    bounds: _BoundsSpec | None = None
    time_limit_s: float | None = spec(None, lo=0.0, open_lo=True, hi=MAX_TIME_LIMIT_S)
    obstacles: tuple[_ObstacleSpec, ...] | None = None


def _check_obstacles(d: Mapping) -> None:
    """Each obstacle item is a mapping with exactly one key, a known obstacle type."""
    obstacles = d.get("obstacles")
    if not isinstance(obstacles, list):
        return  # the validator reports a non-list
    kinds = {f.name for f in dataclass_fields(_ObstacleSpec)}
    for i, item in enumerate(obstacles):
        ip = f"obstacles[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{ip}: must be a mapping, got {describe(item)}")
        if len(item) != 1:
            raise ConfigError(f"{ip}: must have exactly one key (box, wall or cylinder), got {sorted(map(str, item))}")
        (kind,) = item
        if kind not in kinds:
            raise ConfigError(f"{ip}.{kind}: unknown obstacle type (expected box, wall or cylinder)")
        if item[kind] is None:
            raise ConfigError(f"{ip}.{kind}: must be a mapping, got None")


def _parse_world(d: Any, name: str, label: str) -> World:
    try:
        if isinstance(d, Mapping):
            if isinstance(d.get("floor"), (int, float, str)) and not isinstance(d.get("floor"), bool):
                raise ConfigError(f"floor: must be true, false or a mapping {{present: bool}}, got {describe(d['floor'])}")
            _check_obstacles(d)
        s = build(_WorldSpec, d)
    except ConfigError as exc:
        raise ConfigError(f"{label}: {exc}") from None
    floor = s.floor if isinstance(s.floor, bool) else s.floor.present
    robot = None
    if s.robot is not None:
        robot = Pose2D(s.robot.x_m, s.robot.y_m, _either("robot.", s.robot.theta_rad, s.robot.theta_deg, "theta"))
    goal = s.goal
    boxes: list[Box] = []
    walls: list[Wall] = []
    cylinders: list[Cylinder] = []
    bounds = None
    if s.bounds is not None:
        b = s.bounds
        bounds = Bounds(b.x_min_m, b.x_max_m, b.y_min_m, b.y_max_m)
        if b.walled:
            wt = 0.1 if b.wall_thickness_m is None else b.wall_thickness_m
            wh = 1.0 if b.wall_height_m is None else b.wall_height_m
            # Walls just outside the rectangle, so the free interior is exactly the bounds.
            o = wt / 2.0
            x0, x1, y0, y1 = b.x_min_m - o, b.x_max_m + o, b.y_min_m - o, b.y_max_m + o
            walls += [Wall(x0, y0, x1, y0, wt, wh), Wall(x1, y0, x1, y1, wt, wh),
                      Wall(x1, y1, x0, y1, wt, wh), Wall(x0, y1, x0, y0, wt, wh)]
    for o in s.obstacles or ():
        if o.box is not None:
            bx = o.box
            boxes.append(Box(bx.x_m, bx.y_m, bx.length_m, bx.width_m, _either("", bx.yaw_rad, bx.yaw_deg, "yaw"),
                             bx.height_m))
        elif o.wall is not None:
            walls.append(o.wall)
        elif o.cylinder is not None:
            cylinders.append(o.cylinder)
    return World(name=(s.name or "").strip() or name, description=s.description.strip(), floor=floor,
                 boxes=tuple(boxes), walls=tuple(walls), cylinders=tuple(cylinders), robot=robot, goal=goal,
                 bounds=bounds, time_limit_s=s.time_limit_s, source=label)
