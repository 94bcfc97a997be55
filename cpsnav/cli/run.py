"""``cpsnav run --port URL --depth URL``: the on-robot closed loop in real time.

A depth reader thread keeps the newest frame; the main thread ticks the loop at ``loop.rate_hz``
on ``time.monotonic`` (the driver's clock), feeding it the newest frame and the driver's odometry,
and hands every decision to the driver as a command lease. A one-line status (tick rate, v, ω,
loop state, nearest obstacle, battery) is refreshed on stderr. Ctrl-C, ``--seconds``, the end of
a finite depth source or any fault stops the robot first, then closes the recording.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["register", "run", "RealtimeLoop"]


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
    p.add_argument("--record", type=Path, default=None, metavar="PATH", help="record everything to a bag")
    p.add_argument("--seconds", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--baud", type=int, default=9600, help="serial baud (default 9600)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.set_defaults(func=run)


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
    """The real-time wrapper: robot (``p2os.Robot``-like), depth source, loop, recorder."""

    def __init__(self, config: Any, robot: Any, source: Any, loop: Any, recorder: Any = None,
                 status: Any = None, clock=time.monotonic):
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

    def run(self, seconds: float | None = None) -> str:
        """Tick until ``seconds``, a stop request, or the end of the depth source. Returns why it
        ended. The robot is stopped on every exit path (exceptions included)."""
        from hil.lockstep import _record_tick

        period = self.config.loop.period_s
        lease = self.config.loop.lease_s
        reader = _Latest(self.source)
        t0 = self.clock()
        next_t = t0
        last_od_stamp = None
        rate_n, rate_t0, rate = 0, t0, 0.0
        last_status = t0
        why = "time"
        try:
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
                frame = reader.take()
                od = self.robot.odometry
                d = self.loop.tick(now, frame, od)
                self.last_decision = d
                _apply(self.robot, d, lease)
                if self.recorder is not None:
                    last_od_stamp = _record_tick(self.recorder, now, frame, od, d, last_od_stamp)
                self.ticks += 1
                rate_n += 1
                if now - rate_t0 >= 1.0:
                    rate, rate_n, rate_t0 = rate_n / (now - rate_t0), 0, now
                if self.status is not None and now - last_status >= 0.25:
                    last_status = now
                    self.status(_status_line(rate, d, od))
        finally:
            reader.stop()
            try:
                self.robot.stop()
            finally:
                if self.status is not None:
                    self.status(None)
        return why


def _apply(robot: Any, d: Any, lease: float) -> None:
    """Hand a decision to a threaded ``p2os.Robot`` (its clock is the wrapper's)."""
    if d.stop:
        robot.stop()
    elif d.deliver:
        robot.command(d.v_mps, d.omega_radps, lease_s=lease)


def _status_line(rate: float, d: Any, od: Any) -> str:
    dg = d.diagnostics
    near = dg.get("min_obstacle_depth_m")
    near_s = f"{near:.2f} m" if isinstance(near, (int, float)) and math.isfinite(near) else "none"
    batt = f"{od.battery_v:.1f} V" if od is not None else "-"
    regime = dg.get("regime") or "-"
    return (f"{rate:5.1f} Hz  v {d.v_mps:+.2f} m/s  ω {d.omega_radps:+.2f} rad/s  {d.reason}/{regime}"
            f"  nearest {near_s}  battery {batt}")


def _status_printer(stream=sys.stderr):
    def show(line):
        if line is None:
            stream.write("\n")
        else:
            stream.write("\r" + line.ljust(96))
        stream.flush()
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
    if args.seconds is not None and not args.seconds > 0:
        raise CliError(f"--seconds: must be a positive number, got {args.seconds}")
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
        loop = build_loop(cfg, ground=ground)
        robot = pr.connect(args.port, baud=args.baud, lease_s=cfg.loop.lease_s)
        if args.record is not None:
            from cpsnav.record import Recorder

            rec = Recorder(args.record)
            rec.write_diagnostics(time.monotonic(), {"kind": "config", "config": cfg.to_dict(), "seed": 0,
                                                     "world": None, "start_pose": [0.0, 0.0, 0.0]})
        robot.enable()
        rt = RealtimeLoop(cfg, robot, source, loop, rec, None if args.quiet else _status_printer())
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
        print(f"cpsnav run: {why}: {rt.ticks} ticks, {st.frames_in} frames, reasons {st.reasons}",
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
