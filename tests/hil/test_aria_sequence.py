"""Replays of stock clients' wire sequences and timing against the emulator (docs/protocol.md §4.2, §7, §8).

We cannot build ARIA here, so an ARIA-like client replays what ArRobotConnector sends (WMS2
junk on serial, bare SYNC0/1/2, OPEN 1, CONFIG 1, BATTERYINFO 1, the six limits echoing
CONFIG, ENABLE 1, VEL/RVEL every 500 ms, ENABLE 0, CLOSE 1) on ARIA's measured schedule and
asserts the replies ARIA checks. Also the ROS p2os sequence and stale-link recovery.

Each sequence runs over TCP and a pty (the real links, the emulator in its own thread) and over
a virtual clock (:class:`SimWire`: the emulator stepped by the client, sans-I/O). The timing
ARIA depends on (every reply at once, a connect in about 0.4 s, SIPs every 100 ms) is asserted on
the virtual clock, where it is exact whatever the machine's load; over the real links the
client's waits are hang guards and the timing is not asserted.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import time

import pytest
from _poll import wait_until

from hil.emulator import ArcosEmulator
from hil.link import PtyEmulator, TcpEmulatorServer
from p2os.codec import decode_config, decode_sip, decode_sync2, encode_command as E
from p2os.parser import FrameParser
from p2os.tables import PacketType

KNOWN_SUBTYPES = {"p3dx-sh", "p3dx"}   # ARIA has params/<subtype>.p for these
#: ARIA waits this long for each sync reply and for CONFIG (docs/protocol.md, "ARIA's handshake")
ARIA_STEP_S = 1.0
#: how long a real link may take to deliver a reply on a loaded machine (a hang guard only)
LINK_GUARD_S = 10.0


class Wire:
    """A client end (TCP socket or pty fd) that timestamps every received frame."""

    timed = False                 # wall-clock timing on a shared machine: not asserted
    reply_s = LINK_GUARD_S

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

    def now(self) -> float:
        return time.monotonic()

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

    def drain(self) -> None:
        """Read what has arrived, without waiting."""
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 4096)
            if not data:
                return
            now = time.monotonic()
            self.rx += [(now, b) for b in self.parser.feed(data)]

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
        else:
            os.close(self.fd)


class SimWire:
    """A client end wired straight to an :class:`ArcosEmulator` on a virtual clock: writes are
    fed at the client's time, and waiting advances the emulator in ``STEP_S`` steps. Timing is
    exact and independent of the machine's load. A new SimWire on the same emulator discards
    what the emulator sent before it (ARIA flushes on open)."""

    STEP_S = 0.001
    timed = True
    reply_s = ARIA_STEP_S

    def __init__(self, emu: ArcosEmulator, t: float = 0.0) -> None:
        self.emu = emu
        self.t = t
        self.emu.step(t)                  # anchors the emulator's clock; drops older output
        self.parser = FrameParser(None)
        self.rx: list[tuple[float, bytes]] = []
        self.t0 = t

    def now(self) -> float:
        return self.t

    def write(self, data: bytes) -> None:
        self.emu.feed(data, self.t)       # the reply is read by the next wait (as on a real link)

    def _read(self) -> None:
        out = self.emu.step(self.t)
        if out:
            self.rx += [(self.t, b) for b in self.parser.feed(out)]

    def pump_until(self, t_abs: float) -> None:
        while self.t < t_abs:
            self.t = min(t_abs, round(self.t + self.STEP_S, 9))
            self._read()

    def wait_frame(self, pred, timeout: float) -> tuple[float, bytes] | None:
        start = len(self.rx)
        deadline = self.t + timeout
        while True:
            for item in self.rx[start:]:
                if pred(item[1]):
                    return item
            start = len(self.rx)
            if self.t >= deadline:
                return None
            self.pump_until(min(deadline, self.t + self.STEP_S))

    def drain(self) -> None:
        self._read()

    def close(self) -> None:
        pass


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
        sent = w.now()
        w.write(E(step))
        got = w.wait_frame(lambda b: True, w.reply_s)    # ARIA waits <= 1000 ms per reply
        assert got is not None, f"no reply to SYNC{step}"
        assert got[1][0] == step, f"SYNC{step} answered with id {got[1][0]}"
        assert len(w.rx) == n_before + 1                  # one request, one reply
        assert not any(is_sip(b) for _, b in w.rx)
        if w.timed:
            assert got[0] - sent < 0.05                   # answered at once
        if step == 2:
            info = decode_sync2(got[1])
            assert info.subclass.lower() in KNOWN_SUBTYPES and info.robot_class == "Pioneer"
        w.pump_until(sent + 0.071)
    w.pump_until(w.now() + 0.02)
    assert not any(is_sip(b) for _, b in w.rx), "SIP before OPEN makes ARIA close and resync"
    sent = w.now()
    w.write(E(1, 1))                                      # OPEN 1
    w.write(E(18, 1))                                     # CONFIG 1
    got = w.wait_frame(lambda b: b[0] == PacketType.CONFIG, w.reply_s)
    assert got is not None
    if w.timed:
        assert got[0] - sent < 0.05
    cfg = decode_config(got[1])
    w.pump_until(sent + 0.072)
    w.write(E(62, 1))                                     # BATTERYINFO 1
    for number, value in ((6, cfg["transvelmax"]), (5, cfg["transaccel"]), (5, -cfg["transdecel"]),
                          (10, cfg["rotvelmax"]), (23, cfg["rotaccel"]), (23, -cfg["rotdecel"])):
        w.write(E(number, value))
    return {"cfg": cfg, "connect_s": w.now() - t0}


class _Direct:
    """The emulator itself where the tests use a link's ``truth`` and ``call``."""

    def __init__(self, emu: ArcosEmulator) -> None:
        self.emu = emu

    @property
    def truth(self):
        return self.emu.truth

    def call(self, fn):
        return fn(self.emu)

    def close(self) -> None:
        pass


def _wire(kind: str, target):
    return SimWire(target) if kind == "virtual" else Wire(kind, target)


@pytest.fixture(params=["tcp", "pty", "virtual"])
def endpoint(request):
    emu = ArcosEmulator()
    if request.param == "tcp":
        link = TcpEmulatorServer("127.0.0.1", 0, emu)
        target = link.address
    elif request.param == "pty":
        link = PtyEmulator(emu)
        target = link.device_path
    else:
        link, target = _Direct(emu), emu
    yield request.param, target, link
    link.close()


def test_aria_sequence_accepted_as_p3dx(endpoint):
    kind, target, link = endpoint
    w = _wire(kind, target)
    try:
        res = aria_connect(w, serial_link=(kind != "tcp"))
        if w.timed:
            assert res["connect_s"] < 0.45                # ARIA: ~0.4 s
        cfg = res["cfg"]
        assert cfg["subtype"] == "p3dx-sh" and cfg["resetbaud"] != 2 and cfg["watchdog"] >= 1000
        w.write(E(4, 1))                                  # ENABLE 1
        enabled = w.wait_frame(lambda b: is_sip(b) and decode_sip(b).flag(0), 0.3 if w.timed else LINK_GUARD_S)
        assert enabled is not None
        t = w.now()
        first = len(w.rx)
        for _ in range(4):                                # VEL/RVEL every 500 ms
            w.write(E(11, 300))
            w.write(E(21, 10))
            t += 0.5
            w.pump_until(t)
        sips = [(ts, decode_sip(b)) for ts, b in w.rx[first:] if is_sip(b)]
        gaps = [b[0] - a[0] for a, b in zip(sips, sips[1:])]
        assert sips
        if w.timed:
            assert 19 <= len(sips) <= 21 and max(gaps) < 0.2   # 10 Hz; ARIA times out after 200 ms
        assert sips[-1][1].lvel > 0 and sips[-1][1].rvel > sips[-1][1].lvel
        assert sips[-1][1].type == PacketType.SIP_MOVING and sips[-1][1].rotvel == 100
        assert link.truth.v_mps == pytest.approx(0.3) and not link.truth.watchdog_tripped
        w.write(E(4, 0))                                  # ENABLE 0, 100 ms, CLOSE 1
        off = w.wait_frame(lambda b: is_sip(b) and not decode_sip(b).flag(0), 0.3 if w.timed else LINK_GUARD_S)
        assert off is not None
        w.pump_until(w.now() + 0.1)
        w.write(E(2, 1))
        closed = w.now()
        w.pump_until(closed + 0.35)
        if w.timed:
            assert not [b for ts, b in w.rx if ts > closed + 0.1 and is_sip(b)]
        assert wait_until(lambda: link.call(lambda e: e.client_state) == "noconn", 0.0 if w.timed else LINK_GUARD_S)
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


@pytest.mark.parametrize("kind", ["pty", "virtual"])
def test_stale_link_recovery_like_aria(kind):
    emu = ArcosEmulator()
    link = PtyEmulator(emu) if kind == "pty" else _Direct(emu)
    target = link.device_path if kind == "pty" else emu
    try:
        a = _wire(kind, target)
        aria_connect(a, serial_link=True)
        a.write(E(4, 1))
        assert a.wait_frame(lambda b: is_sip(b) and decode_sip(b).flag(0), 0.3 if a.timed else LINK_GUARD_S)
        a.close()                                          # dies while OPEN: no CLOSE
        b = SimWire(emu, a.now()) if kind == "virtual" else Wire("pty", target)
        try:
            b.write(b"WMS2\r")
            b.write(E(0))
            got = b.wait_frame(lambda x: True, b.reply_s)
            assert got is not None and got[1][0] == PacketType.SIP_STOPPED   # a SIP, not SYNC0
            b.write(E(2, 1))                               # "closing previous connection"
            b.pump_until(b.now() + 0.2)                    # ARIA drains about 200 ms
            assert wait_until(lambda: link.call(lambda e: e.client_state) == "noconn", 0.0 if b.timed else LINK_GUARD_S)
            b.drain()                                      # (SIPs a loaded machine delivers late)
            b.rx.clear()
            b.t0 = b.now()
            res = aria_connect(b, serial_link=True)        # then the normal handshake works
            if b.timed:
                assert res["connect_s"] < 0.45             # as fast as a fresh connect
            assert b.wait_frame(is_sip, 0.3 if b.timed else LINK_GUARD_S) is not None
        finally:
            b.close()
    finally:
        link.close()
