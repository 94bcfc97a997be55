"""Seeded world generator: fresh ``clutter``, ``maze`` and ``office`` worlds nobody tuned for.

``generate(kind, seed)`` returns the world as a mapping in the YAML schema of ``docs/worlds.md``
(so ``World.from_mapping`` validates it and ``to_yaml`` writes a file ``World.load`` reads). The
result depends only on (kind, seed, options): numbers come from one
``numpy.random.default_rng((seed, attempt))`` and are rounded to millimetres before validation.

Every returned world is valid: the start pose and the goal are free for the robot disc
(clearance ≥ radius + ``margin_m``), and the goal is reachable on the world's true geometry
(:func:`hil.reach.goal_reachable`). A draw that fails either check is discarded and redrawn with the
next attempt number (recorded in the description); :class:`GenerationError` after
``max_attempts``. The description also records the shortest path length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpsnav.errors import CpsnavError

__all__ = ["KINDS", "GenOptions", "GenerationError", "generate", "generate_world", "to_yaml"]

KINDS = ("clutter", "maze", "office")


class GenerationError(CpsnavError):
    """No valid world in ``max_attempts`` draws (or bad generator options)."""


@dataclass(frozen=True)
class GenOptions:
    """Generator options. ``width_m`` × ``height_m`` is the arena (walled); ``density`` scales
    the number of obstacles (clutter: obstacles per 10 m² ≈ 4·density; office: furniture);
    ``cell_m`` is the maze cell (corridor pitch); ``radius_m`` the robot disc; ``margin_m`` the
    extra free clearance demanded at the start and the goal."""

    width_m: float | None = None
    height_m: float | None = None
    density: float = 1.0
    cell_m: float = 1.3
    radius_m: float = 0.26
    margin_m: float = 0.15
    max_attempts: int = 50
    time_limit_s: float | None = None

    def check(self) -> None:
        for k in ("width_m", "height_m"):
            v = getattr(self, k)
            if v is not None and not (3.0 <= v <= 40.0):
                raise GenerationError(f"{k}: must be between 3 and 40 m, got {v:g}")
        if not (0.0 <= self.density <= 4.0):
            raise GenerationError(f"density: must be between 0 and 4, got {self.density:g}")
        if not (0.9 <= self.cell_m <= 4.0):
            raise GenerationError(f"cell_m: must be between 0.9 and 4 m, got {self.cell_m:g}")
        if not (0.05 <= self.radius_m <= 1.0):
            raise GenerationError(f"radius_m: must be between 0.05 and 1 m, got {self.radius_m:g}")
        if not (1 <= self.max_attempts <= 10000):
            raise GenerationError(f"max_attempts: must be between 1 and 10000, got {self.max_attempts}")
        if self.time_limit_s is not None and not (0 < self.time_limit_s <= 3600):
            raise GenerationError(f"time_limit_s: must be in (0, 3600] s, got {self.time_limit_s:g}")


def _r(v: float) -> float:
    return round(float(v), 3) + 0.0  # mm; + 0.0 turns -0.0 into 0.0


def _walled(x0: float, x1: float, y0: float, y1: float) -> dict:
    return {"x_min_m": _r(x0), "x_max_m": _r(x1), "y_min_m": _r(y0), "y_max_m": _r(y1), "walled": True}


def _wall(x1, y1, x2, y2, t=0.1, h=1.0) -> dict:
    return {"wall": {"x1_m": _r(x1), "y1_m": _r(y1), "x2_m": _r(x2), "y2_m": _r(y2), "thickness_m": _r(t),
                     "height_m": _r(h)}}


# ------------------------------------------------------------------------------- kinds
def _clutter(rng: np.random.Generator, o: GenOptions) -> dict:
    W = o.width_m or float(rng.uniform(7.0, 10.0))
    H = o.height_m or float(rng.uniform(5.0, 7.0))
    sx, sy = 0.6, float(rng.uniform(0.8, H - 0.8))
    gx, gy = W - 0.7, float(rng.uniform(0.8, H - 0.8))
    n = int(round(0.4 * o.density * W * H))
    obs: list[dict] = []
    tries = 0
    while len(obs) < n and tries < 50 * max(n, 1):
        tries += 1
        x, y = float(rng.uniform(0.2, W - 0.2)), float(rng.uniform(0.2, H - 0.2))
        if math.hypot(x - sx, y - sy) < 1.0 or math.hypot(x - gx, y - gy) < 0.9:
            continue
        h = _r(rng.choice([0.12, 0.3, 0.6, 0.9, 1.2], p=[0.1, 0.15, 0.25, 0.25, 0.25]))
        if rng.random() < 0.4:
            r = float(rng.choice([0.02, 0.05, 0.1, 0.15, 0.25], p=[0.15, 0.2, 0.25, 0.25, 0.15]))
            obs.append({"cylinder": {"x_m": _r(x), "y_m": _r(y), "radius_m": _r(r), "height_m": h}})
        else:
            obs.append({"box": {"x_m": _r(x), "y_m": _r(y), "length_m": _r(rng.uniform(0.2, 0.9)),
                                "width_m": _r(rng.uniform(0.2, 0.7)), "yaw_deg": _r(rng.uniform(-90, 90)),
                                "height_m": h}})
    theta = math.degrees(math.atan2(gy - sy, gx - sx))
    return {"robot": {"x_m": _r(sx), "y_m": _r(sy), "theta_deg": _r(theta)},
            "goal": {"x_m": _r(gx), "y_m": _r(gy), "radius_m": 0.4},
            "bounds": _walled(0.0, W, 0.0, H), "obstacles": obs,
            "_what": f"{W:.1f} x {H:.1f} m walled room, {len(obs)} boxes and cylinders (2-25 cm posts "
                     f"included, heights 0.12-1.2 m)"}


def _maze(rng: np.random.Generator, o: GenOptions) -> dict:
    c = o.cell_m
    W = o.width_m or float(rng.choice([5.2, 6.5, 7.8]))
    H = o.height_m or float(rng.choice([3.9, 5.2]))
    nc, nr = max(2, int(W / c + 1e-9)), max(2, int(H / c + 1e-9))   # 5.2 // 1.3 is 3.0 in floats
    W, H = nc * c, nr * c
    # recursive backtracker over cells; walls between cells that were not carved
    seen = np.zeros((nr, nc), dtype=bool)
    open_e = np.zeros((nr, nc), dtype=bool)   # passage from (r, c) to (r, c+1)
    open_n = np.zeros((nr, nc), dtype=bool)   # passage from (r, c) to (r+1, c)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        r, k = stack[-1]
        nb = [(r + dr, k + dk) for dr, dk in ((0, 1), (0, -1), (1, 0), (-1, 0))
              if 0 <= r + dr < nr and 0 <= k + dk < nc and not seen[r + dr, k + dk]]
        if not nb:
            stack.pop()
            continue
        r2, k2 = nb[int(rng.integers(len(nb)))]
        if r2 == r:
            open_e[r, min(k, k2)] = True
        else:
            open_n[min(r, r2), k] = True
        seen[r2, k2] = True
        stack.append((r2, k2))
    # a few loops, so the maze is not a perfect tree (there is more than one way)
    for _ in range(int(round(0.1 * o.density * nr * nc))):
        r, k = int(rng.integers(nr)), int(rng.integers(nc))
        if rng.random() < 0.5 and k + 1 < nc:
            open_e[r, k] = True
        elif r + 1 < nr:
            open_n[r, k] = True
    obs = []
    for r in range(nr):
        for k in range(nc):
            if k + 1 < nc and not open_e[r, k]:
                obs.append(_wall((k + 1) * c, r * c, (k + 1) * c, (r + 1) * c))
            if r + 1 < nr and not open_n[r, k]:
                obs.append(_wall(k * c, (r + 1) * c, (k + 1) * c, (r + 1) * c))
    sx, sy = 0.5 * c, 0.5 * c
    theta = 0.0 if open_e[0, 0] else 90.0
    return {"robot": {"x_m": _r(sx), "y_m": _r(sy), "theta_deg": theta},
            "goal": {"x_m": _r(W - 0.5 * c), "y_m": _r(H - 0.5 * c), "radius_m": 0.4},
            "bounds": _walled(0.0, W, 0.0, H), "obstacles": obs,
            "_what": f"{nc} x {nr} cell maze ({c:.2f} m pitch, {c - 0.1:.2f} m corridors), start and goal in "
                     f"opposite corners"}


def _office(rng: np.random.Generator, o: GenOptions) -> dict:
    W = o.width_m or float(rng.uniform(9.0, 13.0))
    H = o.height_m or float(rng.uniform(7.0, 9.0))
    cw = float(rng.uniform(1.4, 2.0))          # corridor width
    yc0 = H / 2 - cw / 2
    yc1 = H / 2 + cw / 2
    obs: list[dict] = []
    rooms: list[tuple[float, float, float, float]] = []
    for side in (0, 1):
        xs = [0.0]
        while xs[-1] < W - 0.1:
            xs.append(min(W, xs[-1] + float(rng.uniform(2.5, 4.0))))
        if W - xs[-2] < 2.0 and len(xs) > 2:
            xs.pop(-2)
        yw = yc0 if side == 0 else yc1
        ya, yb = (0.0, yc0) if side == 0 else (yc1, H)
        for a, b in zip(xs, xs[1:]):
            rooms.append((a, b, ya, yb))
            door = float(rng.uniform(0.9, 1.1))
            dx = float(rng.uniform(a + 0.3, b - 0.3 - door))
            obs.append(_wall(a, yw, dx, yw))
            obs.append(_wall(dx + door, yw, b, yw))
            if b < W - 1e-6:
                obs.append(_wall(b, ya, b, yb))
            # furniture: a desk against the outer wall, sometimes a cabinet or a chair's legs
            for _ in range(int(rng.poisson(1.2 * o.density))):
                L, Wd = float(rng.uniform(0.6, 1.4)), float(rng.uniform(0.4, 0.7))
                bx = float(rng.uniform(a + 0.1 + L / 2, max(a + 0.11 + L / 2, b - 0.1 - L / 2)))
                outer = 0.05 + Wd / 2 if side == 0 else H - 0.05 - Wd / 2
                obs.append({"box": {"x_m": _r(bx), "y_m": _r(outer), "length_m": _r(L), "width_m": _r(Wd),
                                    "height_m": _r(rng.choice([0.45, 0.75, 1.8]))}})
            if rng.random() < 0.5 * o.density:
                cx = float(rng.uniform(a + 0.5, b - 0.5))
                cy = float(rng.uniform(ya + 0.6, yb - 0.6))
                for ddx in (-0.2, 0.2):
                    for ddy in (-0.2, 0.2):
                        obs.append({"cylinder": {"x_m": _r(cx + ddx), "y_m": _r(cy + ddy), "radius_m": 0.015,
                                                 "height_m": 0.45}})
    # start in one room, goal in another on the other side, far apart
    i = int(rng.integers(len(rooms)))
    far = sorted(range(len(rooms)), key=lambda k: -abs((rooms[k][0] + rooms[k][1]) - (rooms[i][0] + rooms[i][1]))
                 - abs(rooms[k][2] - rooms[i][2]))
    j = far[int(rng.integers(min(3, len(far))))]
    if j == i:
        j = far[0]

    def centre(rm):
        return ((rm[0] + rm[1]) / 2 + float(rng.uniform(-0.3, 0.3)), (rm[2] + rm[3]) / 2 + float(rng.uniform(-0.2, 0.2)))

    (sx, sy), (gx, gy) = centre(rooms[i]), centre(rooms[j])
    theta = float(rng.uniform(-180.0, 180.0))
    return {"robot": {"x_m": _r(sx), "y_m": _r(sy), "theta_deg": _r(theta)},
            "goal": {"x_m": _r(gx), "y_m": _r(gy), "radius_m": 0.4},
            "bounds": _walled(0.0, W, 0.0, H), "obstacles": obs,
            "_what": f"{W:.1f} x {H:.1f} m office, {len(rooms)} rooms off a {cw:.2f} m corridor, 0.9-1.1 m doors, "
                     f"desks and chairs (1.5 cm legs); start and goal in different rooms"}


_KIND_FN = {"clutter": _clutter, "maze": _maze, "office": _office}


# ------------------------------------------------------------------------------- entry points
def generate(kind: str, seed: int, options: GenOptions | None = None) -> dict:
    """A valid world mapping of ``kind`` for ``seed`` (see the module docstring)."""
    from hil.reach import goal_field, goal_reachable
    from hil.world import World

    o = options or GenOptions()
    o.check()
    if kind not in _KIND_FN:
        raise GenerationError(f"unknown kind {kind!r} (expected one of: {', '.join(KINDS)})")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (0 <= int(seed) < 2**63):
        raise GenerationError(f"seed: must be an integer in [0, 2^63), got {seed!r}")
    seed = int(seed)
    for attempt in range(o.max_attempts):
        rng = np.random.default_rng((seed, attempt))
        m = _KIND_FN[kind](rng, o)
        what = m.pop("_what")
        name = f"gen_{kind}_{seed}"
        m = {"name": name, **m}
        w = World.from_mapping(m, name=name, source=f"<generated {kind} seed {seed}>")
        need = o.radius_m + o.margin_m
        if w.clearance(w.robot.x_m, w.robot.y_m) < need or w.clearance(w.goal.x_m, w.goal.y_m) < need:
            continue
        if not goal_reachable(w, radius_m=o.radius_m):
            continue
        # the path length (description, time limit) on a 0.1 m grid: within a few cm, 8x faster
        sp = goal_field(w, radius_m=o.radius_m, cell_m=0.1).shortest_path_m(w.robot.x_m, w.robot.y_m)
        if not math.isfinite(sp):   # only a gap too narrow for the coarse grid: use the fine one
            sp = goal_field(w, radius_m=o.radius_m).shortest_path_m(w.robot.x_m, w.robot.y_m)
        # about 3.3x the shortest path at the 0.3 m/s top speed, at least 60 s
        limit = o.time_limit_s or float(max(60.0, 10.0 * math.ceil(sp)))
        m["description"] = (f"Generated: cpsnav worlds generate --kind {kind} --seed {seed}{_cli_options(o)} "
                            f"(attempt {attempt}). "
                            f"{what}. Goal reachable, shortest collision-free path about {sp:.1f} m for a "
                            f"{o.radius_m:.2f} m disc.")
        m["time_limit_s"] = _r(limit)
        return m
    raise GenerationError(f"no valid {kind} world for seed {seed} in {o.max_attempts} attempts "
                          f"(start/goal blocked or goal unreachable); lower the density")


def generate_world(kind: str, seed: int, options: GenOptions | None = None):
    """:func:`generate` as a :class:`hil.world.World`."""
    from hil.world import World

    m = generate(kind, seed, options)
    return World.from_mapping(m, name=m["name"], source=f"<generated {kind} seed {seed}>")


def _cli_options(o: GenOptions) -> str:
    """The non-default options as ``cpsnav worlds generate`` flags (for the description)."""
    d = GenOptions()
    out = []
    for key, flag in (("width_m", "--width"), ("height_m", "--height"), ("density", "--density"),
                      ("cell_m", "--cell"), ("radius_m", "--radius"), ("time_limit_s", "--time-limit")):
        v = getattr(o, key)
        if v != getattr(d, key):
            out.append(f" {flag} {v:g}")
    return "".join(out)


def to_yaml(m: dict) -> str:
    """YAML text of a world mapping, one obstacle per line (loads back with ``World.load``)."""
    import yaml

    def flow(d: Any) -> str:
        return yaml.safe_dump(d, default_flow_style=True, sort_keys=False, width=10_000).strip()

    out = [f"name: {m['name']}"]
    if "description" in m:
        out.append(yaml.safe_dump({"description": m["description"]}, width=96, sort_keys=False).rstrip())
    for k in ("robot", "goal", "bounds"):
        if k in m:
            out.append(f"{k}: {flow(m[k])}")
    if "time_limit_s" in m:
        out.append(f"time_limit_s: {m['time_limit_s']}")
    out.append("obstacles:" if m.get("obstacles") else "obstacles: []")
    for item in m.get("obstacles", []):
        out.append(f"  - {flow(item)}")
    return "\n".join(out) + "\n"
