"""Transports: emu:// pyserial handler (faults, unplug, determinism), TCP server, pty."""

from __future__ import annotations

import os
import socket
import termios
import time

import pytest
import serial
from _poll import wait_until

import hil  # noqa: F401 - registers emu://
from hil.emulator import ArcosEmulator
from hil.link import PtyEmulator, TcpEmulatorServer, parse_hostport
from p2os.codec import decode_sync2, encode_command as E
from p2os.parser import FrameParser
from p2os.tables import PacketType


class FakeClock:
    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def _sim_port(url: str, timeout: float = 0.5):
    clk = FakeClock()
    ser = serial.serial_for_url(url, do_not_open=True, timeout=timeout)
    ser.clock = clk
    ser.sleep = clk.sleep
    ser.open()
    return ser, clk


def _read_frames(ser, parser: FrameParser, want: int, limit: float = 2.0) -> list[bytes]:
    out: list[bytes] = []
    deadline = time.monotonic() + limit
    while len(out) < want and time.monotonic() < deadline:
        out += parser.feed(ser.read(max(1, ser.in_waiting)))
    return out


def _handshake(ser, parser: FrameParser) -> list[bytes]:
    replies = []
    for step in (0, 1, 2):
        ser.write(E(step))
        replies += _read_frames(ser, parser, 1)
    ser.write(E(1, 1))
    return replies


def test_emu_url_handshake_and_emulator_exposed():
    ser = serial.serial_for_url("emu://?model=p3dx&sip_ms=50&watchdog_ms=1000&seed=1", timeout=0.5)
    try:
        assert isinstance(ser.emulator, ArcosEmulator)
        assert ser.emulator.sip_ms == 50 and ser.emulator.watchdog_ms == 1000
        p = FrameParser(None)
        replies = _handshake(ser, p)
        assert [r[0] for r in replies] == [0, 1, 2]
        assert decode_sync2(replies[2]).subclass == "p3dx"
        frames = _read_frames(ser, p, 3)
        assert all(f[0] in PacketType.SIP_TYPES for f in frames)
        assert ser.emulator.client_state == "open"
    finally:
        ser.close()


def test_emu_url_bad_parameters():
    with pytest.raises(serial.SerialException, match="unknown emu:// parameter"):
        serial.serial_for_url("emu://?colour=red")
    with pytest.raises(serial.SerialException, match="not a number"):
        serial.serial_for_url("emu://?ber=much")
    with pytest.raises(serial.SerialException, match="no robot model"):
        serial.serial_for_url("emu://?model=amigobot")


def test_emu_url_same_seed_same_bytes_on_simulated_clock():
    url = "emu://?seed=5&ber=2e-3&p_garbage=0.01&p_drop=0.002&max_chunk=7&delay_ms=3&jitter_ms=4"

    def run() -> bytes:
        ser, clk = _sim_port(url, timeout=0.05)
        got = bytearray()
        for data in (b"WMS2\r", E(0), E(1), E(2), E(1, 1), E(4, 1), E(11, 300)):
            ser.write(data)
            for _ in range(10):
                got += ser.read(64)
        for _ in range(60):
            got += ser.read(64)
            clk.t += 0.01
        ser.close()
        return bytes(got)

    a, b = run(), run()
    assert a == b and len(a) > 300
    assert run() == a


def test_emu_url_chunked_reads_and_delay():
    ser, clk = _sim_port("emu://?max_chunk=3&delay_ms=40", timeout=1.0)
    t0 = clk.t
    ser.write(E(0))
    first = ser.read(10)
    assert first and len(first) <= 3
    assert clk.t - t0 >= 0.040 - 1e-9          # host->robot and robot->host each 40 ms
    assert clk.t - t0 == pytest.approx(0.080, abs=1e-6)
    sizes = []
    ser.write(E(1))
    ser.write(E(2))
    buf = b""
    while len(buf) < 6 + 29:
        chunk = ser.read(100)
        sizes.append(len(chunk))
        buf += chunk
    assert max(sizes) <= 3
    ser.close()


def test_emu_url_unplug_and_replug():
    ser, clk = _sim_port("emu://?unplug_at=1.0&replug_at=2.0&stale_open=1", timeout=0.3)
    p = FrameParser(None)
    ser.write(E(0))                              # stale link: SYNC0 answered by a SIP
    frames = p.feed(ser.read(200))
    assert frames and frames[0][0] in PacketType.SIP_TYPES
    clk.t += 1.0
    with pytest.raises(serial.SerialException):
        ser.read(10)
    with pytest.raises(serial.SerialException):
        ser.write(E(0))
    ser.close()
    with pytest.raises(serial.SerialException, match="unplugged"):
        ser.open()
    clk.t += 1.0
    ser.open()
    ser.write(E(2, 1))                           # the robot is still OPEN: close, then resync
    assert ser.emulator.client_state == "noconn"
    ser.reset_input_buffer()
    assert [r[0] for r in _handshake(ser, FrameParser(None))] == [0, 1, 2]
    ser.close()


def test_emu_url_estop_schedule_and_baud_mismatch():
    ser, clk = _sim_port("emu://?estop_at=0.5&estop_release_at=1.0", timeout=0.2)
    clk.t += 0.6
    ser.read(1)
    assert ser.emulator.estop
    clk.t += 0.5
    ser.read(1)
    assert not ser.emulator.estop
    ser.close()
    ser, clk = _sim_port("emu://?baud=38400&seed=2", timeout=0.2)   # port at 9600
    ser.write(E(0))
    assert FrameParser(None).feed(ser.read(50)) == []
    ser.baudrate = 38400
    ser.write(E(0))
    assert FrameParser(None).feed(ser.read(6)) == [b"\x00"]
    ser.close()


def test_parse_hostport():
    assert parse_hostport("127.0.0.1:8101") == ("127.0.0.1", 8101)
    assert parse_hostport(":0") == ("127.0.0.1", 0)
    assert parse_hostport("") == ("127.0.0.1", 8101)
    assert parse_hostport("localhost") == ("localhost", 8101)
    with pytest.raises(ValueError):
        parse_hostport("h:70000")


def _recv_frames(sock: socket.socket, parser: FrameParser, want: int, limit: float = 2.0) -> list[bytes]:
    out: list[bytes] = []
    deadline = time.monotonic() + limit
    while len(out) < want and time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data = sock.recv(4096)
        except socket.timeout:
            break
        if not data:
            break
        out += parser.feed(data)
    return out


def test_tcp_one_client_at_a_time_and_eof_is_close():
    with TcpEmulatorServer("127.0.0.1", 0) as srv:
        a = socket.create_connection(srv.address)
        assert srv.connected.wait(2.0)
        pa = FrameParser(None)
        for step in (0, 1, 2):
            a.sendall(E(step))
            assert _recv_frames(a, pa, 1)[0][0] == step
        a.sendall(E(1, 1))
        assert _recv_frames(a, pa, 2)[0][0] in PacketType.SIP_TYPES
        b = socket.create_connection(srv.address)        # queued, not served yet
        b.sendall(E(0))
        assert _recv_frames(b, FrameParser(None), 1, limit=0.3) == []
        a.close()
        assert wait_until(lambda: srv.connections == 2, 2.0)
        assert srv.call(lambda e: e.client_state) in ("noconn", "sync1")
        pb = FrameParser(None)
        got = _recv_frames(b, pb, 1)                    # b's SYNC0, sent while queued
        assert got and got[0] == b"\x00"
        b.close()


def test_tcp_port_in_use_raises():
    with TcpEmulatorServer("127.0.0.1", 0) as srv:
        with pytest.raises(OSError):
            TcpEmulatorServer("127.0.0.1", srv.address[1])


def test_tcp_without_eof_close_leaves_stale_link():
    with TcpEmulatorServer("127.0.0.1", 0, eof_is_close=False) as srv:
        a = socket.create_connection(srv.address)
        pa = FrameParser(None)
        for step in (0, 1, 2):
            a.sendall(E(step))
            _recv_frames(a, pa, 1)
        a.sendall(E(1, 1))
        assert _recv_frames(a, pa, 1)[0][0] in PacketType.SIP_TYPES
        a.close()
        b = socket.create_connection(srv.address)
        b.sendall(E(0))
        got = _recv_frames(b, FrameParser(None), 1)
        assert got and got[0][0] in PacketType.SIP_TYPES
        b.close()


def test_pty_raw_slave_reopen_and_stale_link():
    truths = []
    with PtyEmulator(ArcosEmulator(), on_truth=truths.append) as pty:
        assert os.path.exists(pty.device_path)
        fd = os.open(pty.device_path, os.O_RDWR | os.O_NOCTTY)
        attrs = termios.tcgetattr(fd)
        assert not attrs[3] & termios.ECHO and not attrs[3] & termios.ICANON
        termios.tcflush(fd, termios.TCIOFLUSH)
        p = FrameParser(None)

        def frames(want, limit=2.0):
            out = []
            deadline = time.monotonic() + limit
            while len(out) < want and time.monotonic() < deadline:
                import select
                r, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
                if r:
                    out += p.feed(os.read(fd, 4096))
            return out

        for step in (0, 1, 2):
            os.write(fd, E(step))
            assert frames(1)[0][0] == step
        os.write(fd, E(1, 1))
        assert frames(2)[-1][0] in PacketType.SIP_TYPES
        os.close(fd)                                   # client dies while OPEN
        fd = os.open(pty.device_path, os.O_RDWR | os.O_NOCTTY)
        termios.tcflush(fd, termios.TCIOFLUSH)
        p = FrameParser(None)
        os.write(fd, E(0))
        got = frames(1)
        assert got and got[0][0] in PacketType.SIP_TYPES
        os.close(fd)
    assert truths and truths[-1].client_state == "open"
