"""Cost-to-go over a grid: an exact min-plus sweep solver in numpy (no per-cell Python loop).

The field ``d`` is the cheapest cost of a path from every cell to the sources (the goal, or the
frontier cells when exploring), moving between 8-connected cells; entering a cell costs its
``cost`` per cell step (×√2 diagonally); ``lethal`` cells cannot be entered (``d = inf``).

Why not Dijkstra: a heap in Python costs several µs per cell (~100 ms for a 16k-cell map).
Instead the solver runs *sweeps*: along every line of the grid in one of 8 directions (rows,
columns, both diagonals, each both ways) the recurrence ``d[j] = min(d[j], d[j-1] + c[j])`` is a
min-plus scan, and a min-plus scan is a cumulative minimum after subtracting the cumulative cost:

    d[j] = C[j] + min_{i <= j, same free run} (d[i] − C[i]),   C = cumsum(c) along the line.

One ``np.minimum.accumulate`` along an axis does every line of a direction at once (rows and
columns directly; the diagonals on a skewed copy of the grid, where they are columns). A lethal
cell gets the entry cost ``BIG``, so nothing propagates across it (a value >= BIG/2 is reset to
inf). Repeating the 8 sweeps until nothing changes gives the exact 8-connected shortest paths
(each round follows a path through at least one more change of direction); ``max_rounds`` bounds
the work, and every finite value is always the cost of a real path (an upper bound of the
exact one).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import as_strided

from cpsnav.nav import _kernels

__all__ = ["cost_to_go", "block_reduce", "descend"]

_BIG = 1.0e7          # entry cost of a lethal cell: far above any path cost (cells)
_LIM = 0.5 * _BIG     # a swept value at or above this crossed a lethal cell: unreachable
_SQRT2 = math.sqrt(2.0)
_TOL = 1e-6          # a round that improves no cell by more than this ends the sweeps
_NBR8 = tuple((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx)   # descend's neighbour order


class _Sweep:
    """One axis-0 min-plus scan over an array ``a`` (a view), forwards and backwards, with the
    cumulative entry costs precomputed for the current cost map."""

    __slots__ = ("fwd", "bwd", "off_f", "off_b")

    def __init__(self, a: np.ndarray, c: np.ndarray):
        self.fwd = a
        self.bwd = a[::-1]
        self.off_f = np.cumsum(c, axis=0)
        self.off_b = np.cumsum(c[::-1], axis=0)

    def run(self) -> None:
        for a, off in ((self.fwd, self.off_f), (self.bwd, self.off_b)):
            v = a - off
            np.minimum.accumulate(v, axis=0, out=v)
            v += off
            v[v >= _LIM] = np.inf
            np.minimum(a, v, out=a)


def _skewed(n: int, m: int, sign: int):
    """A padded (n, n+m) buffer and a view of its cells as the n×m grid, shifted by +i
    (``sign`` = +1: buffer columns are the anti-diagonals i + j) or by n−1−i (−1: the
    diagonals j − i)."""
    w = n + m
    buf = np.empty(n * w)
    es = buf.itemsize
    if sign > 0:
        view = as_strided(buf, shape=(n, m), strides=((w + 1) * es, es))
    else:
        view = as_strided(buf[n - 1:], shape=(n, m), strides=((w - 1) * es, es))
    return buf.reshape(n, w), view


def cost_to_go(cost: np.ndarray, lethal: np.ndarray, sources: np.ndarray, source_value: np.ndarray | None = None,
               max_rounds: int = 12) -> tuple[np.ndarray, int]:
    """Cost-to-go field (n×m float64, in cell steps; inf = unreachable) and the rounds run.

    ``cost``: per-cell entry cost (>= 1 for free space); ``lethal``: bool mask; ``sources``:
    bool mask of the cells the paths end at, with initial value ``source_value`` (0 if None).

    The sweeps run in a compiled kernel (:mod:`cpsnav.nav._kernels`) when numba is there, else
    in numpy (:func:`_sweeps_numpy`); both give bit-identical fields and round counts."""
    n, m = cost.shape
    src = sources & ~lethal
    d = np.full((n, m), np.inf)
    if not src.any():
        return d, 0
    d[src] = 0.0 if source_value is None else np.asarray(source_value, dtype=np.float64)[src]
    c = np.where(lethal, _BIG, cost).astype(np.float64)
    if _kernels.ENABLED:
        rounds = int(_kernels.sweep_rounds(d, c, int(max_rounds), _BIG * _SQRT2, _SQRT2, _LIM, _TOL))
    else:
        rounds = _sweeps_numpy(d, c, max_rounds)
    d[lethal] = np.inf
    return d, rounds


def _sweeps_numpy(d: np.ndarray, c: np.ndarray, max_rounds: int) -> int:
    """The rounds of 8 sweeps in place on ``d`` with entry costs ``c`` (the numpy path)."""
    n, m = d.shape
    rows = _Sweep(d.T, c.T)           # axis 0 of d.T runs along the rows of d
    cols = _Sweep(d, c)
    diag = []
    for sign in (1, -1):
        buf, view = _skewed(n, m, sign)
        buf.fill(_BIG)
        view[...] = c
        cb = buf * _SQRT2
        buf.fill(np.inf)
        diag.append((buf, view, _Sweep(buf, cb)))
    rounds = 0
    for rounds in range(1, max_rounds + 1):
        before = d.copy()
        rows.run()
        cols.run()
        for buf, view, sw in diag:
            view[...] = d
            sw.run()
            d[...] = view
        # (a − C) + C may differ from a in the last bit: stop when nothing improves by > 1e-6
        if not bool((d < before - _TOL).any()):
            break
    return rounds


def block_reduce(a: np.ndarray, k: int, op=np.minimum) -> np.ndarray:
    """``a`` (n·k × m·k) reduced over its k×k blocks by the elementwise ``op`` (``np.minimum``,
    ``np.logical_or``, ...): the same values as ``fn(fn(a.reshape(n, k, m, k), axis=3), axis=1)``
    for the matching reduction (min and or do not depend on the order), without the slow
    reductions over short axes."""
    out = a[0::k, 0::k].copy()
    for dy in range(k):
        for dx in range(k):
            if dy or dx:
                op(out, a[dy::k, dx::k], out=out)
    return out


def descend(field: np.ndarray, fy: np.ndarray, fx: np.ndarray, cx: int, cy: int, steps: int,
            tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Steepest descent of ``field`` over 8-connected cells from cell (cx, cy): up to ``steps``
    moves, each to the lowest neighbour that is lower than the current cell by more than ``tol``
    (neighbours in row-major order, dy then dx from −1 to 1; a later one replaces the best only
    if lower than it by more than ``tol``); stops where no neighbour is. Returns ``fx`` and ``fy``
    (int64 arrays of the field's shape) at the cells visited, the start first. In a compiled
    kernel when numba is there (:mod:`cpsnav.nav._kernels`), the same cells either way."""
    if _kernels.ENABLED:
        ix = np.empty(steps + 1, np.int64)
        iy = np.empty(steps + 1, np.int64)
        k = _kernels.descend(field, fy, fx, int(cx), int(cy), int(steps), float(tol), ix, iy)
        return ix[:k], iy[:k]
    nb, mb = field.shape
    pts = [(cx, cy)]
    for _ in range(steps):
        best, bv = None, field[cy, cx]
        for dy, dx in _NBR8:
            ny, nx = cy + dy, cx + dx
            if 0 <= ny < nb and 0 <= nx < mb:
                v = field[ny, nx]
                if v < bv - tol:
                    best, bv = (nx, ny), v
        if best is None:
            break
        cx, cy = best
        pts.append(best)
    return (np.array([fx[q[1], q[0]] for q in pts], dtype=np.int64),
            np.array([fy[q[1], q[0]] for q in pts], dtype=np.int64))
