"""The scenario suite: every world × guidance mode × loss setting, in lockstep.

Loss settings (paper.md §6.3), Gilbert–Elliott with loss 0 in Good and 1 in Bad on the
**command** link (one packet per loop tick), robot side holding the last command (config
``channels.on_command_loss``): none, 10 % and 30 % loss with mean bursts of 5 and 20 packets.

Runs are independent and deterministic (seeded), so they are spread over worker processes.
``--suite`` renders at ``SUITE_CAMERA`` (320×240 by default; rendering dominates the cost and the
guidance works on image fractions), the rest of the config is used as given.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

from cpsnav.config import CameraParams, ChannelSpec, CpsnavConfig

__all__ = ["LOSS_SETTINGS", "SuiteRow", "run_suite", "format_table", "run_suite_cli", "SUITE_CAMERA"]

#: (label, loss, mean burst) — "none" has no channel.
LOSS_SETTINGS: tuple[tuple[str, float, float], ...] = (
    ("none", 0.0, 1.0), ("10%/b5", 0.10, 5.0), ("30%/b5", 0.30, 5.0), ("10%/b20", 0.10, 20.0), ("30%/b20", 0.30, 20.0),
)
QUICK_LOSS = (LOSS_SETTINGS[0], LOSS_SETTINGS[4])
SUITE_CAMERA = (320, 240)
MODES = ("paper", "robust")


@dataclass(frozen=True)
class SuiteRow:
    world: str
    mode: str
    loss: str
    collided: bool
    collision_time_s: float | None
    min_clearance_m: float
    distance_m: float
    reached_goal: bool
    end_reason: str
    commands_lost: int
    mean_abs_omega: float
    sim_time_s: float
    wall_time_s: float


def _one(job: tuple) -> tuple[SuiteRow, Any]:
    cfg, world_path, mode, (label, loss, burst), seed, seconds, keep = job
    from hil.lockstep import Lockstep

    c = cfg.with_guidance_mode(mode)
    if loss > 0:
        c = c.with_channels(command=ChannelSpec.for_target(loss, burst, seed=seed))
    res = Lockstep(c, world_path, seed=seed, seconds=seconds, keep_trace=keep).run()
    s = res.summary
    row = SuiteRow(s.world, mode, label, s.collided, s.collision_time_s, s.min_clearance_m, s.distance_m,
                   s.reached_goal, s.end_reason, s.commands_lost, s.mean_abs_omega, s.sim_time_s, s.wall_time_s)
    if keep:
        res.config = None  # not needed for plotting; keeps the pickle small
        res.loop_stats = {}
        return row, (res.trace, res.summary, res.world)
    return row, None


def run_suite(config: CpsnavConfig, worlds: Sequence[str | Path], *, modes: Sequence[str] = MODES,
              losses: Sequence[tuple[str, float, float]] = LOSS_SETTINGS, seed: int = 0,
              seconds: float | None = None, workers: int | None = None, keep_traces: bool = False,
              camera: tuple[int, int] | None = SUITE_CAMERA, progress: Any = None) -> list[tuple[SuiteRow, Any]]:
    """Run the suite; returns (row, (trace, summary, world) or None) in job order."""
    if camera is not None:
        config = config.replace(camera=replace(config.camera, width=camera[0], height=camera[1]))
    jobs = [(config, str(w), m, l, seed, seconds, keep_traces) for w in worlds for m in modes for l in losses]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    out: list = []
    if workers <= 1 or len(jobs) <= 1:
        for j in jobs:
            out.append(_one(j))
            if progress:
                progress(out[-1][0], len(out), len(jobs))
        return out
    import multiprocessing as mp

    ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context()
    with ctx.Pool(workers) as pool:
        for r in pool.imap(_one, jobs):
            out.append(r)
            if progress:
                progress(r[0], len(out), len(jobs))
    return out


def format_table(rows: Sequence[SuiteRow], losses: Sequence[str]) -> str:
    """World rows × (mode, loss) columns: 'ok 0.32' (min clearance) or 'HIT 12.3s'."""
    worlds = list(dict.fromkeys(r.world for r in rows))
    modes = list(dict.fromkeys(r.mode for r in rows))
    cell = {(r.world, r.mode, r.loss): r for r in rows}
    cols = [(m, l) for m in modes for l in losses]
    w0 = max(8, max(len(w) for w in worlds))
    head = f"{'world':<{w0}} " + " ".join(f"{m[:6] + ' ' + l:>15}" for m, l in cols)
    lines = [head, "-" * len(head)]
    for w in worlds:
        parts = []
        for m, l in cols:
            r = cell.get((w, m, l))
            if r is None:
                parts.append(f"{'-':>15}")
            elif r.collided:
                parts.append(f"{'HIT %.1fs' % (r.collision_time_s or 0):>15}")
            else:
                parts.append(f"{('ok %.2f' % r.min_clearance_m) + ('*' if r.reached_goal else ''):>15}")
        lines.append(f"{w:<{w0}} " + " ".join(parts))
    lines.append("")
    for m in modes:
        for l in losses:
            rs = [r for r in rows if r.mode == m and r.loss == l]
            if rs:
                lines.append(f"{m:>6} {l:>8}: {sum(r.collided for r in rs)}/{len(rs)} collisions, "
                             f"{sum(r.reached_goal for r in rs)} reached the goal, min clearance "
                             f"{min(r.min_clearance_m for r in rs):.3f} m")
    lines.append("cells: 'ok C' = no collision, minimum clearance C [m] (* = goal reached); 'HIT t' = collision at t")
    return "\n".join(lines)


def run_suite_cli(args: Any, config: CpsnavConfig) -> int:
    from cpsnav.cli import CliError

    d = Path(args.suite)
    if not d.is_dir():
        raise CliError(f"--suite: {d} is not a directory")
    worlds = sorted(d.glob("*.yaml"))
    if not worlds:
        raise CliError(f"--suite: no *.yaml worlds in {d}")
    losses = QUICK_LOSS if getattr(args, "quick", False) else LOSS_SETTINGS
    modes = (args.mode,) if getattr(args, "mode", None) else MODES
    seed = config.sim.seed if args.seed is None else args.seed
    keep = args.plot is not None

    def progress(row, i, n):
        if not args.json:
            print(f"\r  {i}/{n} {row.world} {row.mode} {row.loss}".ljust(60), end="", file=sys.stderr, flush=True)

    results = run_suite(config, worlds, modes=modes, losses=losses, seed=seed, seconds=args.seconds,
                        keep_traces=keep, progress=progress)
    if not args.json:
        print("\r".ljust(62) + "\r", end="", file=sys.stderr)
    rows = [r for r, _ in results]
    if args.plot is not None:
        _plot_grid(results, args.plot, [l for l, _, _ in losses])
    if args.json:
        print(json.dumps([r.__dict__ for r in rows], sort_keys=True))
    else:
        print(format_table(rows, [l for l, _, _ in losses]))
        if args.plot is not None:
            print(f"grid: {args.plot}")
    return 0


def _plot_grid(results: Sequence, path: Path, losses: Sequence[str]) -> None:
    from hil.plot import plot_grid

    class _R:  # what plot_grid needs of a SimResult
        def __init__(self, trace, summary, world, radius):
            self.trace, self.summary, self.world = trace, summary, world
            self.config = CpsnavConfig()

    worlds = list(dict.fromkeys(r.world for r, _ in results))
    cols = list(dict.fromkeys((r.mode, r.loss) for r, _ in results))
    grid = [[None] * len(cols) for _ in worlds]
    for r, extra in results:
        if extra is not None:
            grid[worlds.index(r.world)][cols.index((r.mode, r.loss))] = _R(*extra, None)
    plot_grid(grid, path, worlds, [f"{m} {l}" for m, l in cols])
