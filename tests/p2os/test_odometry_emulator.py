"""Odometry over >= 100 counter wraps equals the emulated ARCOS's truth, on both subtypes
(driver core and emulator core in lockstep on one simulated clock)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("hil")
try:
    from hil.emulator import ArcosEmulator
except Exception as exc:  # pragma: no cover - emulator written concurrently
    pytest.skip(f"hil emulator not importable: {exc}", allow_module_level=True)

from p2os.connection import Connection, ConnectionConfig, State
from p2os.odometry import wrap_pi


def _lockstep(conn, emu, t, t_end, dt, owner=None, check=None):
    while t < t_end - 1e-9:
        if owner is not None:
            owner(t)
        emu.feed(conn.tick(t), t)
        conn.feed(emu.step(t), t)
        if check is not None:
            check(emu.pop_truth_log())
        t = round(t + dt, 6)
    return t


@pytest.mark.parametrize("subtype", ["p3dx-sh", "p3dx"])
def test_odometry_over_100_wraps_equals_emulator_truth(subtype):
    emu = ArcosEmulator(subtype, config_overrides={"transvelmax": 2200, "transveltop": 2200})
    conv_m = emu.model.dist_conv_mm_per_unit / 1000.0
    wrap_m = 32768 * conv_m
    conn = Connection(ConnectionConfig())
    conn.start(0.0)
    t = _lockstep(conn, emu, 0.0, 1.0, 0.01)
    assert conn.state is State.READY and conn.limits.v_mps == pytest.approx(2.2)
    conn.enable(t)
    t = _lockstep(conn, emu, t, t + 0.3, 0.01)
    assert conn.motors_enabled
    emu.pop_truth_log()
    worst = [0.0, 0.0, 0.0]
    checked = [0]

    def check(truths):
        od = conn.odometry
        for tr in truths:
            # compare at the SIP this truth snapshot was sent with
            if (tr.xpos, tr.ypos, tr.thpos) == (od.raw_xpos & 0x7FFF, od.raw_ypos & 0x7FFF, od.raw_thpos % 4096):
                worst[0] = max(worst[0], abs(od.x_m - tr.odo_x_m))
                worst[1] = max(worst[1], abs(od.y_m - tr.odo_y_m))
                worst[2] = max(worst[2], abs(wrap_pi(od.theta_rad - tr.odo_theta_rad)))
                checked[0] += 1

    # turn to 45 deg so that both x and y wrap (51 times each: >= 100 wraps), then drive
    # straight at 2.2 m/s, renewing the lease
    t = _lockstep(conn, emu, t, t + 1.5, 0.1, owner=lambda now: conn.command(0.0, math.radians(30), now), check=check)
    distance = 51 * wrap_m * math.sqrt(2)
    seconds = distance / 2.2 + 5
    t = _lockstep(conn, emu, t, t + seconds, 0.1, owner=lambda now: conn.command(2.2, 0.0, now), check=check)
    conn.stop(t)
    t = _lockstep(conn, emu, t, t + 10.0, 0.1, check=check)
    od = conn.odometry
    tr = emu.truth
    wraps = (abs(od.ticks_x) + abs(od.ticks_y)) * conv_m / wrap_m
    assert wraps >= 100 and min(abs(od.ticks_x), abs(od.ticks_y)) * conv_m >= 50 * wrap_m
    assert checked[0] > 0.9 * seconds * 10
    unit = conv_m
    assert worst[0] <= unit + 1e-9 and worst[1] <= unit + 1e-9, worst
    assert worst[2] <= 2 * math.pi / 4096 + 1e-9
    assert od.x_m == pytest.approx(tr.odo_x_m, abs=unit)
    assert od.y_m == pytest.approx(tr.odo_y_m, abs=unit)
    assert not conn.stats["implausible"]
