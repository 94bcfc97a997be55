"""The sweep cost-to-go solver against a plain Dijkstra on random grids, and its guarantees; its
compiled kernel (:mod:`cpsnav.nav._kernels`) against the numpy fallback, bit for bit."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpsnav.nav import _kernels, planner
from cpsnav.nav.planner import cost_to_go


def _dijkstra(cost, lethal, src, val):
    n, m = cost.shape
    d = np.full((n, m), np.inf)
    heap = []
    for i, j in zip(*np.nonzero(src & ~lethal)):
        d[i, j] = 0.0 if val is None else val[i, j]
        heap.append((d[i, j], i, j))
    heapq.heapify(heap)
    while heap:
        dv, i, j = heapq.heappop(heap)
        if dv > d[i, j]:
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < n and 0 <= b < m and not lethal[a, b]:
                    nd = dv + cost[a, b] * (math.sqrt(2.0) if di and dj else 1.0)
                    if nd < d[a, b] - 1e-12:
                        d[a, b] = nd
                        heapq.heappush(heap, (nd, a, b))
    return d


@pytest.mark.parametrize("seed", range(12))
def test_sweeps_equal_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    n, m = (int(v) for v in rng.integers(4, 30, 2))
    cost = 1.0 + rng.random((n, m)) * float(rng.integers(0, 4))
    lethal = rng.random((n, m)) < 0.35 * rng.random()
    src = rng.random((n, m)) < 0.02
    src[int(rng.integers(n)), int(rng.integers(m))] = True
    val = rng.random((n, m)) * 3.0
    d, rounds = cost_to_go(cost, lethal, src, val, max_rounds=500)
    ref = _dijkstra(cost, lethal, src, val)
    assert np.array_equal(np.isinf(d), np.isinf(ref))
    fin = np.isfinite(ref)
    assert np.allclose(d[fin], ref[fin], rtol=0, atol=1e-6)
    assert rounds < 500


def test_walls_block_and_paths_go_round():
    n = 40
    cost = np.ones((n, n))
    lethal = np.zeros((n, n), bool)
    lethal[5:35, 20] = True                  # a wall with gaps at both ends
    src = np.zeros((n, n), bool)
    src[20, 30] = True
    d, _ = cost_to_go(cost, lethal, src)
    assert np.isinf(d[lethal]).all()
    # straight line blocked: the way round the wall's end is longer than the 20 cells across
    assert d[20, 10] > 20.0 + 1.0
    # a closed box is unreachable
    lethal[0:10, 0:10] = False
    lethal[2, 2:8] = lethal[7, 2:8] = lethal[2:8, 2] = lethal[2:8, 7] = True
    d, _ = cost_to_go(cost, lethal, src)
    assert np.isinf(d[4, 4])


def test_no_source_and_bounded_rounds_give_real_path_costs():
    n = 30
    cost = np.ones((n, n))
    lethal = np.zeros((n, n), bool)
    d, r = cost_to_go(cost, lethal, np.zeros((n, n), bool))
    assert r == 0 and np.isinf(d).all()
    # a spiral needs many rounds; a bounded run is an upper bound of the exact field
    for k in range(2, n - 2, 4):
        lethal[k, 1 if (k // 4) % 2 else 0:n - 1 if (k // 4) % 2 else n] = True
    src = np.zeros((n, n), bool)
    src[0, 0] = True
    exact, _ = cost_to_go(cost, lethal, src, max_rounds=500)
    rough, r = cost_to_go(cost, lethal, src, max_rounds=1)
    assert r == 1
    fin = np.isfinite(rough)
    assert (rough[fin] >= exact[fin] - 1e-9).all()


@st.composite
def grids(draw):
    """A random planning problem: entry costs, lethal cells (sparse to wall-like), sources with
    or without start values; also rows and columns of one cell (the skew's edge cases)."""
    n = draw(st.integers(1, 24))
    m = draw(st.integers(1, 24))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    cost = 1.0 + rng.random((n, m)) * draw(st.sampled_from([0.0, 0.5, 4.0, 40.0]))
    lethal = rng.random((n, m)) < draw(st.sampled_from([0.0, 0.1, 0.3, 0.6]))
    if draw(st.booleans()) and n > 2:                     # a wall with one gap
        r = int(rng.integers(1, n - 1))
        lethal[r, :] = True
        lethal[r, int(rng.integers(m))] = False
    src = rng.random((n, m)) < 0.03
    src[int(rng.integers(n)), int(rng.integers(m))] = True
    val = rng.random((n, m)) * 30.0 if draw(st.booleans()) else None
    return cost, lethal, src, val


@pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0)")
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(grids(), st.integers(0, 14))
def test_sweep_kernel_bit_identical_to_numpy(monkeypatch, grid, max_rounds):
    cost, lethal, src, val = grid
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        out.append(planner.cost_to_go(cost, lethal, src, val, max_rounds=max_rounds))
    (a, ra), (b, rb) = out
    assert ra == rb
    assert a.tobytes() == b.tobytes()           # every bit, infinities included


@settings(max_examples=80, deadline=None)
@given(grids())
def test_planner_equals_dijkstra(grid):
    """Whichever path is active: converged sweeps are the exact 8-connected shortest paths."""
    cost, lethal, src, val = grid
    d, rounds = planner.cost_to_go(cost, lethal, src, val, max_rounds=1000)
    ref = _dijkstra(cost, lethal, src, val)
    assert rounds < 1000
    assert np.array_equal(np.isinf(d), np.isinf(ref))
    fin = np.isfinite(ref)
    assert np.allclose(d[fin], ref[fin], rtol=0, atol=1e-6)


@pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0)")
@pytest.mark.parametrize("shape", [(64, 37), (37, 64), (64, 64)])
def test_sweep_kernel_bit_identical_on_map_sized_grids(monkeypatch, shape):
    """Grids of the navigator's size (a 12.8 m window in 2x2 blocks of 0.1 m), with walls and a
    goal outside (edge sources with start values), converged and cut off at 10 rounds."""
    rng = np.random.default_rng(sum(shape))
    n, m = shape
    cost = 1.0 + 4.0 * rng.random((n, m)) ** 4 + 0.3 * (rng.random((n, m)) < 0.5)
    lethal = rng.random((n, m)) < 0.05
    for k in range(6, n - 6, 9):
        lethal[k, : m - 8] = True
    src = np.zeros((n, m), bool)
    src[0, :] = src[:, -1] = True
    val = rng.random((n, m)) * 50.0
    for rounds in (10, 200):
        out = []
        for enabled in (True, False):
            monkeypatch.setattr(_kernels, "ENABLED", enabled)
            out.append(planner.cost_to_go(cost, lethal, src, val, max_rounds=rounds))
        (a, ra), (b, rb) = out
        assert ra == rb and a.tobytes() == b.tobytes()
        assert np.isfinite(a).sum() > n * m // 2
