"""The threaded p2os.Robot wrapper over a real TCP socket to the scripted robot (no hil)."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _fake_arcos import FakeArcos, FakeArcosServer  # noqa: E402

import p2os  # noqa: E402
from p2os.connection import ConnectionLost, LeaseExpired, MotorsChanged, State  # noqa: E402
from p2os.errors import ConnectTimeout, MotorsNotEnabled, PortError, UnknownRobot  # noqa: E402


@pytest.fixture
def server():
    srv = FakeArcosServer(FakeArcos())
    yield srv
    srv.close()


def test_exit_path_stops_robot_even_on_exception(server):
    with pytest.raises(RuntimeError):
        with p2os.connect(server.url) as r:
            r.enable()
            r.command(0.4, 0.0)
            assert r.wait_for(lambda rb: server.robot.v == 400, 1.0)
            raise RuntimeError("application bug")
    rb = server.robot
    assert r.wait_for(lambda _: rb.state == "NOCONN", 1.0)
    names = [(n, a) for _, n, a in rb.received][-4:]
    assert names == [("VEL", 0), ("RVEL", 0), ("ENABLE", 0), ("CLOSE", 1)]
    assert rb.v == 0 and not rb.motors
    # this robot's reader has ended (another test's robot may still be closing on a loaded machine)
    assert not any(t is r._thread and t.is_alive() for t in threading.enumerate())


def test_reader_thread_never_renews_motion(server):
    """Owner stops calling command(): the reader emits exactly one zero, nothing else moving."""
    with p2os.connect(server.url) as r:
        r.enable()
        r.command(0.3, 0.1)
        t_cmd = time.monotonic()
        assert r.wait_event(LeaseExpired, 1.0, after=0)
        assert time.monotonic() - t_cmd <= 0.6
        r.wait_for(lambda rb: False, 0.4)
        motion = server.robot.motion_commands()
        assert [(n, a) for _, n, a in motion] == [("VEL", 300), ("RVEL", 6), ("VEL", 0), ("RVEL", 0)]


def test_enable_confirmation_and_failure():
    srv = FakeArcosServer(FakeArcos(enable_ignored=True))
    try:
        with p2os.connect(srv.url) as r:
            t0 = time.monotonic()
            with pytest.raises(MotorsNotEnabled):
                r.enable(timeout_s=0.5)
            assert time.monotonic() - t0 < 1.5
            assert not r.motors_enabled
    finally:
        srv.close()


def test_connect_errors():
    with pytest.raises(PortError):
        p2os.connect("/dev/ttyDOES_NOT_EXIST")
    with pytest.raises(TypeError):
        p2os.connect("loop://", no_such_option=1)
    # a line that never answers: ConnectTimeout within the timeout (from the first handshake byte)
    from _lines import SilentLine

    with SilentLine() as line:
        with pytest.raises(ConnectTimeout):
            p2os.connect(line.device, timeout_s=0.8)
        t_done = time.monotonic()
    assert line.first_byte_s is not None and t_done - line.first_byte_s < 0.8 + 0.7
    srv = FakeArcosServer(FakeArcos(subtype="foo-bar"))
    try:
        with pytest.raises(UnknownRobot):
            p2os.connect(srv.url, timeout_s=2.0)
    finally:
        srv.close()


def test_stale_link_then_unplug_replug(server):
    server.robot.state = "OPEN"                     # left open by a dead client
    server.robot._next_sip = time.monotonic()
    with p2os.connect(server.url, timeout_s=5.0) as r:
        assert r.state is State.READY
        r.enable()
        server.unplug()
        t_cut = time.monotonic()
        assert r.wait_event(ConnectionLost, 1.0, after=0)
        assert time.monotonic() - t_cut <= 0.5
        assert not r.motors_enabled
        cpu0, wall0 = time.process_time(), time.monotonic()
        r.wait_for(lambda rb: False, 0.8)
        assert (time.process_time() - cpu0) / (time.monotonic() - wall0) < 0.05
        server.replug()
        r.reconnect(timeout_s=5.0)
        assert r.state is State.READY and not r.motors_enabled
        with pytest.raises(MotorsNotEnabled):
            r.command(0.1, 0.0)


def test_wait_event_counts_from_now(server):
    with p2os.connect(server.url) as r:
        assert not r.wait_event(MotorsChanged, 0.05)
        r.enable()
        assert r.event_count(MotorsChanged) == 1
        assert r.odometry is not None and r.odometry.motors_enabled
