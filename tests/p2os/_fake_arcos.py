"""A minimal scripted ARCOS robot for driver tests (sans-I/O, built on p2os.codec only).

Not the project emulator (that is hil.emulator); just enough robot to exercise every branch of
the driver deterministically: the SYNC state machine, OPEN/CLOSE, CONFIG, SIPs every 100 ms
with 15-bit counters, ENABLE/FLAGS, VEL/RVEL/VEL2, SETO, E_STOP, the watchdog and a stale-open
start. Kinematics are ideal (commanded velocity applies at once) so the truth is exact.
"""

from __future__ import annotations

import math

from p2os.codec import Sip, decode_command, encode_config, encode_sip, encode_sync2, encode_sync_reply
from p2os.parser import FrameParser


class FakeArcos:
    def __init__(self, subtype: str = "p3dx-sh", conv: float | None = None, *, name: str = "FAKE",
                 stale_open: bool = False, answer_config: bool = True, sip_period: float = 0.1,
                 watchdog_s: float | None = 2.0, motors_on: bool = False, estop: bool = False,
                 mute: bool = False, enable_ignored: bool = False) -> None:
        self.subtype = subtype
        self.conv = conv if conv is not None else (1.0 if subtype == "p3dx-sh" else 0.485)
        self.name = name
        self.parser = FrameParser()
        self.state = "OPEN" if stale_open else "NOCONN"
        self.answer_config = answer_config
        self.sip_period = sip_period
        self.watchdog_s = watchdog_s
        self.motors = motors_on
        self.estop = estop
        self.mute = mute
        self.enable_ignored = enable_ignored
        self.x_mm = self.y_mm = 0.0       # truth in the robot's odometry frame
        self.th = 0.0
        self.v = 0.0                      # mm/s
        self.w = 0.0                      # rad/s
        self._out = bytearray()
        self._next_sip: float | None = 0.0 if stale_open else None
        self._last_cmd: float | None = 0.0
        self._last_step: float | None = None
        self.received: list[tuple[float, str, object]] = []
        self.watchdog_trips = 0
        self.seto_count = 0

    # -- helpers -----------------------------------------------------------------------
    def counters(self) -> tuple[int, int, int]:
        x = int(round(self.x_mm / self.conv)) & 0x7FFF
        y = int(round(self.y_mm / self.conv)) & 0x7FFF
        t = int(round(self.th * 4096 / (2 * math.pi))) % 4096
        return x, y, t

    def sip(self) -> bytes:
        x, y, t = self.counters()
        flags = (1 if self.motors else 0) | (1 << 5 if self.estop else 0)
        half = self.w * 1000.0 / 0.0056 / 1000.0  # (R-L)/2 mm/s for diff_conv 0.0056
        lv = int(round(self.v - half))
        rv = int(round(self.v + half))
        return encode_sip(Sip(type=0x32, xpos=x, ypos=y, thpos=t, lvel=lv, rvel=rv, battery=125,
                              flags=flags, batteryx10=125, chargestate=0,
                              rotvel=int(round(math.degrees(self.w) * 10)), faultflags=0))

    def config(self) -> bytes:
        return encode_config({"type": "Pioneer", "subtype": self.subtype, "serial": "F1",
                              "rotveltop": 360, "transveltop": 1500, "rotacceltop": 300,
                              "transacceltop": 2000, "name": self.name, "sipcycle": 100,
                              "rotvelmax": 300, "transvelmax": 1200, "rotaccel": 100, "rotdecel": 100,
                              "transaccel": 300, "transdecel": 300, "watchdog": 2000, "resetbaud": 0})

    # -- sans-I/O ----------------------------------------------------------------------
    def _advance(self, now: float) -> None:
        if self._last_step is None:
            self._last_step = now
            return
        dt = now - self._last_step
        if dt > 0:
            if self.w:
                th1 = self.th + self.w * dt
                r = self.v / self.w
                self.x_mm += r * (math.sin(th1) - math.sin(self.th))
                self.y_mm -= r * (math.cos(th1) - math.cos(self.th))
                self.th = th1
            else:
                self.x_mm += self.v * math.cos(self.th) * dt
                self.y_mm += self.v * math.sin(self.th) * dt
            self._last_step = now

    def feed(self, data: bytes, now: float) -> None:
        self._advance(now)
        for body in self.parser.feed(data, now):
            c = decode_command(body)
            self.received.append((now, c.name, c.arg))
            if self.mute:
                continue
            n = c.number
            if self.state == "NOCONN":
                if n == 0:
                    self._out += encode_sync_reply(0)
                    self.state = "SYNC1"
            elif self.state == "SYNC1":
                if n == 1:
                    self._out += encode_sync_reply(1)
                    self.state = "SYNC2"
                else:
                    self.state = "NOCONN"
            elif self.state == "SYNC2":
                if n == 2:
                    self._out += encode_sync2(self.name, "Pioneer", self.subtype)
                    self.state = "READY"
                else:
                    self.state = "NOCONN"
            elif self.state == "READY":
                if n == 1:
                    self.state = "OPEN"
                    self._next_sip = now
                    self._last_cmd = now
                elif n == 2:
                    self.state = "NOCONN"
            elif self.state == "OPEN":
                self._last_cmd = now
                self._open_cmd(c, now)

    def _open_cmd(self, c, now: float) -> None:
        n = c.number
        if n == 2:
            self.state = "NOCONN"
            self.v = self.w = 0.0
            self.motors = False
            self._next_sip = None
        elif n == 4:
            if not self.estop and not self.enable_ignored:
                self.motors = c.int_arg() != 0
            if not c.int_arg():
                self.v = self.w = 0.0
        elif n == 18 and self.answer_config:
            self._out += self.config()
        elif n == 11 and self.motors:
            self.v = float(c.int_arg())
        elif n == 21 and self.motors:
            self.w = math.radians(c.int_arg())
        elif n == 32 and self.motors:
            left, right = c.two_bytes()
            self.v = (left + right) * 20 / 2.0
            self.w = (right - left) * 20 / 2.0 * 0.0056
        elif n == 29:
            self.v = self.w = 0.0
        elif n == 7:
            self.x_mm = self.y_mm = self.th = 0.0
            self.seto_count += 1
        elif n == 55:
            self.estop = True
            self.motors = False
            self.v = self.w = 0.0

    def step(self, now: float) -> bytes:
        self._advance(now)
        if self.state == "OPEN":
            if (self.watchdog_s is not None and self._last_cmd is not None
                    and now - self._last_cmd > self.watchdog_s and (self.v or self.w)):
                self.v = self.w = 0.0
                self.watchdog_trips += 1
            while self._next_sip is not None and now >= self._next_sip:
                self._out += self.sip()
                self._next_sip += self.sip_period
        out = bytes(self._out)
        self._out.clear()
        return out

    def motion_commands(self) -> list[tuple[float, str, object]]:
        return [r for r in self.received if r[1] in ("VEL", "RVEL", "VEL2")]


def run_lockstep(conn, robot, t0: float, t1: float, dt: float = 0.01, on_tick=None) -> float:
    """Move bytes between a Connection and a robot on one simulated clock; returns the end time."""
    t = t0
    while t < t1 - 1e-12:
        if on_tick is not None:
            on_tick(t)
        robot.feed(conn.tick(t), t)
        conn.feed(robot.step(t), t)
        t = round(t + dt, 9)
    return t


class FakeArcosServer:
    """Serve one FakeArcos over TCP on 127.0.0.1 (ephemeral port) from a thread. The robot
    outlives client connections (so a new client meets a stale OPEN robot). ``unplug()``
    drops the client and stops listening; ``replug()`` listens again on the same port."""

    def __init__(self, robot: FakeArcos) -> None:
        import socket
        import threading
        import time
        self._socket, self._threading, self._time = socket, threading, time
        self.robot = robot
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._listener = self._listen(0)
        self.port = self._listener.getsockname()[1]
        self._client = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def _listen(self, port: int):
        s = self._socket.socket()
        s.setsockopt(self._socket.SOL_SOCKET, self._socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(1)
        s.setblocking(False)
        return s

    def unplug(self) -> None:
        with self.lock:
            for s in (self._client, self._listener):
                if s is not None:
                    s.close()
            self._client = self._listener = None

    def replug(self) -> None:
        with self.lock:
            self._listener = self._listen(self.port)

    def _run(self) -> None:
        import select
        while not self._stop.is_set():
            with self.lock:
                socks = [s for s in (self._listener, self._client) if s is not None]
            if not socks:
                self._stop.wait(0.01)
                continue
            try:
                ready, _, _ = select.select(socks, [], [], 0.01)
            except (OSError, ValueError):
                continue
            now = self._time.monotonic()
            with self.lock:
                for s in ready:
                    if s is self._listener and s is not None:
                        try:
                            c, _ = s.accept()
                        except OSError:
                            continue
                        if self._client is not None:
                            self._client.close()
                        self._client = c
                    elif s is self._client and s is not None:
                        try:
                            data = s.recv(4096)
                        except OSError:
                            data = b""
                        if not data:
                            s.close()
                            self._client = None
                        else:
                            self.robot.feed(data, now)
                out = self.robot.step(now)
                if out and self._client is not None:
                    try:
                        self._client.sendall(out)
                    except OSError:
                        pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.unplug()
