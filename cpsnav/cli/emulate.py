"""``cpsnav emulate``: run the emulated ARCOS controller on TCP or a pseudo-terminal.

First stdout line: ``listening tcp://HOST:PORT`` or ``listening pty /dev/pts/N`` (flushed).
``--truth FILE`` appends one JSON object per SIP cycle (flushed per line). Runs until SIGINT,
SIGTERM, SIGHUP or SIGQUIT, then closes the link and the truth file and exits 0 (the emulator is
the robot: being switched off is its normal end).
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def register(sub) -> None:
    p = sub.add_parser("emulate", help="run the emulated ARCOS controller (TCP server or pty)",
                       description=__doc__.splitlines()[0])
    where = p.add_mutually_exclusive_group()
    where.add_argument("--tcp", metavar="HOST:PORT", default=None,
                       help="listen on TCP (default 127.0.0.1:8101; port 0 picks a free one)")
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal instead")
    p.add_argument("--model", default="p3dx-sh", help="robot subtype: p3dx-sh (default) or p3dx")
    p.add_argument("--name", default="EMU_P3DX", help="robot name reported in SYNC2 and CONFIG")
    p.add_argument("--sip-ms", type=_positive_int, default=100, help="SIP cycle, ms (default 100)")
    p.add_argument("--watchdog-ms", type=_positive_int, default=2000,
                   help="stop the wheels after this long without a command, ms (0 = off; default 2000)")
    p.add_argument("--idle-ms", type=_positive_int, default=None,
                   help="give up a client that sends no byte for this long, ms: a handshake goes back "
                        "to NOCONN, a TCP client is hung up on (default 3 watchdog periods; 0 = never)")
    p.add_argument("--truth", metavar="FILE", default=None,
                   help="append one JSON ground-truth line per SIP cycle to FILE")
    p.add_argument("--world", metavar="FILE", default=None,
                   help="world YAML for collisions, bumpers and sonar (default: empty floor)")
    p.set_defaults(func=run)


def run(args) -> int:
    import contextlib
    import json
    import os
    import sys
    import threading

    from cpsnav.cli import CliError
    from hil.emulator import ArcosEmulator
    from hil.link import PtyEmulator, TcpEmulatorServer, parse_hostport
    from p2os.errors import UnknownRobot

    if not 1 <= args.sip_ms <= 255:
        raise CliError(f"--sip-ms must be 1..255, got {args.sip_ms}")
    if args.watchdog_ms > 65535:
        raise CliError(f"--watchdog-ms must be 0..65535, got {args.watchdog_ms}")
    if args.idle_ms is not None and args.idle_ms > 655350:
        raise CliError(f"--idle-ms must be 0..655350, got {args.idle_ms}")
    from hil.emulator import check_robot_name

    try:
        check_robot_name(args.name)
    except ValueError as exc:
        raise CliError(f"--name: {exc}") from None
    world = None
    if args.world:
        from hil.world import World

        world = World.load(args.world)
    try:
        emulator = ArcosEmulator(args.model, name=args.name, sip_ms=args.sip_ms,
                                 watchdog_ms=args.watchdog_ms, world=world, idle_timeout_ms=args.idle_ms)
    except (UnknownRobot, ValueError) as exc:   # unknown subtype, bad --name
        raise CliError(str(exc)) from None
    if world is not None and world.robot is not None:
        emulator.set_truth_pose(world.robot.x_m, world.robot.y_m, world.robot.theta_rad)

    truth_file = None
    if args.truth:
        try:
            truth_file = open(args.truth, "a", encoding="utf-8")
        except OSError as exc:
            raise CliError(f"cannot open --truth file {args.truth}: {exc.strerror or exc}") from None

    stop = threading.Event()
    truth_error: list[str] = []

    def on_truth(t) -> None:
        if truth_file is None or truth_error:
            return
        try:
            truth_file.write(json.dumps(t.as_json_dict()) + "\n")
            truth_file.flush()
        except OSError as exc:  # disk full (/dev/full), file system gone: stop, naming the file
            truth_error.append(f"cannot write --truth file {args.truth}: {exc.strerror or exc}")
            stop.set()

    # INT/TERM/HUP/QUIT end the server (cpsnav.signals): link closed, truth file complete, exit 0
    from cpsnav import signals

    cooperative = contextlib.ExitStack()
    cooperative.enter_context(signals.cooperative(stop.set))
    link = None
    try:
        if args.pty:
            link = PtyEmulator(emulator, on_truth=on_truth)
            print(f"listening pty {link.device_path}", flush=True)
        else:
            try:
                host, port = parse_hostport(args.tcp or "")
            except ValueError as exc:
                raise CliError(f"--tcp: {exc}") from None
            try:
                link = TcpEmulatorServer(host, port, emulator, on_truth=on_truth)
            except OSError as exc:
                # socket.gaierror carries a negative EAI_* code: os.strerror() says "Unknown error -2"
                msg = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
                raise OSError(f"cannot listen on {host}:{port}: {msg}") from None
            h, p = link.address
            print(f"listening tcp://{h}:{p}", flush=True)
        while not stop.wait(0.2):
            if link.error is not None:
                raise OSError(f"emulator stopped: {link.error}")
        if truth_error:
            raise OSError(truth_error[0])
        return 0
    finally:
        if link is not None:
            link.close()
        if truth_file is not None:
            try:
                truth_file.close()
            except OSError:  # the write error was reported above
                pass
        cooperative.close()
        sys.stdout.flush()
