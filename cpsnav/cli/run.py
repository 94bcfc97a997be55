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
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from cpsnav.cli._args import seconds

__all__ = ["register", "run", "RealtimeLoop", "parse_goal"]

#: default ``--goal-radius`` [m]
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


class _Latest:
    """Depth reader thread: keeps only the newest frame; records the end or an error."""

    def __init__(self, source: Any):
        self.source = source
        self._lock = threading.Lock()
        self._frame = None
        self.error: BaseException | None = None
        self.ended = False
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="cpsnav-depth", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                f = self.source.read()
                if f is None:
                    self.ended = True
                    return
                with self._lock:
                    self._frame = f
        except BaseException as exc:  # reported to the loop thread, which stops the robot
            self.error = exc

    def take(self):
        with self._lock:
            f, self._frame = self._frame, None
        return f

    def stop(self) -> None:
        self._stop.set()


class RealtimeLoop:
    """The real-time wrapper: robot (``p2os.Robot``-like), depth source, loop, recorder.

    ``goal``: (x, y) in the odometry frame, handed to ``loop.set_goal``; the run ends with
    ``"goal reached"`` once the odometry is within ``goal_radius_m`` of it. ``status``: a
    callable taking a status line (or None at the end); its ``interval_s`` attribute (default
    0.25 s) sets how often it is called."""

    def __init__(self, config: Any, robot: Any, source: Any, loop: Any, recorder: Any = None,
                 status: Any = None, clock=time.monotonic, *, goal: tuple[float, float] | None = None,
                 goal_radius_m: float = GOAL_RADIUS_M):
        self.config = config
        self.robot = robot
        self.source = source
        self.loop = loop
        self.recorder = recorder
        self.status = status
        self.clock = clock
        self.stop_requested = threading.Event()
        self.ticks = 0
        self.last_decision = None
        if not (math.isfinite(goal_radius_m) and goal_radius_m > 0):
            raise ValueError(f"goal radius must be a positive number, got {goal_radius_m!r}")
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self.goal_radius_m = float(goal_radius_m)
        if self.goal is not None:
            loop.set_goal(self.goal)
        self._frames_recorded = 0
        self._last_od_stamp = None

    def goal_distance(self, od: Any) -> float | None:
        if self.goal is None or od is None:
            return None
        return math.hypot(float(od.x_m) - self.goal[0], float(od.y_m) - self.goal[1])

    def run(self, seconds: float | None = None) -> str:
        """Tick until ``seconds``, a stop request, the goal, or the end of the depth source.
        Returns why it ended. The robot is stopped on every exit path (exceptions included)."""
        period = self.config.loop.period_s
        lease = self.config.loop.lease_s
        reader = _Latest(self.source)
        t0 = self.clock()
        next_t = t0
        rate_n, rate_t0, rate = 0, t0, 0.0
        interval = float(getattr(self.status, "interval_s", STATUS_TTY_S))
        last_status = None
        seen: dict = {}
        why = "time"
        try:
            if self.recorder is not None:
                self._record_start(t0)
            while True:
                if self.stop_requested.is_set():
                    why = "interrupted"
                    break
                if reader.error is not None:
                    raise reader.error
                now = self.clock()
                if seconds is not None and now - t0 >= seconds:
                    break
                if reader.ended:
                    why = "depth source ended"
                    break
                if now < next_t:
                    self.stop_requested.wait(next_t - now)  # tick pacing, woken early by a stop
                    continue
                next_t = max(next_t + period, now - period)  # no catch-up burst after a stall
                od = self.robot.odometry
                dist = self.goal_distance(od)
                if dist is not None and dist <= self.goal_radius_m:
                    why = "goal reached"
                    break
                frame = reader.take()
                d = self.loop.tick(now, frame, od)
                self.last_decision = d
                _apply(self.robot, d, lease)
                if self.recorder is not None:
                    self._record_tick(now, frame, od, d)
                self.ticks += 1
                rate_n += 1
                if now - rate_t0 >= 1.0:
                    rate, rate_n, rate_t0 = rate_n / (now - rate_t0), 0, now
                dg = d.diagnostics
                if "regime" in dg:  # guidance ran this tick: its view holds until the next frame
                    seen = {"regime": dg.get("regime"), "near": dg.get("min_obstacle_depth_m")}
                if self.status is not None and (last_status is None or now - last_status >= interval):
                    last_status = now
                    self.status(_status_line(rate, d, od, seen, dist))
        finally:
            reader.stop()
            try:
                self.robot.stop()
            finally:
                if self.status is not None:
                    self.status(None)
        return why

    # ------------------------------------------------------------------ recording
    def _record_start(self, t: float) -> None:
        """What a replay needs besides the config: the ground model the loop's guidance uses and
        the goal."""
        rec = self.recorder
        ground = getattr(getattr(self.loop, "guidance", None), "ground", None)
        if ground is not None:
            rec.write_ground(t, ground.depth_m)
        rec.write_diagnostics(t, {"kind": "run", "goal": None if self.goal is None else list(self.goal),
                                  "goal_radius_m": self.goal_radius_m,
                                  "ground": None if ground is None else list(ground.shape)})

    def _record_tick(self, t: float, frame: Any, od: Any, d: Any) -> None:
        """One tick: depth (if new), odometry (if new), the command, and the diagnostics with the
        exact tick time, the odometry sample and which depth message (index, stamp) the tick used."""
        from cpsnav.sources import rosmsg

        rec = self.recorder
        frame_rec = None
        if frame is not None:
            rec.write_depth(frame)
            frame_rec = {"frame_index": self._frames_recorded, "frame_stamp_ns": rosmsg.stamp_to_ns(frame.stamp_s)}
            self._frames_recorded += 1
        od_rec = None
        if od is not None:
            od_rec = {"stamp_s": od.stamp_s, "x_m": od.x_m, "y_m": od.y_m, "theta_rad": od.theta_rad,
                      "v_mps": od.v_mps, "omega_radps": od.omega_radps}
            if od.stamp_s != self._last_od_stamp:
                rec.write_odometry(od.stamp_s, od.x_m, od.y_m, od.theta_rad, od.v_mps, od.omega_radps)
                self._last_od_stamp = od.stamp_s
        rec.write_command(t, d.v_mps, d.omega_radps)
        dg = d.diagnostics
        if "v_d" in dg:
            rec.write_command(t, dg["v_d"], dg["omega_d"], topic="/cpsnav/cmd_desired")
        rec.write_diagnostics(t, {"kind": "tick", "t_exact": t, "frame_seq": None if frame is None else frame.seq,
                                  **(frame_rec or {}), "odometry": od_rec,
                                  **{k: v for k, v in dg.items() if k != "t"}})


def _apply(robot: Any, d: Any, lease: float) -> None:
    """Hand a decision to a threaded ``p2os.Robot`` (its clock is the wrapper's)."""
    if d.stop:
        robot.stop()
    elif d.deliver:
        robot.command(d.v_mps, d.omega_radps, lease_s=lease)


def _status_line(rate: float, d: Any, od: Any, seen: dict | None = None, goal_m: float | None = None) -> str:
    """rate, v, ω, mode (loop state/guidance regime), nearest obstacle, battery[, goal distance].
    ``seen``: the newest guidance view (regime, nearest) for ticks without a new frame."""
    dg = d.diagnostics
    seen = seen or {}
    near = dg.get("min_obstacle_depth_m", seen.get("near")) if "regime" in dg else seen.get("near")
    regime = (dg.get("regime") if "regime" in dg else seen.get("regime")) or "-"
    near_s = f"{near:.2f} m" if isinstance(near, (int, float)) and math.isfinite(near) else "none"
    batt = f"{od.battery_v:.1f} V" if od is not None and getattr(od, "battery_v", None) is not None else "-"
    line = (f"{rate:5.1f} Hz  v {d.v_mps:+.2f} m/s  ω {d.omega_radps:+.2f} rad/s  mode {d.reason}/{regime}"
            f"  nearest {near_s}  battery {batt}")
    if goal_m is not None:
        line += f"  goal {goal_m:.2f} m"
    return line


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
        from hil.lockstep import make_ground

        return make_ground(cam)
    return None


def run(args) -> int:
    from cpsnav.cli import CliError
    from cpsnav.config import load_config
    from cpsnav.depth import open_source

    cfg = load_config(args.config)
    goal = None
    if args.goal is not None:
        try:
            goal = parse_goal(args.goal)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    if not (math.isfinite(args.goal_radius) and args.goal_radius > 0):
        raise CliError(f"--goal-radius: must be a positive number of metres, got {args.goal_radius}")
    import hil  # noqa: F401 - registers emu:// with pyserial
    import p2os.robot as pr
    from hil.lockstep import build_loop

    source = open_source(args.depth)
    robot = None
    rec = None
    try:
        ground = _ground_for(source, args.ground)
        if ground is None:
            print("cpsnav run: warning: no ground model (--ground): every pixel in range counts as obstacle",
                  file=sys.stderr)
        seed = cfg.sim.seed  # the channels' seed (lossy links in the config), recorded for replay
        loop = build_loop(cfg, ground=ground, seed=seed)
        if goal is not None and cfg.guidance.mode != "robust":
            print("cpsnav run: note: the goal bias needs guidance.mode robust; the goal only ends the run",
                  file=sys.stderr)
        robot = pr.connect(args.port, baud=args.baud, lease_s=cfg.loop.lease_s)
        if args.record is not None:
            from cpsnav.record import Recorder

            rec = Recorder(args.record)
            rec.write_diagnostics(time.monotonic(), {"kind": "config", "config": cfg.to_dict(), "seed": seed,
                                                     "world": None, "start_pose": [0.0, 0.0, 0.0],
                                                     "depth_url": args.depth, "goal": None if goal is None else list(goal)})
        robot.enable()
        rt = RealtimeLoop(cfg, robot, source, loop, rec, None if args.quiet else _status_printer(),
                          goal=goal, goal_radius_m=args.goal_radius)
        old = signal.getsignal(signal.SIGINT)

        def on_sigint(signum, frame):
            if rt.stop_requested.is_set():
                raise KeyboardInterrupt
            rt.stop_requested.set()

        try:
            signal.signal(signal.SIGINT, on_sigint)
        except ValueError:  # not the main thread (tests)
            old = None
        try:
            why = rt.run(args.seconds)
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
        st = loop.stats
        extra = ""
        if goal is not None:
            dist = rt.goal_distance(robot.odometry)
            extra = f", goal ({goal[0]:g}, {goal[1]:g}) " + ("reached" if why == "goal reached" else "not reached") + (
                f" ({dist:.2f} m away)" if dist is not None else "")
        print(f"cpsnav run: {why}: {rt.ticks} ticks, {st.frames_in} frames, reasons {st.reasons}{extra}; robot stopped",
              file=sys.stderr)
        return 130 if why == "interrupted" else 0
    finally:
        try:
            if robot is not None:
                robot.close()   # zero velocity, ENABLE 0, CLOSE 1
        finally:
            try:
                if rec is not None:
                    rec.close()
            finally:
                source.close()
