"""The closed loop, sans-I/O: depth → guidance → [sensor link] → controller → [command link].

One :class:`Loop` object holds the decision logic of every way of running the stack (the
lockstep simulator, ``cpsnav run`` on a robot, ``cpsnav replay``). It knows nothing of ports,
threads or clocks: each call of :meth:`Loop.tick` gets ``now`` (seconds, the same clock as the
driver's odometry stamps), the newest depth frame (or None) and the newest odometry (or None),
and returns a :class:`Decision` that the wrapper hands to the driver's connection core::

    d = loop.tick(now, frame, conn.odometry)
    apply_decision(conn, d, now, loop.params.lease_s)   # command(...) / stop(...) / nothing

The tick is the only emitter of motion commands; every command is a lease (``loop.lease_s``),
so if the ticks stop, or the command link stays dead, the driver stops the robot.

Per tick:

1. a new frame goes through guidance (exceptions propagate: the wrapper stops the robot) and
   its (v_d, ω_d) is sent over the *sensor* link (one packet per frame); the controller uses
   the newest packet that arrived;
2. safety rules, in this order:

   - no depth delivered for more than ``depth_gap_s`` → **stop** (driver STOP, not lossy);
   - no depth yet, or no odometry yet → command zero (``waiting``);
   - depth or odometry older than ``stale_s`` → the last tracked command **ramps** linearly to
     zero over ``ramp_s`` (``stale_depth`` / ``stale_odometry``);
   - otherwise the controller tracks (``track``); with ``predict_odometry`` the pose is first
     propagated from the odometry stamp to ``now`` with the measured (v, ω);

3. the command is clamped to the loop's safety limits and sent over the *command* link (one
   packet per tick). If the packet is lost, the robot side either **holds** (nothing is sent to
   the driver; its lease keeps the last command alive until it expires) or applies **zero**
   (``channels.on_command_loss``).

After any interruption (stale, gap, waiting) the controller's reference is re-anchored at the
robot's pose when tracking resumes (``reanchor_on_resume``), so it never chases a reference
that ran on while the robot was held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Protocol

from cpsnav.config import ChannelSpec, CpsnavConfig, LoopParams
from cpsnav.control import ControlOutput, integrate_unicycle

__all__ = [
    "Loop", "Decision", "Diagnostics", "GuidanceDiag", "TrackDiag", "NavDiag", "GoalDiag", "GuardDiag",
    "LoopStats", "Link", "IdealLink", "make_link", "Channels", "apply_decision", "REASONS",
]

#: Every ``Decision.reason``.
REASONS = ("track", "waiting", "stale_depth", "stale_odometry", "depth_gap")


# ------------------------------------------------------------------------------- links
class Link(Protocol):
    """One direction of a (simulated) network link: one packet in per call, and the packets
    that arrive at the far end at ``now`` out (oldest first; empty if lost or still in flight)."""

    def transmit(self, msg: Any, now: float) -> list: ...


class IdealLink:
    """Every packet arrives at once."""

    sent = 0
    lost = 0

    def transmit(self, msg: Any, now: float) -> list:
        self.sent += 1
        return [msg]


class _ChannelLink:
    """Adapter from a :mod:`cpsnav.channel` channel (``send(item, now)``, ``receive(now)``) to
    :class:`Link`."""

    def __init__(self, channel: Any):
        self.channel = channel

    @property
    def sent(self) -> int:
        return self.channel.sent

    @property
    def lost(self) -> int:
        return self.channel.dropped

    def transmit(self, msg: Any, now: float) -> list:
        self.channel.send(msg, now)
        return self.channel.receive(now)


def make_link(spec: ChannelSpec, period_s: float, seed: int | None = None) -> Link:
    """Build a link from its config (``delay_s`` is rounded to whole ticks of ``period_s``).
    ``seed`` is used when the spec has none (``cpsnav sim --seed``)."""
    from cpsnav import channel as ch

    delay = round(spec.delay_s / period_s) * period_s if spec.delay_s else 0.0
    if spec.kind == "ideal":
        return IdealLink()
    if spec.kind == "delay":
        return _ChannelLink(ch.FixedDelay(delay))
    s = spec.seed if spec.seed is not None else (seed or 0)
    return _ChannelLink(ch.GilbertElliott(spec.p, spec.r, spec.loss_good, spec.loss_bad, seed=s, delay=delay))


@dataclass
class Channels:
    """The two links of the loop."""

    sensor: Link = field(default_factory=IdealLink)
    command: Link = field(default_factory=IdealLink)
    on_command_loss: str = "hold"

    @classmethod
    def from_config(cls, config: CpsnavConfig, seed: int | None = None) -> "Channels":
        period = config.loop.period_s
        base = config.sim.seed if seed is None else seed
        return cls(
            sensor=make_link(config.channels.sensor, period, seed=2 * base + 1),
            command=make_link(config.channels.command, period, seed=2 * base + 2),
            on_command_loss=config.channels.on_command_loss,
        )


# ------------------------------------------------------------------------------- diagnostics
# The typed record of one tick. Every record has a fixed flat JSON form (the ``kind: tick``
# records in /cpsnav/diagnostics, docs/loop.md): ``to_dict`` writes it and ``from_dict`` reads
# it back (recordings made before the typed record replay unchanged). A sub-record is None when
# its part of the loop did not run this tick; then none of its keys is written. The key tables
# below are the one place that maps fields to recorded keys.
def _put(obj: Any, keys: tuple[tuple[str, str], ...], out: dict) -> None:
    for f, k in keys:
        out[k] = getattr(obj, f)


def _kw(keys: tuple[tuple[str, str], ...], m: Mapping[str, Any], **defaults: Any) -> dict[str, Any]:
    return {f: m.get(k, defaults.get(f)) for f, k in keys}


@dataclass(frozen=True, slots=True)
class GuidanceDiag:
    """The guidance output of the frame that arrived this tick (before the sensor link)."""

    seq: int
    v_d_mps: float
    omega_d_radps: float
    regime: str | None
    xc_n: float | None
    center_depth_m: float | None
    obstacle_fraction: float | None
    min_obstacle_depth_m: float | None
    stopped: bool | None

    KEYS = (("seq", "seq"), ("v_d_mps", "g_v_d"), ("omega_d_radps", "g_omega_d"), ("regime", "regime"),
            ("xc_n", "xc_n"), ("center_depth_m", "center_depth_m"), ("obstacle_fraction", "obstacle_fraction"),
            ("min_obstacle_depth_m", "min_obstacle_depth_m"), ("stopped", "g_stopped"))
    MARK = "g_v_d"

    @classmethod
    def of(cls, g: Any) -> "GuidanceDiag":
        return cls(int(getattr(g, "seq", -1)), float(g.v_d_mps), float(g.omega_d_radps), getattr(g, "regime", None),
                   getattr(g, "xc_n", None), getattr(g, "center_depth_m", None),
                   getattr(g, "obstacle_fraction", None), getattr(g, "min_obstacle_depth_m", None),
                   getattr(g, "stopped", None))


@dataclass(frozen=True, slots=True)
class NavDiag:
    """The navigator's command (robust mode with ``nav.enabled`` and a goal or wandering)."""

    state: str
    heading_rad: float | None
    cost_to_go_m: float | None
    heading_error_rad: float | None

    KEYS = (("state", "nav_state"), ("heading_rad", "nav_heading"), ("cost_to_go_m", "nav_cost_m"),
            ("heading_error_rad", "nav_error"))
    MARK = "nav_state"


@dataclass(frozen=True, slots=True)
class GoalDiag:
    """The robust mode's open-space goal bias (without the navigator): the goal's bearing and
    whether the bias was added (the guard found that side clear)."""

    bearing_rad: float
    applied: bool = False

    KEYS = (("bearing_rad", "goal_bearing_rad"), ("applied", "goal_bias"))  # goal_bias: written only if True
    MARK = "goal_bearing_rad"


@dataclass(frozen=True, slots=True)
class GuardDiag:
    """The collision guard on this tick: the governed desired command and, after the
    controller, whether the commanded speed was limited too."""

    v_d_mps: float
    limited: bool
    escape: bool
    points: int
    nearest_m: float | None
    v_c_limited: bool

    KEYS = (("v_d_mps", "guard_v_d"), ("limited", "guard_limited"), ("escape", "guard_escape"),
            ("points", "guard_points"), ("nearest_m", "guard_nearest_m"), ("v_c_limited", "guard_v_c_limited"))
    MARK = "guard_v_d"


#: the recorded keys of the controller step (cpsnav.control.ControlOutput)
CONTROL_KEYS = (("v_c_mps", "v_c"), ("omega_c_radps", "omega_c"), ("xe_m", "xe"), ("ye_m", "ye"),
                ("theta_e_rad", "theta_e"), ("s1", "s1"), ("s2", "s2"), ("saturated", "saturated"),
                ("xd_m", "xd"), ("yd_m", "yd"), ("thetad_rad", "thetad"))


@dataclass(frozen=True, slots=True)
class TrackDiag:
    """A tracking tick (``reason == "track"``): the desired command after navigation, goal bias
    and guard, the pose the controller used, and its step (``control``; its v_c, ω_c are the
    command after the guard's second look)."""

    v_d_mps: float
    omega_d_radps: float
    x_m: float
    y_m: float
    theta_rad: float
    control: ControlOutput
    nav: NavDiag | None = None
    goal: GoalDiag | None = None
    blind_turn_radps: float | None = None     # the guard's turn in place without a usable view
    guard: GuardDiag | None = None

    KEYS = (("v_d_mps", "v_d"), ("omega_d_radps", "omega_d"), ("x_m", "x"), ("y_m", "y"), ("theta_rad", "theta"))
    MARK = "v_d"
    BLIND_KEY = "guard_blind_turn"


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """Everything one tick saw and computed (``Decision.diagnostics``).

    ``t_s``: the tick time; ``frame_lost``: this frame's packet was lost on the sensor link;
    ``age_depth_s`` / ``age_odom_s``: age of the newest guidance packet / odometry at the
    controller (None: none yet); ``guidance``: the new frame's guidance output (None: no frame);
    ``ramp``: the stale ramp factor in [0, 1] (stale ticks only); ``track``: the controller step
    (tracking ticks only)."""

    t_s: float
    frame_lost: bool = False
    age_depth_s: float | None = None
    age_odom_s: float | None = None
    guidance: GuidanceDiag | None = None
    ramp: float | None = None
    track: TrackDiag | None = None

    KEYS = (("age_depth_s", "age_depth_s"), ("age_odom_s", "age_odom_s"), ("frame_lost", "frame_lost"))

    def to_dict(self, *, with_t: bool = True) -> dict[str, Any]:
        """The flat JSON-able record of the diagnostics (``t`` unless ``with_t`` is false);
        :meth:`Decision.to_dict` adds the outcome."""
        out: dict[str, Any] = {"t": self.t_s} if with_t else {}
        if self.guidance is not None:
            _put(self.guidance, GuidanceDiag.KEYS, out)
        _put(self, Diagnostics.KEYS, out)
        if self.ramp is not None:
            out["ramp"] = self.ramp
        tk = self.track
        if tk is not None:
            if tk.nav is not None:
                _put(tk.nav, NavDiag.KEYS, out)
            if tk.goal is not None:
                out["goal_bearing_rad"] = tk.goal.bearing_rad
                if tk.goal.applied:
                    out["goal_bias"] = True
            if tk.blind_turn_radps is not None:
                out[TrackDiag.BLIND_KEY] = tk.blind_turn_radps
            if tk.guard is not None:
                _put(tk.guard, GuardDiag.KEYS, out)
            _put(tk, TrackDiag.KEYS, out)
            _put(tk.control, CONTROL_KEYS, out)
        return out

    @classmethod
    def from_dict(cls, m: Mapping[str, Any], *, t_s: float | None = None) -> "Diagnostics":
        """Read a record written by :meth:`to_dict` (or a recorded tick record: other keys are
        ignored; ``t_s`` if the record has no ``t``). Keys missing from older records read as
        the field's default (None for optional values)."""
        track = None
        if TrackDiag.MARK in m:
            track = TrackDiag(
                **_kw(TrackDiag.KEYS, m), control=ControlOutput(**_kw(CONTROL_KEYS, m, saturated=False)),
                nav=NavDiag(**_kw(NavDiag.KEYS, m)) if NavDiag.MARK in m else None,
                goal=GoalDiag(m[GoalDiag.MARK], bool(m.get("goal_bias", False))) if GoalDiag.MARK in m else None,
                blind_turn_radps=m.get(TrackDiag.BLIND_KEY),
                guard=(GuardDiag(**_kw(GuardDiag.KEYS, m, limited=False, escape=False, points=0, v_c_limited=False))
                       if GuardDiag.MARK in m else None))
        t = m.get("t", t_s)
        if t is None:
            raise ValueError("diagnostics record without a time (t)")
        return cls(t_s=t, **_kw(cls.KEYS, m, frame_lost=False),
                   guidance=GuidanceDiag(**_kw(GuidanceDiag.KEYS, m, seq=-1)) if GuidanceDiag.MARK in m else None,
                   ramp=m.get("ramp"), track=track)


# ------------------------------------------------------------------------------- output
@dataclass(frozen=True)
class Decision:
    """What one tick decided.

    ``v_mps``/``omega_radps`` is the command in effect at the robot after this tick (the held
    one if the packet was lost under ``hold``). ``deliver``: hand (v, ω) to the driver
    (``Connection.command``); ``stop``: call ``Connection.stop``; neither: leave the driver
    alone (its lease runs on). ``reason`` is one of :data:`REASONS`; ``diagnostics`` is the
    typed record of everything the tick saw and computed (:class:`Diagnostics`).

    :meth:`to_dict` is the flat tick record (docs/loop.md, "Recording"), :meth:`from_dict`
    reads it back."""

    v_mps: float
    omega_radps: float
    reason: str
    diagnostics: Diagnostics
    deliver: bool = True
    stop: bool = False
    command_lost: bool = False

    KEYS = (("reason", "reason"), ("v_mps", "v"), ("omega_radps", "omega"), ("command_lost", "command_lost"),
            ("deliver", "deliver"), ("stop", "stop"))

    def to_dict(self, *, with_t: bool = True) -> dict[str, Any]:
        out = self.diagnostics.to_dict(with_t=with_t)
        _put(self, Decision.KEYS, out)
        return out

    @classmethod
    def from_dict(cls, m: Mapping[str, Any], *, t_s: float | None = None) -> "Decision":
        return cls(diagnostics=Diagnostics.from_dict(m, t_s=t_s),
                   **_kw(cls.KEYS, m, reason="", v_mps=0.0, omega_radps=0.0, command_lost=False, deliver=True,
                         stop=False))


@dataclass
class LoopStats:
    ticks: int = 0
    frames_in: int = 0
    frames_lost: int = 0          # guidance packets lost on the sensor link
    commands_sent: int = 0
    commands_lost: int = 0        # command packets lost on the command link
    stale_ticks: int = 0
    gap_stops: int = 0
    reasons: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class _GuidancePacket:
    t_in: float            # loop time the frame entered the sensor link
    v_d: float
    omega_d: float
    seq: int
    open: bool = False     # open regime, no stop, no obstacle in the ROI within the reaction range
    invalid: bool = False  # too few valid depth pixels (guidance output is v = omega = 0)


# ------------------------------------------------------------------------------- the loop
class Loop:
    """The sans-I/O loop. ``config`` is a :class:`CpsnavConfig` (or just its :class:`LoopParams`),
    ``guidance`` has ``step(frame) -> GuidanceOutput``, ``controller`` is a
    :class:`cpsnav.control.SlidingModeController` (``reset(x, y, θ)``, ``step(...)``)."""

    def __init__(self, config: CpsnavConfig | LoopParams, guidance: Any, controller: Any,
                 channels: Channels | None = None):
        self.params: LoopParams = config.loop if isinstance(config, CpsnavConfig) else config
        self.guard = None
        gp = getattr(guidance, "params", None)
        if (isinstance(config, CpsnavConfig) and config.safety.enabled
                and getattr(gp, "mode", None) == "robust"):
            from cpsnav.safety import Guard
            from p2os.models import load_model

            model = load_model(config.robot_model)
            layout = model.sonar_layout if config.safety.sonar_range_m > 0 else ()
            self.guard = Guard(config.safety, config.camera, self.params.lease_s, sonar_layout=layout,
                               sonar_beam_deg=model.sonar_beam_deg)
        self.nav = None
        if self.guard is not None and config.nav.enabled:
            from cpsnav.nav import Navigator

            self.nav = Navigator(config.nav, config.safety, config.camera, self.guard, sonar_layout=layout)
        self._goal: tuple[float, float] | None = None
        self._robust = getattr(gp, "mode", None) == "robust"
        self.guidance = guidance
        self.controller = controller
        self.channels = channels or Channels()
        if self.channels.on_command_loss not in ("hold", "zero"):
            raise ValueError(f"on_command_loss must be 'hold' or 'zero', not {self.channels.on_command_loss!r}")
        self.stats = LoopStats()
        self._pkt: _GuidancePacket | None = None     # newest guidance packet at the controller
        self._gout: Any = None                       # newest guidance output (for diagnostics)
        self._odom: Any = None
        self._sonar_seq: Any = None                  # the odometry sample whose sonar the guard has
        self._last_ctrl_t: float | None = None
        self._tracking = False                       # controller anchored and tracking
        self._stale_since: float | None = None
        self._ramp_base = (0.0, 0.0)
        self._last_tracked = (0.0, 0.0)
        self._applied = (0.0, 0.0)                   # command in effect at the robot
        self._last_now: float | None = None
        self._in_gap = False

    # ------------------------------------------------------------------ helpers
    @property
    def applied(self) -> tuple[float, float]:
        """(v, ω) in effect at the robot after the last tick (as far as the loop knows)."""
        return self._applied

    def _clamp(self, v: float, w: float) -> tuple[float, float]:
        p = self.params
        if not (math.isfinite(v) and math.isfinite(w)):
            return 0.0, 0.0
        v_lo = -p.v_max_mps if p.allow_reverse else 0.0
        return max(v_lo, min(p.v_max_mps, v)), max(-p.omega_max_radps, min(p.omega_max_radps, w))

    def set_goal(self, goal_xy: tuple[float, float] | None) -> None:
        """A goal position in the odometry frame [m] for the robust mode's open-space bias
        (``loop.goal_gain_radps``), or None. Ignored in the paper mode."""
        if goal_xy is None or not self._robust:
            self._goal = None
            if self.nav is not None:
                self.nav.set_goal(None)
            return
        gx, gy = float(goal_xy[0]), float(goal_xy[1])
        if not (math.isfinite(gx) and math.isfinite(gy)):
            raise ValueError(f"goal must be finite, got {goal_xy!r}")
        self._goal = (gx, gy)
        if self.nav is not None:
            self.nav.set_goal(self._goal)

    def _pose_now(self, od: Any, now: float) -> tuple[float, float, float]:
        x, y, th = float(od.x_m), float(od.y_m), float(od.theta_rad)
        if self.params.predict_odometry:
            dt = min(max(0.0, now - float(od.stamp_s)), self.params.stale_s)
            if dt > 0.0:
                x, y, th = integrate_unicycle(x, y, th, float(od.v_mps), float(od.omega_radps), dt)
        return x, y, th

    # ------------------------------------------------------------------ tick
    def tick(self, now: float, frame: Any = None, odometry: Any = None) -> Decision:
        """One loop step at ``now``; ``frame``: a new DepthFrame or None; ``odometry``: the
        newest driver odometry (repeats are fine) or None."""
        now = float(now)
        if not math.isfinite(now):
            raise ValueError(f"loop: now must be finite, got {now!r}")
        if self._last_now is not None and now < self._last_now:
            raise ValueError(f"loop: time went backwards ({now} < {self._last_now})")
        self._last_now = now
        p = self.params
        st = self.stats
        st.ticks += 1
        frame_lost = False
        gdiag = ramp = track = None

        # 1. guidance and the sensor link
        if frame is not None:
            st.frames_in += 1
            g = self.guidance.step(frame)
            self._gout = g
            md = getattr(g, "min_obstacle_depth_m", None)
            clear = (getattr(g, "regime", None) == "open" and not getattr(g, "stopped", False)
                     and (md is None or md >= getattr(self.guidance, "react_range_m", math.inf)))
            pkt = _GuidancePacket(now, float(g.v_d_mps), float(g.omega_d_radps), int(getattr(frame, "seq", -1)), clear,
                                  getattr(g, "regime", None) == "invalid")
            arrived = self.channels.sensor.transmit(pkt, now)
            if arrived:
                newest = arrived[0] if len(arrived) == 1 else max(arrived, key=lambda q: q.t_in)
                if self._pkt is None or newest.t_in >= self._pkt.t_in:
                    self._pkt = newest
            else:
                frame_lost = True
                st.frames_lost += 1
            gdiag = GuidanceDiag.of(g)
        if odometry is not None:
            self._odom = odometry
            sonars = getattr(odometry, "sonars", None)
            seq = getattr(odometry, "seq", None)
            if self.guard is not None and seq is not None and seq != self._sonar_seq:
                # each SIP's new echoes once, at the SIP's own pose (the driver's odometry repeats
                # between SIPs; echoes of SIPs between two ticks are not seen: a slower refresh)
                self._sonar_seq = seq
                if sonars:
                    spose = (float(odometry.x_m), float(odometry.y_m), float(odometry.theta_rad))
                    self.guard.observe_sonar(sonars, spose, now)
                    if self.nav is not None:
                        self.nav.observe_sonar(sonars, spose, now)   # the full-range readings (the guard's are < 1 m)

        pkt, od = self._pkt, self._odom
        pose = None                       # the pose at now (_pose_now of od), once per tick
        if self.guard is not None and frame is not None and od is not None:
            pose = self._pose_now(od, now)
            self.guard.observe(frame, pose, now)
            if self.nav is not None:
                self.nav.observe(frame, pose, now)
        age_d = None if pkt is None else now - pkt.t_in
        age_o = None if od is None else now - float(od.stamp_s)

        # 2. safety rules
        stop = False
        if age_d is not None and age_d <= p.depth_gap_s:
            self._in_gap = False
        if age_d is not None and age_d > p.depth_gap_s:
            reason = "depth_gap"
            v, w = 0.0, 0.0
            stop = True
            if not self._in_gap:
                st.gap_stops += 1
                self._in_gap = True
            self._interrupt()
        elif pkt is None or od is None:
            reason = "waiting"
            v, w = 0.0, 0.0
            self._interrupt()
        elif age_d > p.stale_s or age_o > p.stale_s:
            reason = "stale_depth" if age_d > p.stale_s else "stale_odometry"
            st.stale_ticks += 1
            if self._stale_since is None:
                self._stale_since = now
                self._ramp_base = self._last_tracked if self._tracking else self._applied
            self._tracking = False
            k = 0.0 if p.ramp_s <= 0 else max(0.0, 1.0 - (now - self._stale_since) / p.ramp_s)
            v, w = self._ramp_base[0] * k, self._ramp_base[1] * k
            ramp = k
        else:
            reason = "track"
            x, y, th = pose if pose is not None else self._pose_now(od, now)
            if not self._tracking:
                if self._last_ctrl_t is None or p.reanchor_on_resume:
                    self.controller.reset(x, y, th)
                self._tracking = True
                self._stale_since = None
                dt = p.period_s
            else:
                dt = max(0.0, now - (self._last_ctrl_t if self._last_ctrl_t is not None else now - p.period_s))
            self._last_ctrl_t = now
            v_d, w_d = pkt.v_d, pkt.omega_d
            ndiag = goal = blind = guard = None
            nav = self.nav if (self.nav is not None and self.nav.active) else None
            if nav is not None:
                # goal-directed (or wandering) navigation over the local map; the guidance's
                # fuzzy speed caps v (the paper's speed law as the near-field reflex), the guard
                # governs below
                nc = nav.command((x, y, th), now, v_cap=None if pkt.invalid else pkt.v_d)
                v_d, w_d = nc.v_mps, nc.omega_radps
                ndiag = NavDiag(nc.state, nc.heading_rad, nc.cost_to_go_m, nc.heading_error_rad)
            elif self._goal is not None and pkt.open and p.goal_gain_radps > 0:
                e = math.atan2(self._goal[1] - y, self._goal[0] - x) - th
                e = math.atan2(math.sin(e), math.cos(e))
                # not back towards an obstacle that left the camera's narrow view (guard memory)
                reach = getattr(self.guidance, "react_range_m", 1.0) + (
                    self.guard.params.radius_m if self.guard is not None else 0.0)
                biased = self.guard is None or self.guard.side_clear((x, y, th), 1 if e > 0 else -1, reach)
                if biased:
                    w_d += p.goal_gain_radps * math.tanh(2.0 * e)
                goal = GoalDiag(e, biased)
            if self.guard is not None and pkt.invalid and nav is None:
                # no usable view: an obstacle inside the camera's minimum range (the guard
                # remembers it) -> turn in place until the view clears
                w_d = self.guard.blind_turn((x, y, th))
                blind = w_d
            if self.guard is not None:
                gd = self.guard.govern(v_d, w_d, (x, y, th), float(od.v_mps), escape=nav is None)
                v_d, w_d = gd.v_mps, gd.omega_radps
            if nav is not None and v_d <= 0.0:
                # a turn in place: anchor the reference at the robot, else law R turns any
                # position error into forward speed (−ω·(x_e + y_e)) while v_d is 0
                self.controller.reset(x, y, th)
            c = self.controller.step(x, y, th, v_d, w_d, dt, omega_meas=float(od.omega_radps))
            v, w = float(c.v_c_mps), float(c.omega_c_radps)
            if self.guard is not None:
                v, w = self._clamp(v, w)
                gc = self.guard.govern(v, w, (x, y, th), float(od.v_mps), escape=False)
                if gc.limited:
                    # the controller must not chase a reference that ran ahead of the governed robot;
                    # the re-anchored controller would also lose the turn, so the governed command
                    # keeps the (guarded) feed-forward turn rate: turning is what frees the robot
                    v = gc.v_mps
                    self.controller.reset(x, y, th)
                    if abs(w_d) > abs(w):
                        w = w_d
                guard = GuardDiag(gd.v_mps, gd.limited, gd.escape, gd.n_points, gd.nearest_m, gc.limited)
            if (v, w) != (c.v_c_mps, c.omega_c_radps):
                c = replace(c, v_c_mps=v, omega_c_radps=w)   # the command after the guard
            track = TrackDiag(v_d, w_d, x, y, th, c, ndiag, goal, blind, guard)
            self._last_tracked = (v, w)

        v, w = self._clamp(v, w)
        st.reasons[reason] = st.reasons.get(reason, 0) + 1

        # 3. the command link (stops are local safety actions and bypass it)
        lost = False
        deliver = True
        if stop:
            self._applied = (0.0, 0.0)
        else:
            st.commands_sent += 1
            arrived = self.channels.command.transmit((now, v, w), now)
            if arrived:
                _, v, w = arrived[-1]
                self._applied = (v, w)
            else:
                lost = True
                st.commands_lost += 1
                if self.channels.on_command_loss == "zero":
                    v, w = 0.0, 0.0
                    self._applied = (0.0, 0.0)
                else:
                    deliver = False
                    v, w = self._applied
        deliver = deliver and not stop
        diag = Diagnostics(now, frame_lost, age_d, age_o, gdiag, ramp, track)
        return Decision(v, w, reason, diag, deliver=deliver, stop=stop, command_lost=lost)

    def _interrupt(self) -> None:
        self._tracking = False
        self._stale_since = None
        self._last_tracked = (0.0, 0.0)


def apply_decision(conn: Any, d: Decision, now: float, lease_s: float) -> None:
    """Hand one decision to a driver connection core (or anything with command/stop)."""
    if d.stop:
        conn.stop(now)
    elif d.deliver:
        conn.command(d.v_mps, d.omega_radps, now, lease_s=lease_s)
