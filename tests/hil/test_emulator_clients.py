"""The emulator's transports against clients that misbehave: silent, dead mid-handshake, queued
behind another, stray bytes; and a bounded, seeded fuzz of the TCP server. No client may lock
the controller out: afterwards our driver always connects."""

from __future__ import annotations

import os
import random
import socket
import threading
import time

import pytest
from _poll import wait_until

from hil.emulator import ArcosEmulator
from hil.link import PtyEmulator, TcpEmulatorServer
from p2os import connect
from p2os.codec import encode_command, frame
from p2os.tables import COMMANDS, ArgKind


def _sock(srv: TcpEmulatorServer) -> socket.socket:
    s = socket.create_connection(srv.address, timeout=5.0)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def _status(url: str, timeout_s: float = 3.0) -> float:
    """Connect as ``cpsnav status`` does; return the seconds it took."""
    t0 = time.monotonic()
    with connect(url, timeout_s=timeout_s) as robot:
        assert robot.wait_for(lambda r: r.odometry is not None, 1.0)
    return time.monotonic() - t0


def test_silent_tcp_client_is_dropped_and_the_next_one_connects():
    with TcpEmulatorServer(port=0, emulator=ArcosEmulator(watchdog_ms=200)) as srv:  # idle 0.6 s
        s = _sock(srv)
        assert wait_until(lambda: srv.connections == 1, 2.0)
        s.settimeout(3.0)
        t0 = time.monotonic()
        assert s.recv(64) == b""                   # the server hung up on the silent client
        assert 0.5 <= time.monotonic() - t0 <= 1.5 and srv.idle_drops == 1
        s.close()
        _status(f"socket://{srv.address[0]}:{srv.address[1]}")


def test_frozen_open_tcp_client_is_dropped_robot_stopped_and_released():
    with TcpEmulatorServer(port=0, emulator=ArcosEmulator(watchdog_ms=300)) as srv:  # idle 0.9 s
        url = f"socket://{srv.address[0]}:{srv.address[1]}"
        robot = connect(url, timeout_s=3.0)
        robot.enable()
        robot.command(0.3, 0.0, lease_s=30.0)       # then the owner freezes: nothing more is sent
        assert wait_until(lambda: srv.truth.v_mps > 0.05, 2.0)   # (the watchdog trips at 0.3 s)
        assert wait_until(lambda: srv.idle_drops == 1, 3.0)
        tr = srv.truth
        assert tr.client_state == "noconn" and not tr.motors and tr.v_mps == 0.0
        robot._shutdown()                           # the frozen process goes away
        _status(url)


def test_client_dead_mid_handshake_on_tcp_and_a_queued_client_connects():
    """The first client answers SYNC0/1/2, then freezes with its socket open (no EOF); a second
    client queued behind it connects once the first is given up."""
    with TcpEmulatorServer(port=0, emulator=ArcosEmulator(watchdog_ms=300)) as srv:  # idle 0.9 s
        s = _sock(srv)
        for step in (0, 1, 2):
            s.sendall(encode_command(f"SYNC{step}"))
        assert wait_until(lambda: srv.truth.client_state == "ready", 2.0)
        took = _status(f"socket://{srv.address[0]}:{srv.address[1]}", timeout_s=4.0)
        assert took < 3.0 and srv.idle_drops == 1
        s.close()


def test_second_tcp_client_queued_behind_a_live_one_connects_after_it_leaves():
    with TcpEmulatorServer(port=0, emulator=ArcosEmulator()) as srv:
        url = f"socket://{srv.address[0]}:{srv.address[1]}"
        first = connect(url, timeout_s=3.0)
        result: list = []

        def second() -> None:
            try:
                result.append(_status(url, timeout_s=6.0))
            except Exception as exc:  # noqa: BLE001 - reported below
                result.append(exc)

        th = threading.Thread(target=second)
        th.start()
        deadline = time.monotonic() + 1.5            # the second one queues, retrying SYNC0
        while time.monotonic() < deadline:
            first.pulse()
            time.sleep(0.2)
        first.close()
        th.join(10.0)
        assert result and isinstance(result[0], float), result
        assert srv.connections == 2


@pytest.mark.parametrize("junk", [b"", b"\xfa\xfb\xff"])
def test_pty_client_dead_mid_handshake_or_stray_bytes_do_not_lock_out(junk):
    """On a serial line there is no EOF: a client that died after SYNC2 leaves the controller at
    READY, where SYNC0 is PULSE. Our driver closes it (CLOSE 1 after two silent SYNC0s, as
    ARIA) and connects. A stray ``FA FB FF`` is dropped once older than its deadline."""
    with PtyEmulator(ArcosEmulator()) as emu:      # default watchdog: idle timeout 6 s
        fd = os.open(emu.device_path, os.O_RDWR | os.O_NOCTTY)
        try:
            if junk:
                os.write(fd, junk)
            else:
                for step in (0, 1, 2):
                    os.write(fd, encode_command(f"SYNC{step}"))
                assert wait_until(lambda: emu.truth.client_state == "ready", 2.0)
        finally:
            os.close(fd)
        took = _status(emu.device_path, timeout_s=4.0)
        assert took < 2.5


def _random_frame(rng: random.Random) -> bytes:
    spec = rng.choice(list(COMMANDS.values()))
    kind = spec.arg
    if kind in (ArgKind.INT, ArgKind.TWO_BYTE, ArgKind.NONE_OR_INT, ArgKind.ANY) and rng.random() < 0.8:
        return encode_command(spec.name, rng.randint(-32767, 32767))
    if kind is ArgKind.STR:
        return encode_command(spec.name, bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 40))))
    return frame(bytes((spec.number,)))


def _fuzz_bytes(rng: random.Random) -> bytes:
    parts = []
    for _ in range(rng.randint(1, 30)):
        r = rng.random()
        if r < 0.45:
            parts.append(_random_frame(rng))
        elif r < 0.6:
            parts.append(encode_command(f"SYNC{rng.randint(0, 2)}"))
        elif r < 0.75:
            parts.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 60))))
        elif r < 0.9:                                    # a header claiming more than follows
            parts.append(b"\xfa\xfb" + bytes((rng.randint(0, 255),)) + bytes(rng.randint(0, 10)))
        else:                                            # a good frame with one byte flipped
            f = bytearray(_random_frame(rng))
            f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
            parts.append(bytes(f))
    return b"".join(parts)


def _fd_count() -> int:
    return len(os.listdir("/proc/self/fd"))


def test_fuzz_tcp_server_bounded_and_seeded():
    """Up to 120 seeded hostile clients (random commands and arguments, garbage, partial and
    corrupt frames, bursts, abrupt closes, resets, silence) in at most ~8 s; after each the server is
    alive, and at the end the robot is stopped, no fd leaked, and our driver connects."""
    rng = random.Random(20261217)
    fds = _fd_count()
    with TcpEmulatorServer(port=0, emulator=ArcosEmulator(watchdog_ms=100)) as srv:  # idle 0.3 s
        url = f"socket://{srv.address[0]}:{srv.address[1]}"
        t_end = time.monotonic() + 8.0
        clients = 0
        while clients < 120 and time.monotonic() < t_end:
            s = _sock(srv)
            try:
                for _ in range(rng.randint(1, 4)):
                    s.sendall(_fuzz_bytes(rng))
                    if rng.random() < 0.3:
                        time.sleep(rng.choice((0.0, 0.01, 0.05)))
                if rng.random() < 0.1:   # reset instead of FIN
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
            except OSError:
                pass                     # the server may hang up on a silent or closed client
            finally:
                s.close()
            clients += 1
            assert srv.error is None
        assert clients >= 30, clients
        assert wait_until(lambda: srv.truth.client_state == "noconn" and not srv.truth.motors
                     and srv.truth.v_mps == 0.0, 2.0), srv.truth
        _status(url)
        assert srv.error is None
    assert _fd_count() <= fds


def test_cli_idle_ms_option_reaches_the_emulator(monkeypatch):
    from cpsnav.cli import main

    made = []

    class Probe(ArcosEmulator):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self)
            raise KeyboardInterrupt   # stop before serving

    monkeypatch.setattr("hil.emulator.ArcosEmulator", Probe)
    assert main(["emulate", "--tcp", "127.0.0.1:0", "--idle-ms", "0"]) == 130
    assert made and made[0].idle_timeout_s is None
    assert main(["emulate", "--tcp", "127.0.0.1:0", "--watchdog-ms", "500"]) == 130
    assert made[1].idle_timeout_s == 1.5
    assert main(["emulate", "--idle-ms", "999999"]) == 2
