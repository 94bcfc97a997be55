"""The sans-I/O P2OS/ARCOS client connection: bytes and ``now`` in, bytes and events out.

Nothing here touches a port, a thread or a clock. Drive it with::

    conn = Connection(ConnectionConfig(), model=None)
    conn.start(now)
    loop:
        conn.feed(bytes_read, now)          # may queue replies (next handshake step)
        port.write(conn.tick(now))          # everything due now
        for ev in conn.events(): ...

Lifecycle (docs/protocol.md §4): SYNC0 -> SYNC1 -> SYNC2 (each answer must carry its step id;
a wrong id or a timeout restarts at SYNC0), ``OPEN 1``, ``CONFIG 1`` (re-sent until answered or
given up), the limits ``SETV, SETA +, SETA -, SETRV, SETRA +, SETRA -`` from the robot model
and CONFIG, optionally ``SONAR``; the first SIP baselines odometry at (0, 0, 0) and completes
the connect. A SIP in reply to SYNC0 means a previous client left the robot OPEN (stale link):
``SONAR 0, CLOSE 1``, drain, up to three times while SIPs keep coming, then a last try after
the watchdog, then resync.

Safety model:

* Motors are enabled only by :meth:`Connection.enable`, verified by the SIP FLAGS (bit 0 on,
  bit 5 e-stop off). After a reconnect, a lost link or an e-stop a new ``enable`` is needed;
  if the robot reports motors on at connect we send ``ENABLE 0``.
* Every motion command is a *lease* (default 0.5 s). Motion frames are emitted only by
  :meth:`command` (the owner renewing the lease, identical re-sends rate-limited to one per
  ``resend_s``) or, if ``resend_in_tick``, by :meth:`tick` while the lease is still valid. At
  expiry exactly one zero command is sent and then no motion frame until the next command().
* :meth:`close` sends zero velocity, ``ENABLE 0`` and ``CLOSE 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from p2os.codec import SyncInfo, decode_config, decode_sip, decode_sync2, encode_command
from p2os.errors import ConnectionLostError
from p2os.errors import DecodeError, EStopActive, MotorsNotEnabled, P2OSError, UnknownRobot
from p2os.handshake import HANDSHAKE_STATES, SYNC_STATES, TRANSITIONS, Action, Input, State, classify
from p2os.models import RobotModel, load_model
from p2os.odometry import Odometry, OdometryTracker, PlausibilityGates
from p2os.parser import FrameParser
from p2os.tables import FLAG_BITS, INT_MAX, PacketType

__all__ = [
    "Connection", "ConnectionConfig", "State", "Limits", "Event",
    "Connected", "ConnectFailed", "ConfigReceived", "OdometryUpdated", "MotorsChanged",
    "EnableFailed", "EStopChanged", "ConnectionLost", "Implausible", "LeaseExpired",
    "StaleLink", "BaudChange", "Closed", "Packet", "BAUD_CODES",
]

BAUD_CODES = {9600: 0, 19200: 1, 38400: 2, 57600: 3, 115200: 4}   # HOSTBAUD argument (§3)


@dataclass(frozen=True)
class ConnectionConfig:
    """Timing and behaviour of the connection. All times in seconds."""

    sync_retry_s: float = 0.3          # wait per SYNC reply before restarting at SYNC0
    connect_timeout_s: float = 5.0     # whole handshake, including stale-link recovery
    config_retry_s: float = 0.2        # CONFIG 1 re-sent this often ...
    config_timeout_s: float = 1.0      # ... until answered or given up (model limits then)
    lost_link_s: float = 0.5           # no SIP for this long -> ConnectionLost
    lease_s: float = 0.5               # default lifetime of a motion command
    resend_s: float = 0.25             # identical motion re-sent at most this often
    resend_in_tick: bool = True        # tick() keeps a *valid* lease fed (off in the threaded wrapper)
    idle_pulse_s: float | None = None  # PULSE when idle; only while the robot reports standing still
    enable_timeout_s: float = 1.0      # ENABLE 1 must show in FLAGS within this
    motors_stale_s: float = 0.3        # motors_enabled needs a SIP saying so at most this old
    drive: str = "vel"                 # "vel" (VEL + RVEL) or "vel2" (wheel speeds)
    sonar: bool | None = None          # None: leave as is; True/False: SONAR 1/0 at connect
    max_v_mps: float | None = None     # optional tighter limits than model/CONFIG
    max_omega_radps: float | None = None
    accel_mps2: float | None = None
    decel_mps2: float | None = None
    rot_accel_radps2: float | None = None
    rot_decel_radps2: float | None = None
    stale_drain_s: float = 0.3
    stale_max_closes: int = 3
    stale_final_wait_s: float = 2.5    # past the 2 s ARCOS watchdog
    serial: bool = False               # the transport is a real serial line (baud matters)
    baud: int = 9600                   # current host baud
    baud_sweep: tuple[int, ...] = ()   # bauds to try when SYNC0 stays silent (serial only)
    sweep_tries_per_baud: int = 2
    host_baud: int | None = None       # HOSTBAUD target (e.g. 38400) if CONFIG ResetBaud == 2
    baud_switch_timeout_s: float = 0.9
    trace_packets: bool = False        # emit Packet events for every frame both ways
    gates: PlausibilityGates = field(default_factory=PlausibilityGates)

    def __post_init__(self) -> None:
        if self.drive not in ("vel", "vel2"):
            raise ValueError(f"drive must be 'vel' or 'vel2', not {self.drive!r}")
        for name in ("sync_retry_s", "connect_timeout_s", "lost_link_s", "lease_s", "resend_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a positive number, not {v!r}")
        if self.host_baud is not None and self.host_baud not in BAUD_CODES:
            raise ValueError(f"host_baud must be one of {sorted(BAUD_CODES)}")


@dataclass(frozen=True)
class Limits:
    v_mps: float
    omega_radps: float
    accel_mps2: float
    decel_mps2: float
    rot_accel_radps2: float
    rot_decel_radps2: float


# ------------------------------------------------------------------------------ events


class Event:
    """Base of every connection event (all frozen dataclasses)."""


@dataclass(frozen=True)
class Connected(Event):
    sync_info: SyncInfo
    model: RobotModel
    stamp_s: float


@dataclass(frozen=True)
class ConnectFailed(Event):
    reason: str
    error: type = P2OSError
    stamp_s: float = 0.0


@dataclass(frozen=True)
class ConfigReceived(Event):
    config: dict
    stamp_s: float


@dataclass(frozen=True)
class OdometryUpdated(Event):
    odom: Odometry


@dataclass(frozen=True)
class MotorsChanged(Event):
    enabled: bool
    stamp_s: float


@dataclass(frozen=True)
class EnableFailed(Event):
    reason: str
    stamp_s: float


@dataclass(frozen=True)
class EStopChanged(Event):
    active: bool
    stamp_s: float


@dataclass(frozen=True)
class ConnectionLost(Event):
    reason: str
    stamp_s: float


@dataclass(frozen=True)
class Implausible(Event):
    reason: str
    stamp_s: float


@dataclass(frozen=True)
class LeaseExpired(Event):
    stamp_s: float


@dataclass(frozen=True)
class StaleLink(Event):
    closes: int
    stamp_s: float


@dataclass(frozen=True)
class BaudChange(Event):
    """The transport must switch to ``baud`` after writing the bytes of this tick."""

    baud: int
    stamp_s: float


@dataclass(frozen=True)
class Closed(Event):
    reason: str
    stamp_s: float


@dataclass(frozen=True)
class Packet(Event):
    """A frame body in (``rx``) or out (``tx``); only with ``trace_packets``."""

    direction: str
    body: bytes
    stamp_s: float


@dataclass
class _Lease:
    v_mps: float
    omega_radps: float
    expires: float


# -------------------------------------------------------------------------- connection


def _frame_body(fr: bytes) -> bytes:
    return fr[3:-2]


class Connection:
    """Sans-I/O P2OS client. See the module docstring."""

    def __init__(self, config: ConnectionConfig | None = None, model: RobotModel | None = None) -> None:
        self.cfg = config or ConnectionConfig()
        self._model_override = model
        self.model: RobotModel | None = model
        self.parser = FrameParser()
        self.state = State.IDLE
        self.sync_info: SyncInfo | None = None
        self.config: dict[str, Any] = {}
        self.limits: Limits | None = None
        self.baud = self.cfg.baud
        self._out = bytearray()
        self._events: list[Event] = []
        self._tracker: OdometryTracker | None = None
        self.odometry: Odometry | None = None
        self._reset_session()
        self.stats = {"sips": 0, "tx_frames": 0, "motion_frames": 0, "zero_frames": 0,
                      "implausible": 0, "stale_closes": 0, "connects": 0}

    # ------------------------------------------------------------------ internals
    def _reset_session(self) -> None:
        self._deadline: float | None = None       # per-state timer
        self._connect_deadline: float | None = None
        self._config_done = False
        self._config_next: float | None = None
        self._config_give_up: float | None = None
        self._limits_sent = False
        self._have_sip = False
        self._last_sip: float | None = None
        self._last_tx: float | None = None
        self._last_motion_tx: float | None = None
        self._last_motion_args: tuple | None = None
        self._lease: _Lease | None = None
        self._enable_latch = False
        self._enable_deadline: float | None = None
        self._motors_reported = False
        self._estop_reported: bool | None = None
        self._motors_state = False
        self._sips_overdue = False
        self._implausible_config: set[str] = set()
        self._stale_closes = 0
        self._stale_sips = 0
        self._stale_final = False
        self._sweep_silent = 0
        self._sweep_index = 0
        self._silent_sync0 = 0            # SYNC0s in a row with no answer at all
        self._last_sync0: float | None = None
        self._sync0_due = False           # a restart is waiting to send SYNC0
        self._baud_prev: int | None = None
        self._baud_pulse_at: float | None = None
        self._opened = False
        self._started_at: float | None = None

    def _emit(self, ev: Event) -> None:
        self._events.append(ev)

    def _send(self, fr: bytes, now: float) -> None:
        self._out += fr
        self._last_tx = now
        self.stats["tx_frames"] += 1
        if self.cfg.trace_packets:
            self._emit(Packet("tx", _frame_body(fr), now))

    def _cmd(self, name: str, arg: int | None, now: float) -> None:
        self._send(encode_command(name, arg), now)

    # ------------------------------------------------------------------ properties
    @property
    def connected(self) -> bool:
        return self.state is State.READY

    @property
    def motors_enabled(self) -> bool:
        """Enabled by us *and* confirmed by the robot (FLAGS bit 0 on, bit 5 off) in a SIP at
        most ``motors_stale_s`` old (as of the last :meth:`tick`). While SIPs are overdue the
        motors are "not confirmed" and this is False; a fresh SIP that still shows them on makes
        it True again, one that shows them off needs a new :meth:`enable`. (:meth:`command`
        keeps working through such a gap: the lease and ``lost_link_s`` bound it.)"""
        return self._motors_state and not self._sips_overdue

    @property
    def estop_active(self) -> bool:
        return bool(self._estop_reported)

    @property
    def lease_active(self) -> bool:
        return self._lease is not None

    def events(self) -> list[Event]:
        ev, self._events = self._events, []
        return ev

    # ------------------------------------------------------------------ lifecycle
    def start(self, now: float) -> None:
        """Begin (or restart) the handshake. Odometry restarts at the origin."""
        self.parser.reset()
        self._reset_session()
        self.sync_info = None
        self.config = {}
        self.limits = None
        self.model = self._model_override
        self._tracker = None
        self.odometry = None
        self._started_at = now
        self._connect_deadline = now + self.cfg.connect_timeout_s
        self._to_sync0(now)

    reconnect = start

    def _to_sync0(self, now: float) -> None:
        self.state = State.SYNC0
        self._cmd("SYNC0", None, now)
        self._last_sync0 = now
        self._sync0_due = False
        self._deadline = now + self.cfg.sync_retry_s

    def _fail(self, reason: str, error: type, now: float) -> None:
        if self._opened:
            self._cmd("CLOSE", 1, now)
            self._opened = False
        self.state = State.FAILED
        self._deadline = None
        self._emit(ConnectFailed(reason, error, now))

    def close(self, now: float) -> None:
        """Zero velocity, ENABLE 0, CLOSE 1 (whatever the state, best effort), then CLOSED."""
        if self.state in (State.CLOSED, State.IDLE):
            self.state = State.CLOSED
            return
        if self._opened or self.state in (State.READY, State.LOST, State.OPENING, State.BAUD_SWITCH):
            self._send_zero(now)
            self._cmd("ENABLE", 0, now)
            self._cmd("CLOSE", 1, now)
        elif self.state is not State.FAILED:
            self._cmd("CLOSE", 1, now)   # a half-done handshake leaves the robot at READY
        self._lease = None
        self._enable_latch = False
        self._set_motors(False, now)
        self._opened = False
        self.state = State.CLOSED
        self._emit(Closed("closed by client", now))

    # ------------------------------------------------------------------ input
    def feed(self, data: bytes, now: float) -> None:
        for body in self.parser.feed(data, now):
            if self.cfg.trace_packets:
                self._emit(Packet("rx", body, now))
            self._on_packet(body, now)

    def _on_packet(self, body: bytes, now: float) -> None:
        typ = body[0]
        st = self.state
        is_sip = typ in PacketType.SIP_TYPES
        if st in SYNC_STATES:
            inp = classify(body)
            if inp is not None:
                self._transition(inp, now, body)
            return
        if st in (State.OPENING, State.BAUD_SWITCH, State.READY):
            if st is State.BAUD_SWITCH:
                self._baud_switched(now)
            if typ == PacketType.CONFIG:
                self._on_config(body, now)
            elif is_sip:
                self._on_sip(body, now)
            elif typ in (PacketType.RESET_FE, PacketType.RESET_FF):
                self._lose(f"controller reset packet 0x{typ:02X}", now)
            return
        # LOST / FAILED / CLOSED / IDLE: ignore (a reconnect starts from scratch)

    # ------------------------------------------------------------------ handshake (p2os.handshake)
    def _transition(self, inp: Input, now: float, body: bytes = b"") -> None:
        entry = TRANSITIONS.get((self.state, inp))
        if entry is None:
            return
        action, nxt = entry
        if nxt is not None:
            self.state = nxt
        self._ACTIONS[action](self, now, body)

    def _hs_send_sync1(self, now: float, body: bytes) -> None:
        self._sweep_silent = 0
        self._silent_sync0 = 0
        self._cmd("SYNC1", None, now)
        self._deadline = now + self.cfg.sync_retry_s

    def _hs_send_sync2(self, now: float, body: bytes) -> None:
        self._cmd("SYNC2", None, now)
        self._deadline = now + self.cfg.sync_retry_s

    def _hs_restart(self, now: float, body: bytes) -> None:
        # a wrong step id: SYNC0 again, but never sooner than sync_retry_s after the last one
        last = self._last_sync0 if self._last_sync0 is not None else now - self.cfg.sync_retry_s
        self._deadline = max(now, last + self.cfg.sync_retry_s)
        self._sync0_due = True
        if self._deadline <= now:
            self._to_sync0(now)

    def _hs_resync(self, now: float, body: bytes) -> None:
        self._to_sync0(now)

    def _hs_retry_sync0(self, now: float, body: bytes) -> None:
        cfg = self.cfg
        if self._sync0_due:           # a restart's delayed SYNC0, not an unanswered one
            self._to_sync0(now)
            return
        self._silent_sync0 += 1
        if cfg.baud_sweep and cfg.serial:
            self._sweep_silent += 1
            if self._sweep_silent >= cfg.sweep_tries_per_baud:
                self._sweep_silent = 0
                self._sweep_index = (self._sweep_index + 1) % len(cfg.baud_sweep)
                self.baud = cfg.baud_sweep[self._sweep_index]
                self._emit(BaudChange(self.baud, now))
        if self._silent_sync0 >= 2:
            # a controller left at READY (client died mid-handshake) ignores SYNC0 until closed
            self._cmd("CLOSE", 1, now)
        self._to_sync0(now)

    def _hs_open(self, now: float, body: bytes) -> None:
        self._on_sync2(body, now)

    def _hs_stale_close(self, now: float, body: bytes) -> None:
        self._begin_stale(now)

    def _hs_stale_sip(self, now: float, body: bytes) -> None:
        self._stale_sips += 1

    def _hs_stale_next(self, now: float, body: bytes) -> None:
        cfg = self.cfg
        if self._stale_final or self._stale_sips == 0:
            self._to_sync0(now)
        elif self._stale_closes < cfg.stale_max_closes:
            self._stale_close(now)
        else:
            # SIPs persist: wait past the watchdog, then a last try
            self.state = State.STALE_DRAIN
            self._stale_final = True
            self._cmd("CLOSE", 1, now)
            self._deadline = now + cfg.stale_final_wait_s

    def _hs_ignore(self, now: float, body: bytes) -> None:
        pass

    _ACTIONS = {
        Action.SEND_SYNC1: _hs_send_sync1, Action.SEND_SYNC2: _hs_send_sync2, Action.OPEN: _hs_open,
        Action.RESTART: _hs_restart, Action.RESYNC: _hs_resync, Action.RETRY_SYNC0: _hs_retry_sync0,
        Action.STALE_CLOSE: _hs_stale_close, Action.STALE_SIP: _hs_stale_sip,
        Action.STALE_NEXT: _hs_stale_next, Action.IGNORE: _hs_ignore,
    }

    def _on_sync2(self, body: bytes, now: float) -> None:
        try:
            info = decode_sync2(body)
        except DecodeError:
            self._to_sync0(now)
            return
        self.sync_info = info
        if self._model_override is not None:
            self.model = self._model_override
        else:
            try:
                self.model = load_model(info.subclass)
            except UnknownRobot as exc:
                self._cmd("CLOSE", 1, now)
                self.state = State.FAILED
                self._deadline = None
                self._emit(ConnectFailed(str(exc), UnknownRobot, now))
                return
            except P2OSError as exc:
                self._cmd("CLOSE", 1, now)
                self.state = State.FAILED
                self._emit(ConnectFailed(str(exc), P2OSError, now))
                return
        self._tracker = OdometryTracker(self.model, gates=self.cfg.gates)
        self.state = State.OPENING
        self._cmd("OPEN", 1, now)
        self._opened = True
        self._cmd("CONFIG", 1, now)
        self._config_next = now + self.cfg.config_retry_s
        self._config_give_up = now + self.cfg.config_timeout_s
        self._deadline = None

    def _on_config(self, body: bytes, now: float) -> None:
        try:
            cfg = decode_config(body)
        except DecodeError:
            return
        self.config = cfg
        self._emit(ConfigReceived(dict(cfg), now))
        if self.state is State.OPENING and not self._config_done:
            self._config_done = True
            if (self.cfg.host_baud and self.cfg.serial and cfg.get("resetbaud") == 2
                    and self.cfg.host_baud > self.baud):
                self._begin_baud_switch(now)
                return
            self._send_setup(now)
            self._maybe_ready(now)

    def _on_sip(self, body: bytes, now: float) -> None:
        try:
            sip = decode_sip(body)
        except DecodeError as exc:
            self.stats["implausible"] += 1
            self._emit(Implausible(f"undecodable SIP: {exc}", now))
            return
        assert self._tracker is not None
        odom = self._tracker.update(sip, now)
        self.odometry = odom
        self.stats["sips"] += 1
        self._last_sip = now
        self._sips_overdue = False
        self._have_sip = True
        for reason in odom.implausible:
            self.stats["implausible"] += 1
            self._emit(Implausible(reason, now))
        self._emit(OdometryUpdated(odom))
        estop = sip.flag(FLAG_BITS["estop"])
        if estop != self._estop_reported:
            if self._estop_reported is not None or estop:
                self._emit(EStopChanged(estop, now))
            self._estop_reported = estop
            if estop:
                self._lease = None
                self._enable_latch = False
                if self._enable_deadline is not None:
                    self._enable_deadline = None
                    self._emit(EnableFailed("e-stop active: enable refused", now))
        self._motors_reported = sip.flag(FLAG_BITS["motors"])
        if self._enable_deadline is not None and self._motors_reported and not estop:
            self._enable_deadline = None
        self._update_motors(now)
        if self.state is State.OPENING:
            self._maybe_ready(now)

    def _update_motors(self, now: float) -> None:
        on = (self._enable_latch and self._enable_deadline is None and self._motors_reported
              and not self._estop_reported)
        if self._enable_latch and self._enable_deadline is None and not self._motors_reported \
                and self.state is State.READY:
            # the robot dropped the motors by itself (button, watchdog, stall), perhaps while
            # its SIPs were overdue: a later "on" must not count without a new enable
            self._enable_latch = False
            self._lease = None
        self._set_motors(on, now)

    def _set_motors(self, on: bool, now: float) -> None:
        if on != self._motors_state:
            self._motors_state = on
            self._emit(MotorsChanged(on, now))

    def _maybe_ready(self, now: float) -> None:
        if self.state is not State.OPENING or not self._config_done or not self._have_sip:
            return
        if self._motors_reported:
            self._cmd("ENABLE", 0, now)   # never inherit enabled motors
        self.state = State.READY
        self.stats["connects"] += 1
        assert self.sync_info is not None and self.model is not None
        self._emit(Connected(self.sync_info, self.model, now))

    # ------------------------------------------------------------------ setup
    def _compute_limits(self) -> Limits:
        m = self.model
        assert m is not None
        c = self.config

        g = self.cfg.gates
        most = {"transvelmax": g.v_max_mps * 1000, "transveltop": g.v_max_mps * 1000,
                "rotvelmax": g.omega_max_dps, "rotveltop": g.omega_max_dps,
                "transaccel": g.accel_max_mps2 * 1000, "transdecel": g.accel_max_mps2 * 1000,
                "rotaccel": g.rot_accel_max_dps2, "rotdecel": g.rot_accel_max_dps2}

        def pos(key: str) -> float | None:
            v = c.get(key)
            if not (isinstance(v, int) and v > 0):
                return None
            if v > most[key]:   # e.g. 65535: a corrupt or foreign CONFIG; never drive on it
                self._implausible_config.add(f"CONFIG {key} {v} is implausible (at most {most[key]:g}); "
                                             "using the robot model's value")
                return None
            return float(v)

        v = m.max_trans_vel_mps
        if pos("transvelmax"):
            v = pos("transvelmax") / 1000.0
        if pos("transveltop"):
            v = min(v, pos("transveltop") / 1000.0)
        w = math.radians(m.max_rot_vel_dps)
        if pos("rotvelmax"):
            w = math.radians(pos("rotvelmax"))
        if pos("rotveltop"):
            w = min(w, math.radians(pos("rotveltop")))
        acc = pos("transaccel") / 1000.0 if pos("transaccel") else m.max_trans_accel_mps2
        dec = pos("transdecel") / 1000.0 if pos("transdecel") else m.max_trans_accel_mps2
        racc = math.radians(pos("rotaccel")) if pos("rotaccel") else math.radians(m.max_rot_accel_dps2)
        rdec = math.radians(pos("rotdecel")) if pos("rotdecel") else math.radians(m.max_rot_accel_dps2)
        f = self.cfg
        if f.max_v_mps is not None:
            v = min(v, f.max_v_mps)
        if f.max_omega_radps is not None:
            w = min(w, f.max_omega_radps)
        acc = f.accel_mps2 if f.accel_mps2 is not None else acc
        dec = f.decel_mps2 if f.decel_mps2 is not None else dec
        racc = f.rot_accel_radps2 if f.rot_accel_radps2 is not None else racc
        rdec = f.rot_decel_radps2 if f.rot_decel_radps2 is not None else rdec
        return Limits(v, w, acc, dec, racc, rdec)

    def _send_setup(self, now: float) -> None:
        self._implausible_config = set()
        lim = self._compute_limits()
        self.limits = lim
        for reason in sorted(self._implausible_config):
            self.stats["implausible"] += 1
            self._emit(Implausible(reason, now))

        def mm(x: float) -> int:
            return max(1, min(32767, int(round(x * 1000.0))))

        def deg(x: float) -> int:
            return max(1, min(32767, int(round(math.degrees(x)))))

        self._cmd("SETV", mm(lim.v_mps), now)
        self._cmd("SETA", mm(lim.accel_mps2), now)
        self._cmd("SETA", -mm(lim.decel_mps2), now)
        self._cmd("SETRV", deg(lim.omega_radps), now)
        self._cmd("SETRA", deg(lim.rot_accel_radps2), now)
        self._cmd("SETRA", -deg(lim.rot_decel_radps2), now)
        if self.cfg.sonar is not None:
            self._cmd("SONAR", 1 if self.cfg.sonar else 0, now)
        self._limits_sent = True

    def _begin_baud_switch(self, now: float) -> None:
        target = self.cfg.host_baud
        assert target is not None
        self._cmd("HOSTBAUD", BAUD_CODES[target], now)
        self._baud_prev = self.baud
        self.baud = target
        self._emit(BaudChange(target, now))
        self.state = State.BAUD_SWITCH
        self._baud_pulse_at = now + 0.02
        self._deadline = now + self.cfg.baud_switch_timeout_s

    def _baud_switched(self, now: float) -> None:
        self.state = State.OPENING
        self._deadline = None
        self._send_setup(now)

    def _begin_stale(self, now: float) -> None:
        self._stale_closes = 0
        self._stale_final = False
        self._stale_close(now)

    def _stale_close(self, now: float) -> None:
        self.state = State.STALE_DRAIN
        self._cmd("SONAR", 0, now)
        self._cmd("CLOSE", 1, now)
        self._stale_closes += 1
        self.stats["stale_closes"] += 1
        self._stale_sips = 0
        self._deadline = now + self.cfg.stale_drain_s
        self._emit(StaleLink(self._stale_closes, now))

    # ------------------------------------------------------------------ timers
    def tick(self, now: float) -> bytes:
        """Advance timers to ``now`` and return every byte to write now."""
        st = self.state
        cfg = self.cfg
        if st in HANDSHAKE_STATES and self._connect_deadline is not None and now >= self._connect_deadline:
            where = {State.SYNC0: "no answer to SYNC0", State.SYNC1: "no answer to SYNC1",
                     State.SYNC2: "no answer to SYNC2", State.STALE_DRAIN: "stale link did not close",
                     State.OPENING: "no SIP after OPEN", State.BAUD_SWITCH: "baud switch failed"}[st]
            from p2os.errors import ConnectTimeout
            self._fail(f"robot did not answer the handshake within {cfg.connect_timeout_s:g} s ({where})",
                       ConnectTimeout, now)
        elif st in SYNC_STATES:
            if self._deadline is not None and now >= self._deadline:
                self._transition(Input.TIMEOUT, now)
        elif st is State.OPENING:
            if not self._config_done:
                if self._config_give_up is not None and now >= self._config_give_up:
                    self._config_done = True
                    self._send_setup(now)
                    self._maybe_ready(now)
                elif self._config_next is not None and now >= self._config_next:
                    self._cmd("CONFIG", 1, now)
                    self._config_next = now + cfg.config_retry_s
        elif st is State.BAUD_SWITCH:
            if self._deadline is not None and now >= self._deadline:
                # controller did not follow: revert
                self.baud = self._baud_prev or cfg.baud
                self._emit(BaudChange(self.baud, now))
                self._baud_switched(now)
            elif self._baud_pulse_at is not None and now >= self._baud_pulse_at:
                self._cmd("PULSE", None, now)
                self._baud_pulse_at = now + 0.1
        elif st is State.READY:
            self._tick_ready(now)
        out = bytes(self._out)
        self._out.clear()
        return out

    def _tick_ready(self, now: float) -> None:
        cfg = self.cfg
        self._sips_overdue = self._last_sip is not None and now - self._last_sip > cfg.motors_stale_s
        if self._last_sip is not None and now - self._last_sip > cfg.lost_link_s:
            self._lose(f"no SIP for {now - self._last_sip:.3f} s (limit {cfg.lost_link_s:g} s)", now)
            return
        if self._enable_deadline is not None and now >= self._enable_deadline:
            self._enable_deadline = None
            self._enable_latch = False
            self._emit(EnableFailed("motors did not report enabled (FLAGS bit 0)", now))
        lease = self._lease
        if lease is not None:
            if now >= lease.expires:
                self._lease = None
                self._send_zero(now)
                self._emit(LeaseExpired(now))
            elif cfg.resend_in_tick and (self._last_motion_tx is None or now - self._last_motion_tx >= cfg.resend_s):
                self._send_motion(lease.v_mps, lease.omega_radps, now)
        elif cfg.idle_pulse_s is not None and (self._last_tx is None or now - self._last_tx >= cfg.idle_pulse_s):
            od = self.odometry
            if od is not None and od.raw_lvel == 0 and od.raw_rvel == 0:
                self._cmd("PULSE", None, now)

    def transport_lost(self, reason: str, now: float) -> None:
        """The transport itself failed (device unplugged, socket closed): lose the link now
        instead of waiting ``lost_link_s`` for the silence."""
        if self.state is State.READY:
            self._lose(f"transport failed: {reason}", now)

    def _lose(self, reason: str, now: float) -> None:
        if self._lease is not None:
            self._lease = None
            self._send_zero(now)      # harmless if the line is dead, useful if only RX died
        self._enable_latch = False
        self._enable_deadline = None
        self._set_motors(False, now)
        self.state = State.LOST
        self._emit(ConnectionLost(reason, now))

    # ------------------------------------------------------------------ motion
    def _motion_args(self, v_mps: float, omega_radps: float) -> tuple:
        """The integer arguments of the motion frames for (v, omega): (VEL, RVEL) or (VEL2,)."""
        m = self.model
        assert m is not None
        if self.cfg.drive == "vel2":
            from p2os.codec import encode_vel2_arg
            v_mm = v_mps * 1000.0
            d = omega_radps / m.diff_conv / m.vel_conv   # (R - L) / 2 in mm/s
            return (encode_vel2_arg(v_mm - d, v_mm + d, m.vel2_divisor_mmps),)
        # clamp to what the protocol can carry (±32767), whatever the limits say
        vel = max(-INT_MAX, min(INT_MAX, int(round(v_mps * 1000.0 / m.vel_conv))))
        rvel = max(-INT_MAX, min(INT_MAX, int(round(math.degrees(omega_radps)))))
        return (vel, rvel)

    def _encode_motion(self, args: tuple) -> list[bytes]:
        if self.cfg.drive == "vel2":
            return [encode_command("VEL2", args[0])]
        return [encode_command("VEL", args[0]), encode_command("RVEL", args[1])]

    def _send_motion(self, v_mps: float, omega_radps: float, now: float, args: tuple | None = None) -> None:
        if args is None:
            args = self._motion_args(v_mps, omega_radps)
        for fr in self._encode_motion(args):
            self._send(fr, now)
        self._last_motion_tx = now
        self._last_motion_args = args
        self.stats["motion_frames"] += 1

    def _send_zero(self, now: float) -> None:
        if self.model is None:
            return
        self._send_motion(0.0, 0.0, now)
        self.stats["zero_frames"] += 1

    def _require_ready(self) -> None:
        if self.state is State.LOST:
            raise ConnectionLostError("the link is lost; reconnect first")
        if self.state is not State.READY:
            raise P2OSError(f"not connected (state {self.state.value})")

    def enable(self, now: float) -> None:
        """Send ENABLE 1. It counts only once a SIP shows FLAGS bit 0 set and bit 5 clear
        (event MotorsChanged(True)); under e-stop it fails (EStopActive / EnableFailed)."""
        self._require_ready()
        if self._estop_reported:
            raise EStopActive("the robot reports its e-stop: enable refused")
        self._cmd("ENABLE", 1, now)
        self._enable_latch = True
        self._enable_deadline = now + self.cfg.enable_timeout_s

    def disable(self, now: float) -> None:
        """Zero velocity (if moving) and ENABLE 0."""
        if self.state not in (State.READY, State.LOST):
            return
        if self._lease is not None:
            self._send_zero(now)
        self._lease = None
        self._enable_latch = False
        self._enable_deadline = None
        self._cmd("ENABLE", 0, now)
        self._set_motors(False, now)

    def command(self, v_mps: float, omega_radps: float, now: float, lease_s: float | None = None) -> tuple[float, float]:
        """Command (v, omega) for ``lease_s`` (default ``config.lease_s``), clamped to the
        limits. Returns the clamped command. Raises MotorsNotEnabled unless enabled."""
        v = float(v_mps)
        w = float(omega_radps)
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f"velocity command must be finite, got ({v_mps!r}, {omega_radps!r})")
        lease_s = self.cfg.lease_s if lease_s is None else float(lease_s)
        if not lease_s > 0:
            raise ValueError(f"lease_s must be positive, got {lease_s!r}")
        self._require_ready()
        if self._estop_reported:
            raise EStopActive("the robot reports its e-stop")
        if not self._motors_state:
            raise MotorsNotEnabled("motors are not enabled (call enable() and wait for the robot to confirm)")
        lim = self.limits
        assert lim is not None
        v = max(-lim.v_mps, min(lim.v_mps, v))
        w = max(-lim.omega_radps, min(lim.omega_radps, w))
        self._lease = _Lease(v, w, now + lease_s)
        args = self._motion_args(v, w)      # frames are encoded only when they are sent
        if (args != self._last_motion_args or self._last_motion_tx is None
                or now - self._last_motion_tx >= self.cfg.resend_s):
            self._send_motion(v, w, now, args)
        return v, w

    def stop(self, now: float) -> None:
        """End the lease and command zero now (motors stay enabled)."""
        if self.state is not State.READY:
            self._lease = None
            return
        self._lease = None
        self._send_zero(now)

    def pulse(self, now: float) -> None:
        """Owner keep-alive when idle: PULSE (never a motion frame)."""
        if self.state is State.READY:
            self._cmd("PULSE", None, now)

    def estop(self, now: float) -> None:
        """Send E_STOP; motion needs a new enable afterwards."""
        self._lease = None
        self._enable_latch = False
        self._enable_deadline = None
        if self.state in (State.READY, State.LOST, State.OPENING):
            self._cmd("E_STOP", None, now)
        self._set_motors(False, now)

    def set_sonar(self, on: bool, now: float) -> None:
        """SONAR 1 / SONAR 0 (all arrays)."""
        self._require_ready()
        self._cmd("SONAR", 1 if on else 0, now)

    def seto(self, now: float) -> None:
        """Send SETO (robot odometry to zero) and restart our pose at (0, 0, 0)."""
        self._require_ready()
        self._cmd("SETO", None, now)
        assert self._tracker is not None
        self._tracker.expect_zeroed_counters(now)

    def reset_odometry(self, x_m: float = 0.0, y_m: float = 0.0, theta_rad: float = 0.0) -> None:
        """Local re-origin: the next SIP becomes (x_m, y_m, theta_rad); nothing is sent."""
        if self._tracker is not None:
            self._tracker.reset(x_m, y_m, theta_rad)

    set_odometry_origin = reset_odometry
