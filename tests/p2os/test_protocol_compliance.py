"""Driver against the emulated ARCOS, lockstep on a simulated clock: docs/protocol.md §9
guards not covered elsewhere (#13 deadman at 500 mm/s, #16 configurable deadman) and §5.3
CONFIG echo from the real emulator."""

from __future__ import annotations

import pytest

from hil.emulator import ArcosEmulator
from p2os.codec import decode_command
from p2os.connection import Connection, ConnectionConfig, LeaseExpired
from p2os.parser import FrameParser

DT = 0.01


class Lockstep:
    """Connection core <-> emulator core, zero latency, 10 ms steps."""

    def __init__(self, conn: Connection, emu: ArcosEmulator, t: float = 10.0) -> None:
        self.conn, self.emu, self.t = conn, emu, t
        self.tx: list[tuple[float, str, object]] = []   # what the emulator received
        self._p = FrameParser(None)

    def pump(self) -> None:
        out = self.conn.tick(self.t)
        if out:
            for body in self._p.feed(out):
                c = decode_command(body)
                self.tx.append((self.t, c.name, c.arg))
            self.emu.feed(out, self.t)
        back = self.emu.step(self.t)
        if back:
            self.conn.feed(back, self.t)

    def run_until(self, cond, seconds: float, each=None) -> bool:
        end = self.t + seconds
        while self.t < end:
            self.t = round(self.t + DT, 9)
            if each is not None:
                each(self)
            self.pump()
            if cond():
                return True
        return cond()


def _connected(**cfg) -> Lockstep:
    emu = ArcosEmulator("p3dx-sh")
    conn = Connection(ConnectionConfig(resend_in_tick=False, **cfg))
    ls = Lockstep(conn, emu)
    conn.start(ls.t)
    ls.pump()
    assert ls.run_until(lambda: conn.connected, 3.0)
    conn.enable(ls.t)
    assert ls.run_until(lambda: conn.motors_enabled, 1.0)
    return ls


def test_deadman_owner_stalls_at_500_mm_s():
    """§9 #13: the owner's loop stalls while driving at 500 mm/s; the driver (no keep-alive
    thread) sends the zero command <= 0.5 s later and the emulator's velocity setpoint is 0
    <= 0.6 s later; the robot then decelerates to rest and stays there."""
    ls = _connected()
    conn, emu = ls.conn, ls.emu
    assert ls.run_until(lambda: abs(emu.truth.v_mps - 0.5) < 1e-9, 4.0,
                        each=lambda s: conn.command(0.5, 0.0, s.t))
    t_stall = ls.t                                   # last owner call was in this step
    n_before = len(ls.tx)
    ls.run_until(lambda: False, 0.6)
    after = [(t, n, a) for t, n, a in ls.tx[n_before:] if n in ("VEL", "RVEL", "VEL2")]
    assert [(n, a) for _, n, a in after] == [("VEL", 0), ("RVEL", 0)]
    assert after[0][0] - t_stall <= 0.5 + 1e-9
    assert emu._v_tgt == 0.0 and emu._w_tgt == 0.0   # setpoint zero within 0.6 s
    assert any(isinstance(e, LeaseExpired) for e in conn.events())
    v = [emu.truth.v_mps]
    assert ls.run_until(lambda: emu.truth.v_mps == 0.0, 2.5, each=lambda s: v.append(emu.truth.v_mps))
    assert all(b <= a + 1e-12 for a, b in zip(v, v[1:]))        # monotone ramp down
    ls.run_until(lambda: False, 3.0)                              # past the watchdog: still at rest
    assert emu.truth.v_mps == 0.0
    assert not [n for _, n, _ in ls.tx[n_before + 2:] if n in ("VEL", "RVEL", "VEL2")]


def test_configurable_deadman_stops_within_0_6_s():
    """§9 #13/#16: with a shorter lease and the maximum decel the robot itself is at rest
    <= 0.6 s after the owner stalls at 500 mm/s."""
    ls = _connected(lease_s=0.25, decel_mps2=2.0)
    conn, emu = ls.conn, ls.emu
    assert ("SETA", -2000) in [(n, a) for _, n, a in ls.tx]
    assert ls.run_until(lambda: abs(emu.truth.v_mps - 0.5) < 1e-9, 4.0,
                        each=lambda s: conn.command(0.5, 0.0, s.t))
    t_stall = ls.t
    assert ls.run_until(lambda: emu.truth.v_mps == 0.0, 0.6)
    assert ls.t - t_stall <= 0.6 + 1e-9


def test_limits_echo_the_emulator_config():
    """§5.3 / §8.4: fields 25-28 and 32-33 of the emulator's CONFIG are echoed as
    SETV, SETA +/-, SETRV, SETRA +/- (decel always sent as a negative argument, §9 #10)."""
    ls = _connected()
    setup = [(n, a) for _, n, a in ls.tx if n in ("SETV", "SETA", "SETRV", "SETRA")]
    cfg = ls.emu.config_values
    assert setup == [("SETV", cfg["transvelmax"]), ("SETA", cfg["transaccel"]), ("SETA", -cfg["transdecel"]),
                     ("SETRV", cfg["rotvelmax"]), ("SETRA", cfg["rotaccel"]), ("SETRA", -cfg["rotdecel"])]
    assert ls.conn.limits.v_mps == pytest.approx(cfg["transvelmax"] / 1000)
