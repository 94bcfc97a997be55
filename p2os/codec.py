"""P2OS/ARCOS packet codec: pure functions over bytes (docs/protocol.md §1, §2, §5).

A *frame* is ``FA FB N body ck_hi ck_lo``; a *body* is the type byte plus payload. Encoders
return whole frames, decoders take bodies (what :class:`p2os.parser.FrameParser` yields).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Mapping

from p2os.errors import DecodeError, EncodeError
from p2os.tables import (
    ARG_NEG, ARG_POS, ARG_STR, BY_NUMBER, COMMANDS, CONFIG_FIELDS, HEADER, INT_MAX, MAX_N,
    MIN_N, SIP_BASE_FIELDS, SIP_OPTIONAL_FIELDS, SIP_TAIL_FIELDS, STR_MAX, ArgKind, PacketType,
)

__all__ = [
    "checksum", "frame", "unframe", "encode_int", "encode_command", "encode_vel2_arg",
    "Command", "decode_command", "encode_sync_reply", "encode_sync2", "SyncInfo", "decode_sync2",
    "Sip", "encode_sip", "decode_sip", "encode_config", "decode_config",
    "Encoder", "encode_encoder", "decode_encoder", "IOPacket", "encode_io", "decode_io",
]


def checksum(body: bytes) -> int:
    """P2OS checksum over ``body`` (type byte .. last payload byte): the 16-bit sum of
    big-endian byte pairs, with a leftover odd byte XORed in."""
    n = len(body)
    even = n & ~1
    c = sum(struct.unpack(f">{even // 2}H", body[:even])) & 0xFFFF if even else 0
    if n & 1:
        c ^= body[-1]
    return c


def frame(body: bytes) -> bytes:
    """Wrap a body (type + payload) into a frame. Raises EncodeError if N would exceed 255."""
    n = len(body) + 2
    if n < MIN_N:
        raise EncodeError("a packet needs at least a type byte")
    if n > MAX_N:
        raise EncodeError(f"packet too long: N = {n} > {MAX_N}")
    c = checksum(body)
    return HEADER + bytes((n,)) + body + bytes((c >> 8, c & 0xFF))


def unframe(data: bytes) -> bytes:
    """Check one complete frame and return its body (for tests and tools)."""
    if len(data) < 6 or data[:2] != HEADER:
        raise DecodeError("not a P2OS frame")
    n = data[2]
    if n < MIN_N or len(data) != n + 3:
        raise DecodeError(f"length byte {n} does not match frame of {len(data)} bytes")
    body = data[3:-2]
    if checksum(body) != (data[-2] << 8 | data[-1]):
        raise DecodeError("bad checksum")
    return body


# ---------------------------------------------------------------------------------- commands


def encode_int(value: int) -> bytes:
    """Sign-magnitude integer argument: 0x3B + u16 for >= 0, 0x1B + |v| for < 0."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise EncodeError(f"integer argument expected, got {value!r}")
    if not -INT_MAX <= value <= INT_MAX:
        raise EncodeError(f"integer argument {value} outside +-{INT_MAX}")
    if value >= 0:
        return bytes((ARG_POS, value & 0xFF, value >> 8))
    mag = -value
    return bytes((ARG_NEG, mag & 0xFF, mag >> 8))


def _command_number(command: int | str) -> int:
    if isinstance(command, str):
        try:
            return COMMANDS[command.upper()].number
        except KeyError:
            raise EncodeError(f"unknown command {command!r}") from None
    if not 0 <= command <= 255:
        raise EncodeError(f"command number {command} outside 0..255")
    return command


def encode_command(command: int | str, arg: int | str | bytes | None = None, *, nul: bool = False,
                   unsigned: bool = False) -> bytes:
    """Encode a client command frame. ``arg`` None = bare, int = 0x3B/0x1B, str/bytes = 0x2B.
    ``nul`` appends an uncounted NUL after a string argument (as ARIA's comStr does).
    ``unsigned`` sends an int 0..65535 as 0x3B + raw u16 (Player's two-byte commands)."""
    number = _command_number(command)
    if arg is None:
        return frame(bytes((number,)))
    if isinstance(arg, int) and unsigned:
        if isinstance(arg, bool) or not 0 <= arg <= 0xFFFF:
            raise EncodeError(f"unsigned argument {arg!r} outside 0..65535")
        return frame(bytes((number, ARG_POS, arg & 0xFF, arg >> 8)))
    if isinstance(arg, int):
        return frame(bytes((number,)) + encode_int(arg))
    data = arg.encode("latin-1") if isinstance(arg, str) else bytes(arg)
    if len(data) > STR_MAX:
        raise EncodeError(f"string argument of {len(data)} bytes > {STR_MAX}")
    return frame(bytes((number, ARG_STR, len(data))) + data + (b"\x00" if nul else b""))


def encode_vel2_arg(left_mmps: float, right_mmps: float, divisor: float = 20.0, style: str = "aria") -> int:
    """The integer argument of VEL2: wheel bytes = s8 round(mm/s / divisor), clamped to +-127.
    ``style="aria"`` packs them as a signed short (negative left -> 0x1B form);
    ``style="player"`` returns the raw unsigned 16-bit value, to send with
    ``encode_command("VEL2", v, unsigned=True)`` (always 0x3B)."""
    lb = max(-127, min(127, int(round(left_mmps / divisor))))
    rb = max(-127, min(127, int(round(right_mmps / divisor))))
    raw = ((lb & 0xFF) << 8) | (rb & 0xFF)
    if style == "player":
        return raw
    if style != "aria":
        raise EncodeError(f"unknown VEL2 style {style!r}")
    return raw - 0x10000 if raw & 0x8000 else raw


@dataclass(frozen=True)
class Command:
    """A decoded client command. ``arg`` is None (bare or truncated), an int, or bytes."""

    number: int
    arg: int | bytes | None

    @property
    def name(self) -> str:
        spec = BY_NUMBER.get(self.number)
        return spec.name if spec else f"CMD{self.number}"

    def int_arg(self, default: int = 0) -> int:
        return self.arg if isinstance(self.arg, int) else default

    def two_bytes(self) -> tuple[int, int]:
        """(high, low) of a two-byte command; as signed bytes."""
        v = self.int_arg() & 0xFFFF
        hi, lo = v >> 8, v & 0xFF
        return (hi - 256 if hi > 127 else hi, lo - 256 if lo > 127 else lo)


def decode_command(body: bytes) -> Command:
    """Decode a client command body, tolerantly (as an emulator must, §2): a truncated argument
    counts as none; a string argument without its length byte (Soar) is taken to the end."""
    if not body:
        raise DecodeError("empty command")
    number, rest = body[0], body[1:]
    if not rest:
        return Command(number, None)
    kind = rest[0]
    if kind in (ARG_POS, ARG_NEG):
        if len(rest) < 3:
            return Command(number, None)
        mag = rest[1] | rest[2] << 8
        return Command(number, mag if kind == ARG_POS else -mag)
    if kind == ARG_STR:
        spec = BY_NUMBER.get(number)
        if len(rest) >= 2 and rest[1] <= len(rest) - 2:
            return Command(number, bytes(rest[2:2 + rest[1]]))
        if spec is None or spec.arg in (ArgKind.STR, ArgKind.ANY):
            return Command(number, bytes(rest[1:]).rstrip(b"\x00"))
        return Command(number, None)
    return Command(number, None)


# ------------------------------------------------------------------------------- sync / ids


def encode_sync_reply(step: int) -> bytes:
    """Robot's reply to SYNC0 / SYNC1: a bare packet whose type is the step number."""
    if step not in (0, 1):
        raise EncodeError("SYNC reply step must be 0 or 1 (SYNC2 carries the identity)")
    return frame(bytes((step,)))


def encode_sync2(name: str, robot_class: str, subclass: str) -> bytes:
    body = bytes((PacketType.SYNC2,))
    for s in (name, robot_class, subclass):
        body += s.encode("latin-1") + b"\x00"
    return frame(body)


@dataclass(frozen=True)
class SyncInfo:
    name: str
    robot_class: str
    subclass: str


def _cstr(payload: bytes, pos: int) -> tuple[str, int]:
    end = payload.find(b"\x00", pos)
    if end < 0:
        end = len(payload)
    return payload[pos:end].decode("latin-1"), end + 1


def decode_sync2(body: bytes) -> SyncInfo:
    if not body or body[0] != PacketType.SYNC2:
        raise DecodeError("not a SYNC2 reply")
    pos = 1
    parts = []
    for _ in range(3):
        s, pos = _cstr(body, pos)
        parts.append(s)
    return SyncInfo(*parts)


# ------------------------------------------------------------------------------------- SIP


@dataclass(frozen=True)
class Sip:
    """A standard SIP (0x32 stopped / 0x33 moving), raw counters as on the wire (§5.2).
    Optional tail fields are None when the packet ended before them."""

    type: int = PacketType.SIP_STOPPED
    xpos: int = 0
    ypos: int = 0
    thpos: int = 0
    lvel: int = 0
    rvel: int = 0
    battery: int = 0
    stallbump: int = 0
    control: int = 0
    flags: int = 0
    compass: int = 0
    sonars: tuple[tuple[int, int], ...] = ()
    grip_state: int | None = 0
    anport: int | None = 0
    analog: int | None = 0
    digin: int | None = 0
    digout: int | None = 0
    batteryx10: int | None = None
    chargestate: int | None = None
    rotvel: int | None = None
    faultflags: int | None = None
    extra: bytes = field(default=b"", repr=False)

    @property
    def moving(self) -> bool:
        return bool(self.type & 1)

    def flag(self, bit: int) -> bool:
        return bool(self.flags >> bit & 1)


_BASE_FMT = "<" + "".join(f for _, f in SIP_BASE_FIELDS)
_BASE_LEN = struct.calcsize(_BASE_FMT)
_TAIL_FMT = "<" + "".join(f for _, f in SIP_TAIL_FIELDS)
_TAIL_LEN = struct.calcsize(_TAIL_FMT)
_OPT = [(name, "<" + f, struct.calcsize("<" + f)) for name, f in SIP_OPTIONAL_FIELDS]


def encode_sip(sip: Sip) -> bytes:
    """Encode a SIP frame. Tail and optional fields are written up to the last non-None one."""
    if sip.type not in PacketType.SIP_TYPES:
        raise EncodeError(f"SIP type 0x{sip.type:02X} is not a standard SIP type")
    vals = [getattr(sip, n) for n, _ in SIP_BASE_FIELDS]
    vals[0] &= 0xFFFF
    vals[1] &= 0xFFFF
    body = bytes((sip.type,)) + struct.pack(_BASE_FMT, *vals)
    body += bytes((len(sip.sonars),))
    for idx, rng in sip.sonars:
        body += struct.pack("<BH", idx, rng)
    tail = [getattr(sip, n) for n, _ in SIP_TAIL_FIELDS]
    if all(v is None for v in tail) and sip.batteryx10 is None:
        return frame(body + sip.extra)
    body += struct.pack(_TAIL_FMT, *[0 if v is None else v for v in tail])
    opts = [getattr(sip, n) for n, _, _ in _OPT]
    last = max((i for i, v in enumerate(opts) if v is not None), default=-1)
    for i in range(last + 1):
        _, f, _ = _OPT[i]
        body += struct.pack(f, 0 if opts[i] is None else opts[i])
    return frame(body + sip.extra)


def decode_sip(body: bytes) -> Sip:
    """Decode a standard SIP body. Raises DecodeError if it is too short for its sonar count."""
    if not body or body[0] not in PacketType.SIP_TYPES:
        raise DecodeError("not a standard SIP")
    need = 1 + _BASE_LEN + 1
    if len(body) < need:
        raise DecodeError(f"SIP of {len(body)} bytes is shorter than its {need}-byte header")
    vals = struct.unpack_from(_BASE_FMT, body, 1)
    kw = {n: v for (n, _), v in zip(SIP_BASE_FIELDS, vals)}
    pos = 1 + _BASE_LEN
    count = body[pos]
    pos += 1
    if len(body) < pos + 3 * count:
        raise DecodeError(f"SIP claims {count} sonar readings but has room for {(len(body) - pos) // 3}")
    sonars = tuple(struct.unpack_from("<BH", body, pos + 3 * i) for i in range(count))
    pos += 3 * count
    if len(body) >= pos + _TAIL_LEN:
        kw.update(zip((n for n, _ in SIP_TAIL_FIELDS), struct.unpack_from(_TAIL_FMT, body, pos)))
        pos += _TAIL_LEN
        for name, f, size in _OPT:
            if len(body) < pos + size:
                break
            kw[name] = struct.unpack_from(f, body, pos)[0]
            pos += size
    else:
        kw.update({n: None for n, _ in SIP_TAIL_FIELDS})
    return Sip(type=body[0], sonars=sonars, extra=bytes(body[pos:]), **kw)


# ---------------------------------------------------------------------------------- CONFIG


def encode_config(values: Mapping[str, int | str], upto: int | None = None) -> bytes:
    """Encode a CONFIG (0x20) frame from field values (missing fields are 0 / ""), writing
    fields 1..``upto`` (default: all of §5.3's fields 1-59)."""
    fields = CONFIG_FIELDS if upto is None else CONFIG_FIELDS[:upto]
    unknown = set(values) - {n for n, _ in CONFIG_FIELDS}
    if unknown:
        raise EncodeError(f"unknown CONFIG fields: {', '.join(sorted(unknown))}")
    body = bytearray((PacketType.CONFIG,))
    for name, f in fields:
        v = values.get(name)
        if f == "s":
            body += str(v or "").encode("latin-1") + b"\x00"
        else:
            body += struct.pack("<" + f, int(v or 0))
    return frame(bytes(body))


def decode_config(body: bytes) -> dict[str, int | str]:
    """Decode a CONFIG body; a packet may end anywhere (missing fields are absent)."""
    if not body or body[0] != PacketType.CONFIG:
        raise DecodeError("not a CONFIG packet")
    out: dict[str, int | str] = {}
    pos = 1
    for name, f in CONFIG_FIELDS:
        if pos >= len(body):
            break
        if f == "s":
            out[name], pos = _cstr(body, pos)
        else:
            size = struct.calcsize(f)
            if pos + size > len(body):
                break
            out[name] = struct.unpack_from("<" + f, body, pos)[0]
            pos += size
    return out


# ------------------------------------------------------------------------------ ENCODER / IO


@dataclass(frozen=True)
class Encoder:
    left: int
    right: int


def encode_encoder(left: int, right: int) -> bytes:
    return frame(bytes((PacketType.ENCODER,)) + struct.pack("<ii", left, right))


def decode_encoder(body: bytes) -> Encoder:
    if len(body) < 9 or body[0] != PacketType.ENCODER:
        raise DecodeError("not an ENCODER packet")
    return Encoder(*struct.unpack_from("<ii", body, 1))


@dataclass(frozen=True)
class IOPacket:
    digin: tuple[int, ...]
    digout: tuple[int, ...]
    analog: tuple[int, ...]


def encode_io(digin: bytes | tuple[int, ...], digout: bytes | tuple[int, ...], analog: tuple[int, ...]) -> bytes:
    body = bytes((PacketType.IO, len(digin))) + bytes(digin) + bytes((len(digout),)) + bytes(digout)
    body += bytes((len(analog),)) + b"".join(struct.pack("<H", a) for a in analog)
    return frame(body)


def decode_io(body: bytes) -> IOPacket:
    if not body or body[0] != PacketType.IO:
        raise DecodeError("not an IO packet")
    try:
        pos = 1
        n = body[pos]
        din = tuple(body[pos + 1:pos + 1 + n])
        pos += 1 + n
        m = body[pos]
        dout = tuple(body[pos + 1:pos + 1 + m])
        pos += 1 + m
        k = body[pos]
        ana = tuple(struct.unpack_from(f"<{k}H", body, pos + 1))
    except (IndexError, struct.error):
        raise DecodeError("truncated IO packet") from None
    if len(din) != n or len(dout) != m:
        raise DecodeError("truncated IO packet")
    return IOPacket(din, dout, ana)
