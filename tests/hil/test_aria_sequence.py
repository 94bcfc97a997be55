"""Replays of stock clients' wire sequences and timing against the emulator (docs/protocol.md §4.2, §7, §8).

We cannot build ARIA here, so an ARIA-like client replays what ArRobotConnector sends (WMS2
junk on serial, bare SYNC0/1/2, OPEN 1, CONFIG 1, BATTERYINFO 1, the six limits echoing
CONFIG, ENABLE 1, VEL/RVEL every 500 ms, ENABLE 0, CLOSE 1) on ARIA's measured schedule and
asserts the replies ARIA checks. Also the ROS p2os sequence and stale-link recovery.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import time

import pytest

from hil.emulator import ArcosEmulator
from hil.link import PtyEmulator, TcpEmulatorServer
from p2os.codec import decode_config, decode_sip, decode_sync2, encode_command as E
from p2os.parser import FrameParser
from p2os.tables import PacketType

KNOWN_SUBTYPES = {"p3dx-sh", "p3dx"}   # ARIA has params/<subtype>.p for these


class Wire:
    """A client end (TCP socket or pty fd) that timestamps every received frame."""

    def __init__(self, kind: str, target) -> None:
        self.kind = kind
        if kind == "tcp":
            self.sock = socket.create_connection(target)
            self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.fd = self.sock.fileno()
        else:
            self.sock = None
            self.fd = os.open(target, os.O_RDWR | os.O_NOCTTY)
            termios.tcflush(self.fd, termios.TCIOFLUSH)   # ARIA flushes on open
        self.parser = FrameParser(None)
        self.rx: list[tuple[float, bytes]] = []
        self.t0 = time.monotonic()

    def write(self, data: bytes) -> None:
        os.write(self.fd, data)

    def pump_until(self, t_abs: float) -> None:
        while True:
            left = t_abs - time.monotonic()
            if left <= 0:
                return
            r, _, _ = select.select([self.fd], [], [], left)
            if r:
                data = os.read(self.fd, 4096)
                if not data:
                    return
                now = time.monotonic()
                self.rx += [(now, b) for b in self.parser.feed(data)]

    def wait_frame(self, pred, timeout: float) -> tuple[float, bytes] | None:
        start = len(self.rx)
        deadline = time.monotonic() + timeout
        while True:
            for item in self.rx[start:]:
                if pred(item[1]):
                    return item
            start = len(self.rx)
            if time.monotonic() >= deadline:
                return None
            self.pump_until(min(deadline, time.monotonic() + 0.01))

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
        else:
            os.close(self.fd)


def is_sip(b: bytes) -> bool:
    return b[0] in PacketType.SIP_TYPES


def aria_connect(w: Wire, serial_link: bool) -> dict:
    """ArRobotConnector's handshake on ARIA's schedule; returns what it learned."""
    t0 = w.t0
    if serial_link:
        w.write(b"WMS2\r")
    w.pump_until(t0 + 0.072)
    for step in (0, 1, 2):
        n_before = len(w.rx)
        w.write(E(step))
        sent = time.monotonic()
        got = w.wait_frame(lambda b: True, 1.0)          # ARIA waits <= 1000 ms per reply
        assert got is not None, f"no reply to SYNC{step}"
        assert got[1][0] == step, f"SYNC{step} answered with id {got[1][0]}"
        assert got[0] - sent < 0.05                       # answered at once
        assert not any(is_sip(b) for _, b in w.rx[:n_before + 1])
        if step == 2:
            info = decode_sync2(got[1])
            assert info.subclass.lower() in KNOWN_SUBTYPES and info.robot_class == "Pioneer"
        w.pump_until(sent + 0.071)
    w.pump_until(time.monotonic() + 0.02)
    assert not any(is_sip(b) for _, b in w.rx), "SIP before OPEN makes ARIA close and resync"
    w.write(E(1, 1))                                      # OPEN 1
    w.write(E(18, 1))                                     # CONFIG 1
    sent = time.monotonic()
    got = w.wait_frame(lambda b: b[0] == PacketType.CONFIG, 1.0)
    assert got is not None and got[0] - sent < 0.05
    cfg = decode_config(got[1])
    w.pump_until(sent + 0.072)
    w.write(E(62, 1))                                     # BATTERYINFO 1
    for number, value in ((6, cfg["transvelmax"]), (5, cfg["transaccel"]), (5, -cfg["transdecel"]),
                          (10, cfg["rotvelmax"]), (23, cfg["rotaccel"]), (23, -cfg["rotdecel"])):
        w.write(E(number, value))
    connected = time.monotonic()
    return {"cfg": cfg, "connect_s": connected - t0}


@pytest.fixture(params=["tcp", "pty"])
def endpoint(request):
    emu = ArcosEmulator()
    if request.param == "tcp":
        link = TcpEmulatorServer("127.0.0.1", 0, emu)
        target = link.address
    else:
        link = PtyEmulator(emu)
        target = link.device_path
    yield request.param, target, link
    link.close()


def test_aria_sequence_accepted_as_p3dx(endpoint):
    kind, target, link = endpoint
    w = Wire(kind, target)
    try:
        res = aria_connect(w, serial_link=(kind == "pty"))
        assert res["connect_s"] < 0.45                    # ARIA: ~0.4 s
        cfg = res["cfg"]
        assert cfg["subtype"] == "p3dx-sh" and cfg["resetbaud"] != 2 and cfg["watchdog"] >= 1000
        w.write(E(4, 1))                                  # ENABLE 1
        enabled = w.wait_frame(lambda b: is_sip(b) and decode_sip(b).flag(0), 0.3)
        assert enabled is not None
        t = time.monotonic()
        first = len(w.rx)
        for _ in range(4):                                # VEL/RVEL every 500 ms
            w.write(E(11, 300))
            w.write(E(21, 10))
            t += 0.5
            w.pump_until(t)
        sips = [(ts, decode_sip(b)) for ts, b in w.rx[first:] if is_sip(b)]
        gaps = [b[0] - a[0] for a, b in zip(sips, sips[1:])]
        assert 17 <= len(sips) <= 23 and max(gaps) < 0.2   # ARIA times out after 200 ms
        assert sips[-1][1].lvel > 0 and sips[-1][1].rvel > sips[-1][1].lvel
        assert sips[-1][1].type == PacketType.SIP_MOVING and sips[-1][1].rotvel == 100
        assert link.truth.v_mps == pytest.approx(0.3) and not link.truth.watchdog_tripped
        w.write(E(4, 0))                                  # ENABLE 0, 100 ms, CLOSE 1
        off = w.wait_frame(lambda b: is_sip(b) and not decode_sip(b).flag(0), 0.3)
        assert off is not None
        w.pump_until(time.monotonic() + 0.1)
        w.write(E(2, 1))
        closed = time.monotonic()
        w.pump_until(closed + 0.35)
        assert not [b for ts, b in w.rx if ts > closed + 0.1 and is_sip(b)]
        assert link.call(lambda e: e.client_state) == "noconn"
    finally:
        w.close()


def test_ros_p2os_sequence():
    with PtyEmulator(ArcosEmulator()) as link:
        w = Wire("pty", link.device_path)
        try:
            for step in (0, 1, 2):                         # SYNC, 200 ms, read
                w.write(E(step))
                got = w.wait_frame(lambda b: True, 0.2)
                assert got is not None and got[1][0] == step
            w.write(E(1))                                  # bare OPEN
            w.pump_until(time.monotonic() + 0.2)
            w.write(E(0))                                  # bare PULSE
            assert w.wait_frame(is_sip, 0.2) is not None
            w.write(E(28, 0))                              # SONAR 0
            w.pump_until(time.monotonic() + 0.15)
            n = len(w.rx)
            w.pump_until(time.monotonic() + 0.3)
            quiet = [decode_sip(b) for _, b in w.rx[n:] if is_sip(b)]
            assert quiet and all(not s.sonars and not s.flag(1) for s in quiet)
            w.write(E(4, 1))
            w.write(E(11, 300))
            moved = w.wait_frame(lambda b: is_sip(b) and decode_sip(b).xpos > 50, 1.0)
            assert moved is not None
            w.write(E(29))                                 # STOP
            w.wait_frame(lambda b: is_sip(b) and decode_sip(b).type == PacketType.SIP_STOPPED, 1.0)
            w.write(bytes.fromhex("FA FB 04 07 3B 07 3B")) # truncated SETO
            zero = w.wait_frame(lambda b: is_sip(b) and decode_sip(b).xpos == 0, 0.3)
            assert zero is not None
            w.write(E(2))                                  # bare CLOSE
            closed = time.monotonic()
            w.pump_until(closed + 0.3)
            assert not [b for ts, b in w.rx if ts > closed + 0.05 and is_sip(b)]
        finally:
            w.close()


def test_stale_link_recovery_like_aria():
    with PtyEmulator(ArcosEmulator()) as link:
        a = Wire("pty", link.device_path)
        aria_connect(a, serial_link=True)
        a.write(E(4, 1))
        a.wait_frame(lambda b: is_sip(b) and decode_sip(b).flag(0), 0.3)
        a.close()                                          # dies while OPEN: no CLOSE
        b = Wire("pty", link.device_path)
        try:
            b.write(b"WMS2\r")
            b.write(E(0))
            got = b.wait_frame(lambda x: True, 1.0)
            assert got is not None and got[1][0] == PacketType.SIP_STOPPED   # a SIP, not SYNC0
            b.write(E(2, 1))                               # "closing previous connection"
            b.pump_until(time.monotonic() + 0.2)
            b.rx.clear()
            b.t0 = time.monotonic()
            res = aria_connect(b, serial_link=True)        # then the normal handshake works
            assert res["connect_s"] < 0.45
            assert b.wait_frame(is_sip, 0.3) is not None
        finally:
            b.close()
