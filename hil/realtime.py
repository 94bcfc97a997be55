"""``cpsnav sim --realtime``: the closed loop in real time over a pty to a ``cpsnav emulate`` child.

The lockstep run (:mod:`hil.lockstep`) moves bytes on one simulated clock inside one process;
this runs the same pieces on the wall clock across a process boundary:

* ``python -m cpsnav emulate --pty --truth FILE [--world WORLD] --model MODEL`` is started as a
  child process (own session, so a terminal Ctrl-C reaches only us and we stop the robot first;
  on Linux it also gets SIGTERM if we die). Its first stdout line names the pty (read with a
  deadline); its truth file gets one JSON line per SIP cycle (100 ms) with the emulator's true
  pose on ``CLOCK_MONOTONIC``.
* the real driver, :func:`p2os.connect`, opens that pty; odometry is reset to the world start
  pose and the motors are enabled, as in lockstep.
* the real-time runner (:class:`cpsnav.runtime.RealtimeLoop`, as in ``cpsnav run``) ticks at
  ``loop.rate_hz`` on ``time.monotonic``; its depth source (:class:`TruthCameraSource`) tails the
  truth file and renders the synthetic camera at the newest true pose, extrapolated (constant
  v, ω, at most :data:`MAX_EXTRAPOLATION_S`) from the truth stamp to the render time.
* collisions, clearance, distance, goal and bounds are judged on the truth lines themselves
  (the emulator's exact poses); a collision, the goal or leaving the bounds ends the run as in
  lockstep (``sim.stop_on_collision`` / ``sim.stop_at_goal``).

Every exit path (end, collision, exception, Ctrl-C) stops the robot through the driver
(``RealtimeLoop`` stops it, ``Robot.close`` sends zero velocity, ENABLE 0, CLOSE), waits for a
truth line showing the wheels at rest, then ends the child (SIGINT, wait, SIGKILL as the last
resort) and removes the temporary directory. The result is a :class:`hil.lockstep.SimSummary`
with the lockstep keys; ``sim_time_s`` is the loop's real duration, ``bytes_to_robot`` and
``bytes_from_robot`` are -1 (the pyserial port is not instrumented).
"""

from __future__ import annotations

import json
import math
import os
import selectors
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

from cpsnav.config import CpsnavConfig
from cpsnav.depth import DepthFrame
from cpsnav import signals
from cpsnav.runtime import RealtimeLoop, Referee, RunInfo, TruePose, build_stack, stop_on_signals
from hil.lockstep import SimFault, SimSummary, make_camera, make_ground, resolve_world, run_seconds

__all__ = ["run_realtime", "EmulatorProcess", "TruthTail", "TruthCameraSource", "TruthMonitor",
           "MAX_EXTRAPOLATION_S"]

MAX_EXTRAPOLATION_S = 0.25      # never extrapolate the true pose further than this past a truth line
STARTUP_TIMEOUT_S = 15.0        # child start to its `listening pty` line
STOP_TIMEOUT_S = 3.0            # SIGINT to exit before SIGKILL
REST_TIMEOUT_S = 2.0            # robot closed to a truth line at rest


# ------------------------------------------------------------------------------- the child
def _child_setup() -> None:  # runs in the child between fork and exec
    os.setsid()
    if hasattr(signal, "pthread_sigmask"):  # the mask survives exec: SIGINT is how we stop it
        signal.pthread_sigmask(signal.SIG_UNBLOCK, set(signals.TERMINATING))
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except Exception:  # noqa: BLE001 - not Linux: the finally clauses still end the child
        pass


class EmulatorProcess:
    """``cpsnav emulate --pty --truth FILE`` as a child process (a context manager).

    ``start()`` returns the pty path from the child's first stdout line or raises
    :class:`SimFault` (with the child's last stderr line) if it exits or stays silent past
    ``startup_timeout_s``. ``stop()`` (idempotent): SIGINT, wait ``stop_timeout_s``, SIGKILL,
    then the truth file is copied to ``truth_out`` (if given) and the temporary directory
    (truth and stderr files) is removed."""

    def __init__(self, world_file: str | None = None, model: str = "p3dx-sh", *,
                 startup_timeout_s: float = STARTUP_TIMEOUT_S, stop_timeout_s: float = STOP_TIMEOUT_S,
                 extra_args: tuple[str, ...] = (), truth_out: str | Path | None = None):
        self.world_file = world_file
        self.truth_out = truth_out
        self.model = model
        self.startup_timeout_s = float(startup_timeout_s)
        self.stop_timeout_s = float(stop_timeout_s)
        self.extra_args = tuple(extra_args)
        self.tmpdir: str | None = None
        self.truth_path: str | None = None
        self.pty_path: str | None = None
        self.proc: subprocess.Popen | None = None
        self.returncode: int | None = None
        self.killed = False
        self._stderr = None

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", "cpsnav", "emulate", "--pty", "--truth", str(self.truth_path),
               "--model", self.model]
        if self.world_file is not None:
            cmd += ["--world", str(self.world_file)]
        return cmd + list(self.extra_args)

    def start(self) -> str:
        try:
            self.tmpdir = tempfile.mkdtemp(prefix="cpsnav-rt-")
            self.truth_path = os.path.join(self.tmpdir, "truth.jsonl")
            Path(self.truth_path).touch()
            self._stderr = open(os.path.join(self.tmpdir, "emulate.stderr"), "w+b")
            repo = str(Path(__file__).resolve().parents[1])
            env = {**os.environ, "PYTHONUNBUFFERED": "1",
                   "PYTHONPATH": repo + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else "")}
            # a Ctrl-C (TERM, HUP, QUIT) inside Popen would leave a child we hold no handle to: defer it until
            # self.proc is set (the finally below then ends the child)
            block = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
            if block:
                old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(signals.TERMINATING))
            try:
                self.proc = subprocess.Popen(self.command(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                             stderr=self._stderr, env=env, bufsize=0, preexec_fn=_child_setup)
            finally:
                if block:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            self.pty_path = self._read_pty_line()
            return self.pty_path
        except BaseException:
            self.stop()
            raise

    def _read_pty_line(self) -> str:
        assert self.proc is not None and self.proc.stdout is not None
        out = self.proc.stdout
        deadline = time.monotonic() + self.startup_timeout_s
        buf = b""
        with selectors.DefaultSelector() as sel:
            sel.register(out, selectors.EVENT_READ)
            while b"\n" not in buf:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SimFault(f"cpsnav emulate printed no pty within {self.startup_timeout_s:g} s"
                                   f"{self._stderr_tail()}")
                if not sel.select(left):
                    continue
                chunk = os.read(out.fileno(), 4096)
                if not chunk:  # EOF: the child exited
                    self.proc.wait(timeout=self.stop_timeout_s)
                    raise SimFault(f"cpsnav emulate exited with status {self.proc.returncode} before "
                                   f"listening{self._stderr_tail()}")
                buf += chunk
        line = buf.split(b"\n", 1)[0].decode("utf-8", "replace").strip()
        prefix = "listening pty "
        if not line.startswith(prefix) or not line[len(prefix):].strip():
            raise SimFault(f"cpsnav emulate: unexpected first line {line!r}")
        return line[len(prefix):].strip()

    def _stderr_tail(self) -> str:
        f = self._stderr
        if f is None:
            return ""
        try:
            f.flush()
            f.seek(0)
            lines = [ln for ln in f.read().decode("utf-8", "replace").splitlines() if ln.strip()]
        except (OSError, ValueError):
            return ""
        return f": {lines[-1].strip()}" if lines else ""

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> int | None:
        """End the child (SIGINT, wait, SIGKILL) and remove the temporary files. Idempotent."""
        proc = self.proc
        try:
            if proc is not None and self.returncode is None:
                try:
                    if proc.poll() is None:
                        proc.send_signal(signal.SIGINT)
                        try:
                            proc.wait(timeout=self.stop_timeout_s)
                        except subprocess.TimeoutExpired:
                            self.killed = True
                            proc.kill()
                            proc.wait(timeout=self.stop_timeout_s)
                finally:
                    if proc.stdout is not None:
                        proc.stdout.close()
                self.returncode = proc.returncode
        finally:
            if self._stderr is not None:
                self._stderr.close()
                self._stderr = None
            if self.tmpdir is not None:
                if self.truth_out is not None and self.truth_path and os.path.exists(self.truth_path):
                    try:
                        shutil.copyfile(self.truth_path, self.truth_out)
                    except OSError:
                        pass
                shutil.rmtree(self.tmpdir, ignore_errors=True)
                self.tmpdir = None
        return self.returncode

    def __enter__(self) -> "EmulatorProcess":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# ------------------------------------------------------------------------------- truth
class TruthTail:
    """Reads the complete JSON lines appended to a truth file since the last :meth:`poll`.

    ``origin`` (x, y, θ): the world pose of the emulator's frame (used when the emulator runs
    without the world and starts at its own origin). Thread-safe."""

    def __init__(self, path: str, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        self.path = path
        self.origin = tuple(float(v) for v in origin)
        self._f = open(path, "rb")
        self._partial = b""
        self._lock = threading.Lock()
        self.latest: dict | None = None
        self.lines = 0

    def _to_world(self, d: dict) -> dict:
        ox, oy, oth = self.origin
        if ox == 0.0 and oy == 0.0 and oth == 0.0:
            return d
        c, s = math.cos(oth), math.sin(oth)
        x, y = float(d["x_m"]), float(d["y_m"])
        th = math.atan2(math.sin(float(d["theta_rad"]) + oth), math.cos(float(d["theta_rad"]) + oth))
        return {**d, "x_m": ox + c * x - s * y, "y_m": oy + s * x + c * y, "theta_rad": th}

    def poll(self) -> list[dict]:
        with self._lock:
            if self._f.closed:
                return []
            data = self._f.read()
            if not data:
                return []
            data = self._partial + data
            *complete, self._partial = data.split(b"\n")
            out = []
            for raw in complete:
                if not raw.strip():
                    continue
                try:
                    d = json.loads(raw)
                    d = self._to_world(d)
                    float(d["t"]), float(d["x_m"]), float(d["y_m"]), float(d["theta_rad"])
                except (ValueError, KeyError, TypeError) as exc:
                    raise SimFault(f"truth file {self.path}: bad line {raw[:80]!r} ({exc})") from None
                out.append(d)
            if out:
                self.latest = out[-1]
                self.lines += len(out)
            return out

    def pose_at(self, now: float) -> tuple[float, float, float] | None:
        """The newest true pose, extrapolated with its (v, ω) to ``now`` (at most
        :data:`MAX_EXTRAPOLATION_S`)."""
        d = self.latest
        if d is None:
            return None
        x, y, th = float(d["x_m"]), float(d["y_m"]), float(d["theta_rad"])
        dt = min(max(0.0, now - float(d["t"])), MAX_EXTRAPOLATION_S)
        if dt > 0.0 and (d.get("v_mps") or d.get("omega_radps")):
            from cpsnav.control import integrate_unicycle

            x, y, th = integrate_unicycle(x, y, th, float(d.get("v_mps") or 0.0),
                                          float(d.get("omega_radps") or 0.0), dt)
        return x, y, th

    def close(self) -> None:
        with self._lock:
            self._f.close()


class TruthMonitor(Referee):
    """The world's :class:`cpsnav.runtime.Referee` fed with truth lines: only lines stamped in
    [t_start, t_end] count (times relative to ``t_start``). ``on_end(reason)`` is called once
    when the run must end (``collision``, ``goal``, ``left_bounds``)."""

    def __init__(self, world: Any, config: CpsnavConfig, on_end: Callable[[str], None] | None = None):
        g, b = world.goal, world.bounds
        super().__init__(clearance=world.clearance, radius_m=config.sim.robot_radius_m,
                         goal=None if g is None else (g.x_m, g.y_m), goal_radius_m=0.0 if g is None else g.radius_m,
                         inside=None if b is None else b.contains, stop_on_collision=config.sim.stop_on_collision,
                         stop_at_goal=config.sim.stop_at_goal)
        self.world = world
        self.radius = self.radius_m
        self.on_end = on_end
        self.t_start: float | None = None
        self.t_end: float | None = None
        self.track: list[tuple[float, float, float]] = []   # (t_rel, x, y): the navigation metrics

    def feed(self, lines: list[dict]) -> None:
        for d in lines:
            t = float(d["t"])
            if self.t_start is None or t < self.t_start or (self.t_end is not None and t > self.t_end):
                continue
            x, y = float(d["x_m"]), float(d["y_m"])
            self.track.append((t - self.t_start, x, y))
            self.observe(t - self.t_start, x, y, float(d.get("omega_radps") or 0.0))


class TruthCameraSource:
    """A :class:`cpsnav.depth.DepthSource`: at ``fps`` (paced on ``time.monotonic``, woken early
    by ``close``) it polls the truth file, feeds the monitor and renders the camera at the true
    pose extrapolated to the render time (frames are stamped with that time)."""

    def __init__(self, camera: Any, tail: TruthTail, monitor: TruthMonitor, fps: float,
                 clock: Callable[[], float] = time.monotonic):
        self.camera = camera
        self.tail = tail
        self.monitor = monitor
        self.period = 1.0 / float(fps)
        self.clock = clock
        self._closed = threading.Event()
        self._next: float | None = None
        self.seq = 0

    def read(self) -> DepthFrame | None:
        if self._next is None:
            self._next = self.clock()
        while True:
            now = self.clock()
            if self._closed.is_set():
                return None
            if now < self._next:
                self._closed.wait(self._next - now)
                continue
            self._next = max(self._next + self.period, now - self.period)
            self.monitor.feed(self.tail.poll())
            pose = self.tail.pose_at(now)
            if pose is None:      # no truth line yet: nothing to render from
                continue
            f = self.camera.render(pose, stamp_s=now, seq=self.seq)
            self.seq += 1
            return f

    def close(self) -> None:
        self._closed.set()

    def __enter__(self) -> "TruthCameraSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ------------------------------------------------------------------------------- the run
def _await_rest(tail: TruthTail, emu: EmulatorProcess, timeout_s: float = REST_TIMEOUT_S) -> bool:
    """After the robot was closed: wait for a truth line, stamped after now, with the wheels at
    rest (v = ω = 0). False on timeout or if the child is gone."""
    t_closed = time.monotonic()
    deadline = t_closed + timeout_s
    waiter = threading.Event()
    while True:
        tail.poll()
        d = tail.latest
        if d is not None and float(d["t"]) >= t_closed and d.get("v_mps") == 0 and d.get("omega_radps") == 0:
            return True
        if time.monotonic() >= deadline or not emu.alive():
            return False
        waiter.wait(0.02)  # polling a file the child appends to every 100 ms


def _world_file(world: Any) -> str | None:
    src = getattr(world, "source", None)
    if src and Path(src).is_file():
        return str(Path(src).resolve())
    return None


def run_realtime(config: CpsnavConfig | None = None, world: Any = None, *, seconds: float | None = None,
                 seed: int | None = None, record: Any = None, loss_labels: tuple = (None, None),
                 startup_timeout_s: float = STARTUP_TIMEOUT_S, handle_sigint: bool = True,
                 truth_out: str | Path | None = None, on_started: Callable[[EmulatorProcess], None] | None = None,
                 sinks: tuple = (), lost_link_s: float | None = None) -> SimSummary:
    """One real-time run against a ``cpsnav emulate --pty`` child (see the module docstring).

    ``record``: a path (a new :class:`cpsnav.record.Recorder`) or a recorder. ``handle_sigint``
    (main thread only): the first Ctrl-C ends the run cleanly (``end_reason`` ``interrupted``),
    a second raises KeyboardInterrupt (the robot is still stopped, the child still ended).
    ``truth_out``: keep a copy of the emulator's truth file there. ``on_started(emulator)`` is
    called once the child is listening (tests). ``sinks``: more tick observers (the live view).
    ``lost_link_s``: the driver's lost-link limit (None: its default)."""
    import p2os

    wall0 = time.perf_counter()
    cfg = config or CpsnavConfig()
    w = resolve_world(world, cfg)
    seed = cfg.sim.seed if seed is None else int(seed)
    seconds = run_seconds(seconds, w, cfg)
    start = w.robot
    start_pose = (start.x_m, start.y_m, start.theta_rad) if start is not None else (0.0, 0.0, 0.0)
    wfile = _world_file(w)
    camera = make_camera(cfg, w, seed)
    loop = build_stack(cfg, ground=make_ground(camera), intrinsics=camera.intrinsics, seed=seed)

    rec = None
    own_rec = False
    from hil.warm import warm_kernels

    warm_kernels(cfg)   # before the link exists: a compiling kernel holds the GIL for seconds
    emu = EmulatorProcess(wfile, cfg.robot_model, startup_timeout_s=startup_timeout_s, truth_out=truth_out)
    tail = None
    robot = None
    rt = None
    why = "time"
    robot_stopped = False
    final = None
    t_run0 = t_run1 = None
    try:
        pty_path = emu.start()
        if on_started is not None:
            on_started(emu)
        # without --world the emulator starts at its own origin: map its frame onto the world
        tail = TruthTail(emu.truth_path, origin=(0.0, 0.0, 0.0) if wfile else start_pose)
        monitor = TruthMonitor(w, cfg)
        robot = p2os.connect(pty_path, lease_s=cfg.loop.lease_s,
                             **({} if lost_link_s is None else {"lost_link_s": lost_link_s}))
        with robot:
            robot.reset_odometry(*start_pose)
            if record is not None:
                if hasattr(record, "write_diagnostics"):
                    rec = record
                else:
                    from cpsnav.record import Recorder

                    rec, own_rec = Recorder(record), True
            robot.enable()
            source = TruthCameraSource(camera, tail, monitor, cfg.loop.rate_hz)
            if w.goal is not None:  # odometry starts at the world start pose: the goal bias
                loop.set_goal((w.goal.x_m, w.goal.y_m))
            info = RunInfo(0.0, cfg, seed, w.name, start_pose, extra={"realtime": True})

            def truth(tail=tail):   # the newest truth line, extrapolated to now (the live view's true pose)
                p = tail.pose_at(time.monotonic())
                d = tail.latest   # the line p came from, or a newer one
                return None if p is None else TruePose(*p, float(d.get("v_mps") or 0.0),
                                                       float(d.get("omega_radps") or 0.0))

            omegas = _OmegaSink()   # commanded ω for the reversal metric (the truth tail has the path)
            rt = RealtimeLoop(cfg, robot, source, loop, rec, None, info=info,  # the monitor ends the run
                              sinks=(omegas, *sinks), truth=truth)
            monitor.on_end = lambda reason: rt.stop_requested.set()

            def first_signal():
                if monitor.end_reason is None:
                    monitor.end_reason = "interrupted"

            sig = stop_on_signals(rt.stop_requested, on_first=first_signal) if handle_sigint else None
            monitor.t_start = t_run0 = time.monotonic()
            try:
                if sig is not None:
                    with sig:
                        why = rt.run(seconds)
                else:
                    why = rt.run(seconds)
            finally:
                t_run1 = time.monotonic()
                monitor.t_end = t_run1
                source.close()
                monitor.feed(tail.poll())
    finally:
        with signals.cooperative():  # no signal cuts the stop, the rest wait or the child's end short
            try:
                if robot is not None:
                    robot.close()  # idempotent; the with-block already did it on a normal exit
                if robot is not None and tail is not None:
                    robot_stopped = _await_rest(tail, emu)
                    final = tail.latest
            finally:
                try:
                    emu.stop()
                finally:
                    if tail is not None:
                        tail.close()
                    if own_rec and rec is not None:
                        rec.close()

    end_reason = monitor.end_reason or ("interrupted" if why == "interrupted" else why)
    st = loop.stats
    n = monitor.samples

    def r(v):
        if v is None or not math.isfinite(v):
            return v
        return round(float(v), 6)

    fp = (r(float(final["x_m"])), r(float(final["y_m"])), r(float(final["theta_rad"]))) if final else start_pose
    nav = _nav_metrics(w, cfg, start_pose, monitor, omegas if rt is not None else None)
    return SimSummary(
        world=w.name, guidance_mode=cfg.guidance.mode, control_law=cfg.control.law, seed=seed,
        collided=monitor.collided, collision_time_s=r(monitor.collision_t), min_clearance_m=r(monitor.min_clearance),
        distance_m=r(monitor.distance), sim_time_s=r((t_run1 or 0.0) - (t_run0 or 0.0)),
        wall_time_s=round(time.perf_counter() - wall0, 3),
        mean_abs_omega=r(monitor.abs_omega_sum / n if n else 0.0),
        commands_lost=st.commands_lost, frames_lost=st.frames_lost, reached_goal=monitor.reached,
        goal_time_s=r(monitor.goal_t), end_reason=end_reason, ticks=rt.ticks if rt is not None else 0,
        stale_ticks=st.stale_ticks, gap_stops=st.gap_stops, robot_stopped=robot_stopped, final_pose=fp,
        bytes_to_robot=-1, bytes_from_robot=-1, loss_cmd=loss_labels[0], loss_sensor=loss_labels[1],
        **nav,
    )


class _OmegaSink:
    """Commanded turn rates, per tick, with the tick times (seconds since the first tick)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.w: list[float] = []

    def on_tick(self, rec: Any) -> None:
        self.t.append(float(rec.t_rel))
        self.w.append(float(rec.decision.omega_radps) if rec.decision is not None else math.nan)


def _nav_metrics(w: Any, cfg: CpsnavConfig, start_pose: tuple, monitor: TruthMonitor, omegas: Any) -> dict:
    """hil.metrics for a real-time run: the path from the truth tail, ω reversals from the
    commanded turn rates (both timed on the monotonic clock, from the run start)."""
    from dataclasses import replace

    from hil.metrics import nav_metrics, omega_chatter, omega_reversals, world_goal_field

    tr = [(0.0, start_pose[0], start_pose[1])] + list(monitor.track)
    t, x, y = (list(c) for c in zip(*tr))
    from hil.metrics import TARGETS

    field = world_goal_field(w, cfg.sim.robot_radius_m)
    field_clear = world_goal_field(w, round(cfg.sim.robot_radius_m + TARGETS.min_clearance_m, 6)) if field else None
    m = nav_metrics(t, x, y, [], field=field, field_clear=field_clear, start=start_pose[:2],
                    reached_goal=monitor.reached, goal_time_s=monitor.goal_t, collided=monitor.collided)
    if omegas is not None and len(omegas.t) >= 2:
        n = omega_reversals(omegas.w)
        nch = omega_chatter(omegas.t, omegas.w)
        dur = omegas.t[-1] - omegas.t[0]
        per_min = (lambda k: round(k / (dur / 60.0), 4) if dur > 0 else 0.0)
        m = replace(m, omega_reversals=n, omega_reversals_per_min=per_min(n), omega_chatter_per_min=per_min(nch))
    return m.nav_fields()
