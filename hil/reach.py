"""Shortest collision-free paths on a world's TRUE geometry, for scenario metrics.

The robot is a disc of radius ``radius_m``; its centre may stand where the world's clearance
(:meth:`hil.world.World.clearance`) is at least the radius and, if the world has bounds, inside
the bounds (a run ends when the centre leaves them). That free space is sampled on a square grid
of cell ``cell_m`` (a cell is free when its centre is), and :class:`GoalField` holds the
16-connected (neighbours and knight moves) Dijkstra distance from every free cell to the goal disc (cells whose centre lies in
the disc have distance 0). The same computation answers reachability: the start is reachable if
its distance is finite.

:meth:`GoalField.shortest_path_m` returns the length of the start-to-goal path after string
pulling (shortcuts along grid line-of-sight), which removes most of the 16-connected grid's
up-to-2.7 % metrication error; the raw field (:meth:`GoalField.distance_at`) is used for progress along a
trace, where only differences matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["GoalField", "goal_field", "goal_reachable", "DEFAULT_CELL_M"]

DEFAULT_CELL_M = 0.05
def _stencil16() -> tuple:
    """16-neighbourhood (the 8 neighbours and the 8 knight moves), each with its length in cells
    and the cells the step's segment crosses (which must be free too: no corner cutting)."""
    out = []
    for di in (-2, -1, 0, 1, 2):
        for dj in (-2, -1, 0, 1, 2):
            if (di, dj) == (0, 0) or (abs(di) == 2 and abs(dj) != 1) or (abs(dj) == 2 and abs(di) != 1):
                continue
            via = []
            if abs(di) == 1 and abs(dj) == 1:
                via = [(di, 0), (0, dj)]
            elif abs(di) + abs(dj) == 3:   # knight move: the two cells the segment crosses
                si, sj = (1 if di > 0 else -1), (1 if dj > 0 else -1)
                via = [(si, sj), (0, sj)] if abs(dj) == 2 else [(si, sj), (si, 0)]
            out.append((di, dj, math.hypot(di, dj), tuple(via)))
    return tuple(out)


_STENCIL = _stencil16()


@dataclass(frozen=True)
class GoalField:
    """Free-space grid and distance-to-goal field of one world (see the module docstring).

    ``free[i, j]`` / ``dist[i, j]`` are for the cell centred at
    (``x0 + j * cell_m``, ``y0 + i * cell_m``); ``dist`` is +inf where the goal is unreachable."""

    x0: float
    y0: float
    cell_m: float
    radius_m: float
    free: np.ndarray
    dist: np.ndarray
    parent: np.ndarray   # flat index of the next cell towards the goal (-1: in the goal or unreachable)

    # ---- lookups ------------------------------------------------------------------------
    def _cell(self, x: float, y: float) -> tuple[int, int]:
        return (int(round((y - self.y0) / self.cell_m)), int(round((x - self.x0) / self.cell_m)))

    def _inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.free.shape[0] and 0 <= j < self.free.shape[1]

    def distance_at(self, x: float, y: float, search_cells: int = 2) -> float:
        """Grid distance [m] from (x, y) to the goal disc: the nearest free cell's field value
        plus the distance to it, looking at most ``search_cells`` cells away (a centre closer to
        an obstacle than the radius, i.e. a touch, still gets a value); +inf if none is free or
        the goal is unreachable from there."""
        i0, j0 = self._cell(x, y)
        best = math.inf
        for di in range(-search_cells, search_cells + 1):
            for dj in range(-search_cells, search_cells + 1):
                i, j = i0 + di, j0 + dj
                if self._inside(i, j) and self.free[i, j]:
                    cx, cy = self.x0 + j * self.cell_m, self.y0 + i * self.cell_m
                    d = float(self.dist[i, j]) + math.hypot(x - cx, y - cy)
                    if d < best:
                        best = d
        return best

    def distances_along(self, xs: Any, ys: Any) -> np.ndarray:
        """:meth:`distance_at` for every point of a trace (the same operations on the grid's
        rows as Python lists: a whole run's trace in a few ms instead of ~35 µs a point)."""
        xs = np.asarray(xs, dtype=float).reshape(-1).tolist()
        ys = np.asarray(ys, dtype=float).reshape(-1).tolist()
        rows: dict[int, tuple[list, list]] = {}     # the grid rows the trace visits, as lists
        n_i, n_j = self.free.shape
        x0, y0, cm = self.x0, self.y0, self.cell_m
        hypot, inf = math.hypot, math.inf
        out = []
        for x, y in zip(xs, ys):
            i0, j0 = int(round((y - y0) / cm)), int(round((x - x0) / cm))   # _cell
            best = inf
            for i in range(max(i0 - 2, 0), min(i0 + 3, n_i)):
                r = rows.get(i)
                if r is None:
                    r = rows[i] = (self.free[i].tolist(), self.dist[i].tolist())
                frow, drow = r
                cy = y0 + i * cm
                for j in range(max(j0 - 2, 0), min(j0 + 3, n_j)):
                    if frow[j]:
                        d = drow[j] + hypot(x - (x0 + j * cm), y - cy)
                        if d < best:
                            best = d
            out.append(best)
        return np.array(out, dtype=float)

    def reachable_from(self, x: float, y: float) -> bool:
        return math.isfinite(self.distance_at(x, y))

    # ---- the shortest path --------------------------------------------------------------
    def path_cells(self, x: float, y: float) -> list[tuple[int, int]] | None:
        """Cells of the Dijkstra shortest path from the free cell nearest (x, y) (within 2
        cells) to the goal disc, or None if there is none."""
        i0, j0 = self._cell(x, y)
        start = None
        best = math.inf
        for di in range(-2, 3):
            for dj in range(-2, 3):
                i, j = i0 + di, j0 + dj
                if self._inside(i, j) and self.free[i, j]:
                    d = float(self.dist[i, j]) + self.cell_m * math.hypot(di, dj)
                    if d < best:
                        best, start = d, (i, j)
        if start is None or not math.isfinite(best):
            return None
        w = self.free.shape[1]
        path = [start]
        k = start[0] * w + start[1]
        par = self.parent.reshape(-1)
        for _ in range(self.free.size):
            k = int(par[k])
            if k < 0:
                return path
            path.append((k // w, k % w))
        return None  # a cycle cannot happen on a Dijkstra tree; guard anyway

    def line_of_sight(self, a: tuple[int, int], b: tuple[int, int]) -> bool:
        """True if every cell sampled along the segment between two cell centres is free
        (samples every quarter cell)."""
        (i0, j0), (i1, j1) = a, b
        n = int(max(abs(i1 - i0), abs(j1 - j0)) * 4) + 1
        ii = np.floor(np.linspace(i0, i1, n + 1) + 0.5).astype(int)
        jj = np.floor(np.linspace(j0, j1, n + 1) + 0.5).astype(int)
        return bool(self.free[ii, jj].all())

    def shortest_path_m(self, x: float, y: float) -> float:
        """Length [m] of the shortest collision-free path from (x, y) to the goal disc (string-
        pulled grid path), +inf if the goal is unreachable from (x, y)."""
        cells = self.path_cells(x, y)
        if cells is None:
            return math.inf
        pts = [cells[0]]
        k = 0
        while k < len(cells) - 1:
            m = k + 1   # the furthest cell of the path still in line of sight of cells[k]
            while m + 1 < len(cells) and self.line_of_sight(cells[k], cells[m + 1]):
                m += 1
            pts.append(cells[m])
            k = m
        length = 0.0
        prev = (x, y)
        for i, j in pts:
            c = (self.x0 + j * self.cell_m, self.y0 + i * self.cell_m)
            length += math.hypot(c[0] - prev[0], c[1] - prev[1])
            prev = c
        return length


def _grid(world: Any, radius_m: float, cell_m: float, goal: tuple | None, margin_m: float):
    """(x0, y0, free, in_goal) of the world's free-space grid, or None without a goal."""
    if goal is None:
        if world.goal is None:
            return None
        goal = (world.goal.x_m, world.goal.y_m, world.goal.radius_m)
    gx, gy, gr = (float(v) for v in goal)
    if not (cell_m > 0):
        raise ValueError("cell_m must be > 0")
    b = world.bounds
    if b is not None:
        xa, xb, ya, yb = b.x_min_m, b.x_max_m, b.y_min_m, b.y_max_m
    else:
        xs, ys = world.obstacle_extent_points()
        xs.append(gx)
        ys.append(gy)
        if world.robot is not None:
            xs.append(world.robot.x_m)
            ys.append(world.robot.y_m)
        xa, xb, ya, yb = min(xs) - margin_m, max(xs) + margin_m, min(ys) - margin_m, max(ys) + margin_m
    nx = int(math.floor((xb - xa) / cell_m + 1e-9)) + 1
    ny = int(math.floor((yb - ya) / cell_m + 1e-9)) + 1
    X, Y = np.meshgrid(xa + np.arange(nx) * cell_m, ya + np.arange(ny) * cell_m)
    free = np.asarray(world.clearance(X, Y)) >= radius_m
    in_goal = free & (np.hypot(X - gx, Y - gy) <= gr)
    return float(xa), float(ya), free, in_goal


def goal_field(world: Any, radius_m: float = 0.26, cell_m: float = DEFAULT_CELL_M,
               goal: tuple[float, float, float] | None = None, margin_m: float = 2.0) -> GoalField | None:
    """The :class:`GoalField` of ``world`` for a disc of ``radius_m`` (None if the world has no
    goal and none is given as (x, y, radius)). The grid covers the bounds, or without bounds the
    obstacles, start and goal plus ``margin_m``."""
    g = _grid(world, radius_m, cell_m, goal, margin_m)
    if g is None:
        return None
    x0, y0, free, in_goal = g
    dist, parent = _field(free, in_goal, cell_m)
    return GoalField(x0, y0, float(cell_m), float(radius_m), free, dist, parent)


def goal_reachable(world: Any, x: float | None = None, y: float | None = None, radius_m: float = 0.26,
                   cell_m: float = DEFAULT_CELL_M, goal: tuple[float, float, float] | None = None,
                   margin_m: float = 2.0) -> bool | None:
    """Whether the goal is reachable from (x, y) (default: the world's start): exactly
    ``goal_field(...).reachable_from(x, y)``, but from the grid's connected components (the
    field's moves never cut a corner, so its connectivity is the grid's 4-connectivity), which
    takes milliseconds. None if there is no goal."""
    import cv2

    g = _grid(world, radius_m, cell_m, goal, margin_m)
    if g is None:
        return None
    x0, y0, free, in_goal = g
    if x is None:
        x, y = world.robot.x_m, world.robot.y_m
    _, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    goal_labels = set(np.unique(labels[in_goal]).tolist())
    i0, j0 = int(round((y - y0) / cell_m)), int(round((x - x0) / cell_m))
    h, w = free.shape
    for di in range(-2, 3):   # the same nearest-free-cell rule as GoalField.distance_at
        for dj in range(-2, 3):
            i, j = i0 + di, j0 + dj
            if 0 <= i < h and 0 <= j < w and free[i, j] and int(labels[i, j]) in goal_labels:
                return True
    return False


def _field(free: np.ndarray, seeds: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Shortest 16-connected distance [m] from every cell to the nearest seed cell, through free
    cells (no corner cutting), and each cell's next cell towards a seed (flat index, -1 at seeds
    and where unreachable). Bellman-Ford by whole-array relaxation (numpy) until nothing
    changes: the same distances as Dijkstra on this graph, much faster than a Python heap."""
    h, w = free.shape
    P = 2
    fp = np.zeros((h + 2 * P, w + 2 * P), dtype=bool)
    fp[P:P + h, P:P + w] = free

    def sh(a: np.ndarray, di: int, dj: int) -> np.ndarray:   # a[i + di, j + dj] on the h x w core
        return a[P + di:P + di + h, P + dj:P + dj + w]

    steps = []
    for di, dj, c, via in _STENCIL:
        ok = free & sh(fp, di, dj)
        for vi, vj in via:
            ok = ok & sh(fp, vi, vj)
        if ok.any():
            steps.append((di, dj, np.where(ok, c * cell_m, np.inf)))
    dp = np.full((h + 2 * P, w + 2 * P), np.inf)
    core = dp[P:P + h, P:P + w]          # the distances, updated in place (each step sees the last)
    core[seeds & free] = 0.0
    cand = np.empty((h, w))
    for _ in range(4 * (h + w) + 16):
        before = core.copy()
        for di, dj, cost in steps:
            np.add(sh(dp, di, dj), cost, out=cand)
            np.minimum(core, cand, out=core)
        if np.array_equal(core, before):
            break
    else:  # pragma: no cover - the bound exceeds any shortest path's number of steps
        raise RuntimeError("distance field did not converge")
    dist = core.copy()
    # next cell towards the goal: the neighbour that realises the minimum
    best = np.full((h, w), np.inf)
    parent = np.full((h, w), -1, dtype=np.int64)
    ii, jj = np.mgrid[0:h, 0:w]
    for di, dj, cost in steps:
        cand = sh(dp, di, dj) + cost
        better = cand < best - 1e-12
        best = np.where(better, cand, best)
        parent = np.where(better, (ii + di) * w + (jj + dj), parent)
    parent[(dist == 0.0) | ~np.isfinite(dist)] = -1
    return dist, parent
