"""Unit tests of the sans-I/O ARCOS emulator core on a simulated clock."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from hil.emulator import SONAR_LAYOUT, SONAR_MAX_RANGE_MM, ArcosEmulator
from p2os.codec import (
    decode_config, decode_encoder, decode_io, decode_sip, decode_sync2, encode_command as E,
    encode_vel2_arg, frame,
)
from p2os.parser import FrameParser
from p2os.tables import PacketType

VECTOR_25 = bytes.fromhex("""
FA FB 86 20 50 69 6F 6E 65 65 72 00 70 33 64 78 2D 73 68 00 45 4D 55 5F 30 30 30 31 00 00 68 01
E8 03 2C 01 D0 07 F4 01 45 4D 55 5F 50 33 44 58 00 64 00 00 00 00 01 00 01 6E 00 BA 40 D0 07 00
F4 01 64 00 2C 01 32 00 2C 01 B0 04 64 00 64 00 28 00 14 00 00 00 2C 01 2C 01 28 00 14 00 00 00
05 05 00 28 00 00 00 00 00 00 80 00 69 00 45 4D 55 31 00 00 00 00 00 00 00 00 00 00 00 00 00 00
00 00 00 00 00 00 00 E9 62""")


class Sim:
    """Drives the emulator core like a client on a simulated clock."""

    def __init__(self, emu: ArcosEmulator | None = None, t: float = 100.0) -> None:
        self.emu = emu or ArcosEmulator()
        self.t = t
        self.parser = FrameParser(None)
        self.emu.step(t)

    def send(self, *frames: bytes) -> None:
        for f in frames:
            self.emu.feed(f, self.t)

    def run(self, seconds: float, dt: float = 0.01) -> list[bytes]:
        out: list[bytes] = []
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = min(end, self.t + dt)
            out += self.parser.feed(self.emu.step(self.t))
        return out

    def now(self) -> list[bytes]:
        return self.parser.feed(self.emu.step(self.t))

    def connect(self, open_arg: int | None = 1) -> None:
        for step in (0, 1, 2):
            self.send(E(step))
            replies = self.now()
            assert len(replies) == 1 and replies[0][0] == step
        self.send(E(1, open_arg) if open_arg is not None else E(1))
        assert self.emu.client_state == "open"

    def drive(self, seconds: float, *cmds: bytes, every: float = 0.5) -> list[bytes]:
        """Send ``cmds`` now and every ``every`` s (keeps the watchdog fed)."""
        out: list[bytes] = []
        left = seconds
        while left > 1e-9:
            self.send(*cmds)
            chunk = min(every, left)
            out += self.run(chunk)
            left -= chunk
        return out


def sips(bodies):
    return [decode_sip(b) for b in bodies if b[0] in PacketType.SIP_TYPES]


# ----------------------------------------------------------------------------- handshake

def test_handshake_replies_and_identity():
    s = Sim()
    s.send(b"WMS2\r" + E(0))
    assert s.now() == [b"\x00"]
    s.send(E(1))
    assert s.now() == [b"\x01"]
    s.send(E(2))
    (body,) = s.now()
    info = decode_sync2(body)
    assert (info.name, info.robot_class, info.subclass) == ("EMU_P3DX", "Pioneer", "p3dx-sh")
    assert s.emu.client_state == "ready"
    s2 = Sim(ArcosEmulator("p3dx", name="MyP3DX"))
    for step in (0, 1):
        s2.send(E(step))
        s2.now()
    s2.send(E(2))
    assert decode_sync2(s2.now()[0]).subclass == "p3dx"


def test_sync2_reply_matches_vector_7():
    s = Sim(ArcosEmulator(name="MyP3DX"))
    s.send(E(0), E(1))
    s.parser = FrameParser(None)
    s.emu.step(s.t)
    s.send(E(2))
    raw = s.emu.step(s.t)
    assert raw == bytes.fromhex("FA FB 1A 02 4D 79 50 33 44 58 00 50 69 6F 6E 65 65 72 00 70 33 64 78 2D 73 68 00 08 3B")


def test_out_of_sequence_sync_restarts():
    s = Sim()
    s.send(E(0))
    assert s.now() == [b"\x00"]
    s.send(E(2))                      # skips SYNC1: restart, no reply
    assert s.now() == [] and s.emu.client_state == "noconn"
    s.send(E(1))                      # SYNC1 in NOCONN: ignored
    assert s.now() == [] and s.emu.client_state == "noconn"
    s.send(E(0), E(1), E(0))          # a repeated SYNC0 mid-handshake starts over
    assert s.now() == [b"\x00", b"\x01", b"\x00"] and s.emu.client_state == "sync1"
    bad = bytearray(E(1))
    bad[-1] ^= 0xFF                    # bad checksum mid-handshake: restart
    s.send(bytes(bad))
    assert s.now() == [] and s.emu.client_state == "noconn"


def test_no_sip_before_open_then_every_cycle():
    s = Sim()
    for step in (0, 1, 2):
        s.send(E(step))
    s.now()
    assert s.run(1.0) == []           # READY: nothing unsolicited
    s.send(E(0))                      # PULSE in READY: no reply
    assert s.now() == []
    s.send(E(1, 1))
    times = []
    for _ in range(100):
        s.t += 0.01
        if sips(s.parser.feed(s.emu.step(s.t))):
            times.append(s.t)
    assert len(times) == 10
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert all(abs(g - 0.1) < 1e-6 for g in gaps)
    assert s.emu.next_deadline() == pytest.approx(times[-1] + 0.1)


def test_sip_cycle_configurable_and_next_deadline():
    emu = ArcosEmulator(sip_ms=50)
    s = Sim(emu)
    assert emu.next_deadline() is None
    s.connect()
    assert len(sips(s.run(1.0))) == 20
    dl = emu.next_deadline()
    assert dl is not None and dl > s.t
    assert sips(s.parser.feed(emu.step(dl - 1e-4))) == []
    assert len(sips(s.parser.feed(emu.step(dl)))) == 1


def test_open_ignores_sync0_and_close_resyncs():
    s = Sim()
    s.connect()
    s.send(E(0))                      # a new client's SYNC0: no reply, SIPs go on
    out = s.run(0.25)
    assert out and all(b[0] in PacketType.SIP_TYPES for b in out)
    s.send(E(2, 1))                   # CLOSE 1
    assert s.emu.client_state == "noconn"
    assert s.run(0.5) == []
    s.connect()
    assert sips(s.run(0.2))


def test_bare_open_and_close_as_ros_p2os():
    s = Sim()
    s.connect(open_arg=None)
    assert sips(s.run(0.2))
    s.send(E(2))
    assert s.run(0.3) == [] and s.emu.client_state == "noconn"


def test_disconnect_is_close_and_discards_partial_frame():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 400))
    s.run(0.5)
    s.send(E(11, 400)[:4])            # half a frame, then the peer goes away
    s.emu.disconnect(s.t)
    assert s.emu.client_state == "noconn" and not s.emu.motors_enabled
    assert s.emu.truth.v_mps == 0.0
    s.send(E(0))
    assert s.now() == [b"\x00"]


# ----------------------------------------------------------------------------- CONFIG

def test_config_reply_n_ge_0x80_decodes():
    s = Sim()
    s.connect()
    s.send(E(18, 1))
    raw = s.emu.step(s.t)
    assert raw[:2] == b"\xfa\xfb" and raw[2] >= 0x80
    cfg = decode_config(FrameParser(None).feed(raw)[0])
    assert cfg["subtype"] == "p3dx-sh" and cfg["sipcycle"] == 100 and cfg["watchdog"] == 2000
    assert (cfg["transvelmax"], cfg["transaccel"], cfg["rotvelmax"], cfg["rotaccel"]) == (1200, 300, 300, 100)
    assert cfg["resetbaud"] == 0
    s.send(E(6, 800), E(5, 500), E(5, -700), E(10, 200), E(23, 50), E(23, -80), E(18, 1))
    cfg = decode_config(s.now()[-1])
    assert (cfg["transvelmax"], cfg["transaccel"], cfg["transdecel"]) == (800, 500, 700)
    assert (cfg["rotvelmax"], cfg["rotaccel"], cfg["rotdecel"]) == (200, 50, 80)


def test_config_golden_vector_25():
    emu = ArcosEmulator(config_overrides={"transveltop": 1000})
    assert emu.config_packet() == VECTOR_25


# ----------------------------------------------------------------------------- motion

def test_motion_needs_enable_and_flags_bit0():
    s = Sim()
    s.connect()
    s.send(E(11, 500))
    out = s.run(0.5)
    assert s.emu.truth.v_mps == 0.0 and not sips(out)[-1].flag(0)
    s.send(E(4, 1), E(11, 300))
    sip = sips(s.run(1.5))[-1]
    assert sip.flag(0) and sip.type == PacketType.SIP_MOVING
    assert s.emu.truth.v_mps == pytest.approx(0.3)
    s.send(E(4, 0))
    out = s.run(2.0)
    assert not sips(out)[-1].flag(0) and s.emu.truth.v_mps == 0.0
    assert sips(out)[-1].type == PacketType.SIP_STOPPED


def test_accel_and_velocity_limits():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 200), E(5, -400), E(11, 1000))
    s.run(1.0)
    assert s.emu.truth.v_mps == pytest.approx(0.2, abs=1e-9)  # 200 mm/s^2 for 1 s
    s.run(0.4)
    assert s.emu.truth.v_mps == pytest.approx(0.28, abs=1e-9)
    s.send(E(11, 0))
    s.run(0.5)
    assert s.emu.truth.v_mps == pytest.approx(0.08, abs=1e-9)  # decel 400 mm/s^2
    s.send(E(6, 250), E(5, 2000), E(11, 1000))                  # SETV caps VEL
    s.drive(1.0, E(0))
    assert s.emu.truth.v_mps == pytest.approx(0.25)
    s.send(E(23, 20), E(21, 90))
    s.run(1.0)
    assert math.degrees(s.emu.truth.omega_radps) == pytest.approx(20.0)
    s.send(E(10, 30), E(23, 300))                               # SETRV caps RVEL (new RVEL)
    s.send(E(21, 90))
    s.run(0.5)
    assert math.degrees(s.emu.truth.omega_radps) == pytest.approx(30.0)
    s.send(E(5, 30000))                                         # clamped to TransAccelTop
    s.send(E(18, 1))
    assert decode_config(s.now()[-1])["transaccel"] == 2000


def test_watchdog_stops_wheels_and_pulse_feeds_it():
    emu = ArcosEmulator()
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(5, -1000), E(11, 500))
    t_cmd = s.t
    stopped_at = None
    v_at = {}
    for _ in range(300):
        s.run(0.01)
        v_at[round(s.t - t_cmd, 2)] = emu.truth.v_mps
        if stopped_at is None and emu.truth.v_mps == 0.0 and s.t > t_cmd + 0.5:
            stopped_at = emu.truth.t
    assert stopped_at is not None
    # the watchdog trips after 2.0 s without a command and decelerates to 0 (docs/protocol.md §4.1) at the
    # SETA- decel, 1000 mm/s^2: 500 mm/s -> 0 in 0.5 s
    assert v_at[1.99] == pytest.approx(0.5)
    assert v_at[2.25] == pytest.approx(0.25, abs=0.011)
    assert 2.49 - 1e-6 <= stopped_at - t_cmd <= 2.51 + 1e-6
    assert emu.truth.watchdog_tripped and emu.motors_enabled
    s.send(E(11, 500))                  # the next command resumes
    s.run(0.5)
    assert emu.truth.v_mps == pytest.approx(0.5)
    s.drive(5.0, E(0), every=1.0)        # PULSE every second keeps it going
    assert emu.truth.v_mps == pytest.approx(0.5) and not emu.truth.watchdog_tripped


def test_watchdog_zero_disables():
    s = Sim(ArcosEmulator(watchdog_ms=0))
    s.connect()
    s.send(E(4, 1), E(11, 200))
    s.run(5.0)
    assert s.emu.truth.v_mps == pytest.approx(0.2)


def test_estop_flag_and_enable_refused():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 400))
    s.run(2.0)
    s.emu.set_estop(True, s.t)
    sip = sips(s.run(0.2))[-1]
    assert sip.flag(5) and not sip.flag(0) and s.emu.truth.v_mps == 0.0 and s.emu.truth.estop
    s.send(E(4, 1), E(11, 400))
    sip = sips(s.run(0.5))[-1]
    assert not sip.flag(0) and s.emu.truth.v_mps == 0.0
    s.emu.set_estop(False, s.t)
    sip = sips(s.run(0.2))[-1]
    assert not sip.flag(5) and not sip.flag(0)          # release does not re-enable
    s.send(E(4, 1))
    s.drive(2.0, E(11, 400))
    assert sips(s.run(0.1))[-1].flag(0) and s.emu.truth.v_mps == pytest.approx(0.4)
    s.send(frame(bytes((55,))))                           # E_STOP command: stop at once
    s.run(0.01)
    assert s.emu.truth.v_mps == 0.0


def test_move_rotate_head_dhead():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(6, 500), E(8, 1000))
    s.drive(6.0, E(0))
    tr = s.emu.truth
    assert tr.v_mps == 0.0 and tr.odo_x_m == pytest.approx(1.0, abs=0.002)
    s.send(E(8, -400))
    s.drive(4.0, E(0))
    assert s.emu.truth.odo_x_m == pytest.approx(0.6, abs=0.002)
    s.send(E(12, 90))
    s.drive(4.0, E(0))
    tr = s.emu.truth
    assert math.degrees(tr.odo_theta_rad) == pytest.approx(90.0, abs=0.2) and tr.omega_radps == 0.0
    s.send(E(13, -135))
    s.drive(4.0, E(0))
    assert math.degrees(s.emu.truth.odo_theta_rad) == pytest.approx(-45.0, abs=0.2)
    s.send(E(9, 30))                      # ROTATE = rotational velocity
    s.drive(2.0, E(0))
    assert math.degrees(s.emu.truth.omega_radps) == pytest.approx(30.0)
    s.send(E(29))                         # STOP
    s.drive(1.0, E(0))
    assert s.emu.truth.omega_radps == 0.0 and s.emu.truth.v_mps == 0.0


def test_vel2_wheel_speeds():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(23, 300))
    s.send(frame(bytes.fromhex("20 3B 0F 05")))          # vector 13: L 100, R 300 mm/s
    s.drive(1.5, E(0))
    tr = s.emu.truth
    assert tr.v_mps == pytest.approx(0.2)
    assert tr.omega_radps == pytest.approx((300 - 100) / 2 * 0.0056)
    assert tr.left_mmps == pytest.approx(100) and tr.right_mmps == pytest.approx(300)
    sip = sips(s.run(0.1))[-1]
    assert (sip.lvel, sip.rvel) == (100, 300)
    s.send(E(32, encode_vel2_arg(-100, 100)))             # ARIA-style negative left wheel (0x1B)
    s.drive(1.5, E(0))
    tr = s.emu.truth
    assert tr.v_mps == pytest.approx(0.0, abs=1e-12) and tr.omega_radps == pytest.approx(100 * 0.0056)


def test_unknown_commands_ignored_and_stream_unbroken():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 200))
    before = s.emu.commands_ignored
    for n in (14, 99, 200, 250, 62, 42):
        s.send(E(n, 5))
    s.send(E(42, "hello"), frame(bytes((77, 0x2B, 3, 1, 2))))
    out = s.run(1.0)
    assert len(sips(out)) == 10 and len(out) == 10
    assert s.emu.commands_ignored >= before + 8
    assert s.emu.client_state == "open" and s.emu.truth.v_mps == pytest.approx(0.2)


def test_bad_checksum_dropped():
    s = Sim()
    s.connect()
    s.send(E(4, 1))
    bad = bytearray(E(11, 300))
    bad[-2] ^= 0x01
    s.send(bytes(bad))
    s.run(1.0)
    assert s.emu.truth.v_mps == 0.0
    s.send(b"\xfa\xfa\xfb\x00" + E(11, 300))            # junk before a good frame
    s.run(1.5)
    assert s.emu.truth.v_mps == pytest.approx(0.3)


def test_truncated_seto_from_ros_and_seto_resets_odometry():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 300), E(21, 10))
    s.drive(2.0, E(0))
    s.send(E(29))
    s.drive(2.0, E(0))
    tr = s.emu.truth
    assert tr.xpos != 0 and tr.v_mps == 0.0
    s.send(bytes.fromhex("FA FB 04 07 3B 07 3B"))        # SETO as ROS p2os sends it
    sip = sips(s.run(0.1))[-1]
    assert abs(sip.xpos) <= 1 and abs(sip.ypos) <= 1 and sip.thpos in (0, 1, 4095)
    assert s.emu.truth.x_m == pytest.approx(tr.x_m, abs=0.05)   # world pose unchanged


def test_set_truth_pose_keeps_odometry():
    emu = ArcosEmulator()
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(11, 300))
    s.drive(1.0, E(0))
    before = emu.truth
    emu.set_truth_pose(5.0, -2.0, 1.0)
    after = emu.truth
    assert (after.x_m, after.y_m, after.theta_rad) == pytest.approx((5.0, -2.0, 1.0))
    assert (after.xpos, after.ypos, after.thpos) == (before.xpos, before.ypos, before.thpos)
    s.drive(1.0, E(0))
    tr = emu.truth
    assert tr.y_m > -2.0 and tr.x_m > 5.0                    # moving along theta = 1 rad
    assert tr.odo_x_m > before.odo_x_m and abs(tr.odo_y_m) < 1e-6


def _unwrap(prev: int, cur: int, bits: int = 15) -> int:
    half = 1 << (bits - 1)
    mask = (1 << bits) - 1
    return ((cur - prev + half) & mask) - half


@pytest.mark.parametrize("model", ["p3dx-sh", "p3dx"])
def test_15_bit_position_wrap_equals_integrated_truth(model):
    emu = ArcosEmulator(model, sip_ms=100)
    conv = emu.model.dist_conv_mm_per_unit
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(6, 1500), E(10, 100))
    emu.pop_truth_log()
    x = y = 0
    prev = (0, 0)                          # odometry starts at (0, 0)
    wraps = 0
    for i in range(70):                    # 70 s at up to 1.5 m/s along a curving path
        s.send(E(11, 1500), E(21, 8 if (i // 10) % 2 else -3))
        bodies = s.run(1.0, dt=0.1)
        truths = [t for t in emu.pop_truth_log()]
        ss = sips(bodies)
        assert len(ss) == len(truths) == 10
        for sip, tr in zip(ss, truths):
            assert (sip.xpos, sip.ypos, sip.thpos) == (tr.xpos, tr.ypos, tr.thpos)
            assert 0 <= sip.xpos < 32768 and 0 <= sip.ypos < 32768
            dx, dy = _unwrap(prev[0], sip.xpos), _unwrap(prev[1], sip.ypos)
            wraps += abs(prev[0] - sip.xpos) > 16384 or abs(prev[1] - sip.ypos) > 16384
            x += dx
            y += dy
            prev = (sip.xpos, sip.ypos)
            assert abs(x * conv / 1000 - tr.odo_x_m) <= conv / 1000 * 1.01
            assert abs(y * conv / 1000 - tr.odo_y_m) <= conv / 1000 * 1.01
    assert wraps >= (2 if model == "p3dx-sh" else 4)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.integers(-1200, 1200), st.integers(-100, 100), st.floats(0.2, 3.0)),
                min_size=1, max_size=8), st.sampled_from(["p3dx-sh", "p3dx"]))
def test_odometry_counters_match_truth_property(segments, model):
    emu = ArcosEmulator(model)
    conv = emu.model.dist_conv_mm_per_unit
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(5, 1000), E(23, 200))
    for v, w, dur in segments:
        s.send(E(11, v), E(21, w))
        s.run(dur, dt=0.05)
        tr = emu.truth
        mask = 32767
        assert tr.xpos == int(round(tr.odo_x_m * 1000 / conv)) & mask
        assert tr.ypos == int(round(tr.odo_y_m * 1000 / conv)) & mask
        assert abs(((tr.thpos * 2 * math.pi / 4096) - tr.odo_theta_rad + math.pi) % (2 * math.pi) - math.pi) <= 0.0016


def test_unicycle_kinematics_circle():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(23, 300), E(11, 300), E(21, 30))
    s.run(0.2)                                    # ramps done
    t0 = s.emu.truth
    s.drive(12.0, E(11, 300), E(21, 30))         # exactly one full circle at 30 deg/s
    t1 = s.emu.truth
    assert (t1.x_m, t1.y_m) == pytest.approx((t0.x_m, t0.y_m), abs=1e-6)
    r = 0.3 / math.radians(30)
    assert math.hypot(t0.x_m, t0.y_m - r) == pytest.approx(r, abs=0.01)


class _Wall:
    """Duck-typed world: a wall filling x >= x0."""

    def __init__(self, x0: float, with_clearance: bool = True) -> None:
        self.x0 = x0
        if with_clearance:
            self.clearance = lambda x, y: self.x0 - x

    def collides(self, x, y, radius):
        return x + radius > self.x0


def test_sonar_readings_and_sonar_command():
    s = Sim()
    s.connect()
    out = sips(s.run(1.0))
    readings = [r for sip in out for r in sip.sonars]
    assert 40 <= len(readings) <= 60 and all(rng == SONAR_MAX_RANGE_MM for _, rng in readings)
    assert {i for i, _ in readings} == set(range(16))
    assert all(sip.flag(1) and sip.flag(2) for sip in out)
    s.send(E(28, 0))
    out = sips(s.run(0.5))
    assert all(not sip.sonars and not sip.flag(1) and not sip.flag(2) for sip in out)
    s.send(E(28, 1))
    assert sum(len(sip.sonars) for sip in sips(s.run(0.5))) > 0


@pytest.mark.parametrize("with_clearance", [True, False])
def test_sonar_ranges_against_world(with_clearance):
    s = Sim(ArcosEmulator(world=_Wall(2.0, with_clearance)))
    s.connect()
    got = {}
    for sip in sips(s.run(2.0)):
        got.update(dict(sip.sonars))
    for idx in (3, 4):
        sx, _, sh = SONAR_LAYOUT[idx]
        expect = (2000 - sx) / math.cos(math.radians(sh))
        assert got[idx] == pytest.approx(expect, abs=25 if not with_clearance else 6)
    assert got[0] == SONAR_MAX_RANGE_MM and got[11] == SONAR_MAX_RANGE_MM


def test_sonar_hears_the_nearest_obstacle_in_its_beam_in_a_world():
    """With a :class:`hil.world.World` a transducer reports the nearest obstacle anywhere in its
    beam (the model's sonar_beam_deg, 30), as a real sonar hears the first echo: a 3 cm leg 12°
    off sonar 3's axis, which the axis ray alone misses."""
    from hil.world import Cylinder, World

    sx, sy, sh = SONAR_LAYOUT[3]
    a = math.radians(sh + 12.0)
    lx, ly = sx / 1000.0 + 0.6 * math.cos(a), sy / 1000.0 + 0.6 * math.sin(a)
    emu = ArcosEmulator(world=World("leg", cylinders=(Cylinder(lx, ly, 0.015),)))
    assert emu.model.sonar_beam_deg == 30.0 and emu.model.sonar_layout == SONAR_LAYOUT
    s = Sim(emu)
    s.connect()
    got = {}
    for sip in sips(s.run(2.0)):
        got.update(dict(sip.sonars))
    assert got[3] == pytest.approx(585, abs=1)          # 0.6 m to the leg's centre, less its radius
    assert got[0] == SONAR_MAX_RANGE_MM and got[6] == SONAR_MAX_RANGE_MM
    narrow = ArcosEmulator(emu.model.replace(sonar_beam_deg=20.0), world=emu.world)
    s = Sim(narrow)
    s.connect()
    got = {}
    for sip in sips(s.run(2.0)):
        got.update(dict(sip.sonars))
    assert got[3] == SONAR_MAX_RANGE_MM


def test_stall_and_bumpers_against_world():
    emu = ArcosEmulator(world=_Wall(1.0))
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(11, 300), E(18, 0))
    out = sips(s.drive(5.0, E(11, 300)))
    tr = emu.truth
    assert tr.x_m == pytest.approx(1.0 - emu.model.robot_radius_m, abs=0.01)
    assert tr.stalled and tr.v_mps == 0.0
    sip = out[-1]
    assert sip.stallbump & 0x0001 and sip.stallbump & 0x0100      # both stall bits
    assert sip.stallbump & 0x3E00 and not sip.stallbump & 0x003E   # front bumpers only
    s.send(E(11, -300))                                              # backing off is allowed
    s.drive(1.0, E(11, -300))
    assert emu.truth.x_m < 0.7 and not emu.truth.stalled and sips(s.run(0.1))[-1].stallbump == 0


def test_stall_against_a_world_is_the_same_with_its_clearance_bound():
    """With a :class:`hil.world.World` the emulator computes the clearance of a step only where
    the last one computed cannot decide the collision (``_may_collide``); a collider that only
    has ``collides`` gets every step checked. Driving into a box, along it, into a post and
    away: the same bytes, poses and stall flags either way, and most steps skip the clearance."""
    from hil.world import Box, Cylinder, World

    world = World("box_post", boxes=(Box(1.2, 0.1, 0.5, 0.8, yaw_rad=0.3),),
                  cylinders=(Cylinder(0.2, 0.9, 0.1),))

    class Plain:            # collides (and the sonar's cone_range), no clearance: no bound
        def collides(self, x, y, radius):
            return world.collides(x, y, radius)

        def cone_range(self, *a):
            return world.cone_range(*a)

    clearance = world.clearance
    runs, calls = [], []
    for w in (world, Plain()):
        n = []
        object.__setattr__(world, "clearance", lambda x, y: n.append(1) or clearance(x, y))   # counted
        emu = ArcosEmulator(world=w)
        s = Sim(emu)
        s.connect()
        s.send(E(4, 1))
        out = s.drive(3.0, E(11, 350), E(21, 12))                   # VEL, RVEL: arc into the box
        out += s.drive(1.0, E(11, 250), E(21, -40))
        out += s.drive(2.0, E(11, 400), E(21, 60))                  # round towards the post
        out += s.drive(4.0, E(11, -300), E(21, 0))                  # backing off into the open
        out += s.drive(3.0, E(11, 300), E(21, 90))                  # turning round
        object.__delattr__(world, "clearance")
        runs.append((out, [(t.x_m, t.y_m, t.theta_rad, t.stalled, t.stallbump) for t in emu.pop_truth_log()]))
        calls.append(len(n))
    assert runs[0] == runs[1]
    stalls = [t[3] for t in runs[0][1]]
    assert any(stalls) and not all(stalls)
    assert calls[0] < calls[1] - 500            # 10 ms steps in the open: most need no clearance


def test_encoder_and_io_packets():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 200), E(19, 2), E(40, 1), E(30, 0x0F05))
    s.run(1.0)
    out = s.run(1.0)
    types = [b[0] for b in out]
    assert types.count(0x90) == 10 and types.count(0xF0) == 0
    assert all(types[i + 1] == 0x90 for i, t in enumerate(types) if t in PacketType.SIP_TYPES)
    enc = [decode_encoder(b) for b in out if b[0] == 0x90]
    assert enc[-1].left > enc[0].left > 0 and enc[-1].left == enc[-1].right
    s.send(E(40, 1))
    out = s.run(0.25)
    io = [decode_io(b) for b in out if b[0] == 0xF0]
    assert len(io) == 1 and io[0].digout == (0x05,) and len(io[0].digin) == 4
    assert sips(out)[-1].digout == 0x05
    s.send(E(19, 0))
    assert not [b for b in s.run(0.5) if b[0] == 0x90]


def test_battery_voltage_in_sip():
    s = Sim(ArcosEmulator(battery_v=12.5))
    s.connect()
    sip = sips(s.run(0.1))[-1]
    assert sip.battery == 125 and sip.batteryx10 == 125
    s.emu.set_battery(11.3)
    sip = sips(s.run(0.1))[-1]
    assert sip.battery == 113 and sip.batteryx10 == 113 and sip.faultflags == 0


def test_close_stops_and_disables():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(11, 400))
    s.run(2.0)
    s.send(E(2, 1))
    assert s.emu.truth.v_mps == 0.0 and not s.emu.motors_enabled and s.run(0.5) == []


def test_deterministic_and_independent_of_step_granularity():
    def run(dt: float) -> bytes:
        emu = ArcosEmulator(seed=3, sonar_noise_mm=10.0, world=_Wall(3.0))
        t = 50.0
        emu.step(t)
        script = {0.0: E(0), 0.05: E(1), 0.1: E(2), 0.2: E(1, 1), 0.3: E(4, 1), 0.31: E(11, 500),
                  0.8: E(21, 20), 1.4: E(8, 300), 2.5: E(12, 45), 3.3: E(0)}
        out = b""
        pending = sorted(script.items())
        k = 0
        while k * dt < 4.0:
            k += 1
            now = t + k * dt
            while pending and t + pending[0][0] <= now:
                at, data = pending.pop(0)
                out += emu.step(t + at)
                emu.feed(data, t + at)
            out += emu.step(now)
        return out

    a, b, c = run(0.001), run(0.1), run(0.037)
    assert a == b == c and len(a) > 1000


# ----------------------------------------------------------------------------- dispatch, idle

def test_every_must_and_should_command_has_a_handler():
    """The OPEN dispatch table is keyed by the protocol table: every command marked M or S for
    the emulator has its handler, nothing marked I has one."""
    from hil.emulator import _OPEN_DISPATCH
    from p2os.tables import COMMANDS

    for spec in set(COMMANDS.values()):
        assert (spec.number in _OPEN_DISPATCH) == (spec.emu in ("M", "S")), spec.name


def test_close_with_argument_mid_handshake_restarts_instead_of_answering_sync2():
    s = Sim()
    s.send(E(0), E(1))
    assert s.now() == [b"\x00", b"\x01"]
    s.send(E(2, 1))                       # CLOSE 1 (a client's stale-link CLOSE), not SYNC2
    assert s.now() == [] and s.emu.client_state == "noconn"


@pytest.mark.parametrize("steps", [(0,), (0, 1), (0, 1, 2)])
def test_handshake_abandoned_after_three_silent_watchdog_periods(steps):
    emu = ArcosEmulator(watchdog_ms=500)
    assert emu.idle_timeout_s == 1.5
    s = Sim(emu)
    for step in steps:
        s.send(E(step))
    s.now()
    t_last = s.t
    state = emu.client_state
    assert state in ("sync1", "sync2", "ready")
    s.run(1.49)
    assert emu.client_state == state
    s.run(0.02)
    assert emu.client_state == "noconn" and emu.idle_disconnects == 1
    assert emu.client_idle_s(s.t) == pytest.approx(s.t - t_last)
    s.connect()                            # the next client connects at once


def test_silent_client_in_open_is_legal_the_watchdog_stops_the_robot():
    """ROS p2os sends nothing while idle: a silent OPEN client is not dropped by the core (the
    TCP transport hangs up on it; tests/hil/test_emulator_clients.py)."""
    emu = ArcosEmulator(watchdog_ms=500)
    s = Sim(emu)
    s.connect()
    s.send(E(4, 1), E(11, 400))
    s.run(5.0)
    assert emu.client_state == "open" and emu.truth.v_mps == 0.0 and emu.idle_disconnects == 0
    assert len(sips(s.run(0.5))) == 5


def test_idle_timeout_zero_disables_and_bytes_of_any_kind_count():
    emu = ArcosEmulator(watchdog_ms=500, idle_timeout_ms=0)
    s = Sim(emu)
    s.send(E(0), E(1), E(2))
    s.run(5.0)
    assert emu.client_state == "ready"
    emu2 = ArcosEmulator(watchdog_ms=500)
    s2 = Sim(emu2)
    s2.send(E(0), E(1), E(2))
    for _ in range(10):
        s2.send(b"\x00junk")               # not a valid frame, but the client is there
        s2.run(1.0)
    assert emu2.client_state == "ready"
