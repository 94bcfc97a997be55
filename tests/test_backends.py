"""Driver <-> emulated ARCOS: one scenario suite over the in-process (emu://), pty and TCP
backends, in real time through the threaded p2os.Robot."""

from __future__ import annotations

import math
import threading
import time

import pytest
from _poll import poll

hil = pytest.importorskip("hil")
try:
    from hil.emulator import ArcosEmulator
    from hil.link import PtyEmulator, TcpEmulatorServer
except Exception as exc:  # pragma: no cover - the emulator package is being written concurrently
    pytest.skip(f"hil emulator not importable: {exc}", allow_module_level=True)

import serial

import p2os
from p2os.codec import decode_command
from p2os.connection import Connection, ConnectionConfig, ConnectionLost, LeaseExpired, Packet, State
from p2os.errors import EStopActive, MotorsNotEnabled

BACKENDS = ["emu", "pty", "tcp"]


class Backend:
    """One emulated robot reachable through ``url``; ``emulator()`` runs a call on its core."""

    def __init__(self, kind: str, model: str = "p3dx-sh", watchdog_ms: int | None = None, **emu_kw) -> None:
        self.kind = kind
        self.server = None
        self._robot: p2os.Robot | None = None
        self._sips: list = []             # the robot's truth at every SIP cycle (pty, tcp)
        self._sips_lock = threading.Lock()
        if watchdog_ms is not None:
            emu_kw["watchdog_ms"] = watchdog_ms
        if kind == "emu":
            q = "&".join(f"{k}={v}" for k, v in {"model": model, **emu_kw}.items())
            self.url = f"emu://?{q}"
        elif kind == "tcp":
            # one robot instance for the server's lifetime: it outlives client connections
            self.server = TcpEmulatorServer(port=0, emulator=ArcosEmulator(model, watchdog_ms=watchdog_ms),
                                            eof_is_close=emu_kw.pop("eof_is_close", True), on_truth=self._on_truth)
            host, port = self.server.address
            self.url = f"socket://{host}:{port}"
        elif kind == "pty":
            self.server = PtyEmulator(emulator=lambda: ArcosEmulator(model, watchdog_ms=watchdog_ms),
                                      on_truth=self._on_truth)
            self.url = self.server.device_path
        else:
            raise ValueError(kind)

    def attach(self, robot: p2os.Robot) -> p2os.Robot:
        self._robot = robot
        self._port_obj = robot.transport      # emu://: the same object keeps its robot
        return robot

    def call(self, fn):
        if self.server is not None:
            return self.server.call(fn)
        port = self._port_obj
        assert port is not None and port.emulator is not None
        return fn(port.emulator)

    def truth(self):
        return self.call(lambda e: e.truth)

    def _on_truth(self, t) -> None:
        with self._sips_lock:
            self._sips.append(t)

    def sip_truths(self) -> list:
        """The robot's truth snapshot at every SIP cycle so far (each SIP carries that cycle's
        odometry). pty/tcp: collected from the server thread; emu://: the in-process emulator's log."""
        if self.server is None:
            self._sips += self.call(lambda e: e.pop_truth_log())
        with self._sips_lock:
            return list(self._sips)

    def settled(self, pred, what: str):
        """Wait for the emulated robot to have processed what the client sent. pty and TCP
        emulators read the client's bytes on their own thread: a close written just before is
        in the robot only once that thread has run (on a loaded host, a while later)."""
        return poll(lambda: pred(self.truth()), 5.0, what)

    def close(self) -> None:
        if self.server is not None:
            self.server.close()


@pytest.fixture(params=BACKENDS)
def backend(request):
    b = Backend(request.param)
    yield b
    b.close()


def _connect(b: Backend, **kw) -> p2os.Robot:
    trace: list[Packet] = []

    def on_event(ev):
        if isinstance(ev, Packet):
            trace.append(ev)

    r = b.attach(p2os.connect(b.url, timeout_s=5.0, on_event=on_event, trace_packets=True, **kw))
    r.trace = trace
    return r


def _tx(robot, names=None):
    out = []
    for p in list(robot.trace):
        if p.direction == "tx":
            c = decode_command(p.body)
            if names is None or c.name in names:
                out.append((p.stamp_s, c.name, c.arg))
    return out


def test_connect_identity_limits_and_origin(backend):
    with _connect(backend) as r:
        assert r.state is State.READY
        assert r.sync_info.subclass == "p3dx-sh" and r.model.dist_conv_mm_per_unit == 1.0
        assert r.config.get("subtype") == "p3dx-sh"
        od = r.odometry
        assert (od.x_m, od.y_m, od.theta_rad) == (0.0, 0.0, 0.0)
        assert not r.motors_enabled and not backend.truth().motors       # never auto-enabled
        sent = [(n, a) for _, n, a in _tx(r)]
        assert ("SETA", -round(r.limits.decel_mps2 * 1000)) in sent      # decel too (§9 #10)
        assert any(n == "SETRA" and a < 0 for n, a in sent)
    backend.settled(lambda tr: tr.client_state.lower() in ("noconn", "closed", "ready", "sync0"),
                    "the robot to see the client's CLOSE")


def test_drive_odometry_matches_truth_and_exit_stops(backend):
    with _connect(backend) as r:
        r.enable()
        assert backend.truth().motors
        t_end = time.monotonic() + 0.7
        while time.monotonic() < t_end:
            r.command(0.3, 0.3)
            r.wait_for(lambda rb: False, 0.05)        # pace the owner loop at ~20 Hz
        assert backend.truth().v_mps > 0.1
    # exit path: zero velocity, ENABLE 0, CLOSE 1
    tail = [(n, a) for _, n, a in _tx(r)][-4:]
    assert tail == [("VEL", 0), ("RVEL", 0), ("ENABLE", 0), ("CLOSE", 1)]
    backend.settled(lambda tr: not tr.motors and tr.v_mps == 0, "the robot stopped, motors off")
    od = r.odometry
    # the driver's odometry is the robot's at one SIP cycle (the last the driver decoded, which
    # on a loaded host may be several cycles before the stop): SIP units are 1 mm and 2π/4096
    assert od.x_m > 0.02
    best = min(backend.sip_truths(), key=lambda tr: math.hypot(od.x_m - tr.odo_x_m, od.y_m - tr.odo_y_m))
    assert math.hypot(od.x_m - best.odo_x_m, od.y_m - best.odo_y_m) < 0.002, (od, best)
    assert abs(od.theta_rad - best.odo_theta_rad) < 0.002, (od, best)


def test_lease_expiry_zero_within_0_6_s_and_no_motion_after(backend):
    with _connect(backend) as r:
        r.enable()
        for _ in range(5):
            r.command(0.2, 0.0)
            r.wait_for(lambda rb: False, 0.05)
        t_last = time.monotonic()
        assert r.wait_event(LeaseExpired, 1.0, after=0)
        r.wait_for(lambda rb: False, 0.3)
        motion = _tx(r, {"VEL", "RVEL", "VEL2"})
        after = [m for m in motion if m[0] > t_last]
        assert [(n, a) for _, n, a in after] == [("VEL", 0), ("RVEL", 0)]
        assert after[0][0] - t_last <= 0.6
        assert r.wait_for(lambda rb: abs(backend.truth().v_mps) < 1e-6, 2.0)


@pytest.mark.parametrize("kind", BACKENDS)
def test_steady_command_keepalive_and_no_watchdog_trip(kind):
    """A steady command (unchanged args) is re-sent <= every 500 ms: a 0.7 s watchdog never
    trips during 1.6 s of driving (more than two watchdog periods)."""
    backend = Backend(kind, watchdog_ms=700)
    try:
        _steady(backend)
    finally:
        backend.close()


def _steady(backend):
    with _connect(backend) as r:
        r.enable()
        t_end = time.monotonic() + 1.6
        while time.monotonic() < t_end:
            r.command(0.25, 0.0)
            r.wait_for(lambda rb: False, 0.1)
            assert not backend.truth().watchdog_tripped
        times = [t for t, n, _ in _tx(r, {"VEL"})]
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert max(gaps) <= 0.5
        assert backend.truth().v_mps == pytest.approx(0.25, abs=0.01)


def test_estop_enable_does_not_succeed(backend):
    with _connect(backend) as r:
        backend.call(lambda e: e.set_estop(True))
        assert r.wait_for(lambda rb: rb.estop_active, 1.0)
        with pytest.raises(EStopActive):
            r.enable()
        assert not r.motors_enabled
        with pytest.raises((EStopActive, MotorsNotEnabled)):
            r.command(0.1, 0.0)
        backend.call(lambda e: e.set_estop(False))
        assert r.wait_for(lambda rb: not rb.estop_active, 1.0)
        with pytest.raises(MotorsNotEnabled):       # released: still needs a new enable
            r.command(0.1, 0.0)
        r.enable()
        assert r.motors_enabled


def _dead_client(url: str) -> None:
    """Handshake with a bare core, then vanish without CLOSE (as ARIA's lost-link path does)."""
    port = serial.serial_for_url(url, timeout=0.02)
    conn = Connection(ConnectionConfig())
    now = time.monotonic()
    conn.start(now)
    deadline = now + 3.0
    while conn.state is not State.READY and time.monotonic() < deadline:
        port.write(conn.tick(time.monotonic()))
        conn.feed(port.read(256), time.monotonic())
    assert conn.state is State.READY
    port.close()


@pytest.mark.parametrize("kind", BACKENDS)
def test_connect_to_emulator_left_open_by_dead_client(kind):
    b = Backend(kind, stale_open=1) if kind == "emu" else Backend(kind, eof_is_close=False)
    try:
        if kind != "emu":
            _dead_client(b.url)
            assert b.truth().client_state.lower() == "open"
        with _connect(b) as r:
            assert r.state is State.READY
            sent = [(n, a) for _, n, a in _tx(r)]
            assert ("CLOSE", 1) in sent[: sent.index(("OPEN", 1))]  # closed the stale session first
            assert not r.motors_enabled
    finally:
        b.close()


def test_unplug_lost_within_0_5_s_low_cpu_and_replug_reconnects_disabled():
    b = Backend("emu", unplug_at=1.0, replug_at=2.5)
    with _connect(b) as r:
        r.enable()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0 and r.state is State.READY:
            try:
                r.command(0.2, 0.0)
            except p2os.P2OSError:
                break
            r.wait_for(lambda rb: rb.state is not State.READY, 0.05)
        assert r.wait_event(ConnectionLost, 1.0, after=0)
        lost = [e for e in r.recent_events if isinstance(e, ConnectionLost)][0]
        # the port was opened ~t0 - connect time; unplug at 1.0 s after first open
        assert lost.stamp_s - (t0 - 0.2 + 1.0) <= 0.5 + 0.2
        cpu0, wall0 = time.process_time(), time.monotonic()
        r.wait_for(lambda rb: False, 1.0)                    # unplugged interval
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        assert cpu < 0.05, f"CPU {cpu:.1%} while unplugged"
        r.reconnect(timeout_s=5.0)
        assert r.state is State.READY and not r.motors_enabled
        with pytest.raises(MotorsNotEnabled):
            r.command(0.1, 0.0)
        r.enable()
        assert r.motors_enabled


def test_tcp_server_vanishes_and_returns():
    b = Backend("tcp")
    host, port = b.server.address
    try:
        with _connect(b) as r:
            r.enable()
            b.server.close()
            t_cut = time.monotonic()
            assert r.wait_event(ConnectionLost, 1.0, after=0)
            assert time.monotonic() - t_cut <= 0.5
            cpu0, wall0 = time.process_time(), time.monotonic()
            r.wait_for(lambda rb: False, 0.8)
            assert (time.process_time() - cpu0) / (time.monotonic() - wall0) < 0.05
            b.server = TcpEmulatorServer(host=host, port=port, emulator=lambda: ArcosEmulator("p3dx-sh"))
            r.reconnect(timeout_s=5.0)
            assert r.state is State.READY and not r.motors_enabled
    finally:
        b.close()


def test_mobilesim_profile_p3dx_over_tcp():
    b = Backend("tcp", model="p3dx")
    try:
        with _connect(b) as r:
            assert r.model.dist_conv_mm_per_unit == 0.485
            r.enable()
            t_end = time.monotonic() + 0.8
            while time.monotonic() < t_end:
                r.command(0.4, 0.0)
                r.wait_for(lambda rb: False, 0.05)
            r.stop()
            assert r.wait_for(lambda rb: abs(b.truth().v_mps) < 1e-6, 3.0)
            assert r.wait_for(lambda rb: abs(rb.odometry.x_m - b.truth().odo_x_m) < 0.005, 1.0)
    finally:
        b.close()
