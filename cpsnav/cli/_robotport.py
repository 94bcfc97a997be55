"""Shared helpers of the driver sub-commands (status, drive, dump): port URLs and options."""

from __future__ import annotations

import argparse

from cpsnav.cli._args import finite, positive

__all__ = ["add_port_args", "prepare_url", "positive", "finite", "keep_alive", "warn_implausible"]


def add_port_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", required=True, metavar="URL",
                   help="robot port: a device (/dev/ttyUSB0), socket://HOST:PORT (MobileSim, "
                        "cpsnav emulate), emu://?model=p3dx (in-process emulator), or any pyserial URL")
    p.add_argument("--baud", type=int, default=9600, help="serial baud rate (default 9600)")
    p.add_argument("--timeout", type=positive, default=5.0, metavar="S",
                   help="connect timeout in seconds (default 5)")
    p.add_argument("--robot", metavar="SUBTYPE", default=None,
                   help="robot model to use instead of the one named by the robot (config/robots/<SUBTYPE>.yaml)")


def prepare_url(url: str) -> str:
    """Register the in-process emulator scheme when asked for (p2os itself never imports hil)."""
    if url.startswith("emu://"):
        import hil  # noqa: F401  - registers emu:// with pyserial
    return url


def load_robot_model(name: str | None):
    if name is None:
        return None
    from p2os.models import load_model
    return load_model(name)


def keep_alive(robot, seconds: float, done=lambda r: False, every_s: float = 0.5) -> None:
    """Listen for ``seconds`` (or until ``done(robot)``), sending PULSE every ``every_s`` from
    this, the owner's, thread: a silent client is given up by the controller (the emulator after
    3 watchdog periods), and the driver has no keep-alive thread of its own."""
    import time

    end = time.monotonic() + seconds
    while True:
        left = end - time.monotonic()
        if left <= 0 or robot.wait_for(done, min(every_s, left)):
            return
        if robot.connected:
            robot.pulse()


def warn_implausible(command: str):
    """An ``on_event`` callback printing each distinct Implausible reason once on stderr."""
    import sys

    from p2os.connection import Implausible

    seen: set[str] = set()

    def on_event(ev) -> None:
        if isinstance(ev, Implausible):
            key = ev.reason.split(":")[0]
            if key not in seen:
                seen.add(key)
                print(f"cpsnav {command}: warning: {ev.reason}", file=sys.stderr)

    return on_event
