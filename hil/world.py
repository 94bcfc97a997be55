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
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from cpsnav.errors import ConfigError
from p2os import yamlcompat

__all__ = ["Pose2D", "Box", "Wall", "Cylinder", "Goal", "Bounds", "World", "P3DX_RADIUS_M"]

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
    length_m: float
    width_m: float
    yaw_rad: float = 0.0
    height_m: float = 1.0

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
    thickness_m: float = 0.1
    height_m: float = 1.0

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
    radius_m: float
    height_m: float = 1.0


@dataclass(frozen=True)
class Goal:
    """A goal disc: a run may end successfully when the robot centre enters it."""

    x_m: float
    y_m: float
    radius_m: float = 0.3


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
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"{label}: world file not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{label}: cannot read world file: {exc}") from None
        try:
            data = yamlcompat.load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise ConfigError(f"{label}: invalid YAML{where}: {_one_line(problem)}") from None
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

    @property
    def n_obstacles(self) -> int:
        return len(self.boxes) + len(self.walls) + len(self.cylinders)

    def clearance(self, x, y):
        """Signed distance [m] from (x, y) to the nearest obstacle surface: positive outside,
        negative inside, +inf in a world without obstacles. Scalars give a float; arrays
        broadcast and give an array."""
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return self._geo.clearance_scalar(float(x), float(y))
        return self._geo.clearance_array(np.asarray(x, dtype=float), np.asarray(y, dtype=float))

    def collides(self, x, y, radius_m: float = P3DX_RADIUS_M):
        """True where a disc of ``radius_m`` centred at (x, y) overlaps an obstacle."""
        return self.clearance(x, y) < radius_m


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


# ---------------------------------------------------------------------------------------------
# Parsing and validation
# ---------------------------------------------------------------------------------------------


def _one_line(s: str) -> str:
    return " ".join(str(s).split())


class _Ctx:
    """The file label and key path for error messages."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, path: str, problem: str) -> ConfigError:
        return ConfigError(_one_line(f"{self.label}: {path}: {problem}" if path else f"{self.label}: {problem}"))


def _mapping(ctx: _Ctx, v: Any, path: str) -> Mapping:
    if not isinstance(v, Mapping):
        raise ctx.fail(path, f"must be a mapping, got {_describe(v)}")
    for k in v:
        if not isinstance(k, str):
            raise ctx.fail(path, f"keys must be strings, got {k!r}")
    return v


def _describe(v: Any) -> str:
    r = repr(v)
    if len(r) > 40:
        r = r[:37] + "..."
    return f"{r} ({type(v).__name__})"


def _check_keys(ctx: _Ctx, d: Mapping, path: str, allowed: set[str]) -> None:
    for k in d:
        if k not in allowed:
            where = f"{path}.{k}" if path else k
            raise ctx.fail(where, f"unknown key (expected one of: {', '.join(sorted(allowed))})")


def _number(ctx: _Ctx, d: Mapping, key: str, path: str, default: Any = ..., *, positive: bool = False,
            nonneg: bool = False) -> float:
    where = f"{path}.{key}" if path else key
    if key not in d:
        if default is ...:
            raise ctx.fail(where, "missing required key")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ctx.fail(where, f"must be a number, got {_describe(v)}")
    f = float(v)
    if not math.isfinite(f):
        raise ctx.fail(where, f"must be finite, got {v!r}")
    if positive and not f > 0.0:
        raise ctx.fail(where, f"must be > 0, got {v!r}")
    if nonneg and f < 0.0:
        raise ctx.fail(where, f"must be >= 0, got {v!r}")
    return f


def _angle(ctx: _Ctx, d: Mapping, base: str, path: str, default: Any = ...) -> float:
    """``<base>_rad`` or ``<base>_deg`` (not both)."""
    rk, dk = f"{base}_rad", f"{base}_deg"
    if rk in d and dk in d:
        raise ctx.fail(f"{path}.{dk}" if path else dk, f"give either {rk} or {dk}, not both")
    if dk in d:
        return math.radians(_number(ctx, d, dk, path))
    if rk not in d and default is not ...:
        return default
    return _number(ctx, d, rk, path)


def _string(ctx: _Ctx, d: Mapping, key: str, path: str, default: str) -> str:
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, str):
        raise ctx.fail(f"{path}.{key}" if path else key, f"must be a string, got {_describe(v)}")
    return v.strip()


def _bool(ctx: _Ctx, d: Mapping, key: str, path: str, default: bool) -> bool:
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, bool):
        raise ctx.fail(f"{path}.{key}" if path else key, f"must be true or false, got {_describe(v)}")
    return v


_TOP_KEYS = {"name", "description", "floor", "robot", "goal", "bounds", "time_limit_s", "obstacles"}
_BOX_KEYS = {"x_m", "y_m", "length_m", "width_m", "yaw_rad", "yaw_deg", "height_m"}
_WALL_KEYS = {"x1_m", "y1_m", "x2_m", "y2_m", "thickness_m", "height_m"}
_CYL_KEYS = {"x_m", "y_m", "radius_m", "height_m"}
_ROBOT_KEYS = {"x_m", "y_m", "theta_rad", "theta_deg"}
_GOAL_KEYS = {"x_m", "y_m", "radius_m"}
_BOUNDS_KEYS = {"x_min_m", "x_max_m", "y_min_m", "y_max_m", "walled", "wall_thickness_m", "wall_height_m"}


def _parse_world(d: Any, name: str, label: str) -> World:
    ctx = _Ctx(label)
    d = _mapping(ctx, d, "")
    _check_keys(ctx, d, "", _TOP_KEYS)
    name = _string(ctx, d, "name", "", name) or name
    description = _string(ctx, d, "description", "", "")

    floor = True
    if "floor" in d:
        fv = d["floor"]
        if isinstance(fv, bool):
            floor = fv
        elif isinstance(fv, Mapping):
            fm = _mapping(ctx, fv, "floor")
            _check_keys(ctx, fm, "floor", {"present"})
            floor = _bool(ctx, fm, "present", "floor", True)
        else:
            raise ctx.fail("floor", f"must be true, false or a mapping {{present: bool}}, got {_describe(fv)}")

    robot = None
    if "robot" in d:
        rm = _mapping(ctx, d["robot"], "robot")
        _check_keys(ctx, rm, "robot", _ROBOT_KEYS)
        robot = Pose2D(_number(ctx, rm, "x_m", "robot"), _number(ctx, rm, "y_m", "robot"),
                       _angle(ctx, rm, "theta", "robot", default=0.0))

    goal = None
    if "goal" in d:
        gm = _mapping(ctx, d["goal"], "goal")
        _check_keys(ctx, gm, "goal", _GOAL_KEYS)
        goal = Goal(_number(ctx, gm, "x_m", "goal"), _number(ctx, gm, "y_m", "goal"),
                    _number(ctx, gm, "radius_m", "goal", 0.3, positive=True))

    time_limit = None
    if "time_limit_s" in d:
        time_limit = _number(ctx, d, "time_limit_s", "", positive=True)

    boxes: list[Box] = []
    walls: list[Wall] = []
    cylinders: list[Cylinder] = []

    bounds = None
    if "bounds" in d:
        bm = _mapping(ctx, d["bounds"], "bounds")
        _check_keys(ctx, bm, "bounds", _BOUNDS_KEYS)
        bounds = Bounds(*(_number(ctx, bm, k, "bounds") for k in ("x_min_m", "x_max_m", "y_min_m", "y_max_m")))
        if not bounds.x_max_m > bounds.x_min_m:
            raise ctx.fail("bounds.x_max_m", f"must be > x_min_m ({bounds.x_min_m:g}), got {bounds.x_max_m:g}")
        if not bounds.y_max_m > bounds.y_min_m:
            raise ctx.fail("bounds.y_max_m", f"must be > y_min_m ({bounds.y_min_m:g}), got {bounds.y_max_m:g}")
        walled = _bool(ctx, bm, "walled", "bounds", False)
        wt = _number(ctx, bm, "wall_thickness_m", "bounds", 0.1, positive=True)
        wh = _number(ctx, bm, "wall_height_m", "bounds", 1.0, positive=True)
        if not walled and ("wall_thickness_m" in bm or "wall_height_m" in bm):
            raise ctx.fail("bounds", "wall_thickness_m/wall_height_m need walled: true")
        if walled:
            # Walls just outside the rectangle, so the free interior is exactly the bounds.
            o = wt / 2.0
            x0, x1, y0, y1 = bounds.x_min_m - o, bounds.x_max_m + o, bounds.y_min_m - o, bounds.y_max_m + o
            walls += [Wall(x0, y0, x1, y0, wt, wh), Wall(x1, y0, x1, y1, wt, wh),
                      Wall(x1, y1, x0, y1, wt, wh), Wall(x0, y1, x0, y0, wt, wh)]

    obstacles = d.get("obstacles", [])
    if obstacles is None:
        obstacles = []
    if not isinstance(obstacles, list):
        raise ctx.fail("obstacles", f"must be a list, got {_describe(obstacles)}")
    for i, item in enumerate(obstacles):
        ip = f"obstacles[{i}]"
        im = _mapping(ctx, item, ip)
        if len(im) != 1:
            raise ctx.fail(ip, f"must have exactly one key (box, wall or cylinder), got {sorted(im)}")
        (kind, body), = im.items()
        p = f"{ip}.{kind}"
        if kind == "box":
            bm = _mapping(ctx, body, p)
            _check_keys(ctx, bm, p, _BOX_KEYS)
            boxes.append(Box(
                _number(ctx, bm, "x_m", p), _number(ctx, bm, "y_m", p),
                _number(ctx, bm, "length_m", p, positive=True), _number(ctx, bm, "width_m", p, positive=True),
                _angle(ctx, bm, "yaw", p, default=0.0), _number(ctx, bm, "height_m", p, 1.0, positive=True)))
        elif kind == "wall":
            wm = _mapping(ctx, body, p)
            _check_keys(ctx, wm, p, _WALL_KEYS)
            w = Wall(_number(ctx, wm, "x1_m", p), _number(ctx, wm, "y1_m", p),
                     _number(ctx, wm, "x2_m", p), _number(ctx, wm, "y2_m", p),
                     _number(ctx, wm, "thickness_m", p, 0.1, positive=True),
                     _number(ctx, wm, "height_m", p, 1.0, positive=True))
            if w.x1_m == w.x2_m and w.y1_m == w.y2_m:
                raise ctx.fail(p, "zero-length wall (both endpoints equal); use a box")
            walls.append(w)
        elif kind == "cylinder":
            cm = _mapping(ctx, body, p)
            _check_keys(ctx, cm, p, _CYL_KEYS)
            cylinders.append(Cylinder(_number(ctx, cm, "x_m", p), _number(ctx, cm, "y_m", p),
                                      _number(ctx, cm, "radius_m", p, positive=True),
                                      _number(ctx, cm, "height_m", p, 1.0, positive=True)))
        else:
            raise ctx.fail(f"{ip}.{kind}", "unknown obstacle type (expected box, wall or cylinder)")

    return World(name=name, description=description, floor=floor, boxes=tuple(boxes), walls=tuple(walls),
                 cylinders=tuple(cylinders), robot=robot, goal=goal, bounds=bounds,
                 time_limit_s=time_limit, source=label)
