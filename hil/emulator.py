"""Emulated ARCOS controller (robot side of docs/protocol.md §4, §5, §7, §8): a sans-I/O core.

:class:`ArcosEmulator` is a pure state machine over bytes and an injected time ``now``
(seconds, any monotonic origin). It knows nothing of ports, threads or clocks; the transports
in :mod:`hil.link` and the ``emu://`` pyserial handler wrap it.

- ``feed(data, now)``: bytes from the client. Kinematics are first advanced to ``now``, then
  each complete frame is handled (handshake replies and CONFIG are queued for output).
- ``step(now) -> bytes``: advance to ``now`` and return every byte due: queued replies, the
  SIPs whose cycle time has come (each followed by requested ENCODER 0x90 / IO 0xF0 packets).
- ``next_deadline()``: the next time ``step`` will have output (for a lockstep runner).

Time is discretised on a fixed grid anchored at the first ``now`` seen: motion is integrated
in ``tick_ms`` steps (default 10 ms) and SIPs fall on multiples of ``sip_ms``, so the result
depends only on *when* bytes arrive, not on how often ``step`` is polled: runs are
reproducible bit for bit.

Motion model: unicycle (paper eq. 1: xdot = v cos th, ydot = v sin th, thdot = w), integrated
exactly over each tick, with the translational / rotational accelerations and limits set by
SETA/SETV/SETRA/SETRV. Choices where real ARCOS behaviour is UNVERIFIED (see docs/emulator.md):
motors off after OPEN; CLOSE stops the robot at once and disables the motors; a watchdog trip
decelerates the wheels to 0 at the current decel, after holding speed for the whole timeout
(§4.1; motors stay enabled, the next motion command resumes; worst case in docs/emulator.md);
E_STOP stops
at once without latching; the e-stop *button* (:meth:`ArcosEmulator.set_estop`) sets FLAGS
bit 5, disables the motors and makes ENABLE ineffective until released.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Any, Mapping, Protocol

from p2os.codec import (
    Command, Sip, decode_command, encode_config, encode_encoder, encode_io, encode_sip,
    encode_sync2, encode_sync_reply,
)
from p2os.models import RobotModel, load_model
from p2os.parser import FrameParser
from p2os.tables import COMMANDS, CONFIG_FIELDS, FLAG_BITS, PacketType, cmd

__all__ = [
    "ArcosEmulator", "Truth", "ClientState", "Collider", "SONAR_LAYOUT", "SONAR_MAX_RANGE_MM",
    "DEFAULT_CONFIG", "check_robot_name", "NAME_MAX", "IDLE_WATCHDOG_PERIODS",
]

#: Sonar layout of a P3-DX (x mm forward, y mm left, heading deg), AriaCoda's table (§6.3); an
#: emulator uses its robot model's ``sonar_layout`` (the same table for the P3-DX models).
SONAR_LAYOUT: tuple[tuple[int, int, int], ...] = RobotModel("p3dx").sonar_layout
#: Sonar arrays (front 0-7, rear 8-15); each fires one transducer per SonarCycle.
SONAR_ARRAYS: tuple[tuple[int, ...], ...] = (tuple(range(0, 8)), tuple(range(8, 16)))
#: Reported range when nothing echoes (ARIA's maximum range; the ARCOS value is UNVERIFIED).
SONAR_MAX_RANGE_MM = 5000

#: CONFIG (0x20) values of the emulated P3DX-SH (§5.3, vector 25), except TransVelTop which is
#: raised to 1500 so that the TransVelMax of 1200 lies below it. Per-model fields (subtype,
#: SipCycle, Watchdog, current limits) are filled in from the robot model.
DEFAULT_CONFIG: Mapping[str, int | str] = {
    "type": "Pioneer", "serial": "EMU_0001", "four_mots": 0,
    "rotveltop": 360, "transveltop": 1500, "rotacceltop": 300, "transacceltop": 2000, "pwmmax": 500,
    "hostbaud": 0, "aux1baud": 0, "hasgripper": 0, "frontsonar": 1, "rearsonar": 1,
    "lowbattery": 110, "revcount": 16570, "normalmpacs": 0, "stallval": 500, "stallcount": 100,
    "joyvel": 300, "joyrvel": 50,
    "rotkp": 40, "rotkv": 20, "rotki": 0, "transkp": 40, "transkv": 20, "transki": 0,
    "frontbumps": 5, "rearbumps": 5, "hascharger": 0, "sonarcycle": 40, "resetbaud": 0,
    "gyrotype": 0, "driftfactor": 0, "aux2baud": 0, "aux3baud": 0, "ticksmm": 128,
    "shutdownvoltage": 105, "firmware": "EMU1",
}

# FLAGS / STALLBUMP bits (§5.2)
_F_MOTORS = 1 << FLAG_BITS["motors"]
_F_SONAR = (1 << FLAG_BITS["sonar0"], 1 << FLAG_BITS["sonar1"])
_F_ESTOP = 1 << FLAG_BITS["estop"]
_SB_LEFT_STALL = 1 << 0
_SB_RIGHT_STALL = 1 << 8
_SB_REAR_BUMPERS = tuple(1 << b for b in range(1, 6))    # 5 rear segments
_SB_FRONT_BUMPERS = tuple(1 << b for b in range(9, 14))  # 5 front segments
_BUMPER_ANGLES_DEG = (-60.0, -30.0, 0.0, 30.0, 60.0)     # segment centres, right to left

_C_PULSE, _C_OPEN, _C_CLOSE = cmd("PULSE"), cmd("OPEN"), cmd("CLOSE")


#: A client that sends no byte for this many watchdog periods is gone (default idle timeout).
IDLE_WATCHDOG_PERIODS = 3

#: Longest FLASH robot name we send (real ones: ``IIT-madras_3906``, 15). It goes into SYNC2 and
#: CONFIG as a NUL-terminated string; 32 keeps CONFIG well under the 200-byte frame limit.
NAME_MAX = 32


def check_robot_name(name: Any) -> str:
    """The robot name as sent in SYNC2/CONFIG: 1..NAME_MAX printable ASCII characters, else
    ValueError (a NUL would end the string early, non-ASCII cannot be encoded as ARCOS does)."""
    if not isinstance(name, str) or not 1 <= len(name) <= NAME_MAX \
            or not all(" " <= ch <= "~" for ch in name):
        shown = name if isinstance(name, str) and len(name) <= 40 else f"{str(name)[:40]}..."
        raise ValueError(f"robot name must be 1..{NAME_MAX} printable ASCII characters, got {shown!r}")
    return name


class ClientState(str, Enum):
    """Robot-side connection state (§4.1)."""

    NOCONN = "noconn"
    SYNC1 = "sync1"
    SYNC2 = "sync2"
    READY = "ready"
    OPEN = "open"


class Collider(Protocol):
    """What the emulator needs from a world (e.g. a :class:`hil.world.World`): disc collision
    (``clearance`` is optional and makes sonar ray casting fast)."""

    def collides(self, x: float, y: float, radius: float) -> bool: ...


@dataclass(frozen=True)
class Truth:
    """Ground truth of the emulated robot, SI units, world frame; raw counters as in the SIP."""

    t: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    motors: bool
    estop: bool
    client_state: str
    xpos: int            # 15-bit wrapped XPOS as sent
    ypos: int
    thpos: int           # 0..4095
    odo_x_m: float       # odometry frame (origin at the last SETO)
    odo_y_m: float
    odo_theta_rad: float
    left_mmps: float
    right_mmps: float
    stalled: bool
    stallbump: int
    watchdog_tripped: bool
    battery_v: float

    def as_json_dict(self) -> dict[str, Any]:
        """The ``--truth`` line of ``cpsnav emulate`` (§ CLI contract)."""
        return {"t": round(self.t, 6), "x_m": self.x_m, "y_m": self.y_m, "theta_rad": self.theta_rad,
                "v_mps": self.v_mps, "omega_radps": self.omega_radps, "motors": self.motors,
                "estop": self.estop, "client": self.client_state}


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _wrap180(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def _ramp(cur: float, tgt: float, acc: float, dec: float, dt: float) -> float:
    """Move ``cur`` toward ``tgt`` at ``acc`` when speeding up, ``dec`` when slowing or reversing."""
    if cur == tgt:
        return cur
    rate = acc if (cur * tgt >= 0.0 and abs(tgt) > abs(cur)) else dec
    step = rate * dt
    if abs(tgt - cur) <= step:
        return tgt
    return cur + math.copysign(step, tgt - cur)


class ArcosEmulator:
    """The emulated ARCOS controller (sans-I/O). See the module docstring.

    ``model``: a subtype (``"p3dx-sh"`` default, ``"p3dx"``) loaded from config/robots, or a
    :class:`p2os.models.RobotModel`. ``name``: the FLASH robot name sent in SYNC2 and CONFIG.
    ``sip_ms`` / ``watchdog_ms`` (0 disables the watchdog). ``seed``: sonar noise
    (``sonar_noise_mm``). ``world``: any object with ``collides(x, y, radius) -> bool`` (and
    optionally ``clearance(x, y)``), used for stall/bumper flags, to stop motion into obstacles
    and for sonar ranges.
    """

    def __init__(self, model: str | RobotModel = "p3dx-sh", *, name: str = "EMU_P3DX",
                 sip_ms: int | None = None, watchdog_ms: int | None = None, seed: int = 0,
                 world: Collider | None = None, tick_ms: int = 10, battery_v: float = 12.5,
                 sonar_noise_mm: float = 0.0, config_overrides: Mapping[str, int | str] | None = None,
                 interbyte_timeout_s: float | None = 0.5, idle_timeout_ms: int | None = None) -> None:
        self.model: RobotModel = load_model(model) if isinstance(model, str) else model
        self.name = check_robot_name(name)
        sip_ms = self.model.sip_cycle_ms if sip_ms is None else int(sip_ms)
        watchdog_ms = self.model.watchdog_ms if watchdog_ms is None else int(watchdog_ms)
        if not 1 <= sip_ms <= 255:
            raise ValueError(f"sip_ms must be 1..255 (CONFIG SipCycle is a u8), got {sip_ms}")
        if not 0 <= watchdog_ms <= 65535:
            raise ValueError(f"watchdog_ms must be 0..65535, got {watchdog_ms}")
        if not 1 <= tick_ms <= sip_ms:
            raise ValueError(f"tick_ms must be 1..sip_ms, got {tick_ms}")
        if idle_timeout_ms is None:
            idle_timeout_ms = IDLE_WATCHDOG_PERIODS * watchdog_ms
        if not 0 <= idle_timeout_ms <= 10 * 65535:
            raise ValueError(f"idle_timeout_ms must be 0..655350, got {idle_timeout_ms}")
        self.sip_ms = sip_ms
        self.watchdog_ms = watchdog_ms
        self.idle_timeout_ms = int(idle_timeout_ms)
        self.idle_disconnects = 0     # handshakes given up for silence (see client_idle_s)
        self.tick_ms = tick_ms
        self.world = world
        self.battery_v = float(battery_v)
        self.sonar_noise_mm = float(sonar_noise_mm)
        self._rng = random.Random(seed)
        cfg = dict(DEFAULT_CONFIG)
        cfg.update({
            "subtype": self.model.subtype, "name": name, "sipcycle": sip_ms, "watchdog": watchdog_ms,
            "rotvelmax": int(round(self.model.max_rot_vel_dps)),
            "transvelmax": int(round(self.model.max_trans_vel_mps * 1000)),
            "rotaccel": int(round(self.model.max_rot_accel_dps2)),
            "rotdecel": int(round(self.model.max_rot_accel_dps2)),
            "transaccel": int(round(self.model.max_trans_accel_mps2 * 1000)),
            "transdecel": int(round(self.model.max_trans_accel_mps2 * 1000)),
        })
        cfg["type"] = self.model.robot_class
        if config_overrides:
            unknown = set(config_overrides) - {n for n, _ in CONFIG_FIELDS}
            if unknown:
                raise ValueError(f"unknown CONFIG fields: {', '.join(sorted(unknown))}")
            cfg.update(config_overrides)
        self._cfg = cfg
        self._parser = FrameParser(interbyte_timeout_s=interbyte_timeout_s)
        self._half_track_mm = 1.0 / self.model.diff_conv  # (R - L)/2 * diff_conv = w rad/s
        self._tick_us = tick_ms * 1000
        self._sip_us = sip_ms * 1000
        self._sonar_us = max(1, int(cfg.get("sonarcycle") or 40)) * 1000
        self._t0: float | None = None
        self._now_us = 0
        self._tick_k = 0          # ticks integrated (state time = tick_k * tick_us)
        self._sip_m = 0           # cycles passed
        self._out: list[bytes] = []
        self._truth_log: deque[Truth] = deque(maxlen=4096)
        self.commands_seen = 0
        self.commands_ignored = 0
        # world pose (m, rad) and odometry origin (world pose of the odometry frame)
        self._x = self._y = self._th = 0.0
        self._ox = self._oy = self._oth = 0.0
        self._enc_l_mm = self._enc_r_mm = 0.0
        self._sdf_key: Any = None               # the world _may_collide last saw, and whether it is a World
        self._sdf_ok = False
        self._clear_ref: tuple | None = None   # (x, y, clearance) of its last computed point
        self._reset_connection_state()
        self._estop = False
        self._battery_override = None

    # ------------------------------------------------------------------ connection state
    def _reset_connection_state(self) -> None:
        self.state = ClientState.NOCONN
        self._motors = False
        self._v = 0.0            # actual trans vel, mm/s
        self._w = 0.0            # actual rot vel, deg/s
        self._stop_motion()
        self._trans_max = float(self._cfg["transvelmax"])
        self._rot_max = float(self._cfg["rotvelmax"])
        self._trans_acc = float(self._cfg["transaccel"])
        self._trans_dec = float(self._cfg["transdecel"])
        self._rot_acc = float(self._cfg["rotaccel"])
        self._rot_dec = float(self._cfg["rotdecel"])
        self._sonar_on = [True, True]
        self._sonar_next = [0, 0]
        self._encoder_req = 0
        self._io_req = 0
        self._digout = 0
        self.digin = 0
        self.bumpstall = 0
        self.hostbaud = 0
        self._last_cmd_us = self._now_us
        self._last_rx_us = self._now_us
        self._watchdog_tripped = False
        self._stalled = False
        self._stallbump = 0

    def _stop_motion(self, abrupt: bool = False) -> None:
        self._trans_mode = "vel"   # "vel" | "move"
        self._rot_mode = "vel"     # "vel" | "head"
        self._v_tgt = 0.0
        self._w_tgt = 0.0
        self._move_rem = 0.0
        self._head_tgt = 0.0
        if abrupt:
            self._v = 0.0
            self._w = 0.0

    # ------------------------------------------------------------------ time
    def _to_us(self, now: float) -> int:
        if self._t0 is None:
            self._t0 = float(now)
        us = int(round((float(now) - self._t0) * 1e6))
        return max(us, self._now_us)  # time never runs backwards

    def _t(self, us: int) -> float:
        return (self._t0 or 0.0) + us / 1e6

    def _advance(self, now: float) -> None:
        target = self._to_us(now)
        tick_us, sip_us = self._tick_us, self._sip_us
        while True:
            t_tick = (self._tick_k + 1) * tick_us
            t_sip = (self._sip_m + 1) * sip_us
            if t_tick <= target and t_tick <= t_sip:
                self._tick_k += 1
                self._tick(t_tick)
            elif t_sip <= target:
                self._sip_m += 1
                self._cycle(t_sip)
            else:
                break
        self._now_us = target

    # ------------------------------------------------------------------ public API
    def feed(self, data: bytes, now: float) -> None:
        """Bytes from the client at time ``now``."""
        self._advance(now)
        if data:
            self._last_rx_us = self._now_us
        bad_before = self._parser.stats.bad_checksum
        bodies = self._parser.feed(bytes(data), now)
        if self._parser.stats.bad_checksum != bad_before and self.state in (ClientState.SYNC1, ClientState.SYNC2):
            self.state = ClientState.NOCONN  # bad frame mid-handshake: restart (§4.1)
        for body in bodies:
            try:
                command = decode_command(body)
            except Exception:  # pragma: no cover - decode_command only rejects empty bodies
                continue
            self._handle(command)

    def step(self, now: float) -> bytes:
        """Advance to ``now`` and return every byte due."""
        self._advance(now)
        out = b"".join(self._out)
        self._out.clear()
        return out

    def next_deadline(self) -> float | None:
        """The next time :meth:`step` will have output, or None if only input can cause some."""
        if self._t0 is None:
            return None
        if self._out:
            return self._t(self._now_us)
        if self.state is ClientState.OPEN:
            return self._t((self._sip_m + 1) * self._sip_us)
        return None

    def disconnect(self, now: float) -> None:
        """The transport closed (TCP peer EOF): as CLOSE, and any partial frame is discarded."""
        self._advance(now)
        if self.state is ClientState.OPEN:
            self._close()
        self.state = ClientState.NOCONN
        self._parser.reset()

    def discard_partial_input(self) -> None:
        """Forget a partly received frame (a new byte stream begins)."""
        self._parser.reset()

    def client_connected(self, now: float) -> None:
        """A new client's byte stream begins (TCP accept): no partial frame, and its idle time
        counts from now."""
        self._advance(now)
        self._parser.reset()
        self._last_rx_us = self._now_us

    def client_idle_s(self, now: float) -> float:
        """Seconds since the last byte from the client (as of ``now``)."""
        return max(0.0, float(now) - self._t(self._last_rx_us)) if self._t0 is not None else 0.0

    @property
    def idle_timeout_s(self) -> float | None:
        """No byte at all for this long means the client is gone (None: never): a handshake
        is abandoned (back to NOCONN), a TCP client is hung up on (hil.link)."""
        return self.idle_timeout_ms / 1000.0 if self.idle_timeout_ms else None

    def start_open(self, now: float) -> None:
        """Put the controller straight into OPEN, streaming SIPs, as a previous client that died
        without CLOSE leaves it (§10 half-open link, ``stale_open``)."""
        self._advance(now)
        self.state = ClientState.OPEN
        self._last_cmd_us = self._now_us
        self._last_rx_us = self._now_us

    def set_truth_pose(self, x: float, y: float, theta: float) -> None:
        """Place the robot in the world (metres, radians). Odometry is unchanged, as when a robot
        is picked up and put down: the odometry origin moves with it."""
        ox, oy, oth = self._odometry_m()
        self._x, self._y, self._th = float(x), float(y), _wrap_pi(float(theta))
        self._oth = _wrap_pi(self._th - oth)
        c, s = math.cos(self._oth), math.sin(self._oth)
        self._ox = self._x - (c * ox - s * oy)
        self._oy = self._y - (s * ox + c * oy)

    def set_estop(self, pressed: bool, now: float | None = None) -> None:
        """Press or release the e-stop button: FLAGS bit 5; pressing stops at once and disables
        the motors; ENABLE is ineffective while pressed; releasing does not re-enable."""
        if now is not None:
            self._advance(now)
        self._estop = bool(pressed)
        if pressed:
            self._motors = False
            self._stop_motion(abrupt=True)

    def set_battery(self, volts: float) -> None:
        self.battery_v = float(volts)

    @property
    def motors_enabled(self) -> bool:
        return self._motors

    @property
    def estop(self) -> bool:
        return self._estop

    @property
    def client_state(self) -> str:
        return self.state.value

    @property
    def identity(self) -> tuple[str, str, str]:
        """SYNC2 (name, class, subclass)."""
        return (self.name, self.model.robot_class, self.model.subtype)

    @property
    def config_values(self) -> dict[str, int | str]:
        """CONFIG fields as they would be sent now (current limits included)."""
        cfg = dict(self._cfg)
        cfg.update({"transvelmax": int(round(self._trans_max)), "rotvelmax": int(round(self._rot_max)),
                    "transaccel": int(round(self._trans_acc)), "transdecel": int(round(self._trans_dec)),
                    "rotaccel": int(round(self._rot_acc)), "rotdecel": int(round(self._rot_dec)),
                    "hostbaud": self.hostbaud})
        return cfg

    def config_packet(self) -> bytes:
        return encode_config(self.config_values)

    @property
    def truth(self) -> Truth:
        return self._snapshot(self._tick_k * self._tick_us)

    def true_motion(self) -> tuple[float, float, float, float, float]:
        """(x_m, y_m, theta_rad, v_mps, omega_radps) of :attr:`truth`, without building the
        whole snapshot (raw counters, odometry, flags): the lockstep's per-tick truth."""
        return self._x, self._y, self._th, self._v / 1000.0, math.radians(self._w)

    def pop_truth_log(self) -> list[Truth]:
        """Truth snapshots taken at every SIP cycle (whether or not a client is OPEN) since the
        last call (at most the latest 4096)."""
        out = list(self._truth_log)
        self._truth_log.clear()
        return out

    # ------------------------------------------------------------------ commands
    def _handle(self, c: Command) -> None:
        self.commands_seen += 1
        st = self.state
        if st is ClientState.OPEN:
            self._last_cmd_us = self._now_us  # any valid frame feeds the watchdog
            self._watchdog_tripped = False
            handler = _OPEN_DISPATCH.get(c.number)
            if handler is None:
                self.commands_ignored += 1  # accepted and ignored (§3 "I" and unknown numbers)
            else:
                handler(self, c)
            return
        if st is ClientState.READY:
            handler = _READY_DISPATCH.get(c.number)
            if handler is None:
                self.commands_ignored += 1
            else:
                handler(self, c)
            return
        self._handshake(c)

    # -- before OPEN (§4.1): the SYNC steps are the bare commands 0, 1, 2
    def _handshake(self, c: Command) -> None:
        n = c.number
        if n not in _SYNC_STEPS:
            self.commands_ignored += 1  # nothing else is answered before OPEN
            return
        expected = _SYNC_EXPECTED[self.state]
        if n != expected or c.arg is not None:
            # out of sequence (or CLOSE 1 / OPEN 1 mid-handshake): restart at NOCONN; a bare
            # SYNC0 then starts a new handshake at once
            self.state = ClientState.NOCONN
            if n != _C_PULSE or c.arg is not None:
                return
            expected = 0
        if expected == 0:
            self._out.append(encode_sync_reply(0))
            self.state = ClientState.SYNC1
        elif expected == 1:
            self._out.append(encode_sync_reply(1))
            self.state = ClientState.SYNC2
        else:
            self._out.append(encode_sync2(*self.identity))
            self.state = ClientState.READY

    def _ready_open(self, c: Command) -> None:
        self.state = ClientState.OPEN
        self._last_cmd_us = self._now_us
        self._sonar_on = [True, True]

    def _ready_close(self, c: Command) -> None:
        self.state = ClientState.NOCONN

    def _ready_pulse(self, c: Command) -> None:
        pass

    # -- OPEN: one handler per command of the protocol table (p2os.tables, emu "M"/"S")
    def _close(self) -> None:
        self._motors = False
        self._stop_motion(abrupt=True)
        self._encoder_req = 0
        self._io_req = 0
        self._sonar_on = [False, False]

    def _cmd_nothing(self, c: Command) -> None:   # PULSE (watchdog fed above), OPEN again
        pass

    def _cmd_close(self, c: Command) -> None:
        self._close()
        self.state = ClientState.NOCONN

    def _cmd_enable(self, c: Command) -> None:
        if isinstance(c.arg, int) and not self._estop and self._motors != (c.arg != 0):
            self._motors = c.arg != 0
            self._stop_motion(abrupt=False)  # a change of motor state never keeps a setpoint

    def _cmd_config(self, c: Command) -> None:
        self._out.append(self.config_packet())

    def _cmd_seta(self, c: Command) -> None:
        a = c.int_arg()
        if isinstance(c.arg, int) and a != 0:
            top = float(min(abs(a), int(self._cfg["transacceltop"])))
            if a > 0:
                self._trans_acc = top
            else:
                self._trans_dec = top

    def _cmd_setra(self, c: Command) -> None:
        a = c.int_arg()
        if isinstance(c.arg, int) and a != 0:
            top = float(min(abs(a), int(self._cfg["rotacceltop"])))
            if a > 0:
                self._rot_acc = top
            else:
                self._rot_dec = top

    def _cmd_setv(self, c: Command) -> None:
        if isinstance(c.arg, int):
            self._trans_max = float(max(0, min(abs(c.arg), int(self._cfg["transveltop"]))))

    def _cmd_setrv(self, c: Command) -> None:
        if isinstance(c.arg, int):
            self._rot_max = float(max(0, min(abs(c.arg), int(self._cfg["rotveltop"]))))

    def _cmd_seto(self, c: Command) -> None:
        self._ox, self._oy, self._oth = self._x, self._y, self._th

    def _cmd_sonar(self, c: Command) -> None:
        if isinstance(c.arg, int):
            on = bool(c.arg & 1)
            arr = (c.arg >> 1) & 0x7
            for i in range(len(self._sonar_on)):
                if arr == 0 or arr == i + 1:
                    self._sonar_on[i] = on

    def _cmd_encoder(self, c: Command) -> None:
        if isinstance(c.arg, int):
            self._encoder_req = max(0, c.arg)

    def _cmd_iorequest(self, c: Command) -> None:
        if isinstance(c.arg, int):
            self._io_req = max(0, c.arg)

    def _cmd_digout(self, c: Command) -> None:
        if isinstance(c.arg, int):
            raw = c.arg & 0xFFFF
            mask, vals = raw >> 8, raw & 0xFF
            self._digout = (self._digout & ~mask | vals & mask) & 0xFF

    def _cmd_bumpstall(self, c: Command) -> None:
        if isinstance(c.arg, int):
            self.bumpstall = c.arg

    def _cmd_hostbaud(self, c: Command) -> None:
        if isinstance(c.arg, int) and 0 <= c.arg <= 4:
            self.hostbaud = c.arg

    def _cmd_e_stop(self, c: Command) -> None:
        self._stop_motion(abrupt=True)

    def _cmd_stop(self, c: Command) -> None:
        self._stop_motion(abrupt=False)

    def _motion_allowed(self, c: Command) -> bool:
        # ignored while the motors are off: a stale setpoint must never start the robot
        if not self._motors or not isinstance(c.arg, int):
            self.commands_ignored += 1
            return False
        return True

    def _cmd_vel(self, c: Command) -> None:
        if self._motion_allowed(c):
            self._trans_mode = "vel"
            self._v_tgt = max(-self._trans_max, min(self._trans_max, float(c.arg)))

    def _cmd_rvel(self, c: Command) -> None:   # RVEL and ROTATE
        if self._motion_allowed(c):
            self._rot_mode = "vel"
            self._w_tgt = max(-self._rot_max, min(self._rot_max, float(c.arg)))

    def _cmd_vel2(self, c: Command) -> None:
        if self._motion_allowed(c):
            hi, lo = c.two_bytes()
            div = self.model.vel2_divisor_mmps
            left, right = hi * div, lo * div
            v = (left + right) / 2.0
            w = math.degrees((right - left) / 2.0 * self.model.diff_conv)
            self._trans_mode, self._rot_mode = "vel", "vel"
            self._v_tgt = max(-self._trans_max, min(self._trans_max, v))
            self._w_tgt = max(-self._rot_max, min(self._rot_max, w))

    def _cmd_move(self, c: Command) -> None:
        if self._motion_allowed(c):
            self._trans_mode = "move"
            self._move_rem = float(c.arg)

    def _cmd_head(self, c: Command) -> None:
        if self._motion_allowed(c):
            self._rot_mode = "head"
            self._head_tgt = _wrap180(float(c.arg))

    def _cmd_dhead(self, c: Command) -> None:
        if self._motion_allowed(c):
            self._rot_mode = "head"
            self._head_tgt = _wrap180(math.degrees(self._odometry_m()[2]) + c.arg)

    # ------------------------------------------------------------------ motion
    def _tick(self, t_us: int) -> None:
        dt = self._tick_us / 1e6
        if (self.idle_timeout_ms and self.state in _HANDSHAKE_STATES
                and t_us - self._last_rx_us >= self.idle_timeout_ms * 1000):
            # not a byte for a few watchdog periods in mid-handshake: that client is gone (no
            # live one is silent there); listen for a new SYNC0 (§4.1 NOCONN). A silent client
            # in OPEN is legal (ROS p2os sends nothing while idle): the watchdog has stopped
            # the robot and the link is stale; on TCP the transport hangs up (hil.link).
            self.state = ClientState.NOCONN
            self._parser.reset()
            self.idle_disconnects += 1
        if (self.state is ClientState.OPEN and self.watchdog_ms > 0 and not self._watchdog_tripped
                and t_us - self._last_cmd_us >= self.watchdog_ms * 1000):
            self._watchdog_tripped = True
            self._stop_motion(abrupt=False)  # decelerate to 0 at the current decel (§4.1)
        if not self._motors:
            self._stop_motion(abrupt=False)
        arrived_v = arrived_w = False
        # translational target
        if self._trans_mode == "move":
            rem = self._move_rem
            vmax = self._trans_max
            want = math.copysign(min(vmax, math.sqrt(2.0 * self._trans_dec * abs(rem))), rem) if rem else 0.0
            v = _ramp(self._v, want, self._trans_acc, self._trans_dec, dt)
            if abs(rem) <= abs(v) * dt or abs(rem) < 0.5:
                v = rem / dt if abs(rem) >= 0.5 else 0.0
                v = max(-vmax, min(vmax, v))
                if abs(rem - v * dt) < 0.5:
                    self._trans_mode, self._v_tgt = "vel", 0.0
                    arrived_v = True
        else:
            v = _ramp(self._v, self._v_tgt, self._trans_acc, self._trans_dec, dt)
        # rotational target
        if self._rot_mode == "head":
            err = _wrap180(self._head_tgt - math.degrees(self._odometry_m()[2]))
            wmax = self._rot_max
            want = math.copysign(min(wmax, math.sqrt(2.0 * self._rot_dec * abs(err))), err) if err else 0.0
            w = _ramp(self._w, want, self._rot_acc, self._rot_dec, dt)
            if abs(err) <= abs(w) * dt or abs(err) < 0.05:
                w = max(-wmax, min(wmax, err / dt))
                if abs(err - w * dt) < 0.05:
                    self._rot_mode, self._w_tgt = "vel", 0.0
                    arrived_w = True
        else:
            w = _ramp(self._w, self._w_tgt, self._rot_acc, self._rot_dec, dt)
        self._integrate(v, w, dt)
        # MOVE / HEAD reached their goal in this tick: the robot holds there (no residual
        # velocity ramping down past the goal)
        if arrived_v:
            self._v = 0.0
        if arrived_w:
            self._w = 0.0

    def _integrate(self, v_mmps: float, w_dps: float, dt: float) -> None:
        v = v_mmps / 1000.0
        w = math.radians(w_dps)
        th = self._th
        if abs(w) > 1e-12:
            nx = self._x + v / w * (math.sin(th + w * dt) - math.sin(th))
            ny = self._y - v / w * (math.cos(th + w * dt) - math.cos(th))
        else:
            nx = self._x + v * math.cos(th) * dt
            ny = self._y + v * math.sin(th) * dt
        self._stalled = False
        self._stallbump = 0
        world = self.world
        if world is not None and v != 0.0:
            r = self.model.robot_radius_m
            if self._may_collide(world, nx, ny, r) and not world.collides(self._x, self._y, r):
                self._stalled = True
                self._stallbump = _SB_LEFT_STALL | _SB_RIGHT_STALL | self._bumper_bits(v > 0)
                nx, ny = self._x, self._y
                v_mmps = 0.0
        if self._trans_mode == "move":
            self._move_rem -= v_mmps * dt
        self._v, self._w = v_mmps, w_dps
        self._x, self._y = nx, ny
        self._th = _wrap_pi(th + w * dt)
        half = self._half_track_mm
        w_rad = math.radians(w_dps)
        self._enc_l_mm += (v_mmps - w_rad * half) * dt
        self._enc_r_mm += (v_mmps + w_rad * half) * dt

    def _may_collide(self, world: Any, x: float, y: float, r: float) -> bool:
        """``world.collides(x, y, r)`` of the pose the integration steps to. For a
        :class:`hil.world.World` (collides: clearance < r) the clearance is computed only where
        the last one computed cannot decide: a signed distance changes by at most the distance
        moved, so a point within ``c - r - 1e-9`` of a point of clearance ``c`` does not collide
        (the margin is far above the clearance's rounding, ~1e-14 m). The same answers; a step of
        10 ms moves at most 1.2 cm, so most steps in the open need no clearance."""
        if world is not self._sdf_key:       # first use, or another world
            from hil.world import World

            self._sdf_key, self._sdf_ok, self._clear_ref = world, type(world).collides is World.collides, None
        if not self._sdf_ok:
            return world.collides(x, y, r)
        ref = self._clear_ref
        if ref is not None and ref[2] - math.hypot(x - ref[0], y - ref[1]) - 1e-9 >= r:
            return False
        c = world.clearance(x, y)
        self._clear_ref = (x, y, c)
        return c < r

    def _bumper_bits(self, forward: bool) -> int:
        world = self.world
        r = self.model.robot_radius_m
        bits = _SB_FRONT_BUMPERS if forward else _SB_REAR_BUMPERS
        base = self._th if forward else self._th + math.pi
        out = 0
        probe = 0.06
        for i, ang in enumerate(_BUMPER_ANGLES_DEG):
            a = base + math.radians(ang)
            px = self._x + (r + probe) * math.cos(a)
            py = self._y + (r + probe) * math.sin(a)
            if world.collides(px, py, probe):
                out |= bits[i]
        return out or bits[2]

    # ------------------------------------------------------------------ odometry and packets
    def _odometry_m(self) -> tuple[float, float, float]:
        dx, dy = self._x - self._ox, self._y - self._oy
        c, s = math.cos(self._oth), math.sin(self._oth)
        return (c * dx + s * dy, -s * dx + c * dy, _wrap_pi(self._th - self._oth))

    def _raw_counters(self) -> tuple[int, int, int]:
        ox, oy, oth = self._odometry_m()
        conv = self.model.dist_conv_mm_per_unit
        mask = self.model.position_wrap_units - 1
        upt = self.model.angle_units_per_turn
        xpos = int(round(ox * 1000.0 / conv)) & mask
        ypos = int(round(oy * 1000.0 / conv)) & mask
        thpos = int(round(oth / (2.0 * math.pi) * upt)) % upt
        return xpos, ypos, thpos

    def _flags(self) -> int:
        f = _F_MOTORS if self._motors else 0
        for i, on in enumerate(self._sonar_on):
            if on:
                f |= _F_SONAR[i]
        if self._estop:
            f |= _F_ESTOP
        return f

    def _snapshot(self, t_us: int) -> Truth:
        xpos, ypos, thpos = self._raw_counters()
        ox, oy, oth = self._odometry_m()
        half = self._half_track_mm
        w_rad = math.radians(self._w)
        return Truth(
            t=self._t(t_us), x_m=self._x, y_m=self._y, theta_rad=self._th, v_mps=self._v / 1000.0,
            omega_radps=w_rad, motors=self._motors, estop=self._estop, client_state=self.state.value,
            xpos=xpos, ypos=ypos, thpos=thpos, odo_x_m=ox, odo_y_m=oy, odo_theta_rad=oth,
            left_mmps=self._v - w_rad * half, right_mmps=self._v + w_rad * half,
            stalled=self._stalled, stallbump=self._stallbump, watchdog_tripped=self._watchdog_tripped,
            battery_v=self.battery_v)

    def _cycle(self, t_us: int) -> None:
        self._truth_log.append(self._snapshot(t_us))
        if self.state is not ClientState.OPEN:
            return
        self._out.append(self._sip_packet(t_us))
        if self._encoder_req:
            ticks = float(self._cfg.get("ticksmm") or 128)
            left = int(round(self._enc_l_mm * ticks))
            right = int(round(self._enc_r_mm * ticks))
            wrap = lambda v: (v + 2**31) % 2**32 - 2**31  # noqa: E731 - s32 counters wrap
            self._out.append(encode_encoder(wrap(left), wrap(right)))
            if self._encoder_req == 1:
                self._encoder_req = 0
        if self._io_req:
            bumps = self._stallbump
            front = (bumps >> 9) & 0x7F
            rear = (bumps >> 1) & 0x7F
            self._out.append(encode_io((self.digin & 0xFF, front, rear, 0), (self._digout,), (0, 0, 0, 0)))
            if self._io_req == 1:
                self._io_req = 0

    def _sonar_readings(self, t_us: int) -> tuple[tuple[int, int], ...]:
        """Readings of the transducers fired since the previous SIP (one per array per SonarCycle)."""
        out = []
        prev = t_us - self._sip_us
        n_fire = t_us // self._sonar_us - max(prev, 0) // self._sonar_us
        # each transducer at most once per SIP: a short SonarCycle never pushes the SIP past
        # the 200-byte limit (§1 rule 3, §5.2)
        n_fire = min(n_fire, max(len(m) for m in SONAR_ARRAYS))
        for a, members in enumerate(SONAR_ARRAYS):
            if not self._sonar_on[a]:
                continue
            for _ in range(n_fire):
                idx = members[self._sonar_next[a] % len(members)]
                self._sonar_next[a] = (self._sonar_next[a] + 1) % len(members)
                out.append((idx, self._sonar_range_mm(idx)))
        return tuple(out)

    def _sonar_range_mm(self, idx: int) -> int:
        """Range of transducer ``idx`` of the model's ``sonar_layout``: the nearest obstacle in its
        beam (``sonar_beam_deg`` wide) if the world has ``cone_range`` (:class:`hil.world.World`),
        else along its axis; the model's ``sonar_max_range_mm`` when nothing echoes."""
        m = self.model
        max_mm = int(m.sonar_max_range_mm)
        rng = float(max_mm)
        world = self.world
        if world is not None and idx < len(m.sonar_layout):
            sx, sy, sh = m.sonar_layout[idx]
            c, s = math.cos(self._th), math.sin(self._th)
            px = self._x + (c * sx - s * sy) / 1000.0
            py = self._y + (s * sx + c * sy) / 1000.0
            ang = self._th + math.radians(sh)
            cone = getattr(world, "cone_range", None)
            if cone is not None:
                rng = float(cone(px, py, ang, math.radians(0.5 * m.sonar_beam_deg), max_mm / 1000.0)) * 1000.0
            else:
                rng = self._raycast(px, py, ang, max_mm / 1000.0) * 1000.0
        if self.sonar_noise_mm > 0 and rng < max_mm:
            rng += self._rng.gauss(0.0, self.sonar_noise_mm)
        return int(max(0, min(max_mm, round(rng))))

    def _raycast(self, x: float, y: float, ang: float, max_m: float) -> float:
        world = self.world
        dx, dy = math.cos(ang), math.sin(ang)
        clearance = getattr(world, "clearance", None)
        d = 0.0
        if clearance is not None:  # sphere tracing on the signed distance
            for _ in range(64):
                c = float(clearance(x + d * dx, y + d * dy))
                if c < 0.005:
                    return d
                d += c
                if d >= max_m:
                    return max_m
            return min(d, max_m)
        step = 0.02
        while d < max_m:
            if world.collides(x + d * dx, y + d * dy, 0.01):
                return d
            d += step
        return max_m

    def _sip_packet(self, t_us: int) -> bytes:
        """The standard SIP of cycle ``t_us`` (0x33 moving, 0x32 stopped)."""
        xpos, ypos, thpos = self._raw_counters()
        moving = self._v != 0.0 or self._w != 0.0
        half = self._half_track_mm
        w_rad = math.radians(self._w)
        vc = self.model.vel_conv
        lvel = int(round((self._v - w_rad * half) / vc))
        rvel = int(round((self._v + w_rad * half) / vc))
        if self._rot_mode == "head":
            control = int(round(self._head_tgt / 360.0 * self.model.angle_units_per_turn)) % self.model.angle_units_per_turn
        else:
            control = thpos
        b10 = max(0, min(0xFFFF, int(round(self.battery_v * 10))))
        sip = Sip(
            type=PacketType.SIP_MOVING if moving else PacketType.SIP_STOPPED,
            xpos=xpos, ypos=ypos, thpos=thpos,
            lvel=max(-32768, min(32767, lvel)), rvel=max(-32768, min(32767, rvel)),
            battery=min(255, b10), stallbump=self._stallbump, control=control,
            flags=self._flags(), compass=0, sonars=self._sonar_readings(t_us),
            grip_state=0, anport=0, analog=0, digin=self.digin & 0xFF, digout=self._digout,
            batteryx10=b10, chargestate=0,
            rotvel=max(-32768, min(32767, int(round(self._w * 10)))), faultflags=0)
        return encode_sip(sip)


# ------------------------------------------------------------------ dispatch tables
# Keyed by the protocol table (p2os.tables.COMMANDS): every command the table marks "M" (must)
# or "S" (should) for the emulator has a handler in OPEN; "I" and unknown numbers are ignored.
_OPEN_HANDLERS: dict[str, Any] = {
    "PULSE": ArcosEmulator._cmd_nothing, "OPEN": ArcosEmulator._cmd_nothing,
    "CLOSE": ArcosEmulator._cmd_close, "ENABLE": ArcosEmulator._cmd_enable,
    "SETA": ArcosEmulator._cmd_seta, "SETV": ArcosEmulator._cmd_setv, "SETO": ArcosEmulator._cmd_seto,
    "MOVE": ArcosEmulator._cmd_move, "ROTATE": ArcosEmulator._cmd_rvel, "SETRV": ArcosEmulator._cmd_setrv,
    "VEL": ArcosEmulator._cmd_vel, "HEAD": ArcosEmulator._cmd_head, "DHEAD": ArcosEmulator._cmd_dhead,
    "CONFIG": ArcosEmulator._cmd_config, "ENCODER": ArcosEmulator._cmd_encoder,
    "RVEL": ArcosEmulator._cmd_rvel, "SETRA": ArcosEmulator._cmd_setra, "SONAR": ArcosEmulator._cmd_sonar,
    "STOP": ArcosEmulator._cmd_stop, "DIGOUT": ArcosEmulator._cmd_digout, "VEL2": ArcosEmulator._cmd_vel2,
    "IOREQUEST": ArcosEmulator._cmd_iorequest, "BUMPSTALL": ArcosEmulator._cmd_bumpstall,
    "HOSTBAUD": ArcosEmulator._cmd_hostbaud, "E_STOP": ArcosEmulator._cmd_e_stop,
}
_OPEN_DISPATCH = {COMMANDS[name].number: fn for name, fn in _OPEN_HANDLERS.items()}
_READY_DISPATCH = {_C_OPEN: ArcosEmulator._ready_open, _C_CLOSE: ArcosEmulator._ready_close,
                   cmd("CONFIG"): ArcosEmulator._cmd_config, _C_PULSE: ArcosEmulator._ready_pulse}
_SYNC_STEPS = (_C_PULSE, _C_OPEN, _C_CLOSE)
_SYNC_EXPECTED = {ClientState.NOCONN: 0, ClientState.SYNC1: 1, ClientState.SYNC2: 2}
_HANDSHAKE_STATES = frozenset({ClientState.SYNC1, ClientState.SYNC2, ClientState.READY})
