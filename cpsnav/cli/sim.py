"""``cpsnav sim [WORLD] ...``: the closed loop against the emulated robot, in lockstep.

The emulated ARCOS controller and the real driver connection core exchange real protocol bytes
on one simulated clock; the synthetic depth camera renders the world at the robot's true pose;
the loop runs on the driver's odometry. ``--realtime`` runs the same loop in real time over a pty
to a ``cpsnav emulate`` child process instead. ``--suite DIR`` runs every world in DIR × guidance
modes × loss settings and prints a table.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cpsnav.cli._args import add_lost_link_arg, lost_link_kw, seconds

__all__ = ["register", "run", "parse_loss"]


def parse_loss(text: str | None, flag: str):
    """``P,R`` (Gilbert–Elliott p = P(G→B), r = P(B→G)) or ``LOSS%/BURST`` (e.g. ``10%/5``)."""
    if text is None:
        return None
    from cpsnav.cli import CliError
    from cpsnav.config import ChannelSpec
    from cpsnav.errors import ConfigError

    t = text.strip()
    try:
        if "/" in t:
            a, b = t.split("/", 1)
            loss = float(a.rstrip("%")) / (100.0 if a.endswith("%") else 1.0)
            return ChannelSpec.for_target(loss, float(b))
        a, b = t.split(",")
        return ChannelSpec.burst_loss(float(a), float(b))
    except (ValueError, ConfigError) as exc:
        raise CliError(f"{flag}: expected P,R (e.g. 0.0222,0.2) or LOSS%/BURST (e.g. 10%/5), got {text!r}"
                       f" ({exc})" if isinstance(exc, ConfigError) else
                       f"{flag}: expected P,R (e.g. 0.0222,0.2) or LOSS%/BURST (e.g. 10%/5), got {text!r}") from None


def register(sub) -> None:
    p = sub.add_parser("sim", help="closed loop against the emulated robot and a synthetic camera (lockstep)",
                       description=__doc__.splitlines()[0] + " With no WORLD: config sim.world "
                       "(config/worlds/two_boxes.yaml, the paper's two-obstacle experiment).")
    p.add_argument("world", nargs="?", default=None, metavar="WORLD.yaml",
                   help="world file or built-in world name (default: config sim.world)")
    p.add_argument("--config", type=Path, default=None, metavar="FILE", help="config (default config/cpsnav.yaml)")
    p.add_argument("--seconds", type=seconds, default=None, metavar="S",
                   help="simulated duration (default: the world's time limit, else config sim.seconds)")
    p.add_argument("--seed", type=int, default=None, metavar="N", help="seed (default config sim.seed)")
    p.add_argument("--mode", choices=("paper", "robust"), default=None, help="guidance mode (default: config)")
    p.add_argument("--law", choices=("paper", "R"), default=None, help="control law (default: config)")
    p.add_argument("--loss-cmd", default=None, metavar="P,R",
                   help="Gilbert-Elliott loss on the command link: P,R or LOSS%%/BURST")
    p.add_argument("--loss-sensor", default=None, metavar="P,R",
                   help="Gilbert-Elliott loss on the sensor link: P,R or LOSS%%/BURST")
    p.add_argument("--on-loss", choices=("hold", "zero"), default=None, help="robot side on a lost command")
    p.add_argument("--record", type=Path, default=None, metavar="PATH", help="record the run to a bag")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="plot world, path, v/ω and errors")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--realtime", action="store_true",
                   help="run in real time over a pty to a `cpsnav emulate` process")
    add_lost_link_arg(p, "with --realtime: ")
    p.add_argument("--suite", type=Path, default=None, metavar="DIR",
                   help="run every world in DIR x guidance modes x loss settings")
    p.add_argument("--quick", action="store_true", help="with --suite: fewer loss settings, shorter runs")
    p.add_argument("--generated", type=int, default=None, metavar="N",
                   help="with --suite: also run N fresh generated worlds (default 20, with --quick 0)")
    p.add_argument("--gen-seed", type=int, default=None, metavar="S",
                   help="with --suite: seed of the first generated world (default 1000)")
    p.add_argument("--losses", default=None, metavar="L,L",
                   help="with --suite: only these loss settings (none, 10%%/b5, 30%%/b5, 10%%/b20, 30%%/b20)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with --suite: worker processes (default: one per CPU)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="with --suite: run seeds SEED .. SEED+N-1 (default 1)")
    from cpsnav.cli._live import add_live_args

    add_live_args(p, lockstep=True)
    p.set_defaults(func=run)


def _config(args):
    from cpsnav.cli import CliError
    from cpsnav.config import load_config
    from cpsnav.params import ControlParams

    cfg = load_config(args.config)
    if args.seed is not None and args.seed < 0:
        raise CliError(f"--seed: must be >= 0, got {args.seed}")
    if args.mode:
        cfg = cfg.with_guidance_mode(args.mode)
    if args.law:
        cfg = cfg.replace(control=ControlParams.from_mapping({**cfg.control.to_dict(), "law": args.law},
                                                             prefix="control."))
    cmd = parse_loss(args.loss_cmd, "--loss-cmd")
    sen = parse_loss(args.loss_sensor, "--loss-sensor")
    cfg = cfg.with_channels(command=cmd, sensor=sen, on_command_loss=args.on_loss)
    return cfg, cmd, sen


def _print_summary(s, out=None) -> None:
    out = out or sys.stdout
    status = "COLLISION at %.2f s" % s.collision_time_s if s.collided else (
        "reached goal at %.2f s" % s.goal_time_s if s.reached_goal else f"no collision ({s.end_reason})")
    print(f"{s.world}: {s.guidance_mode} guidance, law {s.control_law}, seed {s.seed}: {status}", file=out)
    print(f"  min clearance {s.min_clearance_m:.3f} m, distance {s.distance_m:.2f} m, mean |ω| "
          f"{s.mean_abs_omega:.3f} rad/s", file=out)
    print(f"  {s.sim_time_s:.1f} s simulated in {s.wall_time_s:.2f} s wall "
          f"({s.sim_time_s / max(s.wall_time_s, 1e-9):.0f}x), {s.ticks} ticks, "
          f"{s.commands_lost} commands / {s.frames_lost} frames lost, robot stopped: {s.robot_stopped}", file=out)


def run(args) -> int:
    if args.plot is not None:
        from cpsnav.cli._paths import PLOT_SUFFIXES, check_output_file

        check_output_file(args.plot, "--plot", PLOT_SUFFIXES)
    cfg, cmd, sen = _config(args)
    if args.lost_link_timeout is not None and not args.realtime:
        from cpsnav.cli import CliError

        raise CliError("--lost-link-timeout is for --realtime (lockstep has no real link)")
    if args.suite is not None:
        from cpsnav.cli import CliError
        from hil.suite import run_suite_cli

        if args.live is not None or args.mcap is not None:
            raise CliError("--live/--mcap show one run; not available with --suite")

        return run_suite_cli(args, cfg)
    labels = (None if cmd is None else (cmd.p, cmd.r), None if sen is None else (sen.p, sen.r))
    if args.realtime:
        from cpsnav.cli import CliError
        from hil.realtime import run_realtime

        if args.plot is not None:
            raise CliError("--plot is not available with --realtime (no per-tick trace); use lockstep")
        if args.live_rate is not None:
            raise CliError("--live-rate is for lockstep; --realtime runs in real time")
        lost_link_kw(args)   # checks its range
        from cpsnav.cli._live import make_live_sinks, report, world_scene
        from hil.lockstep import resolve_world

        live = make_live_sinks(args, scene=world_scene(resolve_world(args.world, cfg)), world_frame=True,
                               prog="cpsnav sim")
        try:
            summary = run_realtime(cfg, args.world, seconds=args.seconds, seed=args.seed, record=args.record,
                                   loss_labels=labels, sinks=tuple(live), lost_link_s=args.lost_link_timeout)
        finally:
            report(live, "cpsnav sim")
        if args.json:
            print(json.dumps(summary.to_dict(), sort_keys=True))
        else:
            _print_summary(summary)
        from cpsnav import signals

        return signals.exit_code() if summary.end_reason == "interrupted" else 0
    from hil.lockstep import Lockstep

    rec = None
    if args.record is not None:
        from cpsnav.record import Recorder

        rec = Recorder(args.record)
    live: list = []
    try:
        ls = Lockstep(cfg, args.world, seed=args.seed, seconds=args.seconds, recorder=rec, loss_labels=labels)
        from cpsnav.cli._live import make_live_sinks, report, world_scene

        live = make_live_sinks(args, scene=world_scene(ls.world), world_frame=True, lossless=args.mcap is not None,
                               pace=True, prog="cpsnav sim")
        ls.sinks = tuple(ls.sinks) + tuple(live)
        res = ls.run()
    finally:
        try:
            if rec is not None:
                rec.close()
        finally:
            if live:
                report(live, "cpsnav sim")
    s = res.summary
    if args.plot is not None:
        from hil.plot import plot_run

        plot_run(res, args.plot)
    if args.json:
        print(json.dumps(s.to_dict(), sort_keys=True))
    else:
        _print_summary(s)
        if args.plot is not None:
            print(f"  plot: {args.plot}")
        if args.record is not None:
            print(f"  recording: {args.record}")
    return 0
