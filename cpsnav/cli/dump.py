"""`cpsnav dump --port URL [--seconds S]`: connect and print every packet both ways, decoded,
one line each: ``<t_s> <-|-> <NAME> <fields>`` (``->`` to the robot, ``<-`` from it)."""

from __future__ import annotations

import sys

from cpsnav.cli._args import seconds
from cpsnav.cli._robotport import add_port_args, keep_alive, load_robot_model, prepare_url


def register(sub) -> None:
    p = sub.add_parser("dump", help="print every packet both ways, decoded, one line each")
    add_port_args(p)
    p.add_argument("--seconds", type=seconds, default=5.0, metavar="S", help="how long to listen (default 5)")
    p.set_defaults(func=run)


def describe(direction: str, body: bytes) -> str:
    """One-line decoding of a frame body."""
    from p2os import codec
    from p2os.errors import DecodeError
    from p2os.tables import PacketType

    try:
        if direction == "tx":
            c = codec.decode_command(body)
            if c.arg is None:
                # bare 0/1/2 are the SYNC steps during the handshake, PULSE/OPEN/CLOSE after
                return {0: "SYNC0|PULSE", 1: "SYNC1|OPEN", 2: "SYNC2|CLOSE"}.get(c.number, c.name)
            if isinstance(c.arg, bytes):
                return f"{c.name} {c.arg!r}"
            if c.name in ("VEL2", "DIGOUT", "PTUPOS"):
                hi, lo = c.two_bytes()
                return f"{c.name} {c.arg} (high {hi}, low {lo})"
            return f"{c.name} {c.arg}"
        t = body[0]
        if t in (PacketType.SYNC0, PacketType.SYNC1) and len(body) == 1:
            return f"SYNC{t}"
        if t == PacketType.SYNC2:
            s = codec.decode_sync2(body)
            return f"SYNC2 name={s.name!r} type={s.robot_class!r} subtype={s.subclass!r}"
        if t in PacketType.SIP_TYPES:
            s = codec.decode_sip(body)
            parts = [f"SIP 0x{t:02X}", f"x={s.xpos}", f"y={s.ypos}", f"th={s.thpos}", f"l={s.lvel}",
                     f"r={s.rvel}", f"batt={(s.batteryx10 if s.batteryx10 is not None else s.battery) / 10:.1f}V",
                     f"flags=0x{s.flags:04X}", f"stallbump=0x{s.stallbump:04X}"]
            if s.rotvel is not None:
                parts.append(f"rotvel={s.rotvel / 10:.1f}")
            if s.sonars:
                parts.append("sonar=" + ",".join(f"{i}:{r}" for i, r in s.sonars))
            return " ".join(parts)
        if t == PacketType.CONFIG:
            c = codec.decode_config(body)
            keys = ("subtype", "name", "transvelmax", "rotvelmax", "transaccel", "transdecel",
                    "rotaccel", "rotdecel", "watchdog", "sipcycle", "resetbaud")
            return "CONFIG " + " ".join(f"{k}={c[k]!r}" for k in keys if k in c)
        if t == PacketType.ENCODER:
            e = codec.decode_encoder(body)
            return f"ENCODER left={e.left} right={e.right}"
        if t == PacketType.IO:
            io = codec.decode_io(body)
            return f"IO digin={list(io.digin)} digout={list(io.digout)} analog={list(io.analog)}"
        return f"PACKET 0x{t:02X} {body[1:].hex(' ')}"
    except DecodeError as exc:
        return f"UNDECODABLE 0x{body[0]:02X} ({exc}) {body[1:].hex(' ')}"


def run(args) -> int:
    """Exit 0 when the reader goes away (``cpsnav dump ... | head -2``): the pipe closing ends the
    dump at once, quietly, as the end of ``--seconds`` would."""
    import os

    import p2os
    from p2os.connection import Implausible, Packet

    t0: list[float] = []
    out = sys.stdout
    broken: list[bool] = []

    def write(line: str) -> None:
        if broken:
            return
        try:
            out.write(line)
            out.flush()           # line by line: a reader that went away is noticed at once
        except BrokenPipeError:   # runs in the reader thread: flag it, the main thread stops
            broken.append(True)

    def on_event(ev):
        if isinstance(ev, Packet):
            if not t0:
                t0.append(ev.stamp_s)
            arrow = "->" if ev.direction == "tx" else "<-"
            write(f"{ev.stamp_s - t0[0]:9.3f} {arrow} {describe(ev.direction, ev.body)}\n")
        elif isinstance(ev, Implausible):
            write(f"{'':9} !! implausible: {ev.reason}\n")

    url = prepare_url(args.port)
    with p2os.connect(url, baud=args.baud, timeout_s=args.timeout, model=load_robot_model(args.robot),
                      on_event=on_event, trace_packets=True) as robot:
        keep_alive(robot, args.seconds, lambda r: not r.connected or bool(broken))
    if not broken:
        try:
            out.flush()
        except BrokenPipeError:
            broken.append(True)
    if broken:
        # nothing more can be written; keep the interpreter's final flush from complaining
        os.dup2(os.open(os.devnull, os.O_WRONLY), out.fileno())
    return 0
