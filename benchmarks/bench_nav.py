"""Local map + planner cost per 640x480 depth frame (target <= 2 ms, i.e. <= 6 % of the 33 ms
tick) on a recorded closed-loop run: the frames and odometry poses of a lockstep run through a
cluttered room are fed again to a fresh guard (untimed: its memory is the map's occupied layer and
existed before the map) and a fresh navigator, and the navigator's work per frame is timed —
free-space carving, and, when due (every ``nav.replan_s``), rasterising the guard's memory,
clearance, cost map and the cost-to-go sweeps, plus the heading choice. Printed: mean, 95th
percentile and maximum per frame, the plan alone, each as a ratio to the 33 ms tick."""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import numpy as np

FRAME_BUDGET_S = 1 / 30


def _record(seconds: float = 12.0, world: str = "cluttered_room"):
    from cpsnav.config import load_config
    from hil.lockstep import Lockstep

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=640, height=480))
    frames: list = []

    def keep(t, frame):
        frames.append(frame)
        return frame

    poses: list = []

    def on_tick(t, ls, d):
        od = ls.conn.odometry
        poses.append((t, None if od is None else ls.loop._pose_now(od, ls.t)))

    ls = Lockstep(cfg, world, seconds=seconds, frame_filter=keep, on_tick=on_tick)
    ls.run()
    goal = ls.loop._goal
    return cfg, frames, poses, goal


def main() -> None:
    from cpsnav.nav import Navigator
    from cpsnav.safety import Guard

    cfg, frames, poses, goal = _record()
    guard = Guard(cfg.safety, cfg.camera, cfg.loop.lease_s)
    nav = Navigator(cfg.nav, cfg.safety, cfg.camera, guard)
    nav.set_goal(goal)
    per_frame, per_plan = [], []
    for frame, (t, pose) in zip(frames, poses):
        if pose is None:
            continue
        guard.observe(frame, pose, t)
        plans = nav.stats["plans"]
        t0 = time.perf_counter()
        nav.observe(frame, pose, t)
        nav.command(pose, t)
        dt = time.perf_counter() - t0
        per_frame.append(dt)
        if nav.stats["plans"] > plans:
            per_plan.append(dt)
    a = np.array(per_frame)
    mean, p95, mx = float(a.mean()), float(np.percentile(a, 95)), float(a.max())
    plan = statistics.median(per_plan) if per_plan else float("nan")
    print(f"nav map+planner 640x480 ({a.size} frames, {len(per_plan)} plans, {nav.map.n}x{nav.map.n} cells): "
          f"mean {mean * 1e3:.2f} ms/frame ({mean / FRAME_BUDGET_S:.3f} of the 33 ms tick; target <= 2 ms = 0.06), "
          f"p95 {p95 * 1e3:.2f} ms ({p95 / FRAME_BUDGET_S:.3f}), max {mx * 1e3:.2f} ms ({mx / FRAME_BUDGET_S:.3f})")
    print(f"nav frame with a replan: median {plan * 1e3:.2f} ms ({plan / FRAME_BUDGET_S:.3f} of the tick); "
          f"frames without: median {statistics.median([d for d in per_frame if d not in per_plan]) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
