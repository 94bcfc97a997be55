"""The numba kernels of the cpsnav core (cpsnav._kernels) give bit-identical results to the numpy
fallback (CPSNAV_NUMBA=0): the guard's obstacle memory, frame by frame."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from cpsnav import _kernels, safety
from cpsnav.config import CameraParams, SafetyParams
from cpsnav.depth import DepthFrame

sys.path.insert(0, str(Path(__file__).parent))
from _depth_frames import random_frame  # noqa: E402

pytestmark = pytest.mark.skipif(not _kernels.ENABLED, reason="numba not importable (or CPSNAV_NUMBA=0): "
                                "only the numpy path exists here")

P = SafetyParams()


def _frame(rng, K):
    """Boxes up to half the image, the floor from mid-height, inf and negative pixels too."""
    return random_frame(rng, K, horizon=0.5, n_boxes=(1, 6), box_px=(K.height // 2, K.width // 2),
                        max_depth=None, bad_frac=0.002)


def _state(g):
    return tuple(a.copy() for a in (g._pts, g._seen, g._kx, g._ky))


def _same(a, b):
    for x, y in zip(a, b):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(x, y)


@pytest.mark.parametrize("size,seed", [((160, 120), 0), ((320, 240), 1), ((640, 480), 2)])
def test_guard_memory_kernels_match_numpy(monkeypatch, size, seed):
    cam = CameraParams(width=size[0], height=size[1], noise=False)
    K = cam.intrinsics()
    rng = np.random.default_rng(seed)
    gk, gn = safety.Guard(P, cam, lease_s=0.5), safety.Guard(P, cam, lease_s=0.5)
    used = []
    real = safety.Guard._observe_kernels

    def spy(self, *a):
        used.append(real(self, *a))
        return used[-1]

    monkeypatch.setattr(safety.Guard, "_observe_kernels", spy)
    pose = np.array([0.0, 0.0, 0.0])
    for k in range(12):
        f = _frame(rng, K)
        pose += (rng.uniform(-0.2, 0.6), rng.uniform(-0.2, 0.2), rng.uniform(-0.6, 0.6))
        # frame 9: the first frame's points are exactly memory_s old (kept); then all age out
        now = 0.1 * k if k < 9 else (P.memory_s if k == 9 else 400.0 + k)
        gk.observe(f, tuple(pose), now)
        monkeypatch.setattr(_kernels, "ENABLED", False)
        gn.observe(f, tuple(pose), now)
        monkeypatch.setattr(_kernels, "ENABLED", True)
        _same(_state(gk), _state(gn))
        assert gk.govern(0.3, 0.2, tuple(pose), 0.25) == gn.govern(0.3, 0.2, tuple(pose), 0.25)
    assert gk.points.shape[0] > 0 and all(used)   # the kernels did the updates


def test_guard_kernels_defer_to_numpy_in_the_hypot_band(monkeypatch):
    """A remembered point at exactly the memory range (x² + y² cannot decide hypot <= r there):
    the kernel path declines and the numpy path gives the update."""
    cam = CameraParams(width=160, height=120, noise=False)
    K = cam.intrinsics()
    f = _frame(np.random.default_rng(3), K)
    g = safety.Guard(P, cam, lease_s=0.5)
    g.observe(f, (0.0, 0.0, 0.0), 0.0)
    r = P.memory_range_m
    pts = np.array([[r, 0.0, 0.3], [0.0, -r, 0.3]])
    g._pts, g._seen = pts, np.zeros(2)
    g._kx = np.floor(pts[:, 0] / P.cell_m).astype(np.int64)
    g._ky = np.floor(pts[:, 1] / P.cell_m).astype(np.int64)
    before = _state(g)
    depth = np.asarray(f.depth_m, np.float32)
    assert g._observe_kernels(depth, K, 0.0, 0.0, 1.0, 0.0, 0.1) is False
    _same(_state(g), before)                     # declined without touching the memory
    g2 = safety.Guard(P, cam, lease_s=0.5)
    g2._pts, g2._seen, g2._kx, g2._ky = (a.copy() for a in before)
    g.observe(f, (0.0, 0.0, 0.0), 0.1)
    monkeypatch.setattr(_kernels, "ENABLED", False)
    g2.observe(f, (0.0, 0.0, 0.0), 0.1)
    _same(_state(g), _state(g2))


def test_guard_keep_kernel_matches_numpy():
    """``guard_keep`` against ``Guard._keep`` point by point on random memories: points too old
    (and exactly ``memory_s`` old), beyond the memory range, behind the camera, outside the
    image, seen through (the pixel there is farther), hidden (nearer) or without data; every
    reason occurs."""
    cam = CameraParams(width=160, height=120, noise=False)
    K = cam.intrinsics()
    rng = np.random.default_rng(11)
    g = safety.Guard(P, cam, lease_s=0.5)
    r = P.memory_range_m
    t = np.radians(cam.tilt_deg)
    dropped = kept = 0
    for trial in range(40):
        x, y, th = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)
        c, s = np.cos(th), np.sin(th)
        n = 400
        # robot-frame points: most ahead within the view, some beside/behind, some beyond the range
        fwd = rng.uniform(-2.0, 1.3 * r, n)
        left = rng.uniform(-0.8, 0.8, n) * np.abs(fwd) + rng.uniform(-0.5, 0.5, n)
        pts = np.column_stack([x + c * fwd - s * left, y + s * fwd + c * left, rng.uniform(0.0, 1.2, n)])
        now = 1000.0
        seen = now - rng.uniform(0.0, 1.3 * P.memory_s, n)
        seen[:20] = now - P.memory_s                  # exactly as old as the memory keeps
        # the image: far (sees through most points; beyond the range limit too), near (hides
        # them), no data, or anything (some points near the tolerance)
        depth = rng.choice(np.array([4.4, 0.6, np.nan, 2.0, 9.0], np.float32), size=(K.height, K.width))
        anyd = rng.random(depth.shape) < 0.4
        depth[anyd] = rng.uniform(0.5, 9.0, int(anyd.sum())).astype(np.float32)
        g._pts, g._seen = pts, seen
        keep_np = g._keep(depth, K, x, y, c, s, now)
        keep_k = np.empty(n, dtype=bool)
        amb = _kernels.guard_keep(pts, seen, depth, now, float(P.memory_s), x, y, r * r * (1 - safety._HYPOT_BAND),
                                  r * r * (1 + safety._HYPOT_BAND), c, s, float(cam.forward_m), float(cam.height_m),
                                  np.sin(t), np.cos(t), float(K.fx), float(K.fy), float(K.cx), float(K.cy),
                                  cam.min_range_m + 0.05, cam.max_range_m - 0.1, keep_k)
        if amb:
            continue
        assert np.array_equal(keep_k, keep_np)
        dropped += int((~keep_np).sum())
        kept += int(keep_np.sum())
        # each reason happened on some point of this memory (the kernel agreed on all of them)
        age_ok = (now - seen) <= P.memory_s
        in_range = np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= r
        assert (~age_ok).any() and (~in_range).any() and (age_ok[:20]).all()
        assert (keep_np[:20] == in_range[:20] & keep_np[:20]).all()
    assert dropped > 0 and kept > 0
    # seen-through points (age and range fine, still dropped) occur
    g._pts, g._seen = pts, seen
    k2 = g._keep(depth, K, x, y, c, s, now)
    age_ok = (now - seen) <= P.memory_s
    in_range = np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= r
    assert (age_ok & in_range & ~k2).any() and (age_ok & in_range & k2).any()


def test_numpy_fallback_switch(monkeypatch):
    """CPSNAV_NUMBA=0 at import leaves only the numpy path."""
    import importlib

    monkeypatch.setenv("CPSNAV_NUMBA", "0")
    try:
        mod = importlib.reload(_kernels)
        assert mod.ENABLED is False and mod.guard_points is None
    finally:
        monkeypatch.delenv("CPSNAV_NUMBA")
        importlib.reload(_kernels)
    assert _kernels.ENABLED


# ------------------------------------------------------------------ guidance
def _spy(monkeypatch, cls, name) -> list:
    """A list that gets one entry per call of the method ``cls.name``."""
    calls, real = [], getattr(cls, name)

    def spy(self, *a):
        calls.append(1)
        return real(self, *a)

    monkeypatch.setattr(cls, name, spy)
    return calls


def _guidance_pair(params, ground):
    from cpsnav.guidance import Guidance

    return Guidance(params, ground=ground), Guidance(params, ground=ground)


@pytest.mark.parametrize("mode,weight,use_ground,react", [
    ("paper", "inverse", False, 0.0), ("paper", "inverse", True, 0.0), ("robust", "inverse", True, 0.0),
    ("robust", "linear", True, 0.0), ("robust", "inverse", False, 1.2), ("robust", "linear", False, 0.0)])
def test_guidance_segmentation_kernel_matches_numpy(monkeypatch, mode, weight, use_ground, react):
    """Guidance outputs frame by frame, kernels (segmentation, regime) vs numpy, on
    floor-with-boxes frames (stop, facing, narrow, open, and invalid frames), with and without a
    ground model."""
    from cpsnav.guidance import GroundModel, GuidanceParams

    cam = CameraParams(width=160, height=120, noise=False)
    K = cam.intrinsics()
    rng = np.random.default_rng(7)
    ground = None
    if use_ground:
        g = _frame(np.random.default_rng(99), K).depth_m.copy()
        g[g < 1.0] = np.nan
        ground = GroundModel(g)
    p = GuidanceParams(mode=mode, robust_weight=weight, react_range_m=react, latch=False)
    gk, gn = _guidance_pair(p, ground)
    used, used_regime = _spy(monkeypatch, type(gk), "_segment_kernel"), _spy(monkeypatch, type(gk), "_regime_kernel")
    regimes = set()
    n_valid = 0
    for k in range(30):
        f = _frame(rng, K)
        if react:         # an obstacle exactly at the reaction range (it counts as near)
            f.depth_m[K.height // 2:, K.width // 4 + 2:K.width // 4 + 6] = np.float32(react)
            if k % 3 == 1:    # ... in the passage's left bounding column, among nearer pixels
                c = K.width // 2
                f.depth_m[:, c - 14:c + 40] = 10.0      # beyond R_max: free, valid
                f.depth_m[K.height // 2::2, c - 14:c - 10] = np.float32(react)
                f.depth_m[K.height // 2 + 1::4, c - 14:c - 10] = np.float32(0.7 * react)
        if k % 10 == 9:   # too few valid pixels: the safe output
            f = DepthFrame(0.0, np.full((K.height, K.width), np.nan, np.float32), K, k)
        if k % 7 == 3:    # a non-contiguous frame
            big = np.zeros((K.height, 2 * K.width), np.float32)
            big[:, ::2] = f.depth_m
            f = DepthFrame(0.0, big[:, ::2], K, k)
        a = gk.step(f)
        monkeypatch.setattr(_kernels, "ENABLED", False)
        b = gn.step(f)
        monkeypatch.setattr(_kernels, "ENABLED", True)
        assert a == b
        regimes.add(a.regime)
        n_valid += a.regime != "invalid"
    assert len(used) == 30 and {"invalid", "facing"} <= regimes
    assert len(used_regime) == n_valid > 0       # the regime kernel decided every valid frame
    assert "narrow" in regimes or not (use_ground or react)   # the passage width was measured


# ------------------------------------------------------------------ governor
def test_guard_path_and_admissible_kernels_match_numpy(monkeypatch):
    """The predicted path bit for bit, and the admissibility verdict, over random commands,
    speeds and obstacle sets (including ones the disc touches or is inside)."""
    cam = CameraParams(width=160, height=120, noise=False)
    g = safety.Guard(P, cam, lease_s=0.5)
    rng = np.random.default_rng(11)
    xs, ys = np.empty(safety._PATH_STEPS + 1), np.empty(safety._PATH_STEPS + 1)
    verdicts = []
    for k in range(400):
        v = float(rng.choice([0.0, 1e-4, rng.uniform(0, 0.6)]))
        w = float(rng.uniform(-1.5, 1.5)) if k % 5 else 0.0
        v0 = float(rng.choice([0.0, v, rng.uniform(0, 0.6)]))
        _kernels.guard_path(v, w, v0, P.decel_mps2, g.lease_s + P.hold_s, xs, ys)
        ex, ey = g._path(v, w, v0)
        assert np.array_equal(xs, ex) and np.array_equal(ys, ey)
        local = rng.uniform(-1.5, 1.5, (int(rng.integers(1, 40)), 2))
        a = g.admissible(v, w, v0, local)
        monkeypatch.setattr(_kernels, "ENABLED", False)
        b = g.admissible(v, w, v0, local)
        monkeypatch.setattr(_kernels, "ENABLED", True)
        assert a == b
        verdicts.append(a)
    assert 0.1 < np.mean(verdicts) < 0.9


def test_guard_local_and_nearest_kernels_match_numpy(monkeypatch):
    """Robot-frame local points and the nearest clearance, kernel vs numpy, over random memories
    and reaches, with ties for the nearest point and a point exactly at the reach."""
    cam = CameraParams(width=160, height=120, noise=False)
    g = safety.Guard(P, cam, lease_s=0.5)
    rng = np.random.default_rng(12)
    for k in range(200):
        pts = rng.uniform(-3, 3, (int(rng.integers(1, 300)), 3))
        if k % 4 == 0:   # two points at the same distance: two candidates for the nearest
            pts[1, :2] = -pts[0, :2]
        pose = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-3, 3)))
        reach = float(rng.uniform(0.2, 3.0))
        if k % 5 == 0:   # a point exactly at the reach: the kernel defers to numpy
            pts[2, :2] = (pose[0] + reach, pose[1])
        g._pts = pts
        a = g._local(pose, reach)
        d_a = safety._nearest(a) if a.shape[0] else None
        monkeypatch.setattr(_kernels, "ENABLED", False)
        b = g._local(pose, reach)
        d_b = safety._hypot_min(b[:, 0], b[:, 1]) if b.shape[0] else None
        monkeypatch.setattr(_kernels, "ENABLED", True)
        assert a.shape == b.shape and np.array_equal(a, b) and d_a == d_b
