"""``cpsnav run --port URL --depth URL``: the on-robot closed loop in real time.

A depth reader thread keeps the newest frame; the main thread ticks the loop at ``loop.rate_hz``
on ``time.monotonic`` (the driver's clock), feeding it the newest frame and the driver's odometry,
and hands every decision to the driver as a command lease. A status line (tick rate, v, ω, loop
state/guidance regime, nearest obstacle, battery) is refreshed in place on a terminal's stderr,
printed as plain lines once a second otherwise. Ctrl-C, ``--seconds``, reaching ``--goal``, the
end of a finite depth source or any fault stops the robot first, then closes the recording.

``--goal X,Y`` is a position in the odometry frame (metres from the start pose, x ahead): the
robust mode's open-space goal bias steers towards it, and the run ends (robot stopped, exit 0)
once the odometry is within ``--goal-radius`` of it.

``--record`` makes a self-contained recording for ``cpsnav replay``: the effective config and
seed, the ground model used (``/cpsnav/ground``), the goal, and per tick the exact tick time,
the odometry sample and the index/stamp of the depth message the tick used (``run`` drops
frames, so replay matches ticks to frames by these, not by order).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from cpsnav.cli._args import add_lost_link_arg, lost_link_kw, seconds

__all__ = ["register", "run", "parse_goal"]

#: default ``--goal-radius`` [m] (``cpsnav.runtime.GOAL_RADIUS_M``; not imported here: ``--help`` stays fast)
GOAL_RADIUS_M = 0.4
#: status line refresh interval on a terminal / as plain lines [s]
STATUS_TTY_S = 0.25
STATUS_PLAIN_S = 1.0


def register(sub) -> None:
    p = sub.add_parser("run", help="run the closed loop on a robot (real time)",
                       description=__doc__.splitlines()[0])
    p.add_argument("--port", required=True, metavar="URL",
                   help="robot: serial device or pyserial URL (socket://host:8101, emu://, spy://...)")
    p.add_argument("--depth", required=True, metavar="URL",
                   help="depth source URL (freenect://0, openni2://, bag:PATH, sim:WORLD.yaml, ...)")
    p.add_argument("--config", type=Path, default=None, metavar="FILE", help="config (default config/cpsnav.yaml)")
    p.add_argument("--ground", type=Path, default=None, metavar="FILE",
                   help="ground model from `cpsnav calibrate` (sim: sources derive their own)")
    p.add_argument("--goal", default=None, metavar="X,Y",
                   help="goal in metres in the odometry frame (from the start pose, x ahead); "
                        "the run ends when it is reached (negative X: --goal=-1,2)")
    p.add_argument("--goal-radius", type=float, default=GOAL_RADIUS_M, metavar="M",
                   help=f"goal reached within this distance (default {GOAL_RADIUS_M} m)")
    p.add_argument("--record", type=Path, default=None, metavar="PATH", help="record everything to a bag")
    p.add_argument("--seconds", type=seconds, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--baud", type=int, default=9600, help="serial baud (default 9600)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    add_lost_link_arg(p)
    from cpsnav.cli._live import add_live_args

    add_live_args(p)
    p.set_defaults(func=run)


def parse_goal(text: str) -> tuple[float, float]:
    """``"X,Y"`` -> (x, y) metres; ValueError with a one-line message otherwise."""
    parts = [q.strip() for q in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise ValueError(f"--goal: expected X,Y (two numbers in metres), got {text!r}")
    try:
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--goal: expected X,Y (two numbers in metres), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"--goal: X and Y must be finite numbers, got {text!r}")
    return x, y


def __getattr__(name: str):
    """``RealtimeLoop`` and ``_status_line`` live in the runtime layer (imported lazily)."""
    if name in ("RealtimeLoop", "_status_line"):
        from cpsnav import runtime

        return runtime.RealtimeLoop if name == "RealtimeLoop" else runtime.status_line
    raise AttributeError(name)


def _status_printer(stream=None):
    """Status output: on a terminal one line rewritten in place (``\r``), else plain lines."""
    stream = stream if stream is not None else sys.stderr
    try:
        tty = bool(stream.isatty())
    except (AttributeError, ValueError):
        tty = False
    state = {"width": 0, "shown": False}

    def show(line):
        if line is None:
            if tty and state["shown"]:
                stream.write("\n")
        elif tty:
            stream.write("\r" + line.ljust(state["width"]))
            state["width"] = max(state["width"], len(line))
            state["shown"] = True
        else:
            stream.write(line + "\n")
        stream.flush()

    show.interval_s = STATUS_TTY_S if tty else STATUS_PLAIN_S
    show.tty = tty
    return show


def _ground_for(source: Any, path: Path | None):
    if path is not None:
        from cpsnav.guidance import GroundModel

        return GroundModel.load(path)
    cam = getattr(source, "camera", None)
    if cam is not None and hasattr(cam, "floor_depth"):  # sim: the analytic floor
        from cpsnav import runtime

        return runtime.ground_from_floor(cam.floor_depth(), cam.min_range_m, cam.max_range_m)
    return None


def _warm(cfg) -> None:
    """Load the numba kernels before the robot's port opens (:mod:`hil.warm`); say so when it
    took long (a cold cache: the first run after installing)."""
    from hil.warm import warm_kernels

    cpu = warm_kernels(cfg)
    if cpu > 3.0:
        print(f"cpsnav run: compiled the numba kernels ({cpu:.0f} s CPU; cached for later runs)", file=sys.stderr)


def run(args) -> int:
    from cpsnav.cli import CliError
    from cpsnav.config import load_config
    from cpsnav.depth import open_source

    cfg = load_config(args.config)
    link_kw = lost_link_kw(args)
    goal = None
    if args.goal is not None:
        try:
            goal = parse_goal(args.goal)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    if not (math.isfinite(args.goal_radius) and args.goal_radius > 0):
        raise CliError(f"--goal-radius: must be a positive number of metres, got {args.goal_radius}")
    import hil  # noqa: F401 - registers emu:// and sim: (pyserial URL handler, depth scheme)
    import p2os.robot as pr
    from cpsnav import runtime

    from cpsnav.cli._live import make_live_sinks, report

    live = make_live_sinks(args, prog="cpsnav run")   # before the robot: an address in use fails first
    try:
        source = open_source(args.depth)
    except BaseException:
        report(live, "cpsnav run")
        raise
    robot = None
    rec = None
    try:
        ground = _ground_for(source, args.ground)
        if ground is None:
            print("cpsnav run: warning: no ground model (--ground): every pixel in range counts as obstacle",
                  file=sys.stderr)
        seed = cfg.sim.seed  # the channels' seed (lossy links in the config), recorded for replay
        loop = runtime.build_stack(cfg, ground=ground, seed=seed)
        if goal is not None and cfg.guidance.mode != "robust":
            print("cpsnav run: note: the goal bias needs guidance.mode robust; the goal only ends the run",
                  file=sys.stderr)
        _warm(cfg)   # before the port: a compiling kernel must not starve the driver's reader
        robot = pr.connect(args.port, baud=args.baud, lease_s=cfg.loop.lease_s, **link_kw)
        if args.record is not None:
            from cpsnav.record import Recorder

            rec = Recorder(args.record)
        robot.enable()
        info = runtime.RunInfo(0.0, cfg, seed, None, (0.0, 0.0, 0.0), extra={"depth_url": args.depth})
        from hil.metrics import MetricsSink

        nav = MetricsSink(None)   # on odometry: path length and ω reversals (no world truth on a robot)
        rt = runtime.RealtimeLoop(cfg, robot, source, loop, rec, None if args.quiet else _status_printer(),
                          goal=goal, goal_radius_m=args.goal_radius, info=info, sinks=(nav, *live))
        with runtime.stop_on_signals(rt.stop_requested):
            why = rt.run(args.seconds)
        st = loop.stats
        extra = ""
        if goal is not None:
            dist = rt.goal_distance(robot.odometry)
            extra = f", goal ({goal[0]:g}, {goal[1]:g}) " + ("reached" if why == "goal reached" else "not reached") + (
                f" ({dist:.2f} m away)" if dist is not None else "")
        m = nav.metrics
        if m is not None:
            extra += (f", path {m.path_length_m:.2f} m (odometry), {m.omega_reversals} ω reversals "
                      f"({m.omega_reversals_per_min:.1f}/min)")
        print(f"cpsnav run: {why}: {rt.ticks} ticks, {st.frames_in} frames, reasons {st.reasons}{extra}; robot stopped",
              file=sys.stderr)
        from cpsnav import signals

        return signals.exit_code() if why == "interrupted" else 0  # 128 + signo
    finally:
        from cpsnav import signals

        with signals.cooperative():  # no signal cuts the stop or the bag's index short
            try:
                if robot is not None:
                    robot.close()   # zero velocity, ENABLE 0, CLOSE 1
            finally:
                try:
                    if rec is not None:
                        rec.close()
                finally:
                    try:
                        source.close()
                    finally:
                        report(live, "cpsnav run")
