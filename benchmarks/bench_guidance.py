"""Guidance time per 640x480 depth frame (target <= 0.5 ms on one core, >= 60x inside the 33 ms
frame budget) against a straightforward full-frame reference implementation run on the same
frames; SMC controller step time against a straightforward numpy transcription."""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np

from cpsnav.control import SlidingModeController
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.fuzzy import fuzzy_speed
from cpsnav.guidance import GroundModel, Guidance, law_facing, law_open
from cpsnav.params import ControlParams, GuidanceParams

FRAME_BUDGET_S = 1 / 30


def _scene(seed: int = 0) -> tuple[np.ndarray, GroundModel]:
    rng = np.random.default_rng(seed)
    floor = np.linspace(4.2, 0.9, 480, dtype=np.float32)[:, None].repeat(640, axis=1)
    ground = GroundModel(floor)
    d = floor + rng.normal(0, 0.01, floor.shape).astype(np.float32)
    d[260:430, 180:300] = 1.4      # a box on the left
    d[300:480, 420:520] = 1.0      # a nearer one on the right
    d[rng.random(d.shape) < 0.08] = np.nan  # speckle / no data
    return d, ground


def reference_step(depth: np.ndarray, ground: GroundModel | None, p: GuidanceParams, intr: Intrinsics) -> tuple[float, float]:
    """Straightforward transcription of Sec. III: full-frame ΔD and segmented De, eq. (11) over
    the ROI with an explicit x grid, centre test, column scan for the passage, laws, fuzzy."""
    h, w = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    if ground is not None:
        delta = ground.depth_m - depth
        obst = valid & np.isfinite(delta) & (delta > p.threshold_m) & (depth <= p.max_range_m)
    else:
        obst = valid & (depth <= p.max_range_m)
    De = np.where(obst, depth, 0.0)
    r0, r1 = int(round(p.roi_top_frac * h)), int(round(p.roi_bottom_frac * h))
    wr = int(round(p.roi_width_frac * w))
    c0 = (w - wr) // 2
    roi = De[r0:r1, c0:c0 + wr]
    xs, _ = np.meshgrid(wr / 2 - 0.5 - np.arange(wr), np.arange(r1 - r0))
    tot = roi.sum()
    xc = float((xs * roi).sum() / tot) if tot > 0 else 0.0
    xn = max(-1.0, min(1.0, xc / (wr / 2)))
    cr, cc, hp = (r0 + r1) // 2, w // 2, p.center_patch_px // 2
    patch = obst[cr - hp:cr + hp + 1, cc - hp:cc + hp + 1]
    facing = patch.mean() >= 0.5
    if facing:
        centre = float(np.median(depth[cr - hp:cr + hp + 1, cc - hp:cc + hp + 1][patch]))
        omega = law_facing(xn, p.kappa1_radps)
    else:
        vals = depth[cr - hp:cr + hp + 1, cc - hp:cc + hp + 1]
        vals = vals[np.isfinite(vals) & (vals > 0)]
        centre = float(np.median(vals)) if vals.size else 3.0
        blocked = [(obst[r0:r1, c0 + j].sum() >= max(1, math.ceil(p.column_blocked_frac * (r1 - r0)))) for j in range(wr)]
        j = cc - c0
        while j >= 0 and not blocked[j]:
            j -= 1
        k = cc - c0
        while k < wr and not blocked[k]:
            k += 1
        wide = True
        if j >= 0 or k < wr:
            zl = float(np.median(depth[r0:r1, c0 + j][obst[r0:r1, c0 + j]])) if j >= 0 else None
            zr = float(np.median(depth[r0:r1, c0 + k][obst[r0:r1, c0 + k]])) if k < wr else None
            zl, zr = zl or zr, zr or zl
            width = ((c0 + k - 0.5 - intr.cx) * zr - (c0 + j + 0.5 - intr.cx) * zl) / intr.fx
            wide = width >= p.robot_width_m + p.passage_margin_m
        omega = law_open(xn, p.kappa2_radps) if wide else law_facing(xn, p.kappa1_radps)
    return fuzzy_speed(min(max(centre, 0.0), 3.0)), omega


def _median_time(fn, n: int) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main() -> None:
    intr = Intrinsics.kinect_v1()
    p = GuidanceParams(latch=False)
    cases = [("synthetic+ground", *_scene())]
    real = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real-depth" / "tum_fr2_desk_slambook2_ch7_1_depth.png"
    if real.is_file():
        import cv2

        raw = cv2.imread(str(real), cv2.IMREAD_UNCHANGED)
        d = raw.astype(np.float32) / 5000
        d[raw == 0] = np.nan
        cases.append(("tum_fr2_desk", d, None))
    for name, depth, ground in cases:
        frame = DepthFrame(0.0, depth, intr, 0)
        for mode in ("paper", "robust"):
            g = Guidance(p.with_(mode=mode), ground=ground)
            out = g.step(frame)
            if mode == "paper":  # same decision as the reference
                v_ref, w_ref = reference_step(depth, ground, p, intr)
                assert abs(v_ref - out.v_d_mps) < 1e-6 and abs(w_ref - out.omega_d_radps) < 1e-6, (v_ref, w_ref, out)
            t_fast = _median_time(lambda: g.step(frame), 1000)
            t_ref = _median_time(lambda: reference_step(depth, ground, p, intr), 100)
            print(f"guidance {mode} {name} 640x480: {t_fast * 1e3:.3f} ms/frame "
                  f"({t_ref / t_fast:.1f}x vs reference {t_ref * 1e3:.2f} ms; {FRAME_BUDGET_S / t_fast:.0f}x inside 33 ms)")
    c = SlidingModeController(ControlParams(law="R"))
    c.reset(0.5, -0.5, -0.5, ref=(0.0, 0.0, 0.0))
    t_ctl = _median_time(lambda: c.step(0.5, -0.5, -0.5, 0.3, 0.15, 0.05), 20000)

    def ref_ctl():
        q = np.array([0.5, -0.5, -0.5])
        qd = np.array([0.0, 0.0, 0.0])
        th = q[2]
        T = np.array([[np.cos(th), np.sin(th), 0], [-np.sin(th), np.cos(th), 0], [0, 0, 1]])
        xe, ye, te = T @ (q - qd)
        te = (te + np.pi) % (2 * np.pi) - np.pi
        s1, s2 = xe - ye, -xe + ye + te + np.arctan(2 * ye)
        wc = 0.15 - np.tanh(s2)
        vc = -wc * (xe + ye) + 0.3 * np.cos(te) + 0.3 * np.sin(te) - 0.6 * np.tanh(s1)
        return np.clip(vc, -1.2, 1.2), np.clip(wc, -5.24, 5.24)

    t_ref = _median_time(ref_ctl, 5000)
    print(f"controller step (law R): {t_ctl * 1e6:.2f} us/step ({t_ref / t_ctl:.1f}x vs numpy reference "
          f"{t_ref * 1e6:.1f} us; {0.05 / t_ctl:.0f}x inside the 50 ms loop period)")


if __name__ == "__main__":
    main()
