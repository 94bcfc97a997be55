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
from dataclasses import dataclass, field
from typing import Any, Protocol

from cpsnav.config import ChannelSpec, CpsnavConfig, LoopParams

__all__ = [
    "Loop", "Decision", "LoopStats", "Link", "IdealLink", "make_link", "Channels",
    "apply_decision", "REASONS",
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


# ------------------------------------------------------------------------------- output
@dataclass(frozen=True)
class Decision:
    """What one tick decided.

    ``v_mps``/``omega_radps`` is the command in effect at the robot after this tick (the held
    one if the packet was lost under ``hold``). ``deliver``: hand (v, ω) to the driver
    (``Connection.command``); ``stop``: call ``Connection.stop``; neither: leave the driver
    alone (its lease runs on). ``reason`` is one of :data:`REASONS`; ``diagnostics`` is a flat,
    JSON-able record of everything the tick saw and computed."""

    v_mps: float
    omega_radps: float
    reason: str
    diagnostics: dict
    deliver: bool = True
    stop: bool = False
    command_lost: bool = False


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

            self.guard = Guard(config.safety, config.camera, self.params.lease_s)
        self.nav = None
        if self.guard is not None and config.nav.enabled:
            from cpsnav.nav import Navigator

            self.nav = Navigator(config.nav, config.safety, config.camera, self.guard)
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
                from cpsnav.control import integrate_unicycle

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
        diag: dict[str, Any] = {"t": now}
        frame_lost = False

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
                newest = max(arrived, key=lambda q: q.t_in)
                if self._pkt is None or newest.t_in >= self._pkt.t_in:
                    self._pkt = newest
            else:
                frame_lost = True
                st.frames_lost += 1
            _guidance_diag(diag, g)
        if odometry is not None:
            self._odom = odometry

        pkt, od = self._pkt, self._odom
        if self.guard is not None and frame is not None and od is not None:
            pose = self._pose_now(od, now)
            self.guard.observe(frame, pose, now)
            if self.nav is not None:
                self.nav.observe(frame, pose, now)
        age_d = None if pkt is None else now - pkt.t_in
        age_o = None if od is None else now - float(od.stamp_s)
        diag["age_depth_s"] = age_d
        diag["age_odom_s"] = age_o
        diag["frame_lost"] = frame_lost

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
            diag["ramp"] = k
        else:
            reason = "track"
            x, y, th = self._pose_now(od, now)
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
            nav = self.nav if (self.nav is not None and self.nav.active) else None
            if nav is not None:
                # goal-directed (or wandering) navigation over the local map; the guidance's
                # fuzzy speed caps v (the paper's speed law as the near-field reflex), the guard
                # governs below
                nc = nav.command((x, y, th), now, v_cap=None if pkt.invalid else pkt.v_d)
                v_d, w_d = nc.v_mps, nc.omega_radps
                diag.update(nav_state=nc.state, nav_heading=nc.heading_rad, nav_cost_m=nc.cost_to_go_m,
                            nav_error=nc.heading_error_rad)
            elif self._goal is not None and pkt.open and p.goal_gain_radps > 0:
                e = math.atan2(self._goal[1] - y, self._goal[0] - x) - th
                e = math.atan2(math.sin(e), math.cos(e))
                diag["goal_bearing_rad"] = e
                # not back towards an obstacle that left the camera's narrow view (guard memory)
                reach = getattr(self.guidance, "react_range_m", 1.0) + (
                    self.guard.params.radius_m if self.guard is not None else 0.0)
                if self.guard is None or self.guard.side_clear((x, y, th), 1 if e > 0 else -1, reach):
                    w_d += p.goal_gain_radps * math.tanh(2.0 * e)
                    diag["goal_bias"] = True
            if self.guard is not None and pkt.invalid and nav is None:
                # no usable view: an obstacle inside the camera's minimum range (the guard
                # remembers it) -> turn in place until the view clears
                w_d = self.guard.blind_turn((x, y, th))
                diag["guard_blind_turn"] = w_d
            if self.guard is not None:
                gd = self.guard.govern(v_d, w_d, (x, y, th), float(od.v_mps), escape=nav is None)
                v_d, w_d = gd.v_mps, gd.omega_radps
                diag.update(guard_v_d=v_d, guard_limited=gd.limited, guard_escape=gd.escape,
                            guard_points=gd.n_points, guard_nearest_m=gd.nearest_m)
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
                diag["guard_v_c_limited"] = gc.limited
            diag.update(v_d=v_d, omega_d=w_d, v_c=v, omega_c=w, xe=c.xe_m, ye=c.ye_m,
                        theta_e=c.theta_e_rad, s1=c.s1, s2=c.s2, saturated=c.saturated,
                        x=x, y=y, theta=th, xd=c.xd_m, yd=c.yd_m, thetad=c.thetad_rad)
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
        diag.update(reason=reason, v=v, omega=w, command_lost=lost, deliver=deliver and not stop, stop=stop)
        return Decision(v, w, reason, diag, deliver=deliver and not stop, stop=stop, command_lost=lost)

    def _interrupt(self) -> None:
        self._tracking = False
        self._stale_since = None
        self._last_tracked = (0.0, 0.0)


def _guidance_diag(diag: dict, g: Any) -> None:
    diag.update(
        seq=int(getattr(g, "seq", -1)), g_v_d=float(g.v_d_mps), g_omega_d=float(g.omega_d_radps),
        regime=getattr(g, "regime", None), xc_n=getattr(g, "xc_n", None),
        center_depth_m=getattr(g, "center_depth_m", None),
        obstacle_fraction=getattr(g, "obstacle_fraction", None),
        min_obstacle_depth_m=getattr(g, "min_obstacle_depth_m", None),
        g_stopped=getattr(g, "stopped", None),
    )


def apply_decision(conn: Any, d: Decision, now: float, lease_s: float) -> None:
    """Hand one decision to a driver connection core (or anything with command/stop)."""
    if d.stop:
        conn.stop(now)
    elif d.deliver:
        conn.command(d.v_mps, d.omega_radps, now, lease_s=lease_s)
