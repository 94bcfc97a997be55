"""The scenario suite: every world × guidance mode × loss setting, in lockstep.

Loss settings (docs/paper.md §6.3), Gilbert–Elliott with loss 0 in Good and 1 in Bad on the
**command** link (one packet per loop tick), robot side holding the last command (config
``channels.on_command_loss``): none, 10 % and 30 % loss with mean bursts of 5 and 20 packets.

Runs are independent and deterministic (seeded), so they are spread over worker processes (a Dask
``LocalCluster``, as ``cpsnav sweep``; the preset ``cpsnav sweep suite`` is this suite as a sweep).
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
from hil.metrics import NavFields

__all__ = ["LOSS_SETTINGS", "SuiteRow", "run_one", "suite_config", "run_suite", "format_table", "format_metrics", "aggregate",
           "generated_worlds", "run_suite_cli", "SUITE_CAMERA", "GENERATED_DEFAULT", "GENERATED_SEED0"]

#: (label, loss, mean burst) — "none" has no channel.
LOSS_SETTINGS: tuple[tuple[str, float, float], ...] = (
    ("none", 0.0, 1.0), ("10%/b5", 0.10, 5.0), ("30%/b5", 0.30, 5.0), ("10%/b20", 0.10, 20.0), ("30%/b20", 0.30, 20.0),
)
QUICK_LOSS = (LOSS_SETTINGS[0], LOSS_SETTINGS[4])
SUITE_CAMERA = (320, 240)
MODES = ("paper", "robust")
#: fresh generated worlds the suite adds (nobody tuned for them): kinds cycle clutter, maze, office
GENERATED_DEFAULT = 20
GENERATED_SEED0 = 1000


@dataclass(frozen=True)
class SuiteRow(NavFields):
    """One run of the suite; the navigation metrics (:class:`hil.metrics.NavFields`) come last."""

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
    seed: int = 0
    generated: bool = False


def run_one(config: CpsnavConfig, world: Any, mode: str, loss: tuple[str, float, float], seed: int,
            seconds: float | None = None, keep_trace: bool = False) -> tuple[SuiteRow, Any]:
    """One suite run: ``world`` (path, name or World) in guidance ``mode`` with the command-link
    ``loss`` setting (label, loss, mean burst) and ``seed``. Returns the row and, with
    ``keep_trace``, (trace, summary, world) for plotting."""
    from hil.lockstep import Lockstep
    from hil.world import World

    label = loss[0]
    c = suite_config(config, mode, loss, seed)
    res = Lockstep(c, world, seed=seed, seconds=seconds, keep_trace=keep_trace).run()
    s = res.summary
    row = SuiteRow(s.world, mode, label, s.collided, s.collision_time_s, s.min_clearance_m, s.distance_m,
                   s.reached_goal, s.end_reason, s.commands_lost, s.mean_abs_omega, s.sim_time_s, s.wall_time_s,
                   seed=seed, generated=isinstance(world, World) and s.world.startswith("gen_"),
                   **s.nav_fields())
    if keep_trace:
        res.config = None  # not needed for plotting; keeps the pickle small
        res.loop_stats = {}
        return row, (res.trace, res.summary, res.world)
    return row, None


def suite_config(config: CpsnavConfig, mode: str, loss: tuple[str, float, float], seed: int) -> CpsnavConfig:
    """The config of one suite run: guidance ``mode`` and the command-link ``loss`` setting
    (label, loss, mean burst) seeded with ``seed`` (also used by :mod:`hil.sweep`)."""
    _, p_loss, burst = loss
    c = config.with_guidance_mode(mode)
    if p_loss > 0:
        c = c.with_channels(command=ChannelSpec.for_target(p_loss, burst, seed=seed))
    return c


def _one(job: tuple) -> tuple[SuiteRow, Any]:
    cfg, world, mode, loss, seed, seconds, keep = job
    return run_one(cfg, world, mode, loss, seed, seconds, keep)


def generated_worlds(n: int = GENERATED_DEFAULT, seed0: int = GENERATED_SEED0) -> list:
    """``n`` fresh worlds from :mod:`hil.worldgen`, seeds ``seed0`` … ``seed0 + n - 1``, kinds
    cycling clutter, maze, office."""
    from hil.worldgen import KINDS, generate_world

    return [generate_world(KINDS[k % len(KINDS)], seed0 + k) for k in range(n)]


def run_suite(config: CpsnavConfig, worlds: Sequence[Any], *, modes: Sequence[str] = MODES,
              losses: Sequence[tuple[str, float, float]] = LOSS_SETTINGS, seed: int = 0, seeds: int = 1,
              seconds: float | None = None, workers: int | None = None, keep_traces: bool = False,
              camera: tuple[int, int] | None = SUITE_CAMERA, progress: Any = None) -> list[tuple[SuiteRow, Any]]:
    """Run the suite over ``worlds`` (paths, names or World objects) x modes x losses x seeds
    ``seed`` … ``seed + seeds - 1``; returns (row, (trace, summary, world) or None) in job order."""
    from hil.world import World

    if camera is not None:
        config = config.replace(camera=replace(config.camera, width=camera[0], height=camera[1]))
    jobs = [(config, w if isinstance(w, World) else str(w), m, l, sd, seconds, keep_traces)
            for w in worlds for m in modes for l in losses for sd in range(seed, seed + seeds)]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    out: list = []
    if workers <= 1 or len(jobs) <= 2 * workers:   # a few runs: starting a cluster costs about a run
        for j in jobs:
            out.append(_one(j))
            if progress:
                progress(out[-1][0], len(out), len(jobs))
        return out
    from hil.sweep import map_local   # a Dask LocalCluster (the sweep's), in job order

    for r in map_local(_one, jobs, workers):
        out.append(r)
        if progress:
            progress(r[0], len(out), len(jobs))
    return out


def format_table(rows: Sequence[SuiteRow], losses: Sequence[str]) -> str:
    """World rows × (mode, loss) columns: 'ok 0.32' (min clearance) or 'HIT 12.3s'."""
    multi = len({r.seed for r in rows}) > 1

    def wname(r):
        return f"{r.world}#{r.seed}" if multi else r.world

    worlds = list(dict.fromkeys(wname(r) for r in rows))
    modes = list(dict.fromkeys(r.mode for r in rows))
    cell = {(wname(r), r.mode, r.loss): r for r in rows}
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


def _get(r: Any, k: str) -> Any:
    return r.get(k) if isinstance(r, dict) else getattr(r, k, None)


def _num(v: Any) -> float | None:
    """A metric value as a float (the sweep's journal rows carry JSON numbers; None, '' or text: None)."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def aggregate(rs: Sequence[Any]) -> dict:
    """Issue 10's metrics over runs (:class:`SuiteRow` objects or sweep rows, the ``sim --json``
    fields by name): goals reached of the reachable runs (unreachable and goal-less runs apart),
    collisions, the minimum clearance and the runs below the target, the longest no-progress
    stretch and the runs with one above the target, ω reversals per minute (mean, max, runs above
    the target) and the mean SPL over the reachable runs (:data:`hil.metrics.TARGETS`)."""
    from hil.metrics import TARGETS as T

    reach = [r for r in rs if _get(r, "goal_reachable")]
    spls = [v for v in (_num(_get(r, "spl")) for r in reach) if v is not None]
    stalls = [v for v in (_num(_get(r, "max_stall_s")) for r in reach) if v is not None]
    revs = [v for v in (_num(_get(r, "omega_reversals_per_min")) for r in rs) if v is not None]
    clr = [v for v in (_num(_get(r, "min_clearance_m")) for r in rs) if v is not None]
    chat = [v for v in (_num(_get(r, "omega_chatter_per_min")) for r in rs) if v is not None]
    still = [v for v in (_num(_get(r, "max_still_s")) for r in rs) if v is not None]
    return {
        "runs": len(rs),
        "reachable": len(reach),
        "reached": sum(bool(_get(r, "reached_goal")) for r in reach),
        "unreachable": sum(_get(r, "goal_reachable") is False for r in rs),
        "no_goal": sum(_get(r, "goal_reachable") is None for r in rs),
        "collisions": sum(bool(_get(r, "collided")) for r in rs),
        "min_clearance_m": min(clr, default=math.inf),
        "low_clearance_runs": sum(v < T.min_clearance_m for v in clr),
        "max_stall_s": max(stalls, default=None),
        "stall_runs": sum(v > T.max_stall_s for v in stalls),
        "stalled_s": sum(_num(_get(r, "stalled_s")) or 0.0 for r in reach),
        "reversals_per_min_mean": sum(revs) / len(revs) if revs else None,
        "reversals_per_min_max": max(revs, default=None),
        "reversal_runs": sum(v > T.reversals_per_min for v in revs),
        "mean_spl": sum(spls) / len(spls) if spls else None,
        "reachable_clear": sum(bool(_get(r, "goal_reachable_clear")) for r in reach),
        "reached_clear": sum(bool(_get(r, "reached_goal")) for r in reach if _get(r, "goal_reachable_clear")),
        "chatter_per_min_mean": sum(chat) / len(chat) if chat else None,
        "max_still_s": max(still, default=None),
        "still_runs": sum(v > T.max_stall_s for v in still),
    }


def _f(v: Any, fmt: str, none: str = "-") -> str:
    return none if v is None else (("inf" if v > 0 else "-inf") if isinstance(v, float) and math.isinf(v) else fmt % v)


def format_metrics(rows: Sequence[SuiteRow]) -> str:
    """Per (world, mode) over loss settings and seeds, then totals per mode (shipped and generated
    worlds apart): goals reached of reachable, collisions, min clearance, max stall, ω reversals
    per minute (mean / max), mean SPL. Unreachable goals are counted apart."""
    from hil.metrics import TARGETS as T

    keys = list(dict.fromkeys((r.world, r.mode) for r in rows))
    w0 = max(8, max((len(w) for w, _ in keys), default=8))
    head = (f"{'world':<{w0}} {'mode':>6} {'goals':>7} {'coll':>4} {'min clr':>8} {'max stall':>9} "
            f"{'rev/min':>11} {'SPL':>5}")
    lines = [head, "-" * len(head)]
    for w, m in keys:
        a = aggregate([r for r in rows if r.world == w and r.mode == m])
        goals = (f"{a['reached']}/{a['reachable']}" if a["reachable"] else
                 ("unreach" if a["unreachable"] else "no goal"))
        rev = f"{_f(a['reversals_per_min_mean'], '%.1f')}/{_f(a['reversals_per_min_max'], '%.0f')}"
        lines.append(f"{w:<{w0}} {m:>6} {goals:>7} {a['collisions']:>4} {_f(a['min_clearance_m'], '%.3f'):>8} "
                     f"{_f(a['max_stall_s'], '%.1f s'):>9} {rev:>11} {_f(a['mean_spl'], '%.2f'):>5}")
    lines.append("")
    for m in dict.fromkeys(r.mode for r in rows):
        for label, sel in (("shipped", False), ("generated", True), ("all", None)):
            rs = [r for r in rows if r.mode == m and (sel is None or r.generated == sel)]
            if not rs or (sel is None and len({r.generated for r in rows if r.mode == m}) < 2):
                continue
            a = aggregate(rs)
            lines.append(
                f"{m:>6} {label:>9}: {a['runs']} runs, goals {a['reached']}/{a['reachable']} reachable "
                f"({a['unreachable']} unreachable, {a['no_goal']} without goal apart), {a['collisions']} collisions, "
                f"min clearance {_f(a['min_clearance_m'], '%.3f')} m, max stall {_f(a['max_stall_s'], '%.1f')} s "
                f"({a['stall_runs']} runs > {T.max_stall_s:g} s), reversals {_f(a['reversals_per_min_mean'], '%.1f')}/min "
                f"(max {_f(a['reversals_per_min_max'], '%.1f')}; {a['reversal_runs']} runs > {T.reversals_per_min:g}/min), "
                f"mean SPL {_f(a['mean_spl'], '%.3f')}; goals {a['reached_clear']}/{a['reachable_clear']} of those "
                f"reachable with {T.min_clearance_m:g} m clearance; chatter {_f(a['chatter_per_min_mean'], '%.1f')}/min; "
                f"standing still > {T.max_stall_s:g} s in {a['still_runs']} runs (max {_f(a['max_still_s'], '%.1f')} s)")
    lines.append("goals = reached/reachable runs; max stall = longest stretch without 0.1 m of shortest-path "
                 "progress; rev/min = omega sign reversals per minute, mean/max; SPL over reachable runs; "
                 "chatter = reversals < 2 s after the previous one; standing still = within 0.1 m (turning in place counts)")
    return "\n".join(lines)


def run_suite_cli(args: Any, config: CpsnavConfig) -> int:
    """``cpsnav sim --suite DIR``; a bad DIR is a :class:`cpsnav.errors.ConfigError` (exit 2)."""
    from cpsnav.errors import ConfigError

    d = Path(args.suite)
    if not d.is_dir():
        raise ConfigError(f"--suite: {d} is not a directory")
    worlds = sorted(d.glob("*.yaml"))
    if not worlds:
        raise ConfigError(f"--suite: no *.yaml worlds in {d}")
    losses = QUICK_LOSS if getattr(args, "quick", False) else LOSS_SETTINGS
    if getattr(args, "losses", None):
        by = {l: spec for spec in LOSS_SETTINGS for l in (spec[0],)}
        want = [x.strip() for x in args.losses.split(",") if x.strip()]
        bad = [x for x in want if x not in by]
        if bad or not want:
            raise ConfigError(f"--losses: unknown loss setting {', '.join(bad) or repr(args.losses)} "
                           f"(known: {', '.join(by)})")
        losses = tuple(by[x] for x in want)
    workers = getattr(args, "workers", None)
    if workers is not None and not (1 <= workers <= 64):
        raise ConfigError(f"--workers: must be between 1 and 64, got {workers}")
    modes = (args.mode,) if getattr(args, "mode", None) else MODES
    seed = config.sim.seed if args.seed is None else args.seed
    keep = args.plot is not None
    n_gen = getattr(args, "generated", None)
    if n_gen is None:   # --quick stays quick: generated worlds only when asked for
        n_gen = 0 if getattr(args, "quick", False) else GENERATED_DEFAULT
    seeds = getattr(args, "seeds", None)
    seeds = 1 if seeds is None else seeds
    if not (0 <= n_gen <= 1000):
        raise ConfigError(f"--generated: must be between 0 and 1000, got {n_gen}")
    if not (1 <= seeds <= 100):
        raise ConfigError(f"--seeds: must be between 1 and 100, got {seeds}")
    gen_seed = getattr(args, "gen_seed", None)
    worlds = list(worlds) + generated_worlds(n_gen, GENERATED_SEED0 if gen_seed is None else gen_seed)

    def progress(row, i, n):
        if not args.json:
            print(f"\r  {i}/{n} {row.world} {row.mode} {row.loss}".ljust(60), end="", file=sys.stderr, flush=True)

    results = run_suite(config, worlds, modes=modes, losses=losses, seed=seed, seeds=seeds,
                        seconds=args.seconds, keep_traces=keep, progress=progress, workers=workers)
    if not args.json:
        print("\r".ljust(62) + "\r", end="", file=sys.stderr)
    rows = [r for r, _ in results]
    if args.plot is not None:
        _plot_grid(results, args.plot, [l for l, _, _ in losses])
    if args.json:
        print(json.dumps([r.__dict__ for r in rows], sort_keys=True))
    else:
        print(format_table(rows, [l for l, _, _ in losses]))
        print()
        print(format_metrics(rows))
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
