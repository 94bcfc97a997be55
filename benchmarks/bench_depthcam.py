"""Synthetic depth camera speed: one 640x480 frame of the two-box world.

CPU time of this thread (the machine may be shared). Compares the fast renderer
(hil.depthcam.SimDepthCamera; numba kernels, and their numpy fallback) with two straightforward references
measured in the same run: a per-obstacle vectorised ray caster over all pixels
(hil.depthcam.reference_depth) and a per-pixel pure-Python ray caster (a few rows, extrapolated
to the full frame), and with the 5 ms per frame target (30 Hz closed loop on one core).
"""

from __future__ import annotations

import math
import time

TARGET_MS = 5.0


def _best_ms(fn, repeat: int, number: int) -> float:
    """Best mean CPU time of this thread per call [ms] (other processes on a shared machine do
    not count; every figure here is single-threaded)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        for _ in range(number):
            fn()
        best = min(best, (time.thread_time() - t0) / number)
    return best * 1e3


def _per_pixel_rows(world, pose, intrinsics, mount, rows) -> None:
    """Pure-Python per-pixel ray casting (floor, 3-D slabs per box, quadratic per cylinder)."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    ox, oy, oz = x + c * mount.forward_m, y + s * mount.forward_m, mount.height_m
    st, ct = math.sin(mount.tilt_rad), math.cos(mount.tilt_rad)
    boxes = [(b, math.cos(b.yaw_rad), math.sin(b.yaw_rad)) for b in world.solid_boxes()]
    K = intrinsics
    for v in rows:
        yc = (v - K.cy) / K.fy
        for u in range(K.width):
            xc = (u - K.cx) / K.fx
            fwd, left, up = ct - yc * st, -xc, -(st + yc * ct)
            dx, dy, dz = fwd * c - left * s, fwd * s + left * c, up
            best = -oz / dz if dz < 0 else math.inf
            for b, cb, sb in boxes:
                px, py = ox - b.x_m, oy - b.y_m
                lo_t, hi_t = 0.0, math.inf
                for o, d, lo, hi in ((px * cb + py * sb, dx * cb + dy * sb, -b.length_m / 2, b.length_m / 2),
                                     (-px * sb + py * cb, -dx * sb + dy * cb, -b.width_m / 2, b.width_m / 2),
                                     (oz, dz, 0.0, b.height_m)):
                    if d == 0.0:
                        if not lo <= o <= hi:
                            hi_t = -1.0
                        continue
                    t1, t2 = (lo - o) / d, (hi - o) / d
                    lo_t, hi_t = max(lo_t, min(t1, t2)), min(hi_t, max(t1, t2))
                if lo_t <= hi_t and 0 < lo_t < best:
                    best = lo_t
            for cy in world.cylinders:
                px, py = ox - cy.x_m, oy - cy.y_m
                A, B, C = dx * dx + dy * dy, 2 * (px * dx + py * dy), px * px + py * py - cy.radius_m ** 2
                disc = B * B - 4 * A * C
                if disc >= 0:
                    t = (-B - math.sqrt(disc)) / (2 * A)
                    if 0 < t < best and 0 <= oz + t * dz <= cy.height_m:
                        best = t


def main() -> None:
    from hil.depthcam import SimDepthCamera, reference_depth
    from hil.paths import builtin_world_path
    from hil.world import World

    world = World.load(builtin_world_path("two_boxes"))
    pose = (world.robot.x_m, world.robot.y_m, world.robot.theta_rad)
    exact = SimDepthCamera(world, noise=False)
    noisy = SimDepthCamera(world, noise=True, seed=0)
    K, mount = exact.intrinsics, exact.mount
    exact.depth(pose), noisy.depth(pose)  # warm up (noise bank, caches)

    fast_ms = _best_ms(lambda: exact.depth(pose), repeat=5, number=40)
    noisy_ms = _best_ms(lambda: noisy.depth(pose), repeat=5, number=40)
    ref_ms = _best_ms(lambda: reference_depth(world, pose, K, mount), repeat=3, number=1)
    rows = [0, 120, 240, 360]
    t0 = time.thread_time()
    _per_pixel_rows(world, pose, K, mount, rows)
    pix_ms = (time.thread_time() - t0) / len(rows) * K.height * 1e3
    from hil import _kernels

    kernels = _kernels.ENABLED
    _kernels.ENABLED = False
    try:
        np_exact_ms = _best_ms(lambda: exact.depth(pose), repeat=3, number=10)
        np_noisy_ms = _best_ms(lambda: noisy.depth(pose), repeat=3, number=10)
    finally:
        _kernels.ENABLED = kernels

    n_obs = world.n_obstacles
    print(f"depthcam_two_boxes_exact: {fast_ms:.2f} ms/frame (ratio {ref_ms / fast_ms:.1f}x vs reference "
          f"per-obstacle vectorised ray caster {ref_ms:.1f} ms; {n_obs} obstacles)")
    print(f"depthcam_two_boxes_exact_vs_per_pixel: {fast_ms:.2f} ms/frame (ratio {pix_ms / fast_ms:.0f}x vs reference "
          f"per-pixel Python ray caster {pix_ms / 1e3:.1f} s/frame, extrapolated from {len(rows)} rows)")
    print(f"depthcam_two_boxes_noisy: {noisy_ms:.2f} ms/frame (ratio {ref_ms / noisy_ms:.1f}x vs reference "
          f"{ref_ms:.1f} ms)")
    print(f"depthcam_two_boxes_exact_vs_target: {fast_ms:.2f} ms/frame (ratio {TARGET_MS / fast_ms:.2f}x vs reference "
          f"target {TARGET_MS:.0f} ms)")
    print(f"depthcam_two_boxes_noisy_vs_target: {noisy_ms:.2f} ms/frame (ratio {TARGET_MS / noisy_ms:.2f}x vs reference "
          f"target {TARGET_MS:.0f} ms)")
    if kernels:
        print(f"depthcam_two_boxes_exact_kernels_vs_numpy: {fast_ms:.2f} ms/frame (ratio {np_exact_ms / fast_ms:.1f}x vs "
              f"reference numpy fallback {np_exact_ms:.2f} ms)")
        print(f"depthcam_two_boxes_noisy_kernels_vs_numpy: {noisy_ms:.2f} ms/frame (ratio {np_noisy_ms / noisy_ms:.1f}x vs "
              f"reference numpy fallback {np_noisy_ms:.2f} ms)")
    print(f"depthcam_two_boxes_noisy_rate: {1e3 / noisy_ms:.0f} frames/s (ratio {1e3 / noisy_ms / 30:.1f}x vs reference 30 Hz)")


if __name__ == "__main__":
    main()
