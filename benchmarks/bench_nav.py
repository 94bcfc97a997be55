"""Local map + planner cost per 640x480 depth frame (issue 10 target: <= 2 ms per frame, i.e.
<= 6 % of the 33 ms tick at 30 Hz) on a recorded closed-loop run: the frames and odometry poses
of a lockstep run through a cluttered room with its goal are fed again to a fresh guard
(untimed: its memory is the map's occupied layer and existed before the map) and a fresh
navigator, and the navigator's work per frame is timed — free-space carving, and, when due
(every ``nav.replan_s``), rasterising the guard's memory, clearance, cost map and the
cost-to-go sweeps, plus the heading choice.

The machine may be shared: times are this process's CPU time (``time.process_time``), with the
load average. Printed per frame: mean, median, 95th percentile and maximum, each as a ratio to
the 33 ms tick and to the 2 ms target, for all frames and for the frames that replanned; once
with the compiled kernels (:mod:`cpsnav.nav._kernels`, warmed up first: the compile is not a
frame's cost) and once with the numpy fallback (``CPSNAV_NUMBA=0``), in the same run, and the
two runs' commands and cost-to-go fields are checked to be identical.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import replace

import numpy as np

FRAME_BUDGET_S = 1 / 30
TARGET_S = 2e-3


def _record(seconds: float = 15.0, world: str = "cluttered_room"):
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


def replay(cfg, frames, poses, goal):
    """Per-frame CPU seconds, replan flags and a digest of every command and cost-to-go field."""
    from cpsnav.nav import Navigator
    from cpsnav.safety import Guard

    guard = Guard(cfg.safety, cfg.camera, cfg.loop.lease_s)
    nav = Navigator(cfg.nav, cfg.safety, cfg.camera, guard)
    nav.set_goal(goal)
    per_frame, replanned = [], []
    digest = hashlib.sha256()
    for frame, (t, pose) in zip(frames, poses):
        if pose is None:
            continue
        guard.observe(frame, pose, t)
        plans = nav.stats["plans"]
        c0 = time.process_time()
        nav.observe(frame, pose, t)
        nc = nav.command(pose, t)
        per_frame.append(time.process_time() - c0)
        replanned.append(nav.stats["plans"] > plans)
        digest.update(repr((nc.v_mps, nc.omega_radps, nc.state, nc.heading_rad)).encode())
        if replanned[-1] and nav.d is not None:
            digest.update(nav.d.tobytes())
    return np.array(per_frame), np.array(replanned), digest.hexdigest(), nav


def _line(label: str, a: np.ndarray) -> str:
    if a.size == 0:
        return f"  {label}: none"
    parts = []
    for name, v in (("mean", a.mean()), ("median", np.median(a)), ("p95", np.percentile(a, 95)), ("max", a.max())):
        parts.append(f"{name} {v * 1e3:.2f} ms ({v / FRAME_BUDGET_S:.3f} tick, {v / TARGET_S:.2f}x target)")
    return f"  {label} ({a.size}): " + ", ".join(parts)


def main() -> None:
    try:
        from cpsnav.nav import _kernels
    except ImportError:      # a tree from before the kernels (to compare with): its one path
        _kernels = None
    cfg, frames, poses, goal = _record()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    results = {}
    modes = [True, False] if _kernels is not None and _kernels.ENABLED else [False]
    for enabled in modes:
        if _kernels is not None:
            _kernels.ENABLED = enabled
            _kernels.warm()      # a no-op on the numpy path; the lockstep run above compiled already
        per, rep, dig, nav = replay(cfg, frames, poses, goal)
        results[enabled] = (per, rep, dig)
        name = "numba kernels" if enabled else ("numpy fallback (CPSNAV_NUMBA=0)" if _kernels is not None else "numpy")
        print(f"nav map+planner 640x480, {name}: {per.size} frames, {int(rep.sum())} replans, "
              f"{nav.map.n}x{nav.map.n} cells, CPU time (load {load:.1f})")
        print(_line("every frame", per))
        print(_line("frames with a replan", per[rep]))
        print(_line("frames without", per[~rep]))
    if _kernels is not None:
        _kernels.ENABLED = modes[0]
    if len(results) == 2:
        (pk, _, dk), (pn, _, dn) = results[True], results[False]
        print(f"nav kernels vs numpy fallback: {pn.mean() / pk.mean():.1f}x less CPU per frame (mean), "
              f"{pn.max() / pk.max():.1f}x (max); commands and cost-to-go fields "
              f"{'identical' if dk == dn else 'DIFFER'} ({dk[:12]})")
        if dk != dn:
            raise AssertionError("numba and numpy paths differ")


if __name__ == "__main__":
    main()
