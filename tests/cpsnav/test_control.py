"""SMC: docs/paper.md §7.4 (initial values, the paper law's steady errors) and §7.5 (law R)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.analysis import SMC_CASES, simulate_smc, smc_study
from cpsnav.control import SlidingModeController, integrate_unicycle, smc_law, tracking_error, wrap_angle
from cpsnav.errors import ConfigError
from cpsnav.params import ControlParams

Q0 = (3.0, -3.0, -1.0)


def test_initial_error_and_surfaces():
    e = tracking_error(*Q0, 0.0, 0.0, 0.0)
    assert e == pytest.approx((4.145320, 0.903506, -1.0), abs=1e-6)
    _, _, s1, s2 = smc_law(*e, 0.0, 0.0, "paper", 5.0, 2.0)
    assert (s1, s2) == pytest.approx((3.241814, -4.241814), abs=1e-6)


@pytest.mark.parametrize("case,vc,wc", [("setpoint", -15.07822, 1.99917), ("circle", -19.52571, 2.76077)])
def test_paper_law_at_t0(case, vc, wc):
    e = tracking_error(*Q0, 0.0, 0.0, 0.0)
    vd, wd = SMC_CASES[case](0.0)
    v, w, _, _ = smc_law(*e, vd, wd, "paper", 5.0, 2.0)
    assert (v, w) == pytest.approx((vc, wc), abs=1e-4)


@pytest.fixture(scope="module")
def paper_runs():
    return {c: simulate_smc(c, "paper", h=1e-3) for c in SMC_CASES}


@pytest.fixture(scope="module")
def r_runs():
    return {c: simulate_smc(c, "R", h=1e-3) for c in SMC_CASES}


def test_s1_closed_form(paper_runs):
    s = paper_runs["circle"]["series"]
    for t, want in [(0.25, 2.008457), (0.5, 0.915094), (1.0, 0.085941), (2.0, 0.000580)]:
        i = int(np.argmin(np.abs(s["t"] - t)))
        assert s["t"][i] == pytest.approx(t)
        assert s["s1"][i] == pytest.approx(want, abs=1e-5)
        assert want == pytest.approx(math.asinh(math.sinh(3.241814) * math.exp(-5 * t)), abs=1e-6)


@pytest.mark.parametrize("case,want,tol", [("setpoint", (-0.913, -0.913, 0.0), 0.05), ("line", (-0.798, -0.798, 0.0), 0.05),
                                           ("circle", (-0.2390, -0.2390, -0.1198), 0.002),
                                           ("random", (-0.239, -0.239, 0.115), 0.02), ("random-b", (2.603, 2.603, 0.349), 0.05)])
def test_paper_law_steady_errors(paper_runs, case, want, tol):
    r = paper_runs[case]
    assert r["final_error"] == pytest.approx(want, abs=tol)
    assert r["t_converge_s"] is None


def test_paper_law_circle_equilibrium_closed_form(paper_runs):
    te = math.atanh((math.tanh(1) - 1) / 2)
    assert te == pytest.approx(-0.119772, abs=1e-6)
    assert paper_runs["circle"]["final_error"] == pytest.approx((2 * math.sin(te), 2 * math.sin(te), te), abs=2e-3)


@pytest.mark.parametrize("case,vmax", [("setpoint", 15.08), ("line", 15.68), ("circle", 19.53)])
def test_paper_law_peak_speed(paper_runs, case, vmax):
    assert paper_runs[case]["max_abs_v"] == pytest.approx(vmax, abs=0.05)


def test_paper_law_diverges_on_right_turn():
    r = simulate_smc(lambda t: (0.3, -0.1), "paper", q0=(0, 0, 0), t_end=60.0, h=5e-3, record_dt=0.1)
    xe, ye, _ = r["final_error"]
    assert xe > 10 and ye > 10


@pytest.mark.parametrize("case,tconv", [("line", 4.61), ("circle", 3.31), ("random", 3.44), ("random-b", 3.63)])
def test_law_r_converges(r_runs, case, tconv):
    r = r_runs[case]
    assert np.linalg.norm(r["final_error"]) < 1e-3
    assert r["t_converge_s"] == pytest.approx(tconv, abs=0.5)


def test_law_r_setpoint_documented_non_convergence(r_runs):
    assert r_runs["setpoint"]["final_error"] == pytest.approx((-0.634, -0.634, 0.565), abs=0.05)


@pytest.mark.parametrize("case,limit,tconv", [("line", 1e-3, 9.9), ("circle", 1e-3, 9.1), ("random", 3e-3, 9.2)])
def test_law_r_p3dx(case, limit, tconv):
    r = smc_study(case, "R", "p3dx")
    assert r["final_position_error_m"] < limit
    assert r["t_converge_s"] == pytest.approx(tconv, abs=1.0)
    assert r["max_abs_v"] <= 1.2 + 1e-12 and r["max_abs_omega"] <= math.radians(300) + 1e-12


# ---------------------------------------------------------------- controller class


def test_controller_saturates_and_reports():
    c = SlidingModeController(ControlParams(law="paper", k1_mps=5, k2_radps=2, v_max_mps=1.2))
    c.reset(*Q0, ref=(0.0, 0.0, 0.0))
    out = c.step(*Q0, 0.0, 0.0, 0.05)
    assert out.v_c_mps == -1.2 and out.saturated
    assert out.omega_c_radps == pytest.approx(1.99917, abs=1e-4)
    assert (out.xe_m, out.ye_m, out.theta_e_rad) == pytest.approx((4.145320, 0.903506, -1.0), abs=1e-6)


def test_controller_reference_integration_and_zero_error():
    c = SlidingModeController(ControlParams(law="R"))
    c.reset(0.0, 0.0, 0.0)
    x, y, th = 0.0, 0.0, 0.0
    for _ in range(40):  # robot exactly on the reference -> commands equal the reference
        out = c.step(x, y, th, 0.3, 0.15, 0.05)
        assert out.v_c_mps == pytest.approx(0.3, abs=1e-9) and out.omega_c_radps == pytest.approx(0.15, abs=1e-9)
        x, y, th = integrate_unicycle(x, y, th, 0.3, 0.15, 0.05)
    assert c.reference == pytest.approx((x, y, th), abs=1e-12)
    r = 0.3 / 0.15
    assert (x, y) == pytest.approx((r * math.sin(0.3), r * (1 - math.cos(0.3))), abs=1e-12)


def test_controller_unwraps_heading_for_paper_law():
    c = SlidingModeController(ControlParams(law="paper"))
    c.reset(0.0, 0.0, math.pi - 0.01)
    a = c.step(0.0, 0.0, math.pi - 0.01, 0.0, 0.0, 0.0)
    b = c.step(0.0, 0.0, -math.pi + 0.01, 0.0, 0.0, 0.0)  # odometry wrapped; heading moved +0.02
    assert b.theta_e_rad == pytest.approx(0.02, abs=1e-12) and a.theta_e_rad == 0.0


def test_controller_rejects_nonfinite():
    c = SlidingModeController()
    with pytest.raises(ValueError):
        c.step(float("nan"), 0, 0, 0.1, 0, 0.05)
    with pytest.raises(ValueError):
        c.step(0, 0, 0, 0.1, 0, -1)


def test_wrap_and_params():
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    with pytest.raises(ConfigError, match="law"):
        ControlParams.from_mapping({"law": "S"})
    with pytest.raises(ConfigError, match="v_max_mps"):
        ControlParams.from_mapping({"v_max_mps": 0})
