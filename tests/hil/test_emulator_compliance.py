"""Protocol-compliance checks of the emulated ARCOS against docs/protocol.md, row by row where
the other emulator tests leave a gap (§3 units and signs, §4.1 states, §5.2 SIP fields)."""

from __future__ import annotations

import math

import pytest

from hil.emulator import ArcosEmulator
from p2os.codec import decode_sip, encode_command as E, frame
from p2os.parser import FrameParser
from p2os.tables import BY_NUMBER, PacketType


class Sim:
    def __init__(self, emu: ArcosEmulator | None = None, t: float = 50.0) -> None:
        self.emu = emu or ArcosEmulator()
        self.t = t
        self.parser = FrameParser(None)
        self.raw: list[bytes] = []
        self.emu.step(t)

    def send(self, *frames: bytes) -> None:
        for f in frames:
            self.emu.feed(f, self.t)

    def now(self) -> list[bytes]:
        return self.parser.feed(self.emu.step(self.t))

    def run(self, seconds: float, dt: float = 0.01, every=None) -> list[bytes]:
        out: list[bytes] = []
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = min(end, round(self.t + dt, 9))
            raw = self.emu.step(self.t)
            self.raw.append(raw)
            out += self.parser.feed(raw)
            if every is not None:
                every(self)
        return out

    def handshake(self) -> None:
        for step in (0, 1, 2):
            self.send(E(step))
            (reply,) = self.now()
            assert reply[0] == step

    def connect(self) -> None:
        self.handshake()
        self.send(E(1, 1))
        assert self.emu.client_state == "open"


def sips(bodies):
    return [decode_sip(b) for b in bodies if b[0] in PacketType.SIP_TYPES]


# --------------------------------------------------------------------------- §4.1 states

def test_ready_close_returns_to_noconn_and_unknown_is_ignored():
    s = Sim()
    s.handshake()
    s.send(E(99, 3), E(62, 1), E(11, 300))     # unknown, I, and motion before OPEN: ignored
    assert s.now() == [] and s.emu.client_state == "ready"
    s.send(E(2))                               # READY + cmd 2 -> NOCONN, no reply
    assert s.now() == [] and s.emu.client_state == "noconn"
    assert s.run(0.5) == []                    # nothing unsolicited
    s.send(E(0))                               # a new handshake starts at once
    assert s.now() == [b"\x00"]


def test_open_plus_open_is_a_no_op():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(11, 400))
    s.run(0.5)
    s.send(E(1, 1), E(1))                      # OPEN 1 and bare OPEN while OPEN
    out = s.run(0.5)
    assert all(b[0] in PacketType.SIP_TYPES for b in out) and len(out) == 5
    assert s.emu.motors_enabled and s.emu.truth.v_mps == pytest.approx(0.4)
    assert sips(out)[-1].flag(0)


def test_ready_open_leaves_motors_off_and_starts_sips():
    s = Sim()
    s.handshake()
    s.send(E(1))
    out = s.run(0.3)
    assert len(sips(out)) == 3 and not sips(out)[-1].flag(0)


# ---------------------------------------------------------------- §3 units and signs

def test_vel2_player_raw_bytes_and_aria_signed_form_agree():
    results = []
    for wire in ("FA FB 06 20 1B FB 04 1B 1F", "FA FB 06 20 3B 05 FB 26 36"):   # vector 14
        s = Sim()
        s.connect()
        s.send(E(4, 1), E(23, 300), bytes.fromhex(wire))
        for _ in range(3):
            s.run(0.5)
            s.send(E(0))
        tr = s.emu.truth
        results.append((round(tr.left_mmps, 6), round(tr.right_mmps, 6)))
    # L -5, R +5 units x Vel2Divisor 20 = -100 / +100 mm/s, both wire styles
    assert results == [(-100.0, 100.0), (-100.0, 100.0)]


def test_vel2_uses_divisor_20_on_both_wheels():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(23, 300), frame(bytes((32, 0x3B, 0x0A, 0x0A))))   # L = R = 10
    s.run(1.0)
    assert s.emu.truth.v_mps == pytest.approx(0.2) and s.emu.truth.omega_radps == pytest.approx(0.0)


def test_move_runs_at_setv():
    s = Sim()
    s.connect()
    peak = []
    s.send(E(4, 1), E(5, 2000), E(5, -2000), E(6, 350), E(8, 1500))
    s.run(5.0, every=lambda sim: (peak.append(sim.emu.truth.v_mps), sim.send(E(0)) if len(peak) % 50 == 0 else None))
    assert max(peak) == pytest.approx(0.35)
    assert s.emu.truth.odo_x_m == pytest.approx(1.5, abs=0.002) and s.emu.truth.v_mps == 0.0
    s.send(E(8, -500))                         # negative MOVE backs up at SETV too
    low = []
    s.run(3.0, every=lambda sim: low.append(sim.emu.truth.v_mps))
    assert min(low) == pytest.approx(-0.35) and s.emu.truth.odo_x_m == pytest.approx(1.0, abs=0.002)


def test_head_positive_is_ccw_and_negative_cw():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(12, 45))
    w = []
    s.run(1.0, every=lambda sim: w.append(sim.emu.truth.omega_radps))
    assert max(w) > 0 and min(w) >= 0                       # turns counter-clockwise
    s.run(2.0)
    assert math.degrees(s.emu.truth.odo_theta_rad) == pytest.approx(45.0, abs=0.2)
    s.send(E(12, -45))
    w = []
    s.run(1.0, every=lambda sim: w.append(sim.emu.truth.omega_radps))
    assert min(w) < 0 and max(w) <= 0                       # clockwise


def test_setra_negative_is_rotational_decel():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(10, 90), E(23, 300), E(23, -45), E(21, 90))
    s.run(1.0)
    assert math.degrees(s.emu.truth.omega_radps) == pytest.approx(90.0)
    s.send(E(21, 0))
    s.run(1.0)
    assert math.degrees(s.emu.truth.omega_radps) == pytest.approx(45.0, abs=1e-6)


def test_every_accept_and_ignore_command_keeps_the_sip_stream():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(5, 2000), E(11, 250))
    s.run(0.5)
    before = s.emu.truth
    for spec in BY_NUMBER.values():
        if spec.emu != "I":
            continue
        if spec.arg.value == "str":
            s.send(E(spec.number, "ab"), E(spec.number, "ab", nul=True))
        else:
            s.send(E(spec.number, 1), E(spec.number), E(spec.number, -1))
    s.send(frame(bytes((3, 0x2B)) + b"1234\x00"))          # Soar string without a length byte
    out = s.run(1.0)
    assert len(out) == 10 and all(b[0] in PacketType.SIP_TYPES for b in out)
    tr = s.emu.truth
    assert s.emu.client_state == "open" and tr.motors and tr.v_mps == pytest.approx(0.25)
    assert tr.odo_x_m > before.odo_x_m                     # no pose reset from an I command


# ---------------------------------------------------------------------- §5.2 SIP fields

def test_rotvel_is_tenths_of_deg_per_s_and_0x33_when_only_turning():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(23, 300), E(21, -25))
    sip = sips(s.run(1.0))[-1]
    assert sip.type == PacketType.SIP_MOVING and (sip.lvel, sip.rvel) != (0, 0)
    assert sip.rotvel == -250 and sip.lvel == -sip.rvel and sip.lvel > 0
    s.send(E(29))
    sip = sips(s.run(1.0))[-1]
    assert sip.type == PacketType.SIP_STOPPED and sip.rotvel == 0


def test_control_is_the_heading_setpoint_during_head():
    s = Sim()
    s.connect()
    s.send(E(4, 1), E(12, 90))
    sip = sips(s.run(0.3))[-1]
    assert sip.control == 1024 and sip.thpos != 1024


def test_sonar_flags_track_sonar_command_per_array():
    s = Sim()
    s.connect()
    assert sips(s.run(0.2))[-1].flags & 0x1E == 0x06        # both arrays on after OPEN
    s.send(E(28, 0))
    sip = sips(s.run(0.2))[-1]
    assert sip.flags & 0x1E == 0 and sip.sonars == ()
    s.send(E(28, 0b101))                                    # bits 1-3 = array 2 (rear), on
    sip = sips(s.run(0.2))[-1]
    assert sip.flags & 0x1E == 0x04 and sip.sonars and all(i >= 8 for i, _ in sip.sonars)


def test_sip_never_exceeds_200_bytes_even_with_a_fast_sonar_cycle():
    """§1 rule 3 / §5.2: a SonarCycle shorter than the SIP cycle must not pile up readings
    (255 ms SIPs, 1 ms sonar cycle: 255 firings per array without a cap, N > 255)."""
    s = Sim(ArcosEmulator(sip_ms=255, config_overrides={"sonarcycle": 1}))
    s.connect()
    s.run(1.1)
    frames = [r for r in s.raw if r]
    assert len(frames) >= 4
    assert all(len(f) <= 200 for f in frames)
    seen = sips(FrameParser(None).feed(b"".join(frames)))
    assert len(seen) == len(frames)
    for sip in seen:
        idx = [i for i, _ in sip.sonars]
        assert len(idx) == len(set(idx)) == 16             # each transducer once per SIP
