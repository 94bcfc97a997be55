"""The compiled map kernels (:mod:`cpsnav.nav._kernels`) give bit-identical results to the numpy
fallback (``CPSNAV_NUMBA=0``); the planner's kernel is checked in ``test_planner.py``."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from cpsnav.config import CameraParams, NavParams, SafetyParams
from cpsnav.depth import Intrinsics
from cpsnav.nav import _kernels
from cpsnav.nav.grid import LocalMap, _distance

needs_numba = pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0): "
                                 "only the numpy path exists here")


def _both(monkeypatch, fn):
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        out.append(fn())
    return out


def _frames(seed: int, n: int, W: int = 160, H: int = 120):
    """Depth frames of floor, walls and boxes at random, with dropout (NaN) and zeros."""
    rng = np.random.default_rng(seed)
    K = Intrinsics(580.0 * W / 640, 580.0 * W / 640, (W - 1) / 2, (H - 1) / 2, W, H)
    out = []
    for _ in range(n):
        v = np.arange(H)[:, None]
        floor = np.where(v > H * 0.45, 0.5 / np.maximum(1e-3, (v - H * 0.4) / K.fy + 0.27), np.nan)
        d = np.broadcast_to(floor, (H, W)).astype(np.float32).copy()
        for _ in range(int(rng.integers(0, 4))):
            u0 = int(rng.integers(0, W - 4))
            u1 = int(rng.integers(u0 + 1, W))
            d[: int(rng.integers(H // 3, H)), u0:u1] = rng.uniform(0.4, 5.0)
        d[rng.random((H, W)) < 0.05] = np.nan
        d[rng.random((H, W)) < 0.02] = 0.0
        d += rng.normal(0.0, 0.01, (H, W)).astype(np.float32)
        out.append(SimpleNamespace(depth_m=d, intrinsics=K))
    return out


@needs_numba
@pytest.mark.parametrize("seed", range(3))
def test_free_space_kernel_bit_identical_to_numpy(monkeypatch, seed):
    nav, cam, sp = NavParams(), CameraParams(), SafetyParams()
    frames = _frames(seed, 6 if seed == 0 else 12, *((160, 120) if seed else (640, 480)))
    rng = np.random.default_rng(seed)
    poses = [(float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-3, 3))) for _ in frames]

    def run():
        m = LocalMap(nav, cam, sp)
        polys = []
        for fr, pose in zip(frames, poses):
            m.observe(fr, pose)
            polys.append(m._free_polygon(fr, pose))
        return m.free.copy(), polys

    (fa, pa), (fb, pb) = _both(monkeypatch, run)
    assert np.array_equal(fa, fb) and fa.any()
    assert any(p is not None for p in pa)
    for x, y in zip(pa, pb):
        assert (x is None and y is None) or np.array_equal(x, y)


def test_numba_switch_off_uses_numpy():
    env = dict(os.environ, CPSNAV_NUMBA="0")
    out = subprocess.run([sys.executable, "-c", "from cpsnav.nav import _kernels; print(_kernels.ENABLED)"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("enabled", [True, False], ids=["kernels", "numpy"])
def test_map_caches_follow_every_change(monkeypatch, enabled):
    """occ, clearance_m, seen and unknown_m (cached) after frames, new obstacle points (changed or
    not) and window shifts equal a fresh computation, on both paths."""
    if enabled and not _kernels.ENABLED:
        pytest.skip("numba not importable (or CPSNAV_NUMBA=0)")
    monkeypatch.setattr(_kernels, "ENABLED", enabled)
    nav, cam, sp = NavParams(size_m=6.4), CameraParams(), SafetyParams()
    m = LocalMap(nav, cam, sp)
    rng = np.random.default_rng(7)
    frames = _frames(3, 16)
    pose = [0.0, 0.0, 0.0]
    pts = rng.uniform(-3.0, 3.0, (40, 3))
    for i, fr in enumerate(frames):
        pose = [pose[0] + 0.35, pose[1] + 0.1 * (i % 3), pose[2] + 0.2]      # shifts the window
        m.observe(fr, tuple(pose))
        if i % 4 == 3:
            pts = pts[3:]                                                   # fewer points (a subset of the cells)
        elif i % 3:
            pts = np.vstack([pts, rng.uniform(-3.0, 6.0, (5, 3))])         # else: the same points
        m.set_obstacles(pts)
        occ = np.zeros_like(m.occ)
        ix, iy = m.cell_of(pts[:, 0], pts[:, 1])
        ok = m.inside(ix, iy)
        occ[iy[ok], ix[ok]] = True
        assert np.array_equal(m.occ, occ)
        seen = (m.free > 0) | occ
        assert np.array_equal(m.seen(), seen)
        cols, rows = np.flatnonzero(seen.any(axis=0)), np.flatnonzero(seen.any(axis=1))
        assert m.seen_bounds() == (None if not cols.size else (cols[0], cols[-1], rows[0], rows[-1]))
        assert np.array_equal(m.unknown_m(), _distance(~seen).astype(np.float64) * m.cell - 0.5 * m.cell)
        if occ.any():
            fresh = LocalMap(nav, cam, sp)
            fresh.x0, fresh.y0 = m.x0, m.y0
            fresh.set_obstacles(pts)
            assert np.array_equal(m.clearance_m(), fresh.clearance_m())
            assert np.array_equal(m.clearance_at(pts[:, 0] + 0.3, pts[:, 1]), fresh.clearance_at(pts[:, 0] + 0.3, pts[:, 1]))
    assert m.shifts > 0


@pytest.mark.parametrize("seed", range(4))
def test_distance_is_exact_on_both_paths(monkeypatch, seed):
    """The map's distance transform is float32(sqrt(exact squared distance)) on the kernel and
    the numpy path (OpenCV's own last bits vary from call to call on such grids)."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        n, m = (int(v) for v in rng.integers(1, 64, 2))
        feat = rng.random((n, m)) < rng.random() ** 3 * 0.5
        feat[int(rng.integers(n)), int(rng.integers(m))] = True
        oy, ox = np.nonzero(feat)
        yy, xx = np.mgrid[0:n, 0:m]
        d2 = ((yy[..., None] - oy) ** 2 + (xx[..., None] - ox) ** 2).min(axis=2)
        ref = np.sqrt(d2.astype(np.float32))
        paths = (True, False) if _kernels.ENABLED else (False,)
        for enabled in paths:
            monkeypatch.setattr(_kernels, "ENABLED", enabled)
            assert np.array_equal(_distance(feat), ref)


@pytest.mark.parametrize("enabled", [True, False], ids=["kernels", "numpy"])
def test_lazy_distance_equals_the_whole_transform(monkeypatch, enabled):
    """Rows computed on demand (and point reads) give the values of the whole exact transform."""
    from cpsnav.nav.grid import _LazyDistance

    if enabled and not _kernels.ENABLED:
        pytest.skip("numba not importable (or CPSNAV_NUMBA=0)")
    monkeypatch.setattr(_kernels, "ENABLED", enabled)
    rng = np.random.default_rng(3)
    for n, m in ((200, 160), (37, 90), (1, 5)):
        feat = rng.random((n, m)) < 0.004
        feat[int(rng.integers(n)), int(rng.integers(m))] = True
        whole = _distance(feat)
        lazy = _LazyDistance(feat)
        rows = np.unique(rng.integers(0, n, 12))
        assert np.array_equal(lazy.rows(rows)[rows], whole[rows])
        x = rng.uniform(-1.0, m * 0.05 + 1.0, (7, 9))
        y = rng.uniform(-1.0, n * 0.05 + 1.0, (7, 9))
        got = lazy.at(x, y, 0.0, 0.0, 0.05, 0.01)
        jx, jy = np.floor(x / 0.05).astype(int), np.floor(y / 0.05).astype(int)
        ok = (jx >= 0) & (jx < m) & (jy >= 0) & (jy < n)
        ref = np.where(ok, whole[np.clip(jy, 0, n - 1), np.clip(jx, 0, m - 1)].astype(np.float64) * 0.05 - 0.01, -1.0)
        assert got.shape == x.shape and got.tobytes() == ref.tobytes()
        assert np.array_equal(lazy.rows(np.arange(n)), whole)


@needs_numba
@pytest.mark.parametrize("goal", [(2.0, 0.5), (30.0, -4.0), None], ids=["goal", "far-goal", "wander"])
def test_heading_rays_kernel_bit_identical_to_numpy(monkeypatch, goal):
    """Navigator._rays (per heading: plan score, free run, known-free run) on both paths, along a
    drive through random frames and obstacle points (with and without a plan and unknown map)."""
    from cpsnav.nav import Navigator

    rng = np.random.default_rng(11)
    guard = SimpleNamespace(points=rng.uniform(-2.0, 4.0, (60, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    nav.set_goal(goal)
    frames = _frames(5, 10)
    compared = 0
    for i, fr in enumerate(frames):
        pose = (0.2 * i, 0.05 * i, 0.3 * i)
        nav.observe(fr, pose, 0.1 * i)
        if i == 0:          # before any plan: no field, no unknown distances
            out = _both(monkeypatch, lambda: nav._rays(pose))
            assert all(np.array_equal(a, b) for a, b in zip(*out))
        nav.command(pose, 0.5 * i)
        guard.points = np.vstack([guard.points, rng.uniform(-2.0, 4.0, (10, 3))])
        for dx in (0.0, 0.13, -3.0, 50.0):          # also from outside the map
            p = (pose[0] + dx, pose[1] - dx, pose[2])
            (sa, fa, ka), (sb, fb, kb) = _both(monkeypatch, lambda: nav._rays(p))
            assert sa.tobytes() == sb.tobytes() and fa.tobytes() == fb.tobytes() and ka.tobytes() == kb.tobytes()
            compared += int(np.isfinite(sa).any()) + int((fa > 0).any())
    assert compared > 10


@needs_numba
def test_fine_clearance_kernels_bit_identical_to_numpy(monkeypatch):
    """The fine obstacle grid, the clearance per cell and clearance_at at points all over the
    window (rows the planner did not read are computed on demand) on both paths."""
    rng = np.random.default_rng(5)
    frames = _frames(2, 3)

    def run():
        m = LocalMap(NavParams(size_m=6.4), CameraParams(), SafetyParams())
        out = []
        for i, fr in enumerate(frames):
            m.observe(fr, (0.3 * i, 0.0, 0.4 * i))
            r = np.random.default_rng(i)
            m.set_obstacles(r.uniform(-4.0, 4.0, (80 + 40 * i, 3)))
            qx, qy = r.uniform(-4.0, 4.0, (2, 500))
            out.append((m._focc.copy(), m.clearance_m().copy(), m.clearance_at(qx, qy), m.clearance_at(0.1, 0.2)))
        return out

    a, b = _both(monkeypatch, run)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            assert np.asarray(u).tobytes() == np.asarray(v).tobytes()
    assert (a[-1][2] > 0).any() and (a[-1][2] == -1.0).any()


@pytest.mark.parametrize("f", [2, 4, 5])
def test_block_centre_distance_equals_the_whole_transform(monkeypatch, f):
    """The smallest distance over each block's 2x2 centre cells, on both paths, equals that of
    the whole exact transform."""
    from cpsnav.nav.grid import _LazyDistance

    rng = np.random.default_rng(f)
    n, m = 12 * f, 9 * f
    feat = rng.random((n, m)) < 0.01
    feat[0, 0] = True
    d = _distance(feat)
    h = f // 2
    ref = d.reshape(n // f, f, m // f, f)[:, h - 1:h + 1, :, h - 1:h + 1].min(axis=(1, 3))
    for enabled in ((True, False) if _kernels.ENABLED else (False,)):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        assert _LazyDistance(feat).block_centre(f).tobytes() == ref.tobytes()


@needs_numba
def test_descent_kernel_visits_the_cells_of_the_numpy_descent(monkeypatch):
    """planner.descend on both paths: random fields with plateaus, near-ties (within the 1e-9
    tolerance), unreachable cells and starts on edges and corners."""
    from cpsnav.nav.planner import descend

    rng = np.random.default_rng(21)
    walks = 0
    for trial in range(40):
        nb, mb = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        if trial % 2:       # a cone down to a random cell: long walks, many ties between neighbours
            jy, jx = np.mgrid[0:nb, 0:mb]
            field = np.round(np.hypot(jx - rng.uniform(0, mb), jy - rng.uniform(0, nb)), int(rng.integers(0, 3)))
        else:
            field = np.round(rng.uniform(0.0, 10.0, (nb, mb)), int(rng.integers(0, 3)))
        field[rng.random((nb, mb)) < 0.1] = np.inf
        if trial % 3 == 0:
            field += rng.choice([0.0, 5e-10, 2e-9], (nb, mb))
        fx = rng.integers(0, 500, (nb, mb))
        fy = rng.integers(0, 500, (nb, mb))
        cx, cy = int(rng.integers(0, mb)), int(rng.integers(0, nb))
        steps = int(rng.integers(0, 20))
        (ax, ay), (bx, by) = _both(monkeypatch, lambda: descend(field, fy, fx, cx, cy, steps))
        assert ax.tobytes() == bx.tobytes() and ay.tobytes() == by.tobytes()
        assert ax[0] == fx[cy, cx] and ay[0] == fy[cy, cx] and ax.dtype == np.int64
        walks += int(ax.size > 2)
    assert walks > 15


@pytest.mark.parametrize("density", [0.0005, 0.02, 0.6, "unknown"])
def test_distance_is_exact_on_large_grids(monkeypatch, density):
    """The exact transform on grids of the fine map's size (squared distances up to ~(n + m)², the
    envelope's intersections by a float division) and its block-centre minima, on both paths,
    against brute force; "unknown": features everywhere but in a few seen rectangles, some
    touching the edges, with features inside (the map's never-seen cells)."""
    from cpsnav.nav.grid import _LazyDistance

    rng = np.random.default_rng(int(density * 1e4) if density != "unknown" else 99)
    n, m = 404, 512
    if density == "unknown":
        feat = np.ones((n, m), dtype=bool)
        for y0, x0, h, w in ((50, 60, 120, 200), (0, 300, 90, 212), (200, 0, 204, 150), (300, 400, 1, 3)):
            feat[y0:y0 + h, x0:x0 + w] = False
        feat[60:70, 100] = True
        feat[rng.integers(0, n, 30), rng.integers(0, m, 30)] = True
        feat[150, :] = False                     # a row of no feature, and one of features only
        feat[399, :] = True
    else:
        feat = rng.random((n, m)) < density
        feat[int(rng.integers(n)), int(rng.integers(m))] = True
    # brute force, separably: the distance along each column to its nearest feature, then per
    # cell the smallest (x - c)² + that² over all columns c
    y = np.arange(n)[:, None]
    big = 4 * (n + m)
    above = np.maximum.accumulate(np.where(feat, y, -big), axis=0)
    below = np.minimum.accumulate(np.where(feat, y, big)[::-1], axis=0)[::-1]
    g = np.minimum(y - above, below - y).astype(np.int64)
    c = np.arange(m)
    d2 = np.empty((n, m), np.int64)
    for x in range(m):
        d2[:, x] = ((x - c)[None, :] ** 2 + g * g).min(axis=1)
    ref = np.sqrt(d2.astype(np.float32))
    blocks = ref.reshape(n // 4, 4, m // 4, 4)[:, 1:3, :, 1:3].min(axis=(1, 3))
    for enabled in ((True, False) if _kernels.ENABLED else (False,)):
        monkeypatch.setattr(_kernels, "ENABLED", enabled)
        assert np.array_equal(_distance(feat), ref)
        assert _LazyDistance(feat).block_centre(4).tobytes() == blocks.tobytes()


@needs_numba
@pytest.mark.parametrize("obstacles", [True, False], ids=["obstacles", "none"])
def test_segment_and_centring_kernels_bit_identical_to_numpy(monkeypatch, obstacles):
    """Navigator._segment_ok (straight drives in every direction and length, from inside and
    outside the map, with and without the unknown distances) and Navigator._centred (random
    paths near and far from obstacles) on both paths."""
    from cpsnav.nav import Navigator

    rng = np.random.default_rng(17)
    guard = SimpleNamespace(points=rng.uniform(-2.0, 4.0, (60 if obstacles else 0, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    nav.set_goal((3.0, 1.0))
    frames = _frames(8, 6)
    seen = {True: 0, False: 0}
    moved = 0
    for i, fr in enumerate(frames):
        pose = (0.25 * i, 0.1 * i, 0.4 * i)
        nav.observe(fr, pose, 0.1 * i)
        if i:
            nav.command(pose, 0.5 * i)       # a plan: the unknown distances, the fine transform
        for _ in range(60):
            p = (pose[0] + float(rng.normal(0, 0.5)), pose[1] + float(rng.normal(0, 0.5)), pose[2])
            if rng.random() < 0.05:
                p = (p[0] + 40.0, p[1], p[2])                    # the robot outside the map
            ang, L = rng.uniform(-np.pi, np.pi), float(rng.choice([1e-7, 0.03, 0.3, 0.7, 1.5, 9.0]))
            q = (p[0] + L * np.cos(ang), p[1] + L * np.sin(ang))
            a, b = _both(monkeypatch, lambda: nav._segment_ok(p, q[0], q[1]))
            assert a == b
            seen[a] += 1
        for _ in range(10):
            k = int(rng.integers(1, 12))
            path = np.cumsum(rng.normal(0.0, 0.1, (k, 2)), axis=0) + rng.uniform(-2.0, 4.0, 2)
            if k > 3:
                path[2] = path[1]                                # a zero-length normal
            a, b = _both(monkeypatch, lambda: nav._centred(path))
            assert a.tobytes() == b.tobytes()
            moved += int((a != path).any())
    assert seen[True] > 20 and seen[False] > 20
    assert moved > 0 if obstacles else moved == 0


@needs_numba
@pytest.mark.parametrize("goal", [(2.5, 0.8), (30.0, -4.0), None], ids=["goal", "far-goal", "wander"])
def test_path_and_carrot_kernels_bit_identical_to_numpy(monkeypatch, goal):
    """Navigator._path (descent, cell centres, centring) and Navigator._carrot (arc lengths,
    lookahead point, reachable carrot) on both paths, from poses around a drive through random
    frames and obstacle points."""
    from cpsnav.nav import Navigator

    rng = np.random.default_rng(23)
    guard = SimpleNamespace(points=rng.uniform(-2.0, 4.0, (50, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    nav.set_goal(goal)
    compared = 0
    for i, fr in enumerate(_frames(9, 8)):
        pose = (0.2 * i, 0.05 * i, 0.3 * i)
        nav.observe(fr, pose, 0.1 * i)
        nav.command(pose, 0.5 * i)
        for _ in range(15):
            p = (pose[0] + float(rng.normal(0, 0.6)), pose[1] + float(rng.normal(0, 0.6)), float(rng.uniform(-3, 3)))
            a, b = _both(monkeypatch, lambda: nav._path(p))
            assert (a is None and b is None) or a.tobytes() == b.tobytes()
            ha, hb = _both(monkeypatch, lambda: nav._carrot(p, None))
            assert ha == hb
            compared += int(a is not None and a.shape[0] > 2) + int(ha is not None)
        guard.points = np.vstack([guard.points, rng.uniform(-2.0, 4.0, (8, 3))])
    assert compared > 40


@needs_numba
@pytest.mark.parametrize("goal", [(2.5, 0.8), (30.0, -4.0), None], ids=["goal", "far-goal", "wander"])
def test_plan_kernels_bit_identical_to_numpy(monkeypatch, goal):
    """Navigator.plan (cost map with the previous path's discount, block pooling, cost-to-go,
    clearest cells, bilinear read-back) on both paths from the same state, along a drive through
    random frames and obstacle points, with and without a previous path (also one partly or
    wholly outside the window)."""
    import copy

    from cpsnav.nav import Navigator

    rng = np.random.default_rng(31)
    guard = SimpleNamespace(points=rng.uniform(-2.0, 4.0, (60, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    nav.set_goal(goal)
    compared = 0
    for i, fr in enumerate(_frames(13, 10)):
        pose = (0.2 * i, 0.05 * i, 0.3 * i)
        nav.observe(fr, pose, 0.1 * i)
        nav.command(pose, 0.5 * i)
        guard.points = np.vstack([guard.points, rng.uniform(-2.0, 4.0, (10, 3))])
        paths = [nav._last_path, None, rng.uniform(-3.0, 3.0, (12, 2)), rng.uniform(20.0, 30.0, (5, 2)),
                 np.zeros((0, 2))]
        for lp in paths:
            got = []
            for enabled in (True, False):
                monkeypatch.setattr(_kernels, "ENABLED", enabled)
                n = copy.deepcopy(nav)
                n._last_path = lp
                n.plan(pose)
                got.append(n)
            a, b = got
            assert a.plan_rounds == b.plan_rounds and a.stats == b.stats
            assert (a.d is None) == (b.d is None) and (a._blocks is None) == (b._blocks is None)
            if a.d is not None:
                assert a.d.tobytes() == b.d.tobytes()
                for x, y in zip(a._blocks, b._blocks):
                    assert np.asarray(x).tobytes() == np.asarray(y).tobytes() and np.asarray(x).dtype == np.asarray(y).dtype
                compared += int(np.isfinite(a.d).any())
    assert compared > (3 if goal is None else 20)     # wandering: frontier sources in a few of the plans


@pytest.mark.parametrize("enabled", [True, False], ids=["kernels", "numpy"])
def test_seen_bounds_of_masks(monkeypatch, enabled):
    """LocalMap.seen_bounds: None for an unseen map, else the first and last column and row with a
    seen cell (random masks, single cells at the corners, a full map), on both paths."""
    if enabled and not _kernels.ENABLED:
        pytest.skip("numba not importable (or CPSNAV_NUMBA=0)")
    monkeypatch.setattr(_kernels, "ENABLED", enabled)
    m = LocalMap(NavParams(size_m=3.2), CameraParams(), SafetyParams())
    assert m.seen_bounds() is None
    rng = np.random.default_rng(5)
    masks = [rng.random((m.n, m.n)) < p for p in (0.001, 0.01, 0.3)] + [np.ones((m.n, m.n), bool)]
    for iy, ix in ((0, 0), (m.n - 1, m.n - 1), (0, m.n - 1), (7, 3)):
        one = np.zeros((m.n, m.n), bool)
        one[iy, ix] = True
        masks.append(one)
    for mask in masks:
        m.free = mask.astype(np.uint8)
        m._seen = None
        cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
        assert m.seen_bounds() == (None if not cols.size else (cols[0], cols[-1], rows[0], rows[-1]))


@needs_numba
def test_point_tracking_kernel_bit_identical_to_numpy(monkeypatch):
    """Navigator._track_points (cell keys, nearest ranges, ray shifts, kept for points that did
    not move) on both paths from the same state, over guard memories that keep, move, drop and
    add points, in key order and shuffled (the previous keys then unsorted), with duplicate keys."""
    import copy

    from cpsnav.nav import Navigator

    rng = np.random.default_rng(41)
    guard = SimpleNamespace(points=np.zeros((0, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    pts = rng.uniform(-5.0, 5.0, (300, 3))
    compared = 0
    for i in range(12):
        keep = rng.random(pts.shape[0]) < 0.8
        moved = rng.random(pts.shape[0]) < 0.1
        pts = pts.copy()
        pts[moved, :2] += rng.normal(0.0, 0.02, (int(moved.sum()), 2))
        pts = np.vstack([pts[keep], rng.uniform(-5.0, 5.0, (40, 3)), pts[:3] if i % 4 == 1 else np.zeros((0, 3))])
        if i % 3 == 2:
            pts = pts[rng.permutation(pts.shape[0])]
        else:
            pts = pts[np.argsort(np.floor(pts[:, 0] / 0.04) * 1e6 + np.floor(pts[:, 1] / 0.04), kind="stable")]
        guard.points = np.ascontiguousarray(pts)
        pose = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-3, 3)))
        got = []
        for enabled in (True, False):
            monkeypatch.setattr(_kernels, "ENABLED", enabled)
            n = copy.deepcopy(nav)
            n.guard = guard
            n._track_points(pose)
            got.append(n)
        a, b = got
        for f in ("_t_key", "_t_xy", "_t_rmin", "_t_shift"):
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f
        compared += int((a._t_shift != 0).any())
        nav = a
    assert compared > 8


@needs_numba
def test_noise_relief_kernel_bit_identical_to_numpy(monkeypatch):
    """Navigator._noise_relief (the cells lethal only by far-seen points, less those any of their
    ray intervals holds) on both paths, for random sure and far-seen points in and around the
    window."""
    from cpsnav.nav import Navigator

    rng = np.random.default_rng(43)
    guard = SimpleNamespace(points=np.zeros((0, 3)))
    nav = Navigator(NavParams(), SafetyParams(), CameraParams(), guard)
    nav.observe(_frames(2, 1)[0], (0.0, 0.0, 0.0), 0.0)
    m = nav.map
    compared = 0
    for i in range(12):
        pts = rng.uniform(-4.0, 4.0, (int(rng.integers(20, 300)), 3))
        shifts = rng.normal(0.0, 0.06, (pts.shape[0], 2)) * (rng.random((pts.shape[0], 1)) < 0.6)
        extent = rng.uniform(-4.0, 4.0, (int(rng.integers(0, 20)), 3))
        m.set_obstacles(np.vstack([pts, extent]))
        clear = m.clearance_m()
        y0, x0 = int(rng.integers(0, 30)), int(rng.integers(0, 30))
        win = (slice(y0, y0 + int(rng.integers(20, 90))), slice(x0, x0 + int(rng.integers(20, 90))))
        a, b = _both(monkeypatch, lambda: nav._noise_relief(pts, shifts, extent, clear[win], win))
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
        compared += int(a.any())
    assert compared > 3


@needs_numba
def test_heard_cells_kernel_bit_identical_to_numpy(monkeypatch):
    """Navigator._note_heard (the cells near sonar echoes, sticky, realigned when the window
    moves; the same echoes again on the same window are not marked again) on both paths along a
    drive that shifts the window, with echoes new, repeated and gone, some near the map's edge."""
    from cpsnav.nav import Navigator

    rng = np.random.default_rng(47)
    navs = {}
    for enabled in (True, False):
        guard = SimpleNamespace(points=np.zeros((0, 3)), sonar_points=np.zeros((0, 3)))
        navs[enabled] = Navigator(NavParams(size_m=6.4), SafetyParams(), CameraParams(), guard)
    frames = _frames(4, 14)
    sp = np.zeros((0, 3))
    marked = 0
    for i, fr in enumerate(frames):
        pose = (0.4 * i, 0.1 * (i % 3), 0.2 * i)
        if i % 3 != 1:       # else: the same echoes again
            k = int(rng.integers(0, 8))
            sp = np.column_stack([rng.uniform(-3.5, 3.5, (k, 2)) + [0.4 * i, 0.0], np.full(k, np.nan)])
        got = []
        for enabled, nav in navs.items():
            monkeypatch.setattr(_kernels, "ENABLED", enabled)
            nav.guard.sonar_points = sp.copy()
            nav.observe(fr, pose, 0.1 * i)
            got.append(nav._heard_mask())
        a, b = got
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(a, b)
            marked += int(a.sum())
    assert navs[True].map.shifts > 0 and marked > 50
