"""Odometry: 15-bit unwrap over many wraps, heading in 4096 units, start frame, SETO, gates."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings, strategies as st

from p2os.codec import Sip
from p2os.models import load_model
from p2os.odometry import OdometryTracker, wrap_pi


def _sip(x_units: int, y_units: int, th_units: int, **kw) -> Sip:
    kw.setdefault("battery", 125)
    return Sip(xpos=x_units & 0x7FFF, ypos=y_units & 0x7FFF, thpos=th_units % 4096, **kw)


def _simulate(subtype: str, seed: int, length_m: float, speed_mps: float = 2.0, dt: float = 0.1):
    """Random smooth path; yields (t, truth_x_m, truth_y_m, truth_th, Sip) as a robot would
    report it (counters rounded from the exact truth)."""
    model = load_model(subtype)
    conv = model.dist_conv_mm_per_unit
    rng = random.Random(seed)
    x = y = th = 0.0
    t = 0.0
    travelled = 0.0
    w = 0.0
    while travelled < length_m:
        if rng.random() < 0.05:
            w = rng.uniform(-1.5, 1.5)
        v = speed_mps * rng.uniform(0.5, 1.0)
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        travelled += v * dt
        t += dt
        yield t, x, y, th, _sip(round(x * 1000 / conv), round(y * 1000 / conv),
                                round(th * 4096 / (2 * math.pi)), lvel=int(v * 1000), rvel=int(v * 1000))


@pytest.mark.parametrize("subtype,conv", [("p3dx-sh", 1.0), ("p3dx", 0.485)])
def test_unwrap_over_100_wraps_matches_truth(subtype, conv):
    model = load_model(subtype)
    assert model.dist_conv_mm_per_unit == conv
    wrap_m = 32768 * conv / 1000.0
    trk = OdometryTracker(model)
    n = 0
    # a straight run along +x guarantees >= 100 x wraps; the random path adds y/heading wraps
    length = 101 * wrap_m
    t = 0.0
    x_m = 0.0
    trk.update(_sip(0, 0, 0), t)
    while x_m < length:
        x_m += 0.2
        t += 0.1
        od = trk.update(_sip(round(x_m * 1000 / conv), 0, 0, lvel=2000, rvel=2000), t)
        n += 1
        assert not od.implausible
    assert od.ticks_x * conv / 1000.0 >= 100 * wrap_m
    assert od.x_m == pytest.approx(x_m, abs=conv / 1000.0)
    assert abs(od.y_m) < 1e-9
    # random path: at most one counter unit of error per axis at every SIP
    trk = OdometryTracker(model)
    trk.update(_sip(0, 0, 0), 0.0)
    for t, tx, ty, tth, sip in _simulate(subtype, seed=7, length_m=5 * wrap_m):
        od = trk.update(sip, t)
        assert abs(od.x_m - tx) <= conv / 1000.0
        assert abs(od.y_m - ty) <= conv / 1000.0
        assert abs(wrap_pi(od.theta_rad - tth)) <= 2 * math.pi / 4096
        assert not od.implausible


def test_ten_turns_is_3600_degrees():
    trk = OdometryTracker(load_model("p3dx-sh"))
    trk.update(_sip(0, 0, 0), 0.0)
    for i in range(400):   # 10 turns in steps of 102.4 units
        units = round((i + 1) * 40960 / 400)
        od = trk.update(_sip(0, 0, units, rotvel=3000), i * 0.1 + 0.1)
    assert od.ticks_th == 40960
    assert od.ticks_th * 2 * math.pi / 4096 == pytest.approx(20 * math.pi)
    assert abs(wrap_pi(od.theta_rad)) < 1e-9


def test_signed_thpos_and_bit15_do_not_jump():
    trk = OdometryTracker(load_model("p3dx-sh"))
    trk.update(Sip(xpos=0x7FFF, ypos=0, thpos=2047), 0.0)
    od = trk.update(Sip(xpos=0x8000, ypos=0, thpos=-2048), 0.1)   # bit 15 set, signed heading
    assert (od.ticks_x, od.ticks_y, od.ticks_th) == (1, 0, 1)
    assert od.theta_rad == pytest.approx(2 * math.pi / 4096)
    assert math.hypot(od.x_m, od.y_m) == pytest.approx(0.001)


def test_pose_starts_at_origin_in_start_frame():
    model = load_model("p3dx-sh")
    trk = OdometryTracker(model)
    # robot counters already at (5000, 7000) and heading 90 deg: we start at (0, 0, 0) and
    # driving "forward" (counter +y) is +x for us
    od = trk.update(_sip(5000, 7000, 1024), 0.0)
    assert (od.x_m, od.y_m, od.theta_rad) == (0.0, 0.0, 0.0)
    od = trk.update(_sip(5000, 7100, 1024), 0.1)
    assert od.x_m == pytest.approx(0.1)
    assert od.y_m == pytest.approx(0.0, abs=1e-12)
    trk.reset(1.0, 2.0, math.pi / 2)
    od = trk.update(_sip(5000, 7100, 1024), 0.2)
    assert (od.x_m, od.y_m, od.theta_rad) == pytest.approx((1.0, 2.0, math.pi / 2))
    od = trk.update(_sip(5000, 7200, 1024), 0.3)
    assert (od.x_m, od.y_m) == pytest.approx((1.0, 2.1))


def test_seto_rebases_on_zeroed_counters_not_on_in_flight_sips():
    trk = OdometryTracker(load_model("p3dx-sh"))
    trk.update(_sip(10000, 0, 0), 0.0)
    trk.update(_sip(10100, 0, 0), 0.1)
    trk.expect_zeroed_counters(0.15)
    od = trk.update(_sip(10200, 0, 0), 0.2)     # in flight before the robot applied SETO
    assert (od.x_m, od.y_m) == (0.0, 0.0)
    od = trk.update(_sip(30, 0, 0), 0.3)        # zeroed and moved 30 mm since
    assert od.x_m == pytest.approx(0.030)
    od = trk.update(_sip(130, 0, 0), 0.4)
    assert od.x_m == pytest.approx(0.130)
    assert not od.implausible


def test_corrupt_sip_is_flagged_and_undone_by_the_next():
    trk = OdometryTracker(load_model("p3dx"))
    trk.update(_sip(1000, 1000, 0), 0.0)
    bad = trk.update(_sip(1000 + 4096, 1000, 0), 0.1)           # a 2-bit error that passed the checksum
    assert any("position jump" in r for r in bad.implausible)
    good = trk.update(_sip(1010, 1000, 0), 0.2)
    assert good.x_m == pytest.approx(10 * 0.485 / 1000)
    # heading, velocity, battery gates
    od = trk.update(_sip(1010, 1000, 1500), 0.3)
    assert any("heading jump" in r for r in od.implausible)
    od = trk.update(_sip(1010, 1000, 1500, lvel=9000, rvel=9000), 0.4)
    assert any("velocity" in r for r in od.implausible)
    od = trk.update(_sip(1010, 1000, 1500, battery=40), 0.5)
    assert any("battery" in r for r in od.implausible)


def test_si_fields_and_raw_counters():
    trk = OdometryTracker(load_model("p3dx-sh"))
    od = trk.update(_sip(123, 456, 789, lvel=100, rvel=300, flags=0b100001, battery=120, batteryx10=131,
                         rotvel=573, sonars=((3, 1500),)), 1.5)
    assert od.stamp_s == 1.5
    assert od.v_mps == pytest.approx(0.2)
    assert od.omega_radps == pytest.approx(math.radians(57.3))
    assert od.battery_v == pytest.approx(13.1)
    assert od.motors_enabled and od.estop
    assert (od.raw_xpos, od.raw_ypos, od.raw_thpos, od.raw_lvel, od.raw_rvel) == (123, 456, 789, 100, 300)
    assert od.sonars == ((3, 1.5),)
    with pytest.raises(Exception):
        od.x_m = 1.0  # frozen
    od2 = trk.update(_sip(123, 456, 789, lvel=100, rvel=300), 1.6)   # no ROTVEL: (R-L)/2*DiffConv
    assert od2.omega_radps == pytest.approx(100 * 0.0056)


@settings(max_examples=40, deadline=None)
@given(subtype=st.sampled_from(["p3dx-sh", "p3dx"]),
       steps=st.lists(st.tuples(st.integers(-450, 450), st.integers(-450, 450), st.integers(-569, 569)),
                      min_size=1, max_size=200),
       start=st.tuples(st.integers(0, 32767), st.integers(0, 32767), st.integers(0, 4095)))
def test_property_unwrap_equals_sum_of_deltas(subtype, steps, start):
    """Any per-SIP motion within the gates (2.2 m/s, 500 deg/s) unwraps exactly."""
    model = load_model(subtype)
    trk = OdometryTracker(model)
    x, y, th = start
    trk.update(_sip(x, y, th), 0.0)
    sx = sy = sth = 0
    for i, (dx, dy, dth) in enumerate(steps):
        x, y, th = x + dx, y + dy, th + dth
        sx, sy, sth = sx + dx, sy + dy, sth + dth
        od = trk.update(_sip(x, y, th), 0.1 * (i + 1))
    assert (od.ticks_x, od.ticks_y, od.ticks_th) == (sx, sy, sth)
