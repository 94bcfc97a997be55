"""Protocol tables as data: command numbers and argument kinds, packet types, SIP and CONFIG
layouts. Used by the encoder, the decoders, the driver and the emulated ARCOS alike
(docs/protocol.md §2, §3, §5)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = [
    "ArgKind", "CommandSpec", "COMMANDS", "BY_NUMBER", "cmd", "PacketType",
    "SIP_BASE_FIELDS", "SIP_TAIL_FIELDS", "SIP_OPTIONAL_FIELDS", "CONFIG_FIELDS",
    "HEADER", "MAX_N", "MIN_N", "MAX_EMIT_N", "INT_MAX", "STR_MAX", "FLAG_BITS",
]

HEADER = b"\xfa\xfb"
MIN_N = 3          # type + 2 checksum bytes
MAX_N = 255        # N is an unsigned byte
MAX_EMIT_N = 200   # "spec says packet max size is 200": we never emit more
INT_MAX = 32767    # ±32767 only; -32768 is unrepresentable in sign-magnitude
STR_MAX = 199

ARG_POS = 0x3B
ARG_NEG = 0x1B
ARG_STR = 0x2B


class ArgKind(str, Enum):
    NONE = "none"        # bare command
    INT = "int"          # 0x3B / 0x1B sign-magnitude u16
    NONE_OR_INT = "none/int"
    STR = "str"          # 0x2B, u8 length, bytes
    TWO_BYTE = "2-byte"  # int whose high byte and low byte carry two values
    ANY = "any"          # accepted and ignored by the emulator


@dataclass(frozen=True)
class CommandSpec:
    number: int
    name: str
    arg: ArgKind
    emu: str  # "M" must, "S" should, "I" accept and ignore
    doc: str


_C = CommandSpec
_TABLE = [
    _C(0, "PULSE", ArgKind.NONE, "M", "keep-alive / SYNC0"),
    _C(1, "OPEN", ArgKind.NONE_OR_INT, "M", "start servers and SIPs / SYNC1"),
    _C(2, "CLOSE", ArgKind.NONE_OR_INT, "M", "stop robot and SIPs / SYNC2"),
    _C(3, "POLLING", ArgKind.STR, "I", "sonar polling order"),
    _C(4, "ENABLE", ArgKind.INT, "M", "1/0 motors on/off"),
    _C(5, "SETA", ArgKind.INT, "M", "+accel / -decel, mm/s^2"),
    _C(6, "SETV", ArgKind.INT, "M", "max trans vel, mm/s"),
    _C(7, "SETO", ArgKind.NONE, "M", "odometry to (0,0,0)"),
    _C(8, "MOVE", ArgKind.INT, "S", "+-mm at SETV"),
    _C(9, "ROTATE", ArgKind.INT, "S", "rot vel, deg/s"),
    _C(10, "SETRV", ArgKind.INT, "M", "max rot vel, deg/s"),
    _C(11, "VEL", ArgKind.INT, "M", "trans vel, mm/s"),
    _C(12, "HEAD", ArgKind.INT, "S", "absolute heading, deg, + = CCW"),
    _C(13, "DHEAD", ArgKind.INT, "S", "relative heading, deg"),
    _C(15, "SAY", ArgKind.STR, "I", "tone pairs"),
    _C(17, "JOYINFO", ArgKind.INT, "I", "joystick packets"),
    _C(18, "CONFIG", ArgKind.INT, "M", "request one CONFIG packet"),
    _C(19, "ENCODER", ArgKind.INT, "S", "0 stop, 1 one, >=2 continuous 0x90"),
    _C(20, "SETRVDIR", ArgKind.INT, "I", "rot max per direction"),
    _C(21, "RVEL", ArgKind.INT, "M", "rot vel, deg/s, + = CCW"),
    _C(22, "DCHEAD", ArgKind.INT, "I", "heading setpoint nudge"),
    _C(23, "SETRA", ArgKind.INT, "M", "+rot accel / -rot decel, deg/s^2"),
    _C(28, "SONAR", ArgKind.INT, "M", "1 all on, 0 all off"),
    _C(29, "STOP", ArgKind.NONE, "M", "stop, motors stay enabled"),
    _C(30, "DIGOUT", ArgKind.TWO_BYTE, "S", "high = mask, low = values"),
    _C(32, "VEL2", ArgKind.TWO_BYTE, "M", "high = left, low = right, s8 x Vel2Divisor mm/s"),
    _C(33, "GRIPPER", ArgKind.INT, "I", "gripper command"),
    _C(35, "ADSEL", ArgKind.INT, "I", "SIP A/D port"),
    _C(36, "GRIPPERVAL", ArgKind.INT, "I", "gripper value"),
    _C(37, "GRIPPERPACREQUEST", ArgKind.INT, "I", "gripper packets"),
    _C(40, "IOREQUEST", ArgKind.INT, "S", "0/1/2 IO packets"),
    _C(41, "PTUPOS", ArgKind.TWO_BYTE, "I", "pan-tilt"),
    _C(42, "TTY2", ArgKind.STR, "I", "aux1 write"),
    _C(43, "GETAUX", ArgKind.INT, "I", "aux1 read"),
    _C(44, "BUMPSTALL", ArgKind.INT, "S", "bumper stall mode"),
    _C(45, "TCM2", ArgKind.INT, "I", "compass"),
    _C(47, "JOYDRIVE", ArgKind.INT, "I", "robot joystick"),
    _C(48, "SONARCYCLE", ArgKind.INT, "I", "sonar cycle ms"),
    _C(50, "HOSTBAUD", ArgKind.INT, "S", "0-4 = 9600 .. 115200"),
    _C(51, "AUX1BAUD", ArgKind.INT, "I", "aux1 baud"),
    _C(52, "AUX2BAUD", ArgKind.INT, "I", "aux2 baud"),
    _C(55, "E_STOP", ArgKind.NONE, "M", "emergency stop"),
    _C(56, "ESTALL", ArgKind.INT, "I", "?"),
    _C(58, "GYRO", ArgKind.INT, "I", "gyro packets"),
    _C(60, "TTY4", ArgKind.STR, "I", "aux3 write"),
    _C(61, "GETAUX3", ArgKind.INT, "I", "aux3 read"),
    _C(62, "BATTERYINFO", ArgKind.INT, "I", "MTX battery info (ARIA sends 1 on connect)"),
    _C(65, "CALCOMP", ArgKind.INT, "I", "compass calibration"),
    _C(66, "TTY3", ArgKind.STR, "I", "aux2 write"),
    _C(67, "GETAUX2", ArgKind.INT, "I", "aux2 read"),
    _C(82, "ROTKP", ArgKind.INT, "I", "PID gain"),
    _C(83, "ROTKV", ArgKind.INT, "I", "PID gain"),
    _C(84, "ROTKI", ArgKind.INT, "I", "PID gain"),
    _C(85, "TRANSKP", ArgKind.INT, "I", "PID gain"),
    _C(86, "TRANSKV", ArgKind.INT, "I", "PID gain"),
    _C(87, "TRANSKI", ArgKind.INT, "I", "PID gain"),
    _C(88, "REVCOUNT", ArgKind.INT, "I", "odometry calibration"),
    _C(89, "DRIFTFACTOR", ArgKind.INT, "I", "odometry calibration"),
    _C(93, "TICKSMM", ArgKind.INT, "I", "odometry calibration"),
    _C(224, "SIM_SET_POSE", ArgKind.ANY, "I", "simulator pose"),
    _C(225, "SIM_RESET", ArgKind.ANY, "I", "simulator reset"),
    _C(253, "POWERONLIKE_RESET", ArgKind.INT, "I", "reset"),
]

COMMANDS: dict[str, CommandSpec] = {c.name: c for c in _TABLE}
BY_NUMBER: dict[int, CommandSpec] = {c.number: c for c in _TABLE}
# aliases used in the handshake
COMMANDS["SYNC0"] = COMMANDS["PULSE"]
COMMANDS["SYNC1"] = COMMANDS["OPEN"]
COMMANDS["SYNC2"] = COMMANDS["CLOSE"]


def cmd(name: str) -> int:
    """Command number by name (``cmd("VEL") == 11``)."""
    return COMMANDS[name].number


class PacketType:
    """Server (robot -> client) packet type bytes."""

    SYNC0 = 0x00
    SYNC1 = 0x01
    SYNC2 = 0x02
    CONFIG = 0x20
    SIP_STOPPED = 0x32
    SIP_MOVING = 0x33
    ENCODER = 0x90
    GYRO = 0x98
    IO = 0xF0
    RESET_FE = 0xFE
    RESET_FF = 0xFF
    SIP_TYPES = frozenset({0x30, 0x31, 0x32, 0x33, 0x34})


# Standard SIP layout (§5.2). struct codes, little-endian. Offsets count from the type byte.
SIP_BASE_FIELDS = [  # before the sonar block
    ("xpos", "H"), ("ypos", "H"), ("thpos", "h"), ("lvel", "h"), ("rvel", "h"),
    ("battery", "B"), ("stallbump", "H"), ("control", "h"), ("flags", "H"), ("compass", "B"),
]
SIP_TAIL_FIELDS = [  # after the sonar block; p2os/Player stop here
    ("grip_state", "B"), ("anport", "B"), ("analog", "B"), ("digin", "B"), ("digout", "B"),
]
SIP_OPTIONAL_FIELDS = [  # each present only if the packet is long enough (ARIA length-checks)
    ("batteryx10", "H"), ("chargestate", "B"), ("rotvel", "h"), ("faultflags", "H"),
]

FLAG_BITS = {"motors": 0, "sonar0": 1, "sonar1": 2, "sonar2": 3, "sonar3": 4, "estop": 5,
             "joystick_button": 9, "charger_good": 10, "overtemp": 11}

# CONFIG 0x20 layout (§5.3), fields 1-59. "s" = NUL-terminated string.
CONFIG_FIELDS = [
    ("type", "s"), ("subtype", "s"), ("serial", "s"), ("four_mots", "B"),
    ("rotveltop", "H"), ("transveltop", "H"), ("rotacceltop", "H"), ("transacceltop", "H"), ("pwmmax", "H"),
    ("name", "s"), ("sipcycle", "B"), ("hostbaud", "B"), ("aux1baud", "B"),
    ("hasgripper", "H"), ("frontsonar", "H"), ("rearsonar", "B"),
    ("lowbattery", "H"), ("revcount", "H"), ("watchdog", "H"), ("normalmpacs", "B"),
    ("stallval", "H"), ("stallcount", "H"), ("joyvel", "H"), ("joyrvel", "H"),
    ("rotvelmax", "H"), ("transvelmax", "H"), ("rotaccel", "H"), ("rotdecel", "H"),
    ("rotkp", "H"), ("rotkv", "H"), ("rotki", "H"), ("transaccel", "H"), ("transdecel", "H"),
    ("transkp", "H"), ("transkv", "H"), ("transki", "H"),
    ("frontbumps", "B"), ("rearbumps", "B"), ("hascharger", "B"), ("sonarcycle", "B"),
    ("resetbaud", "B"), ("gyrotype", "B"),
    ("driftfactor", "h"), ("aux2baud", "B"), ("aux3baud", "B"), ("ticksmm", "H"), ("shutdownvoltage", "H"),
    ("firmware", "s"), ("gyrocw", "H"), ("gyroccw", "H"), ("kinematicsdelay", "B"),
    ("latveltop", "H"), ("latacceltop", "H"), ("latvelmax", "H"), ("lataccel", "H"), ("latdecel", "H"),
    ("powerbotchargethreshold", "H"),
    ("pdbport", "B"), ("gyroratelimit", "H"),
]
