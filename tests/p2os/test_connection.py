"""The sans-I/O connection core against a scripted ARCOS, on one simulated clock."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _fake_arcos import FakeArcos, run_lockstep  # noqa: E402

from p2os.codec import decode_command, encode_config, encode_sip, encode_sync2, encode_sync_reply, frame, Sip  # noqa: E402
from p2os.connection import (  # noqa: E402
    BaudChange, Closed, ConnectFailed, Connection, ConnectionConfig,
    ConnectionLost, EnableFailed, EStopChanged, Implausible, LeaseExpired, MotorsChanged,
    OdometryUpdated, Packet, StaleLink, State,
)
from p2os.errors import ConnectTimeout, EStopActive, MotorsNotEnabled, P2OSError, UnknownRobot  # noqa: E402
from p2os.models import load_model  # noqa: E402
from p2os.parser import FrameParser  # noqa: E402


def sent_commands(data: bytes):
    return [decode_command(b) for b in FrameParser().feed(data)]


def connected(robot=None, cfg=None, t_end=1.5, **kw):
    robot = robot or FakeArcos(**kw)
    conn = Connection(cfg or ConnectionConfig())
    conn.start(0.0)
    t = run_lockstep(conn, robot, 0.0, t_end)
    assert conn.state is State.READY, conn.state
    return conn, robot, t


def kinds(events):
    return [type(e).__name__ for e in events if not isinstance(e, (OdometryUpdated, Packet))]


def enabled(**kw):
    conn, robot, t = connected(**kw)
    conn.enable(t)
    t = run_lockstep(conn, robot, t, t + 0.3)
    assert conn.motors_enabled
    conn.events()
    return conn, robot, t


# ------------------------------------------------------------------------- handshake


def test_handshake_sequence_and_setup_commands():
    conn, robot, t = connected()
    names = [(n, a) for _, n, a in robot.received]
    assert names[:3] == [("PULSE", None), ("OPEN", None), ("CLOSE", None)]   # bare SYNC0/1/2
    assert names[3:5] == [("OPEN", 1), ("CONFIG", 1)]
    setup = names[5:11]
    # limits echo CONFIG (1200 mm/s, 300 deg/s, accel/decel 300, rot 100), decel sent too (§9 #10)
    assert setup == [("SETV", 1200), ("SETA", 300), ("SETA", -300), ("SETRV", 300),
                     ("SETRA", 100), ("SETRA", -100)]
    assert not any(n == "ENABLE" for n, _ in names)                 # never auto-enable
    assert conn.sync_info.subclass == "p3dx-sh" and conn.model.dist_conv_mm_per_unit == 1.0
    assert conn.config["transvelmax"] == 1200
    assert conn.limits.v_mps == pytest.approx(1.2)
    assert conn.odometry is not None and (conn.odometry.x_m, conn.odometry.y_m) == (0.0, 0.0)
    ev = kinds(conn.events())
    assert ev == ["ConfigReceived", "Connected"]


def test_subtype_selects_model_and_override_wins():
    conn, _, _ = connected(subtype="p3dx")
    assert conn.model.dist_conv_mm_per_unit == 0.485
    model = load_model("p3dx").replace(dist_conv_mm_per_unit=0.5)
    conn = Connection(model=model)
    conn.start(0.0)
    run_lockstep(conn, FakeArcos(subtype="p3dx-sh"), 0.0, 1.0)
    assert conn.state is State.READY and conn.model.dist_conv_mm_per_unit == 0.5


def test_unknown_subtype_fails_and_closes():
    robot = FakeArcos(subtype="foo-bar")
    conn = Connection()
    conn.start(0.0)
    run_lockstep(conn, robot, 0.0, 1.0)
    assert conn.state is State.FAILED
    fails = [e for e in conn.events() if isinstance(e, ConnectFailed)]
    assert fails and fails[0].error is UnknownRobot and "foo-bar" in fails[0].reason
    assert robot.received[-1][1:] == ("CLOSE", 1) and robot.state == "NOCONN"


def test_silent_robot_times_out_with_retries():
    robot = FakeArcos(mute=True)
    conn = Connection(ConnectionConfig(connect_timeout_s=2.0))
    conn.start(0.0)
    run_lockstep(conn, robot, 0.0, 2.5)
    assert conn.state is State.FAILED
    fail = [e for e in conn.events() if isinstance(e, ConnectFailed)][0]
    assert fail.error is ConnectTimeout and "SYNC0" in fail.reason
    assert 2.0 <= fail.stamp_s < 2.05
    sync0 = [r for r in robot.received if r[1] == "PULSE"]
    assert 5 <= len(sync0) <= 8                       # re-sent every sync_retry_s
    assert not any(r[1] in ("VEL", "RVEL", "ENABLE") for r in robot.received)


def test_wrong_sync_id_restarts_at_sync0_with_backoff():
    conn = Connection()                        # sync_retry_s 0.3
    conn.start(0.0)
    conn.tick(0.0)
    conn.feed(encode_sync_reply(1), 0.01)      # answer to a step we did not ask
    assert conn.state is State.SYNC0
    assert sent_commands(conn.tick(0.01)) == []                 # no SYNC0 flood ...
    assert sent_commands(conn.tick(0.29)) == []
    assert [c.name for c in sent_commands(conn.tick(0.30))] == ["PULSE"]   # ... 0.3 s after the last
    conn.feed(encode_sync_reply(0), 0.32)
    assert conn.state is State.SYNC1
    conn.feed(encode_sync_reply(0), 0.33)      # a late answer to an earlier SYNC0: ignored
    assert conn.state is State.SYNC1
    conn.feed(frame(b"\x02"), 0.34)           # a step we did not ask: restart
    assert conn.state is State.SYNC0


def test_robot_always_answering_the_wrong_id_gets_no_flood():
    """A robot answering every SYNC0 with id 1 at once (35,866 packets in 3 s before)."""
    conn = Connection(ConnectionConfig(connect_timeout_s=3.0))
    conn.start(0.0)
    sent, t = 0, 0.0
    while t <= 3.01:
        cmds = sent_commands(conn.tick(t))
        sent += len(cmds)
        for c in cmds:
            if c.name == "PULSE":
                conn.feed(encode_sync_reply(1), t)
        t = round(t + 0.001, 6)
    assert conn.state is State.FAILED
    assert sent <= 3.0 / 0.3 + 2


def test_close_after_two_silent_sync0s_unlocks_a_controller_left_at_ready():
    """A client died after SYNC2: the controller sits at READY and takes SYNC0 for PULSE. Like
    ARIA, the driver sends CLOSE 1 from the second silent SYNC0 on, and then connects."""
    from hil.emulator import ArcosEmulator

    emu = ArcosEmulator()
    emu.step(0.0)
    for step in (0, 1, 2):
        emu.feed(frame(bytes((step,))), 0.0)
    assert emu.client_state == "ready"
    emu.step(0.0)
    conn = Connection()
    conn.start(0.0)
    sent, t = [], 0.0
    while conn.state is not State.READY and t < 3.0:
        out = conn.tick(t)
        sent += [c.name for c in sent_commands(out)]
        emu.feed(out, t)
        conn.feed(emu.step(t), t)
        t = round(t + 0.01, 6)
    assert conn.state is State.READY, conn.state
    assert sent[:4] == ["PULSE", "PULSE", "CLOSE", "PULSE"]
    assert t < 1.5


def test_config_missing_uses_model_limits_after_timeout():
    robot = FakeArcos(answer_config=False)
    conn = Connection()
    conn.start(0.0)
    run_lockstep(conn, robot, 0.0, 0.9)
    assert conn.state is State.OPENING
    run_lockstep(conn, robot, 0.9, 1.5)
    assert conn.state is State.READY and conn.config == {}
    cfg_reqs = [r for r in robot.received if r[1] == "CONFIG"]
    assert 4 <= len(cfg_reqs) <= 6
    m = load_model("p3dx-sh")
    assert ("SETV", round(m.max_trans_vel_mps * 1000)) in [(n, a) for _, n, a in robot.received]
    assert ("SETRA", -round(m.max_rot_accel_dps2)) in [(n, a) for _, n, a in robot.received]


def test_stale_link_is_closed_and_resynced():
    robot = FakeArcos(stale_open=True)
    conn = Connection()
    conn.start(0.0)
    run_lockstep(conn, robot, 0.0, 2.0)
    assert conn.state is State.READY
    ev = conn.events()
    assert any(isinstance(e, StaleLink) for e in ev)
    names = [n for _, n, _ in robot.received]
    assert names[:3] == ["PULSE", "SONAR", "CLOSE"]
    assert names.count("PULSE") >= 2                 # resynced after the drain


def test_stale_link_that_keeps_streaming_gets_a_final_try_then_fails_in_time():
    class Stubborn(FakeArcos):
        def _open_cmd(self, c, now):   # ignores CLOSE: SIPs never stop
            if c.number != 2:
                super()._open_cmd(c, now)

    robot = Stubborn(stale_open=True)
    conn = Connection()
    conn.start(0.0)
    run_lockstep(conn, robot, 0.0, 5.5)
    assert conn.state is State.FAILED
    closes = [r for r in robot.received if r[1] == "CLOSE"]
    assert len(closes) >= 4
    assert [e for e in conn.events() if isinstance(e, ConnectFailed)][0].error is ConnectTimeout


def test_robot_reporting_motors_on_at_connect_is_disabled():
    conn, robot, t = connected(motors_on=True)
    assert ("ENABLE", 0) in [(n, a) for _, n, a in robot.received]
    run_lockstep(conn, robot, t, t + 0.3)
    assert not robot.motors and not conn.motors_enabled


# --------------------------------------------------------------------- enable / e-stop


def test_enable_is_verified_by_flags():
    conn, robot, t = connected()
    with pytest.raises(MotorsNotEnabled):
        conn.command(0.2, 0.0, t)
    conn.enable(t)
    assert not conn.motors_enabled                   # not before a SIP confirms it
    with pytest.raises(MotorsNotEnabled):
        conn.command(0.2, 0.0, t)
    t = run_lockstep(conn, robot, t, t + 0.2)
    assert conn.motors_enabled
    assert [e.enabled for e in conn.events() if isinstance(e, MotorsChanged)] == [True]


def test_enable_under_estop_does_not_succeed():
    conn, robot, t = connected(estop=True)
    assert conn.estop_active
    with pytest.raises(EStopActive):
        conn.enable(t)
    # e-stop raised after the ENABLE was sent: the enable fails, motors stay off
    conn, robot, t = connected()
    conn.enable(t)
    robot.estop = True
    t = run_lockstep(conn, robot, t, t + 0.3)
    assert not conn.motors_enabled
    ev = conn.events()
    assert any(isinstance(e, EnableFailed) for e in ev) and any(isinstance(e, EStopChanged) and e.active for e in ev)


def test_enable_that_the_robot_ignores_fails():
    conn, robot, t = connected(enable_ignored=True)
    conn.enable(t)
    t = run_lockstep(conn, robot, t, t + 1.2)
    assert not conn.motors_enabled
    assert any(isinstance(e, EnableFailed) for e in conn.events())
    with pytest.raises(MotorsNotEnabled):
        conn.command(0.1, 0.0, t)


def test_estop_stops_and_needs_new_enable_after_release():
    conn, robot, t = enabled()
    conn.command(0.3, 0.0, t)
    t = run_lockstep(conn, robot, t, t + 0.2, on_tick=lambda now: conn.command(0.3, 0.0, now))
    conn.estop(t)
    t = run_lockstep(conn, robot, t, t + 0.3)
    assert robot.estop and robot.v == 0
    assert not conn.motors_enabled
    with pytest.raises(EStopActive):
        conn.command(0.3, 0.0, t)
    robot.estop = False                # released; the robot keeps motors off
    t = run_lockstep(conn, robot, t, t + 0.3)
    with pytest.raises(MotorsNotEnabled):
        conn.command(0.3, 0.0, t)


# ------------------------------------------------------------------------- lease


def test_lease_expiry_sends_one_zero_within_0_6_s_and_no_motion_after():
    conn, robot, t = enabled()
    t_stop = t + 1.0

    def owner(now):
        if now < t_stop:
            conn.command(0.4, 0.2, now)

    t = run_lockstep(conn, robot, t, t + 3.0, on_tick=owner)
    motion = robot.motion_commands()
    last_owner = max(r[0] for r in motion if r[2] != 0)
    zeros = [r for r in motion if r[0] > last_owner]
    assert [(n, a) for _, n, a in zeros] == [("VEL", 0), ("RVEL", 0)]     # exactly one zero command
    assert zeros[0][0] - (t_stop - 0.01) <= 0.6
    assert robot.v == 0 and robot.w == 0
    assert not [r for r in robot.received if r[0] > zeros[0][0] and r[1] in ("VEL", "RVEL", "VEL2")]
    assert sum(isinstance(e, LeaseExpired) for e in conn.events()) == 1


def test_steady_command_keepalive_at_most_500_ms_and_no_watchdog_trip():
    conn, robot, t = enabled()
    t = run_lockstep(conn, robot, t, t + 10.0, on_tick=lambda now: conn.command(0.3, 0.0, now))
    times = [r[0] for r in robot.received if r[1] == "VEL"]
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert max(gaps) <= 0.5 + 1e-9
    assert min(gaps) >= 0.25 - 1e-9                  # identical re-sends rate-limited
    assert robot.watchdog_trips == 0 and robot.v == 300


def test_slow_owner_keeps_robot_moving_only_while_lease_valid():
    """Owner renews every 0.4 s with the default 0.5 s lease: continuous motion; the core's
    tick re-sends keep ARCOS fed in between; no stop-and-go."""
    conn, robot, t = enabled()
    nxt = [t]

    def owner(now):
        if now >= nxt[0]:
            conn.command(0.2, 0.0, now)
            nxt[0] = now + 0.4

    t = run_lockstep(conn, robot, t, t + 4.0, on_tick=owner)
    zeros = [r for r in robot.motion_commands() if r[1] == "VEL" and r[2] == 0]
    assert zeros == []
    assert robot.v == 200


def test_resend_in_tick_off_means_owner_only_motion():
    cfg = ConnectionConfig(resend_in_tick=False)
    conn, robot, t = connected(cfg=cfg)
    conn.enable(t)
    t = run_lockstep(conn, robot, t, t + 0.3)
    conn.command(0.3, 0.0, t)
    robot.feed(conn.tick(t), t)
    n0 = len(robot.motion_commands())
    assert n0 == 2
    t = run_lockstep(conn, robot, t, t + 0.45)        # no command() calls: no re-send by tick
    assert len(robot.motion_commands()) == n0
    t = run_lockstep(conn, robot, t, t + 0.2)         # expiry: one zero
    assert [(n, a) for _, n, a in robot.motion_commands()[n0:]] == [("VEL", 0), ("RVEL", 0)]


def test_command_clamps_to_limits_and_rejects_nan():
    conn, robot, t = enabled()
    v, w = conn.command(5.0, -10.0, t)
    assert v == pytest.approx(1.2) and w == pytest.approx(-math.radians(300))
    out = sent_commands(conn.tick(t))
    assert [(c.name, c.arg) for c in out] == [("VEL", 1200), ("RVEL", -300)]
    with pytest.raises(ValueError):
        conn.command(float("nan"), 0.0, t)
    with pytest.raises(ValueError):
        conn.command(0.1, 0.0, t, lease_s=0)


def test_vel2_mode_drives_wheels():
    conn, robot, t = connected(cfg=ConnectionConfig(drive="vel2"))
    conn.enable(t)
    t = run_lockstep(conn, robot, t, t + 0.3)
    conn.command(0.2, 0.0, t)
    cmds = sent_commands(conn.tick(t))
    assert [c.name for c in cmds] == ["VEL2"] and cmds[0].two_bytes() == (10, 10)
    t = run_lockstep(conn, robot, t, t + 0.3, on_tick=lambda now: conn.command(0.2, 0.0, now))
    assert robot.v == 200


def test_sonar_command():
    conn, robot, t = connected(cfg=ConnectionConfig(sonar=False))
    assert ("SONAR", 0) in [(n, a) for _, n, a in robot.received]
    conn.set_sonar(True, t)
    assert [(c.name, c.arg) for c in sent_commands(conn.tick(t))] == [("SONAR", 1)]


def test_stop_and_disable():
    conn, robot, t = enabled()
    conn.command(0.3, 0.0, t)
    conn.stop(t)
    assert [(c.name, c.arg) for c in sent_commands(conn.tick(t))][-2:] == [("VEL", 0), ("RVEL", 0)]
    assert not conn.lease_active
    conn.disable(t)
    assert ("ENABLE", 0) in [(c.name, c.arg) for c in sent_commands(conn.tick(t))]
    assert not conn.motors_enabled


# ---------------------------------------------------------------------- lost link


def test_silence_is_connection_lost_within_0_5_s_and_reconnect_keeps_motors_off():
    conn, robot, t = enabled()
    conn.command(0.3, 0.0, t)
    robot.mute = True                       # the robot keeps state but we hear nothing
    robot.state = "GONE"
    t_cut = t
    lost = []
    while not lost:
        t = run_lockstep(conn, robot, t, t + 0.01)
        lost = [e for e in conn.events() if isinstance(e, ConnectionLost)]
    assert lost[0].stamp_s - t_cut <= 0.5 + 0.011
    assert conn.state is State.LOST and not conn.motors_enabled
    with pytest.raises(P2OSError):
        conn.command(0.3, 0.0, t)
    # replug: the robot is still OPEN and streaming: stale link, then connected, motors off
    robot.mute = False
    robot.state = "OPEN"
    robot._next_sip = t
    conn.reconnect(t)
    t = run_lockstep(conn, robot, t, t + 2.0)
    assert conn.state is State.READY and not conn.motors_enabled
    with pytest.raises(MotorsNotEnabled):
        conn.command(0.3, 0.0, t)
    assert (conn.odometry.x_m, conn.odometry.y_m) == pytest.approx((0.0, 0.0), abs=0.05)


def test_controller_reset_packet_loses_link_at_once():
    conn, robot, t = connected()
    conn.feed(frame(b"\xff"), t)
    conn.tick(t)
    assert conn.state is State.LOST


def test_transport_lost_is_immediate():
    conn, robot, t = enabled()
    conn.command(0.3, 0.0, t)
    conn.tick(t)
    conn.transport_lost("unplugged", t + 0.01)
    assert conn.state is State.LOST
    assert [(c.name, c.arg) for c in sent_commands(conn.tick(t + 0.01))] == [("VEL", 0), ("RVEL", 0)]


def test_mobilesim_style_robot_no_watchdog_p3dx():
    robot = FakeArcos(subtype="p3dx", watchdog_s=None)
    conn, robot, t = connected(robot=robot)
    conn.enable(t)
    t = run_lockstep(conn, robot, t, t + 0.3)
    t = run_lockstep(conn, robot, t, t + 2.0, on_tick=lambda now: conn.command(0.5, 0.0, now))
    t = run_lockstep(conn, robot, t, t + 1.0)
    assert robot.v == 0          # our lease stopped it; nothing else would have
    assert conn.odometry.x_m == pytest.approx(robot.x_mm / 1000.0, abs=0.06)


# ------------------------------------------------------------------------- close


def test_close_sequence():
    conn, robot, t = enabled()
    conn.command(0.3, 0.1, t)
    conn.tick(t)
    conn.close(t)
    cmds = [(c.name, c.arg) for c in sent_commands(conn.tick(t))]
    assert cmds == [("VEL", 0), ("RVEL", 0), ("ENABLE", 0), ("CLOSE", 1)]
    assert conn.state is State.CLOSED
    assert any(isinstance(e, Closed) for e in conn.events())
    conn.close(t)                                   # idempotent
    assert conn.tick(t + 1.0) == b""


def test_close_during_handshake_sends_close():
    conn = Connection()
    conn.start(0.0)
    conn.tick(0.0)
    conn.close(0.1)
    assert [(c.name, c.arg) for c in sent_commands(conn.tick(0.1))] == [("CLOSE", 1)]


# ---------------------------------------------------------------------- odometry / SETO


def test_odometry_follows_robot_truth_and_seto():
    conn, robot, t = enabled()
    t = run_lockstep(conn, robot, t, t + 3.0, on_tick=lambda now: conn.command(0.5, 0.4, now))
    t = run_lockstep(conn, robot, t, t + 0.7)
    od = conn.odometry
    assert od.x_m == pytest.approx(robot.x_mm / 1000.0, abs=0.002)
    assert od.y_m == pytest.approx(robot.y_mm / 1000.0, abs=0.002)
    assert od.theta_rad == pytest.approx(robot.th, abs=0.002)
    conn.seto(t)
    t = run_lockstep(conn, robot, t, t + 0.5)
    assert robot.seto_count == 1
    assert (conn.odometry.x_m, conn.odometry.y_m, conn.odometry.theta_rad) == (0.0, 0.0, 0.0)
    assert not [e for e in conn.events() if isinstance(e, Implausible)]


def test_corrupt_but_valid_sip_raises_implausible_event():
    conn, robot, t = connected()
    x, y, th = robot.counters()
    conn.feed(encode_sip(Sip(xpos=(x + 3000) & 0x7FFF, ypos=y, thpos=th, battery=125)), t + 0.001)
    ev = [e for e in conn.events() if isinstance(e, Implausible)]
    assert ev and "position jump" in ev[0].reason


# -------------------------------------------------------------------------- baud


def test_hostbaud_switch_and_fallback():
    def script(answer_after_switch: bool):
        conn = Connection(ConnectionConfig(serial=True, host_baud=38400))
        conn.start(0.0)
        out = conn.tick(0.0)
        conn.feed(encode_sync_reply(0), 0.01)
        conn.feed(encode_sync_reply(1), 0.02)
        conn.feed(encode_sync2("R", "Pioneer", "p3dx-sh"), 0.03)
        conn.tick(0.03)
        conn.feed(encode_config({"type": "Pioneer", "subtype": "p3dx-sh", "resetbaud": 2}), 0.04)
        out = [(c.name, c.arg) for c in sent_commands(conn.tick(0.04))]
        assert out == [("HOSTBAUD", 2)]
        assert [e.baud for e in conn.events() if isinstance(e, BaudChange)] == [38400]
        pulses = sent_commands(conn.tick(0.07))
        assert [c.name for c in pulses] == ["PULSE"]
        if answer_after_switch:
            conn.feed(encode_sip(Sip(battery=125)), 0.1)
            assert conn.state is State.READY and conn.baud == 38400
        else:
            for i in range(12):
                conn.tick(0.1 + i * 0.1)
            assert [e.baud for e in conn.events() if isinstance(e, BaudChange)] == [9600]
            assert conn.baud == 9600 and conn.state is State.OPENING
            conn.feed(encode_sip(Sip(battery=125)), 1.3)
            assert conn.state is State.READY

    script(True)
    script(False)


def test_baud_sweep_on_silent_serial():
    conn = Connection(ConnectionConfig(serial=True, baud=9600, baud_sweep=(9600, 38400, 115200, 19200, 57600),
                                       sweep_tries_per_baud=2, connect_timeout_s=10))
    conn.start(0.0)
    t = 0.0
    while t < 3.3:
        conn.tick(t)
        t = round(t + 0.05, 6)
    bauds = [e.baud for e in conn.events() if isinstance(e, BaudChange)]
    assert bauds[:5] == [38400, 115200, 19200, 57600, 9600]      # exactly 5 rates, then wraps


def test_config_validation():
    with pytest.raises(ValueError):
        ConnectionConfig(drive="tank")
    with pytest.raises(ValueError):
        ConnectionConfig(lost_link_s=0)
    with pytest.raises(ValueError):
        ConnectionConfig(host_baud=12345)


def test_trace_packets_both_ways():
    conn = Connection(ConnectionConfig(trace_packets=True))
    conn.start(0.0)
    robot = FakeArcos()
    run_lockstep(conn, robot, 0.0, 1.0)
    pk = [e for e in conn.events() if isinstance(e, Packet)]
    assert pk[0].direction == "tx" and pk[0].body == b"\x00"
    assert any(p.direction == "rx" and p.body[0] == 0x02 for p in pk)
    assert any(p.direction == "rx" and p.body[0] == 0x32 for p in pk)
