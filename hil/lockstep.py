"""Lockstep closed-loop simulation on one simulated clock, through the real byte protocol.

Per loop tick (the depth rate, 30 Hz by default) at time t_k:

1. the **byte pump** advances the emulated ARCOS core (:class:`hil.emulator.ArcosEmulator`) and
   the driver connection core (:class:`p2os.connection.Connection`) to t_k, moving every byte
   between them at the emulator's own deadlines (SIPs every 100 ms, handshake replies), with an
   optional fixed one-way latency; every byte is encoded and parsed by p2os.codec/parser on both
   sides, nothing is shared but bytes;
2. the synthetic camera (:class:`hil.depthcam.SimDepthCamera`) renders a frame at the
   emulator's **true** pose;
3. the loop (:class:`cpsnav.loop.Loop`) ticks on that frame and on the driver's **odometry**
   (decoded from the SIPs), and its decision goes into the connection core as a command lease;
4. the world's clearance at the true pose is checked for collisions.

The run is deterministic for a given config, world and seed (the emulator's time grid, the
camera's noise bank and the channels are all seeded). Any exception (including
KeyboardInterrupt) first stops the emulated robot through the protocol (STOP, then the bytes
are pumped until the emulator reports zero velocity), then propagates.

Public API: :func:`simulate` (one call) or :class:`Lockstep` (``run()``), returning a
:class:`SimResult` with a JSON-able :class:`SimSummary` and a :class:`Trace` of arrays.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from cpsnav.config import CpsnavConfig
from cpsnav.errors import ConfigError, CpsnavError
from hil.metrics import NavFields
from cpsnav.runtime import (ConnectionDriver, Referee, RecordingSink, RunInfo, Runner, SimClock, TruePose,
                            build_stack, ground_from_floor)

__all__ = [
    "Lockstep", "SimResult", "SimSummary", "Trace", "simulate", "BytePump", "default_world",
    "resolve_world", "run_seconds", "SimFault", "build_loop", "make_ground",
]


class SimFault(CpsnavError):
    """The simulated robot link failed (connect failed, link lost) during a lockstep run."""


# ------------------------------------------------------------------------------- worlds
def default_world():
    """A built-in world resembling the paper's two-obstacle experiment (used when
    ``config/worlds/two_boxes.yaml`` is not there): the robot starts at the origin heading +x
    in a 10 m x 5 m walled hall; two 0.5 m boxes stand 2.5 m and 5 m ahead, offset to
    opposite sides of the straight path; the goal is 8.5 m ahead."""
    from hil.world import World

    return World.from_mapping({
        "name": "two_boxes_builtin",
        "description": "built-in default: two boxes on either side of the straight path (paper Sec. VIII)",
        "robot": {"x_m": 0.0, "y_m": 0.0, "theta_deg": 0.0},
        "goal": {"x_m": 8.5, "y_m": 0.0, "radius_m": 0.5},
        "bounds": {"x_min_m": -1.0, "x_max_m": 9.5, "y_min_m": -2.5, "y_max_m": 2.5, "walled": True},
        "time_limit_s": 60.0,
        "obstacles": [
            {"box": {"x_m": 2.5, "y_m": 0.15, "length_m": 0.5, "width_m": 0.5, "height_m": 0.8}},
            {"box": {"x_m": 5.0, "y_m": -0.2, "length_m": 0.5, "width_m": 0.5, "height_m": 0.8}},
        ],
    }, name="two_boxes_builtin", source="<built-in>")


def run_seconds(seconds: float | None, world: Any, config: CpsnavConfig) -> float:
    """How long a simulated run lasts: ``seconds`` (a caller's ``--seconds``), else the world's
    time limit, else ``sim.seconds`` of the config; a positive finite number (ConfigError). The
    one check of a run's duration below the CLI (whose ``--seconds`` type checks the flag)."""
    limit = world.time_limit_s
    s = float(seconds if seconds is not None else (limit if limit else config.sim.seconds))
    if not (s > 0 and math.isfinite(s)):
        raise ConfigError(f"seconds: must be a positive number, got {s!r}")
    return s


def resolve_world(spec: Any = None, config: CpsnavConfig | None = None):
    """A :class:`hil.world.World` from a World, a path, a built-in name, or None (the config's
    ``sim.world``; the built-in default if that is ``two_boxes`` and the file is missing)."""
    from hil.world import World

    if isinstance(spec, World):
        return spec
    if spec is None:
        spec = (config or CpsnavConfig()).sim.world
    s = str(spec)
    p = Path(s)
    if p.suffix in (".yaml", ".yml") or "/" in s or p.is_file():
        return World.load(p)
    from hil.paths import builtin_world_path

    try:
        return World.load(builtin_world_path(s))
    except ConfigError:
        if s == "two_boxes":
            return default_world()
        raise


# ------------------------------------------------------------------------------- the byte pump
class BytePump:
    """Moves bytes between an emulator core and a connection core on a simulated clock.

    ``advance(t)`` processes every emulator deadline and every in-flight byte chunk up to ``t``
    (inclusive) in time order, calling ``conn.tick`` at each of those instants and at ``t``.
    ``latency_s`` delays each direction by a fixed time."""

    def __init__(self, emulator: Any, conn: Any, latency_s: float = 0.0):
        self.emu = emulator
        self.conn = conn
        self.latency_s = float(latency_s)
        self._up: deque[tuple[float, bytes]] = deque()     # driver -> robot
        self._down: deque[tuple[float, bytes]] = deque()   # robot -> driver
        self.bytes_up = 0
        self.bytes_down = 0
        self.now = 0.0

    def _to_robot(self, data: bytes, t: float) -> None:
        if not data:
            return
        self.bytes_up += len(data)
        if self.latency_s > 0:
            self._up.append((t + self.latency_s, data))
        else:
            self.emu.feed(data, t)

    def _to_driver(self, data: bytes, t: float) -> None:
        if not data:
            return
        self.bytes_down += len(data)
        if self.latency_s > 0:
            self._down.append((t + self.latency_s, data))
        else:
            self.conn.feed(data, t)

    def flush_driver(self, t: float) -> None:
        """Send whatever the connection core has queued at ``t``."""
        self._to_robot(self.conn.tick(t), t)

    def advance(self, t: float) -> None:
        emu = self.emu
        while True:
            cands = []
            d = emu.next_deadline()
            if d is not None and d <= t:
                cands.append(d)
            if self._up and self._up[0][0] <= t:
                cands.append(self._up[0][0])
            if self._down and self._down[0][0] <= t:
                cands.append(self._down[0][0])
            if not cands:
                break
            te = max(min(cands), self.now)
            while self._up and self._up[0][0] <= te:
                emu.feed(self._up.popleft()[1], te)
            self._to_driver(emu.step(te), te)
            while self._down and self._down[0][0] <= te:
                self.conn.feed(self._down.popleft()[1], te)
            self.flush_driver(te)
            self.now = te
        self._to_driver(emu.step(t), t)
        self.flush_driver(t)
        self.now = max(self.now, t)


# ------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SimSummary(NavFields):
    """One run's summary; the navigation metrics (:class:`hil.metrics.NavFields`, keyword-only)
    come last."""

    world: str
    guidance_mode: str
    control_law: str
    seed: int
    collided: bool
    collision_time_s: float | None
    min_clearance_m: float
    distance_m: float
    sim_time_s: float
    wall_time_s: float
    mean_abs_omega: float
    commands_lost: int
    frames_lost: int
    reached_goal: bool
    goal_time_s: float | None
    end_reason: str
    ticks: int
    stale_ticks: int
    gap_stops: int
    robot_stopped: bool
    final_pose: tuple[float, float, float]
    bytes_to_robot: int
    bytes_from_robot: int
    loss_cmd: tuple[float, float] | None = None
    loss_sensor: tuple[float, float] | None = None
    def to_dict(self) -> dict:
        d = asdict(self)
        d["final_pose"] = list(self.final_pose)
        for k in ("loss_cmd", "loss_sensor"):
            if d[k] is not None:
                d[k] = list(d[k])
        return d


_TRACE_FIELDS = ("t", "x", "y", "theta", "v_true", "omega_true", "odo_x", "odo_y", "v_cmd", "omega_cmd",
                 "v_d", "omega_d", "xe", "ye", "theta_e", "clearance", "reason", "command_lost", "frame_lost")


@dataclass
class Trace:
    """Per-tick arrays (truth pose, odometry, commands, guidance, errors, clearance).
    ``reason`` holds indices into :data:`cpsnav.loop.REASONS`."""

    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_true: np.ndarray = field(default_factory=lambda: np.zeros(0))
    omega_true: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odo_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odo_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_cmd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    omega_cmd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v_d: np.ndarray = field(default_factory=lambda: np.zeros(0))
    omega_d: np.ndarray = field(default_factory=lambda: np.zeros(0))
    xe: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ye: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta_e: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clearance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reason: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    command_lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    frame_lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @classmethod
    def from_rows(cls, rows: dict[str, list]) -> "Trace":
        kw = {}
        for k in _TRACE_FIELDS:
            dt = np.int8 if k == "reason" else (bool if k in ("command_lost", "frame_lost") else np.float64)
            kw[k] = np.asarray(rows[k], dtype=dt)
        return cls(**kw)


@dataclass
class SimResult:
    summary: SimSummary
    trace: Trace
    world: Any
    config: CpsnavConfig
    loop_stats: dict


# ------------------------------------------------------------------------------- building blocks
def make_ground(camera: Any):
    """The ground model of a synthetic camera: its analytic floor depth within range."""
    return ground_from_floor(camera.floor_depth(), camera.min_range_m, camera.max_range_m)


#: the stack builder lives in the runtime layer (cpsnav.runtime.build_stack); kept under this name
build_loop = build_stack


def make_camera(config: CpsnavConfig, world: Any, seed: int):
    from hil.depthcam import Mount, SimDepthCamera

    c = config.camera
    return SimDepthCamera(world, c.intrinsics(),
                          Mount(height_m=c.height_m, forward_m=c.forward_m, tilt_rad=math.radians(c.tilt_deg)),
                          noise=c.noise, min_range_m=c.min_range_m, max_range_m=c.max_range_m, seed=seed)


# ------------------------------------------------------------------------------- the runner
class Lockstep:
    """One lockstep run. ``world``: World / path / name / None (config default).

    Hooks for fault-injection tests: ``frame_filter(t, frame) -> frame | None`` (drop or alter
    frames), ``guidance`` and ``channels`` (replace the config's), ``hang_at_s`` (the loop stops
    ticking at that time while the driver's I/O keeps running: the deadman case),
    ``on_tick(t, lockstep, decision)`` (called after every tick; may raise to simulate a fault),
    ``recorder`` (a :class:`cpsnav.record.Recorder`; everything the loop sees and decides),
    ``sinks`` (more :class:`cpsnav.runtime.TickSink` observers; one with ``on_summary(summary)``
    also gets the :class:`SimSummary`). The run itself is a :class:`cpsnav.runtime.Runner`."""

    def __init__(self, config: CpsnavConfig | None = None, world: Any = None, *, seed: int | None = None,
                 seconds: float | None = None, frame_filter: Callable | None = None, guidance: Any = None,
                 channels: Any = None, hang_at_s: float | None = None, on_tick: Callable | None = None,
                 recorder: Any = None, keep_trace: bool = True, loss_labels: tuple = (None, None),
                 sinks: tuple = ()):
        from hil.emulator import ArcosEmulator
        from p2os.connection import Connection, ConnectionConfig
        from p2os.models import load_model

        self.config = config or CpsnavConfig()
        cfg = self.config
        self.world = resolve_world(world, cfg)
        self.seed = cfg.sim.seed if seed is None else int(seed)
        self.seconds = run_seconds(seconds, self.world, cfg)
        self.model = load_model(cfg.robot_model)
        self.emu = ArcosEmulator(self.model, seed=self.seed, world=self.world)
        start = self.world.robot
        self.start_pose = (start.x_m, start.y_m, start.theta_rad) if start is not None else (0.0, 0.0, 0.0)
        self.emu.set_truth_pose(*self.start_pose)
        self.conn = Connection(ConnectionConfig(lease_s=cfg.loop.lease_s), model=None)
        self.pump = BytePump(self.emu, self.conn, cfg.sim.link_latency_s)
        self.driver = ConnectionDriver(self.conn, self.pump, cfg.loop.lease_s, on_events=self._on_events,
                                       stopped=lambda: self.emu.truth.v_mps == 0.0 and self.emu.truth.omega_radps == 0.0)
        self.camera = make_camera(cfg, self.world, self.seed)
        self.loop = build_loop(cfg, ground=make_ground(self.camera), intrinsics=self.camera.intrinsics,
                               seed=self.seed, guidance=guidance, channels=channels)
        g = self.world.goal
        if g is not None:  # odometry is reset to the world start pose (connect): world = odometry frame
            self.loop.set_goal((g.x_m, g.y_m))
        self.frame_filter = frame_filter
        self.hang_at_s = hang_at_s
        self.on_tick = on_tick
        self.recorder = recorder
        self.keep_trace = keep_trace
        self.loss_labels = loss_labels
        self.sinks = tuple(sinks)
        self.events: list = []
        self._t0 = 0.0

    # ------------------------------------------------------------------ pieces
    def _on_events(self, evs) -> None:
        if not evs:            # the common case, every tick: not even the import below
            return
        from p2os import connection as pc

        for ev in evs:
            self.events.append(ev)
            if isinstance(ev, (pc.ConnectFailed, pc.ConnectionLost)):
                raise SimFault(f"emulated robot link: {getattr(ev, 'reason', ev)}")

    @property
    def t(self) -> float:
        return self.driver.t

    @t.setter
    def t(self, value: float) -> None:
        self.driver.t = value

    def connect(self) -> None:
        """Handshake, odometry origin at the world start pose, motors enabled."""
        drv = self.driver
        self.conn.start(self.t)
        self.pump.flush_driver(self.t)
        if not drv.pump_until(lambda: self.conn.connected, self.t + 6.0):
            raise SimFault("emulated robot did not connect")
        self.conn.reset_odometry(*self.start_pose)
        self.conn.enable(self.t)
        self.pump.flush_driver(self.t)
        if not drv.pump_until(lambda: self.conn.motors_enabled and self.conn.odometry is not None
                              and abs(self.conn.odometry.x_m - self.start_pose[0]) < 1e-3
                              and abs(self.conn.odometry.y_m - self.start_pose[1]) < 1e-3,
                              self.t + 2.0):
            raise SimFault("emulated robot did not enable its motors")

    def safe_stop(self, max_wait_s: float = 2.0) -> bool:
        """STOP through the protocol and pump until the emulator reports zero velocity."""
        return self.driver.stop_safely(max_wait_s)

    def _truth(self) -> TruePose:
        return TruePose(*self.emu.true_motion())

    def _frame(self, t: float, k: int, truth: TruePose):
        frame = self.camera.render((truth.x_m, truth.y_m, truth.theta_rad), stamp_s=t, seq=k - 1)
        if self.frame_filter is not None:
            frame = self.frame_filter(t - self._t0, frame)
        return frame

    def referee(self) -> Referee:
        """The world's referee: collision at the true pose, goal, bounds (``sim.*`` switches)."""
        cfg, w = self.config, self.world
        g, b = w.goal, w.bounds
        return Referee(clearance=w.clearance, radius_m=cfg.sim.robot_radius_m,
                       goal=None if g is None else (g.x_m, g.y_m), goal_radius_m=0.0 if g is None else g.radius_m,
                       inside=None if b is None else b.contains, stop_on_collision=cfg.sim.stop_on_collision,
                       stop_at_goal=cfg.sim.stop_at_goal)

    # ------------------------------------------------------------------ run
    def run(self) -> SimResult:
        cfg = self.config
        wall0 = time.perf_counter()
        world = self.world
        trace = _TraceSink() if self.keep_trace else None
        sinks: list = list(self.sinks)
        if self.recorder is not None:
            sinks.insert(0, RecordingSink(self.recorder))
        if trace is not None:
            sinks.append(trace)
        if self.on_tick is not None:
            sinks.append(_HookSink(self.on_tick, self))
        from hil.metrics import MetricsSink

        nav = MetricsSink(world, cfg.sim.robot_radius_m)   # kept even without a trace
        sinks.append(nav)
        referee = self.referee()
        try:
            self.connect()
            self._t0 = t0 = self.t
            runner = Runner(self.loop, self.driver, self._frame, SimClock(t0, cfg.loop.period_s, self.seconds),
                            t0=t0, referee=referee, sinks=sinks, truth=self._truth, hang_at_s=self.hang_at_s)
            runner.start(RunInfo(self.t, cfg, self.seed, world.name, self.start_pose, goal=self.loop._goal,
                                 goal_radius_m=None if world.goal is None else world.goal.radius_m,
                                 ground=getattr(self.loop.guidance, "ground", None)))
            out = runner.run()
            self.driver.close()
        except BaseException:
            self.safe_stop()
            raise
        n_ticks = out.ticks
        sim_time = (out.t_last - t0) if n_ticks else 0.0
        tr = self.emu.truth
        st = self.loop.stats
        wall_time = round(time.perf_counter() - wall0, 3)
        summary = SimSummary(
            world=world.name, guidance_mode=cfg.guidance.mode, control_law=cfg.control.law, seed=self.seed,
            collided=referee.collided, collision_time_s=_r(referee.collision_t),
            min_clearance_m=_r(referee.min_clearance), distance_m=_r(referee.distance),
            sim_time_s=_r(sim_time), wall_time_s=wall_time,
            mean_abs_omega=_r(referee.abs_omega_sum / n_ticks if n_ticks else 0.0),
            commands_lost=st.commands_lost, frames_lost=st.frames_lost, reached_goal=referee.reached,
            goal_time_s=_r(referee.goal_t), end_reason=out.end_reason, ticks=n_ticks, stale_ticks=st.stale_ticks,
            gap_stops=st.gap_stops, robot_stopped=out.robot_stopped,
            final_pose=(_r(tr.x_m), _r(tr.y_m), _r(tr.theta_rad)),
            bytes_to_robot=self.pump.bytes_up, bytes_from_robot=self.pump.bytes_down,
            loss_cmd=self.loss_labels[0], loss_sensor=self.loss_labels[1],
            **nav.metrics.nav_fields(),
        )
        for s in sinks:
            if hasattr(s, "on_summary"):
                s.on_summary(summary)
        return SimResult(summary, trace.trace() if trace is not None else Trace(), world, cfg, st.to_dict())


class _HookSink:
    """The ``on_tick(t_rel, lockstep, decision)`` test hook as a sink."""

    def __init__(self, fn: Callable, owner: Any):
        self.fn, self.owner = fn, owner

    def on_tick(self, r) -> None:
        self.fn(r.t_rel, self.owner, r.decision)


class _TraceSink:
    """Per-tick arrays for plots and tests (:class:`Trace`)."""

    def __init__(self) -> None:
        from cpsnav.loop import REASONS

        self.reason_idx = {r: i for i, r in enumerate(REASONS)}
        self.rows: dict[str, list] = {k: [] for k in _TRACE_FIELDS}

    def on_tick(self, r) -> None:
        rows, d, tr, od = self.rows, r.decision, r.truth, r.odometry
        tk = d.diagnostics.track if d is not None else None
        rows["t"].append(r.t_rel)
        rows["x"].append(tr.x_m)
        rows["y"].append(tr.y_m)
        rows["theta"].append(tr.theta_rad)
        rows["v_true"].append(tr.v_mps)
        rows["omega_true"].append(tr.omega_radps)
        rows["odo_x"].append(od.x_m if od is not None else math.nan)
        rows["odo_y"].append(od.y_m if od is not None else math.nan)
        rows["v_cmd"].append(d.v_mps if d is not None else math.nan)
        rows["omega_cmd"].append(d.omega_radps if d is not None else math.nan)
        rows["v_d"].append(tk.v_d_mps if tk is not None else math.nan)
        rows["omega_d"].append(tk.omega_d_radps if tk is not None else math.nan)
        rows["xe"].append(tk.control.xe_m if tk is not None else math.nan)
        rows["ye"].append(tk.control.ye_m if tk is not None else math.nan)
        rows["theta_e"].append(tk.control.theta_e_rad if tk is not None else math.nan)
        rows["clearance"].append(r.clearance_m)
        rows["reason"].append(self.reason_idx.get(d.reason, -1) if d is not None else -1)
        rows["command_lost"].append(bool(d.command_lost) if d is not None else False)
        rows["frame_lost"].append(bool(d.diagnostics.frame_lost) if d is not None else False)

    def trace(self) -> "Trace":
        return Trace.from_rows(self.rows)


def _r(v: float | None, nd: int = 6) -> float | None:
    if v is None:
        return None
    if not math.isfinite(v):
        return v
    return round(float(v), nd)


def simulate(config: CpsnavConfig | None = None, world: Any = None, **kw) -> SimResult:
    """Run one lockstep simulation (see :class:`Lockstep` for the keyword arguments)."""
    return Lockstep(config, world, **kw).run()
