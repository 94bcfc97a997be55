"""The sweep cost-to-go solver against a plain Dijkstra on random grids, and its guarantees."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from cpsnav.nav.planner import cost_to_go


def _dijkstra(cost, lethal, src, val):
    n, m = cost.shape
    d = np.full((n, m), np.inf)
    heap = []
    for i, j in zip(*np.nonzero(src & ~lethal)):
        d[i, j] = val[i, j]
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
