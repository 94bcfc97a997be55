"""The runtime layer: one runner that ``cpsnav sim``, ``sim --realtime``, ``run`` and ``replay``
configure differently (docs/loop.md, "The runner").

Pieces (each replaceable; the simulator injects its world-specific parts from ``hil``):

- **stack** — :func:`build_stack`: guidance, controller, collision guard and channels inside one
  :class:`cpsnav.loop.Loop` (sans-I/O, one ``tick(now, frame, odometry)``).
- **driver adapter** — what the runner commands and reads odometry from:
  :class:`ConnectionDriver` (a sans-I/O ``p2os.connection.Connection`` plus a byte pump that
  advances the robot side on the run's clock: lockstep), :class:`RobotDriver` (a threaded
  ``p2os.Robot``: the real robot, or ``cpsnav emulate`` over a pty) and :class:`ReplayDriver`
  (the recorded odometry; commands go nowhere).
- **frames** — ``frames(t, k, truth) -> DepthFrame | None``: :class:`LatestFrame` (newest frame of
  a :class:`cpsnav.depth.DepthSource` read by its own thread), a synthetic camera rendering the true
  pose (hil), or the recorded frames (replay).
- **clock** — :class:`SimClock` (t0 + k·period on a simulated clock), :class:`WallClock`
  (``time.monotonic`` paced at the loop rate, woken early by a stop), or the recorded tick times.
- **referee** — :class:`Referee`: collision (injected ``clearance(x, y)``), goal, bounds (injected
  ``inside(x, y)``) and the per-run statistics (clearance, distance, mean |ω|), judged on true
  poses in simulation or on odometry on a robot. The first end condition ends the run.
- **sinks** — anything with ``on_tick(TickRecord)`` (optionally ``on_start(RunInfo)`` and
  ``on_end(RunOutcome)``): the recorder (:class:`RecordingSink`), the lockstep trace, metrics,
  live views. A :class:`TickRecord` is the typed record of one tick.
- **SIGINT** — :func:`stop_on_signals`: the first Ctrl-C asks the runner to stop (the robot is
  then commanded to zero by the driver adapter), a second one raises KeyboardInterrupt (still
  stopping the robot through the ``finally`` paths).

Every exit of :meth:`Runner.run` (end, stop request, exception, Ctrl-C) calls
``driver.stop_safely()`` before it returns or re-raises.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Callable, Iterable, Iterator, Protocol

import numpy as np

from cpsnav.config import CpsnavConfig
from cpsnav.loop import Decision, apply_decision

__all__ = [
    "TickRecord", "TruePose", "RunInfo", "RunOutcome", "TickSink", "Runner", "Referee", "build_stack",
    "ground_from_floor", "ConnectionDriver", "RobotDriver", "ReplayDriver", "LatestFrame", "SimClock",
    "WallClock", "RecordingSink", "stop_on_signals", "read_ticks", "RecordedTick", "Recording", "RealtimeLoop",
    "StatusSink", "status_line", "replay_recording",
]


# ------------------------------------------------------------------------------- records
@dataclass(frozen=True)
class TruePose:
    """The robot's true pose and velocity (simulation only), world frame, SI units."""

    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float = 0.0
    omega_radps: float = 0.0


@dataclass(frozen=True)
class TickRecord:
    """One tick as every sink sees it.

    ``t``: the tick time on the run's clock (exact); ``t_rel``: seconds since the first tick's
    origin; ``k``: tick number (1-based); ``frame``: the depth frame the loop got this tick (None:
    no new frame); ``odometry``: the driver odometry sample the loop saw (None before the first
    SIP); ``decision``: the loop's :class:`cpsnav.loop.Decision` (None if the loop did not tick:
    the lockstep ``hang_at_s`` fault); ``command``: the (v, ω) in effect at the robot after the
    tick; ``truth``: the true pose in simulation (None on a robot and in replay);
    ``clearance_m``: the referee's clearance at the true pose minus the robot radius (None
    without a world); ``frames_lost`` / ``commands_lost``: the links' loss counters so far."""

    t: float
    t_rel: float
    k: int
    frame: Any
    odometry: Any
    decision: Any
    command: tuple[float, float] | None
    truth: TruePose | None = None
    clearance_m: float | None = None
    frames_lost: int = 0
    commands_lost: int = 0


@dataclass(frozen=True)
class RunInfo:
    """What a sink learns when the run starts (after the robot is connected and enabled)."""

    t: float
    config: CpsnavConfig
    seed: int
    world: str | None
    start_pose: tuple[float, float, float]
    goal: tuple[float, float] | None = None         # odometry frame
    goal_radius_m: float | None = None
    ground: Any = None                              # cpsnav.guidance.GroundModel or None
    extra: dict = field(default_factory=dict)       # written into the recording's config record


@dataclass
class RunOutcome:
    """How a run ended: ``end_reason`` (``time``, ``interrupted``, ``goal``, ``collision``,
    ``left_bounds``, ``depth source ended``, ...), tick count and times, the referee."""

    end_reason: str
    ticks: int
    t_first: float | None
    t_last: float | None
    referee: "Referee | None"
    robot_stopped: bool = False


class TickSink(Protocol):
    """A per-tick observer. ``on_start`` / ``on_end`` are optional."""

    def on_tick(self, rec: TickRecord) -> None: ...


# ------------------------------------------------------------------------------- the stack
def build_stack(config: CpsnavConfig, *, ground: Any = None, intrinsics: Any = None, seed: int | None = None,
                guidance: Any = None, channels: Any = None):
    """A :class:`cpsnav.loop.Loop` with the config's guidance, controller, guard and channels."""
    from cpsnav.control import SlidingModeController
    from cpsnav.guidance import Guidance
    from cpsnav.loop import Channels, Loop

    g = guidance if guidance is not None else Guidance(config.guidance, intrinsics=intrinsics, ground=ground)
    ctl = SlidingModeController(config.control)
    ch = channels if channels is not None else Channels.from_config(config, seed=seed)
    return Loop(config, g, ctl, ch)


def ground_from_floor(floor_depth_m: np.ndarray, min_range_m: float, max_range_m: float):
    """A ground model from a floor depth image (metres, NaN = none), kept within the range."""
    from cpsnav.guidance import GroundModel

    fd = np.asarray(floor_depth_m).astype(np.float32)
    with np.errstate(invalid="ignore"):
        fd[~((fd >= min_range_m) & (fd <= max_range_m))] = np.nan
    return GroundModel(fd)


# ------------------------------------------------------------------------------- referee
class Referee:
    """Judges a run on poses: collision (``clearance(x, y)`` minus ``radius_m`` below 0), goal
    (within ``goal_radius_m`` of ``goal``), leaving the bounds (``inside(x, y)`` false), plus the
    minimum clearance, the distance travelled and the mean |ω|. World-specific functions are
    injected (hil passes ``World.clearance`` / ``World.bounds.contains``); without them only the
    goal is judged (``cpsnav run --goal`` on odometry).

    :meth:`observe` takes one pose sample (seconds since the start) and returns the clearance;
    ``end_reason`` is set once, by the first of ``collision`` (if ``stop_on_collision``),
    ``goal`` (if ``stop_at_goal``) and ``left_bounds``. Thread-safe."""

    def __init__(self, *, clearance: Callable | None = None, radius_m: float = 0.0,
                 goal: tuple[float, float] | None = None, goal_radius_m: float = 0.0,
                 inside: Callable | None = None, stop_on_collision: bool = True, stop_at_goal: bool = True,
                 goal_reason: str = "goal"):
        self.clearance = clearance
        self.radius_m = float(radius_m)
        self.goal = goal
        self.goal_radius_m = float(goal_radius_m)
        self.inside = inside
        self.stop_on_collision = stop_on_collision
        self.stop_at_goal = stop_at_goal
        self.goal_reason = goal_reason
        self.collided = False
        self.collision_t: float | None = None
        self.reached = False
        self.goal_t: float | None = None
        self.end_reason: str | None = None
        self.min_clearance = math.inf
        self.distance = 0.0
        self.abs_omega_sum = 0.0
        self.samples = 0
        self.last_goal_distance: float | None = None
        self._last_xy: tuple[float, float] | None = None
        self._lock = threading.Lock()
        self.on_end: Callable[[str], None] | None = None

    def _end(self, reason: str) -> None:
        if self.end_reason is None:
            self.end_reason = reason
            if self.on_end is not None:
                self.on_end(reason)

    def observe(self, t_rel: float, x: float, y: float, omega: float = 0.0) -> float | None:
        with self._lock:
            clear = None
            if self.clearance is not None:
                clear = float(self.clearance(x, y)) - self.radius_m
                if clear < self.min_clearance:
                    self.min_clearance = clear
            if self._last_xy is not None:
                self.distance += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
            self._last_xy = (x, y)
            self.abs_omega_sum += abs(omega)
            self.samples += 1
            if clear is not None and clear < 0.0 and not self.collided:
                self.collided, self.collision_t = True, t_rel
                if self.stop_on_collision:
                    self._end("collision")
                    return clear
            g = self.goal
            if g is not None:
                dist = math.hypot(x - g[0], y - g[1])
                self.last_goal_distance = dist
                if not self.reached and dist <= self.goal_radius_m:
                    self.reached, self.goal_t = True, t_rel
                    if self.stop_at_goal:
                        self._end(self.goal_reason)
                        return clear
            if self.inside is not None and not bool(self.inside(x, y)):
                self._end("left_bounds")
            return clear

    @property
    def mean_abs_omega(self) -> float:
        return self.abs_omega_sum / self.samples if self.samples else 0.0


# ------------------------------------------------------------------------------- drivers
@dataclass(eq=False)
class ConnectionDriver:
    """A sans-I/O driver connection plus a byte pump (``advance(t)``, ``flush_driver(t)``) that
    moves the robot side on the run's clock. ``on_events(events)`` may raise to end the run
    (a lost link). Used by the lockstep simulator."""

    conn: Any
    pump: Any
    lease_s: float
    on_events: Callable | None = None
    stopped: Callable[[], bool] | None = None
    step_s: float = 0.01
    t: float = 0.0

    @property
    def odometry(self):
        return self.conn.odometry

    def _events(self) -> None:
        evs = self.conn.events()
        if self.on_events is not None:
            self.on_events(evs)

    def advance(self, t: float) -> None:
        self.t = t
        self.pump.advance(t)
        self._events()

    def pump_until(self, cond: Callable[[], bool], t_max: float) -> bool:
        while self.t < t_max:
            self.t = round(self.t + self.step_s, 9)
            self.pump.advance(self.t)
            self._events()
            if cond():
                return True
        return cond()

    def apply(self, d: Any, t: float) -> None:
        apply_decision(self.conn, d, t, self.lease_s)
        self.pump.flush_driver(t)

    def stop_safely(self, max_wait_s: float = 2.0) -> bool:
        """STOP through the protocol and pump until ``stopped()`` (the robot side at rest)."""
        try:
            self.conn.stop(self.t)
            self.pump.flush_driver(self.t)
        except Exception:  # noqa: BLE001 - the connection may be in any state after a fault
            pass
        if self.stopped is None:
            return False
        t_end = self.t + max_wait_s
        while self.t < t_end and not self.stopped():
            self.t = round(self.t + self.step_s, 9)
            self.pump.advance(self.t)
            self.conn.events()
        return self.stopped()

    def close(self) -> None:
        self.conn.close(self.t)
        self.pump.flush_driver(self.t)
        self.pump.advance(self.t + 0.05)


class RobotDriver:
    """A threaded ``p2os.Robot`` (its own I/O thread and clock, ``time.monotonic``)."""

    def __init__(self, robot: Any, lease_s: float):
        self.robot = robot
        self.lease_s = lease_s

    @property
    def odometry(self):
        return self.robot.odometry

    def advance(self, t: float) -> None:
        pass

    def apply(self, d: Any, t: float) -> None:
        if d.stop:
            self.robot.stop()
        elif d.deliver:
            self.robot.command(d.v_mps, d.omega_radps, lease_s=self.lease_s)

    def stop_safely(self) -> bool:
        self.robot.stop()
        return True


class ReplayDriver:
    """Replay: the odometry is the recorded sample of each tick (set by the replay frames
    function); commands go nowhere (the runner's sinks compare them with the recording)."""

    def __init__(self) -> None:
        self.odometry = None

    def advance(self, t: float) -> None:
        pass

    def apply(self, d: Any, t: float) -> None:
        pass

    def stop_safely(self) -> bool:
        return True


# ------------------------------------------------------------------------------- frames
class LatestFrame:
    """Reads a depth source on its own thread and keeps only the newest frame; records the end
    of the source or an error (re-raised by :meth:`__call__` in the loop thread)."""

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

    def __call__(self, t: float, k: int, truth: Any):
        if self.error is not None:
            raise self.error
        return self.take()

    def stop(self) -> None:
        self._stop.set()


# ------------------------------------------------------------------------------- clocks
class SimClock:
    """Ticks at ``t0 + k·period`` for k = 1 .. floor(seconds/period) on a simulated clock."""

    def __init__(self, t0: float, period_s: float, seconds: float):
        self.t0 = t0
        self.period_s = period_s
        self.k_end = int(math.floor(seconds / period_s + 1e-9))

    def __iter__(self) -> Iterator[float]:
        for k in range(1, self.k_end + 1):
            yield self.t0 + k * self.period_s


class WallClock:
    """Ticks on ``clock`` (``time.monotonic``) every ``period_s`` until ``seconds`` (None: no
    limit) or ``stop`` is set; no catch-up burst after a stall; ``ended()`` ends it early."""

    def __init__(self, period_s: float, seconds: float | None, stop: threading.Event,
                 clock: Callable[[], float] = time.monotonic, ended: Callable[[], str | None] | None = None):
        self.period_s = period_s
        self.seconds = seconds
        self.stop = stop
        self.clock = clock
        self.ended = ended
        self.t0 = clock()
        self.why: str | None = None

    def __iter__(self) -> Iterator[float]:
        next_t = self.t0
        while True:
            if self.stop.is_set():
                self.why = "interrupted"
                return
            now = self.clock()
            if self.seconds is not None and now - self.t0 >= self.seconds:
                self.why = "time"
                return
            why = self.ended() if self.ended is not None else None
            if why:
                self.why = why
                return
            if now < next_t:
                self.stop.wait(next_t - now)  # tick pacing, woken early by a stop
                continue
            next_t = max(next_t + self.period_s, now - self.period_s)
            yield now


# ------------------------------------------------------------------------------- the runner
@dataclass(eq=False)
class Runner:
    """One run: ``clock`` ticks, each tick ``driver.advance(t)``, the true pose (``truth()``,
    simulation), ``frames(t, k, truth)``, the loop tick, ``driver.apply``, the referee (on the
    true pose, or with ``judge_odometry`` on the odometry the loop saw), then every sink. The first
    end condition (referee, stop request, clock end) ends the run; the robot is stopped on every
    exit path. ``hang_at_s``: from then on the loop does not tick (the lockstep deadman test)."""

    stack: Any
    driver: Any
    frames: Callable
    clock: Iterable[float]
    _: KW_ONLY
    t0: float = 0.0
    referee: Referee | None = None
    sinks: list = field(default_factory=list)
    truth: Callable[[], TruePose | None] | None = None
    judge_odometry: bool = False
    stop: threading.Event = field(default_factory=threading.Event)
    hang_at_s: float | None = None
    ticks: int = field(default=0, init=False)
    last_decision: Any = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.sinks = list(self.sinks)
        if self.stop is None:
            self.stop = threading.Event()
        for s in self.sinks:  # optional hook: a sink that reads the stack's newest guidance output
            if hasattr(s, "bind_stack"):
                s.bind_stack(self.stack)

    def start(self, info: RunInfo) -> None:
        for s in self.sinks:
            if hasattr(s, "on_start"):
                s.on_start(info)

    def run(self) -> RunOutcome:
        st = self.stack.stats
        t_last = None
        t_first = None
        end = None
        ref = self.referee
        try:
            for t in self.clock:
                if t_first is None:
                    t_first = t
                t_last = t
                self.driver.advance(t)
                truth = self.truth() if self.truth is not None else None
                t_rel = t - self.t0
                od = self.driver.odometry
                if self.hang_at_s is not None and t_rel >= self.hang_at_s:
                    d = None  # the loop is hung: no tick, no command; the driver runs on
                    frame = None
                else:
                    frame = self.frames(t, self.ticks + 1, truth)
                    od = self.driver.odometry
                    d = self.stack.tick(t, frame, od)
                    self.driver.apply(d, t)
                    self.last_decision = d
                self.ticks += 1
                clear = None
                if ref is not None:
                    if truth is not None:
                        clear = ref.observe(t_rel, truth.x_m, truth.y_m, truth.omega_radps)
                    elif self.judge_odometry and od is not None:
                        ref.observe(t_rel, float(od.x_m), float(od.y_m), float(od.omega_radps))
                rec = TickRecord(t, t_rel, self.ticks, frame, od, d,
                                 None if d is None else (d.v_mps, d.omega_radps), truth, clear,
                                 st.frames_lost, st.commands_lost)
                for s in self.sinks:
                    s.on_tick(rec)
                if ref is not None and ref.end_reason is not None:
                    end = ref.end_reason
                    break
                if self.stop.is_set():
                    end = "interrupted"
                    break
            else:
                end = getattr(self.clock, "why", None) or "time"
            stopped = self.driver.stop_safely()
        except BaseException:
            try:
                self.driver.stop_safely()
            finally:
                raise
        if ref is not None and ref.end_reason is not None:
            end = ref.end_reason
        out = RunOutcome(end, self.ticks, t_first, t_last, ref, robot_stopped=bool(stopped))
        for s in self.sinks:
            if hasattr(s, "on_end"):
                s.on_end(out)
        return out


# ------------------------------------------------------------------------------- SIGINT
class stop_on_signals:
    """Context manager (main thread only; elsewhere a no-op): the first of ``signals`` sets
    ``stop`` (and calls ``on_first``), a second one raises KeyboardInterrupt. The previous
    handlers are restored on exit.

    Under the command line (:func:`cpsnav.signals.install` done) it is the CLI's one stop path
    instead: every terminating signal (INT, TERM, HUP, QUIT) calls ``on_first`` and sets
    ``stop``, and later ones are ignored (one clean stop; exit code 128 + signo)."""

    def __init__(self, stop: threading.Event, signals: Iterable[int] = (signal.SIGINT,),
                 on_first: Callable[[], None] | None = None):
        self.stop = stop
        self.signals = tuple(signals)
        self.on_first = on_first
        self._old: dict[int, Any] = {}

    def _handler(self, signum, frame):
        if self.stop.is_set():
            raise KeyboardInterrupt
        if self.on_first is not None:
            self.on_first()
        self.stop.set()

    def __enter__(self) -> "stop_on_signals":
        from cpsnav import signals as _signals

        self._coop = None
        if _signals.installed():
            cbs = ([self.on_first] if self.on_first is not None else []) + [self.stop.set]
            self._coop = _signals.cooperative(*cbs)
            self._coop.__enter__()
            return self
        if threading.current_thread() is threading.main_thread():
            for s in self.signals:
                try:
                    self._old[s] = signal.signal(s, self._handler)
                except (ValueError, OSError):  # pragma: no cover - not settable here
                    pass
        return self

    def __exit__(self, *exc) -> None:
        coop, self._coop = getattr(self, "_coop", None), None
        if coop is not None:
            coop.__exit__(*exc)
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()


# ------------------------------------------------------------------------------- recording
class RecordingSink:
    """Writes a self-contained recording that :func:`read_ticks` (and ``cpsnav replay``) reads
    back: a config record (effective config, seed, world, start pose, goal), the ground model
    (``/cpsnav/ground``), and per tick the depth (if new), the odometry (if new), the command
    (``/cmd_vel``), the desired command (``/cpsnav/cmd_desired``) and a tick record with the
    exact tick time, the odometry sample and which depth message (index, stamp) it used."""

    def __init__(self, recorder: Any, *, clock: Callable[[], float] | None = None):
        self.rec = recorder
        self.clock = clock
        self._frames = 0
        self._last_od_stamp = None

    def on_start(self, info: RunInfo) -> None:
        rec = self.rec
        t = info.t if self.clock is None else self.clock()
        rec.write_diagnostics(t, {"kind": "config", "config": info.config.to_dict(), "seed": info.seed,
                                  "world": info.world, "start_pose": list(info.start_pose),
                                  "goal": None if info.goal is None else list(info.goal), **info.extra})
        if info.ground is not None:
            rec.write_ground(t, info.ground.depth_m)
        rec.write_diagnostics(t, {"kind": "run", "goal": None if info.goal is None else list(info.goal),
                                  "goal_radius_m": info.goal_radius_m,
                                  "ground": None if info.ground is None else list(info.ground.shape)})

    def on_tick(self, r: TickRecord) -> None:
        from cpsnav.sources import rosmsg

        d = r.decision
        if d is None:
            return
        rec = self.rec
        frame, od, t = r.frame, r.odometry, r.t
        frame_rec = None
        if frame is not None:
            rec.write_depth(frame)
            frame_rec = {"frame_index": self._frames, "frame_stamp_ns": rosmsg.stamp_to_ns(frame.stamp_s)}
            self._frames += 1
        od_rec = None
        if od is not None:
            od_rec = {"stamp_s": od.stamp_s, "x_m": od.x_m, "y_m": od.y_m, "theta_rad": od.theta_rad,
                      "v_mps": od.v_mps, "omega_radps": od.omega_radps}
            seq = getattr(od, "seq", None)
            if seq is not None:   # the SIP's sonar echoes (the guard takes them once per seq)
                od_rec["seq"] = seq
                od_rec["sonars"] = [[int(i), float(r)] for i, r in getattr(od, "sonars", ())]
            if od.stamp_s != self._last_od_stamp:
                rec.write_odometry(od.stamp_s, od.x_m, od.y_m, od.theta_rad, od.v_mps, od.omega_radps)
                self._last_od_stamp = od.stamp_s
        rec.write_command(t, d.v_mps, d.omega_radps)
        dg = d.diagnostics
        if dg.track is not None:
            rec.write_command(t, dg.track.v_d_mps, dg.track.omega_d_radps, topic="/cpsnav/cmd_desired")
        rec.write_diagnostics(t, {"kind": "tick", "t_exact": t, "frame_seq": None if frame is None else frame.seq,
                                  **(frame_rec or {}), "odometry": od_rec, **d.to_dict(with_t=False)})


@dataclass(frozen=True)
class RecordedTick:
    """One tick read back from a recording: the exact time, the frame it used (None: none, or
    missing from a damaged recording — then ``frame_missing``), the odometry sample, the
    command it produced, the tick's decision as recorded, and the raw record."""

    t: float
    frame: Any
    odometry: Any
    command: tuple[float, float]
    frame_missing: bool = False
    raw: dict = field(default_factory=dict, compare=False)
    decision: Decision | None = field(default=None, compare=False)


@dataclass
class Recording:
    """What :func:`read_ticks` returns: the config record, the run record, the ground model
    (or None), the frames, and the ticks."""

    config_record: dict | None
    run_record: dict | None
    ground: Any
    frames: list
    ticks: list[RecordedTick]
    commands_in_bag: dict


def read_ticks(path: Any) -> Recording:
    """Read a recording made by :class:`RecordingSink` (or by older ``cpsnav sim``/``run``)."""
    from types import SimpleNamespace

    from cpsnav.errors import BagError
    from cpsnav.record import read_ground, read_recording
    from cpsnav.sources import rosmsg

    rec = read_recording(path)
    cfg_rec = run_rec = None
    raw_ticks = []
    for d in rec.diagnostics:
        kind = d.values.get("kind")
        if kind == "config" and cfg_rec is None:
            cfg_rec = d.values
        elif kind == "run" and run_rec is None:
            run_rec = d.values
        elif kind == "tick":
            raw_ticks.append(d.values)
    if not raw_ticks:
        raise BagError(f"{path}: no cpsnav tick records (/cpsnav/diagnostics): not a cpsnav sim/run recording")
    frames = list(rec.depth)
    g = read_ground(path)
    ground = None
    if g is not None:
        from cpsnav.guidance import GroundModel

        ground = GroundModel(g)
    # Which depth message each tick used: by its recorded index and stamp (the run's reader
    # thread drops frames, so source seq numbers have gaps); older lockstep recordings wrote one
    # depth message per tick that had a frame, so the k-th such tick used the k-th one.
    stamps = [rosmsg.stamp_to_ns(f.stamp_s) for f in frames]
    by_stamp: dict[int, int] = {}
    for i, ns in enumerate(stamps):
        by_stamp.setdefault(ns, i)
    ticks = []
    k = 0
    for tk in raw_ticks:
        frame = None
        missing = False
        if tk.get("frame_seq") is not None:
            idx = tk.get("frame_index")
            if idx is None:
                idx = k
            ns = tk.get("frame_stamp_ns")
            if ns is not None and not (0 <= idx < len(frames) and abs(stamps[idx] - int(ns)) <= 1000):
                idx = by_stamp.get(int(ns))  # salvaged bag with frames lost: find it by stamp
                if idx is None:  # ns -> s -> ns may be off by a few ns for epoch stamps
                    near = min(range(len(stamps)), key=lambda i: abs(stamps[i] - int(ns)), default=None)
                    idx = near if near is not None and abs(stamps[near] - int(ns)) <= 1000 else None
            frame = frames[idx] if idx is not None and 0 <= idx < len(frames) else None
            k += 1
            missing = frame is None
        od = tk.get("odometry")
        dec = Decision.from_dict(tk, t_s=float(tk["t_exact"]))
        ticks.append(RecordedTick(float(tk["t_exact"]), frame, SimpleNamespace(**od) if od else None,
                                  (float(tk["v"]), float(tk["omega"])), missing, tk, dec))
    commands = {round(c.stamp_s, 6): c for c in rec.commands.get("/cmd_vel", [])}
    return Recording(cfg_rec, run_rec, ground, frames, ticks, commands)


# ------------------------------------------------------------------------------- real time
#: default goal radius of ``cpsnav run --goal`` [m]
GOAL_RADIUS_M = 0.4
#: status line refresh interval on a terminal [s]
STATUS_TTY_S = 0.25


def status_line(rate: float, d: Any, od: Any, seen: dict | None = None, goal_m: float | None = None) -> str:
    """rate, v, ω, mode (loop state/guidance regime), nearest obstacle, battery[, goal distance].
    ``seen``: the newest guidance view (regime, nearest) for ticks without a new frame."""
    g = d.diagnostics.guidance
    seen = seen or {}
    near = g.min_obstacle_depth_m if g is not None else seen.get("near")
    regime = (g.regime if g is not None else seen.get("regime")) or "-"
    near_s = f"{near:.2f} m" if isinstance(near, (int, float)) and math.isfinite(near) else "none"
    batt = f"{od.battery_v:.1f} V" if od is not None and getattr(od, "battery_v", None) is not None else "-"
    line = (f"{rate:5.1f} Hz  v {d.v_mps:+.2f} m/s  ω {d.omega_radps:+.2f} rad/s  mode {d.reason}/{regime}"
            f"  nearest {near_s}  battery {batt}")
    if goal_m is not None:
        line += f"  goal {goal_m:.2f} m"
    return line


class StatusSink:
    """Calls ``show(line)`` at most every ``show.interval_s`` (default 0.25 s) with
    :func:`status_line`, and ``show(None)`` at the end."""

    def __init__(self, show: Callable[[str | None], None], goal_distance: Callable[[Any], float | None]):
        self.show = show
        self.goal_distance = goal_distance
        self.interval = float(getattr(show, "interval_s", STATUS_TTY_S))
        self._last: float | None = None
        self._rate_n = 0
        self._rate_t0: float | None = None
        self.rate = 0.0
        self._seen: dict = {}

    def on_tick(self, r: TickRecord) -> None:
        now, d = r.t, r.decision
        if self._rate_t0 is None:
            self._rate_t0 = now
        self._rate_n += 1
        if now - self._rate_t0 >= 1.0:
            self.rate, self._rate_n, self._rate_t0 = self._rate_n / (now - self._rate_t0), 0, now
        g = d.diagnostics.guidance
        if g is not None:  # guidance ran this tick: its view holds until the next frame
            self._seen = {"regime": g.regime, "near": g.min_obstacle_depth_m}
        if self._last is None or now - self._last >= self.interval:
            self._last = now
            self.show(status_line(self.rate, d, r.odometry, self._seen, self.goal_distance(r.odometry)))


@dataclass(eq=False)
class RealtimeLoop:
    """The real-time configuration of the runner: a threaded robot (``p2os.Robot``-like), a depth
    source read on its own thread, the loop ticked on ``clock`` at ``loop.rate_hz``.

    ``goal``: (x, y) in the odometry frame, handed to ``loop.set_goal``; the run ends with
    ``"goal reached"`` once the odometry is within ``goal_radius_m`` of it. ``status``: a
    callable taking a status line (or None at the end); its ``interval_s`` attribute (default
    0.25 s) sets how often it is called. ``recorder``: a :class:`cpsnav.record.Recorder`
    (recorded through :class:`RecordingSink`; ``info`` is the :class:`RunInfo` it gets).
    ``sinks``: more tick observers. ``truth()``: the true pose (simulation), in every tick record
    (the live view shows it; the goal is then judged on it). :meth:`run` stops the robot on every
    exit path."""

    config: Any
    robot: Any
    source: Any
    loop: Any
    recorder: Any = None
    status: Any = None
    clock: Callable[[], float] = time.monotonic
    _: KW_ONLY
    goal: tuple[float, float] | None = None
    goal_radius_m: float = GOAL_RADIUS_M
    sinks: list = field(default_factory=list)
    info: RunInfo | None = None
    truth: Callable[[], TruePose | None] | None = None
    stop_requested: threading.Event = field(default_factory=threading.Event, init=False)
    ticks: int = field(default=0, init=False)
    last_decision: Any = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.sinks = list(self.sinks)
        if not (math.isfinite(self.goal_radius_m) and self.goal_radius_m > 0):
            raise ValueError(f"goal radius must be a positive number, got {self.goal_radius_m!r}")
        self.goal_radius_m = float(self.goal_radius_m)
        if self.goal is not None:
            self.goal = (float(self.goal[0]), float(self.goal[1]))
            self.loop.set_goal(self.goal)

    def goal_distance(self, od: Any) -> float | None:
        if self.goal is None or od is None:
            return None
        return math.hypot(float(od.x_m) - self.goal[0], float(od.y_m) - self.goal[1])

    def run(self, seconds: float | None = None) -> str:
        """Tick until ``seconds``, a stop request, the goal, or the end of the depth source.
        Returns why it ended. The robot is stopped on every exit path (exceptions included)."""
        reader = LatestFrame(self.source)
        sinks: list = []
        if self.recorder is not None:
            sinks.append(RecordingSink(self.recorder, clock=self.clock))
        sinks += self.sinks
        if self.status is not None:
            sinks.append(StatusSink(self.status, self.goal_distance))
        referee = None
        if self.goal is not None:
            referee = Referee(goal=self.goal, goal_radius_m=self.goal_radius_m, goal_reason="goal reached")
        runner = Runner(self.loop, RobotDriver(self.robot, self.config.loop.lease_s), reader, (),
                        referee=referee, judge_odometry=True, sinks=sinks, stop=self.stop_requested,
                        truth=self.truth)
        try:
            t_start = self.clock()
            info = self.info or RunInfo(t_start, self.config, self.config.sim.seed, None, (0.0, 0.0, 0.0))
            ground = getattr(getattr(self.loop, "guidance", None), "ground", None)
            runner.start(RunInfo(t_start, info.config, info.seed, info.world, info.start_pose, goal=self.goal,
                                 goal_radius_m=self.goal_radius_m, ground=ground, extra=info.extra))
            # the run's time starts after the recording's header (config, ground model) is written
            runner.clock = WallClock(self.config.loop.period_s, seconds, self.stop_requested, self.clock,
                                     ended=lambda: "depth source ended" if reader.ended else None)
            runner.t0 = runner.clock.t0
            out = runner.run()
        finally:
            reader.stop()
            self.ticks = runner.ticks
            self.last_decision = runner.last_decision
            try:
                self.robot.stop()
            finally:
                if self.status is not None:
                    self.status(None)
        return out.end_reason


# ------------------------------------------------------------------------------- replay
class _ReplaySource:
    """Clock, driver and frames of a replay: the recorded tick times, odometry samples and frames."""

    def __init__(self, ticks: list[RecordedTick]):
        self.ticks = ticks
        self.i = -1
        self.odometry = None

    def __iter__(self) -> Iterator[float]:
        for i, tk in enumerate(self.ticks):
            self.i = i
            yield tk.t

    # driver
    def advance(self, t: float) -> None:
        self.odometry = self.ticks[self.i].odometry

    def apply(self, d: Any, t: float) -> None:
        pass

    def stop_safely(self) -> bool:
        return True

    # frames
    def __call__(self, t: float, k: int, truth: Any):
        return self.ticks[self.i].frame


class _CompareSink:
    """Replay: the new command of every tick against the recorded one."""

    def __init__(self, src: _ReplaySource, commands_in_bag: dict):
        self.src = src
        self.cmds = commands_in_bag
        self.rows: list = []
        self.dv = self.dw = 0.0
        self.n_cmp = 0

    def on_tick(self, r: TickRecord) -> None:
        tk = self.src.ticks[self.src.i]
        old, new = tk.command, r.command
        if self.cmds.get(round(r.t, 6)) is not None:
            self.n_cmp += 1
        self.dv = max(self.dv, abs(new[0] - old[0]))
        self.dw = max(self.dw, abs(new[1] - old[1]))
        od = tk.raw.get("odometry")
        self.rows.append((r.t, tk.frame, od, old, new))


def replay_recording(path: Any, config: CpsnavConfig | None = None, *, ground_fallback: Callable | None = None,
                     sinks: Iterable[Any] = ()):
    """Run a fresh stack over a recording on its recorded clock (the replay configuration of the
    runner). ``config``: replay with another config (default: the recorded one).
    ``ground_fallback(config, seed)``: the ground model for old recordings without one (hil
    gives the synthetic floor). Returns (result dict, rows) with rows = [(t, frame | None,
    odometry dict | None, recorded (v, ω), new (v, ω))]."""
    from cpsnav.errors import BagError

    r = read_ticks(path)
    cfg_rec = r.config_record
    if config is None:
        if cfg_rec is None:
            raise BagError(f"{path}: no config record; pass --config")
        config = CpsnavConfig.from_mapping(cfg_rec["config"])
    seed = int(cfg_rec.get("seed", 0)) if cfg_rec else 0
    ground, ground_from = (r.ground, "recorded") if r.ground is not None else (None, "none")
    if ground is None and cfg_rec is not None and cfg_rec.get("world") and ground_fallback is not None:
        ground, ground_from = ground_fallback(config, seed), "sim floor"
    intr = r.frames[0].intrinsics if r.frames else None
    loop = build_stack(config, ground=ground, intrinsics=intr, seed=seed)
    goal = (r.run_record or {}).get("goal") or (cfg_rec or {}).get("goal")
    if goal is not None:
        loop.set_goal((float(goal[0]), float(goal[1])))
    src = _ReplaySource(r.ticks)
    cmp_ = _CompareSink(src, r.commands_in_bag)
    runner = Runner(loop, src, src, src, sinks=[cmp_, *sinks])
    c = cfg_rec or {}
    runner.start(RunInfo(r.ticks[0].t if r.ticks else 0.0, config, seed, c.get("world"),
                         tuple(c.get("start_pose") or (0.0, 0.0, 0.0)),
                         goal=None if goal is None else (float(goal[0]), float(goal[1])), ground=ground))
    runner.run()
    result = {"ticks": len(r.ticks), "frames": len(r.frames), "missing_frames": sum(t.frame_missing for t in r.ticks),
              "max_dv_mps": cmp_.dv, "max_domega_radps": cmp_.dw, "identical": cmp_.dv == 0.0 and cmp_.dw == 0.0,
              "commands_in_bag": cmp_.n_cmp, "guidance_mode": config.guidance.mode,
              "control_law": config.control.law, "ground": ground_from,
              "goal": None if goal is None else [float(goal[0]), float(goal[1])]}
    return result, cmp_.rows
