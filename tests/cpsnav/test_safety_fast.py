"""cpsnav.safety's fast paths (precomputed rays, grid dedup with np.minimum.at, hypot only near
thresholds, min-then-sqrt distances) give bit-identical results to the straightforward
formulation: a sort-based dedup of [new, old] points, np.hypot, sqrt of every pair."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from cpsnav import safety
from cpsnav.config import CameraParams, SafetyParams

sys.path.insert(0, str(Path(__file__).parent))
from _depth_frames import random_frame  # noqa: E402

CAM = CameraParams(width=160, height=120, noise=False)
P = SafetyParams()


def _ref_points(depth, K, cam, p, stride=2):
    d = np.asarray(depth, dtype=np.float32)[::stride, ::stride]
    h, w = d.shape
    xc = ((np.arange(w) * stride - K.cx) / K.fx).astype(np.float32)
    yc = ((np.arange(h) * stride - K.cy) / K.fy).astype(np.float32)
    t = math.radians(cam.tilt_deg)
    st, ct = np.float32(math.sin(t)), np.float32(math.cos(t))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(d) & (d > 0)
        height = cam.height_m - d * (st + yc[:, None] * ct)
        ok &= (height >= p.min_height_m + p.height_noise_per_m2 * d * d) & (height <= p.max_height_m)
    rr, cc = np.nonzero(ok)
    z = d[rr, cc].astype(np.float64)
    return np.column_stack([cam.forward_m + z * (ct - yc[rr] * st), -z * xc[cc],
                            height[rr, cc].astype(np.float64)]).reshape(-1, 3)


class _RefMemory:
    """The memory update written the plain way (np.unique over all points every tick)."""

    def __init__(self, guard):
        self.g = guard
        self.pts = np.empty((0, 3))
        self.seen = np.empty(0)

    def observe(self, frame, pose, now):
        g, p = self.g, self.g.params
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        old, seen = self.pts, self.seen
        if old.shape[0]:
            # the seen-through/age/range rule is shared code (Guard._keep); run it on our state
            g._pts, g._seen = old, seen
            keep = g._keep(np.asarray(frame.depth_m, np.float32), frame.intrinsics, x, y, c, s, now)
            assert np.array_equal(keep & (np.hypot(old[:, 0] - x, old[:, 1] - y) <= p.memory_range_m), keep)
            old, seen = old[keep], seen[keep]
        new = _ref_points(frame.depth_m, frame.intrinsics, g.camera, p)
        wx = x + c * new[:, 0] - s * new[:, 1]
        wy = y + s * new[:, 0] + c * new[:, 1]
        near = np.hypot(wx - x, wy - y) <= p.memory_range_m
        pts = np.concatenate([np.column_stack([wx, wy, new[:, 2]])[near], old])
        tt = np.concatenate([np.full(int(near.sum()), float(now)), seen])
        if pts.shape[0]:
            key = np.floor(pts[:, :2] / p.cell_m).astype(np.int64)
            _, first = np.unique(key[:, 0] * 1_000_003 + key[:, 1], return_index=True)
            pts, tt = pts[first], tt[first]
        self.pts, self.seen = pts, tt


def _random_frame(rng, K):
    return random_frame(rng, K)


@pytest.mark.parametrize("seed", range(4))
def test_memory_matches_the_sort_based_update_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    K = CAM.intrinsics()
    g = safety.Guard(P, CAM, lease_s=0.5)
    ref = _RefMemory(safety.Guard(P, CAM, lease_s=0.5))
    pose = np.array([0.0, 0.0, 0.0])
    for k in range(25):
        f = _random_frame(rng, K)
        pose += (rng.uniform(-0.1, 0.3), rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3))
        now = 0.1 * k
        g.observe(f, tuple(pose), now)
        ref.observe(f, tuple(pose), now)
        np.testing.assert_array_equal(g.points, ref.pts)
        np.testing.assert_array_equal(g._seen, ref.seen)
        np.testing.assert_array_equal(safety.obstacle_points(f.depth_m, K, CAM, P), _ref_points(f.depth_m, K, CAM, P))
    assert g.points.shape[0] > 0


def test_hypot_helpers_match_numpy_hypot_at_the_threshold():
    rng = np.random.default_rng(7)
    r = 2.5
    ang = rng.uniform(-math.pi, math.pi, 20000)
    rad = r * (1 + rng.choice([-1, 1], ang.size) * rng.choice([0, 1e-17, 1e-16, 3e-16, 1e-15, 1e-3], ang.size))
    dx, dy = rad * np.cos(ang), rad * np.sin(ang)
    dx[:3] = (np.nan, np.inf, 0.0)
    np.testing.assert_array_equal(safety._hypot_le(dx, dy, r), np.hypot(dx, dy) <= r)
    fin = np.isfinite(dx)
    assert safety._hypot_min(dx[fin], dy[fin]) == float(np.hypot(dx[fin], dy[fin]).min())
    assert math.isnan(safety._hypot_min(dx, dy)) == math.isnan(float(np.hypot(dx, dy).min()))


def test_grid_dedup_falls_back_to_a_sort_for_a_huge_box():
    kx = np.array([0, 5_000_000, 0, 7], dtype=np.int64)
    ky = np.array([0, 3, 0, -5_000], dtype=np.int64)
    first, dup = safety._first_per_cell(kx, ky, np.array([7, 1], np.int64), np.array([-5_000, 1], np.int64))
    assert sorted(first.tolist()) == [0, 1, 3]
    assert dup.tolist() == [True, False]
    first, dup = safety._first_per_cell(kx[[0, 2, 3]], ky[[0, 2, 3]], np.array([7, 1], np.int64),
                                        np.array([-5_000, 1], np.int64))
    assert sorted(first.tolist()) == [0, 2]
    assert dup.tolist() == [True, False]


def test_sample_stride_keeps_the_far_spacing_within_one_cell():
    for (w, h), want in (((160, 120), 2), ((320, 240), 2), ((640, 480), 4)):
        cam = CameraParams(width=w, height=h)
        g = safety.Guard(P, cam, lease_s=0.5)
        K = cam.intrinsics()
        s = g.stride(K)
        assert s == want
        assert s == 2 or s / K.fx * cam.max_range_m <= P.cell_m
