"""Audit of docs/paper.md §7 against the code: the vectors the other test files check only partly.

- §7.4/§7.5 SMC rows under the exact §7.1 scheme (RK4, h = 5e-4 s; the other files use 1e-3);
  s1(t) closed form for every case, not only the circle; the closed-form case-3 equilibrium.
- §7.4 ZOH band ("ZOH 1–10 ms: −0.876 to −0.962") on the discrete
  :class:`SlidingModeController` with an exact unicycle step per sample.
- §7.2 µ_tri(2.0 m) on the pure-triangle shape; §7.1 column centres and the 314.9 px norm.
- §7.6 the 1e5-packet statistics for GilbertElliott.for_target too, on further seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpsnav.analysis import SMC_CASES, WallGeometry, simulate_smc
from cpsnav.channel import GilbertElliott
from cpsnav.control import SlidingModeController, integrate_unicycle
from cpsnav.fuzzy import memberships
from cpsnav.guidance import column_x_px
from cpsnav.params import ControlParams, FuzzyParams

Q0 = (3.0, -3.0, -1.0)
H = 5e-4  # §7.1: RK4 step


# ---------------------------------------------------------------- §7.4 / §7.5 at h = 5e-4


@pytest.fixture(scope="module")
def paper_runs():
    return {c: simulate_smc(c, "paper", h=H) for c in SMC_CASES}


@pytest.fixture(scope="module")
def r_runs():
    return {c: simulate_smc(c, "R", h=H) for c in SMC_CASES}


def test_runs_use_the_stated_scheme(paper_runs):
    r = paper_runs["setpoint"]
    assert r["h"] == H and r["t_end"] == 15.0 and r["q0"] == list(Q0) and not r["saturated"]
    assert r["t_end_reached"] == pytest.approx(15.0)


S1_T = [(0.25, 2.008457), (0.5, 0.915094), (1.0, 0.085941), (2.0, 0.000580)]


@pytest.mark.parametrize("case", list(SMC_CASES))
def test_s1_closed_form_every_case(paper_runs, case):
    s = paper_runs[case]["series"]
    assert s["s1"][0] == pytest.approx(3.241814, abs=1e-6)
    for t, want in S1_T:
        assert want == pytest.approx(math.asinh(math.sinh(3.241814) * math.exp(-5 * t)), abs=1e-6)
        i = int(np.argmin(np.abs(s["t"] - t)))
        assert s["t"][i] == pytest.approx(t, abs=1e-9)
        assert s["s1"][i] == pytest.approx(want, abs=1e-5)


@pytest.mark.parametrize("case,want,tol", [
    ("setpoint", (-0.913, -0.913, 0.0), 0.05),
    ("line", (-0.798, -0.798, 0.0), 0.05),
    ("circle", (-0.2390, -0.2390, -0.1198), 0.002),
    ("random", (-0.239, -0.239, 0.115), 0.02),
    ("random-b", (2.603, 2.603, 0.349), 0.05),
])
def test_v0_final_error(paper_runs, case, want, tol):
    assert paper_runs[case]["final_error"] == pytest.approx(want, abs=tol)


def test_v0_circle_equilibrium_closed_form_numbers(paper_runs):
    te = math.atanh((math.tanh(1.0) - 1.0) / 2.0)
    ye = 2.0 * math.sin(te)
    assert te == pytest.approx(-0.119772, abs=1e-6)
    assert ye == pytest.approx(-0.238972, abs=1e-6)
    assert paper_runs["circle"]["final_error"] == pytest.approx((ye, ye, te), abs=0.002)


@pytest.mark.parametrize("case,vmax", [("setpoint", 15.08), ("line", 15.68), ("circle", 19.53)])
def test_v0_peak_speed(paper_runs, case, vmax):
    assert paper_runs[case]["max_abs_v"] == pytest.approx(vmax, abs=0.05)


@pytest.mark.parametrize("case,tconv", [("line", 4.61), ("circle", 3.31), ("random", 3.44), ("random-b", 3.63)])
def test_r_converges(r_runs, case, tconv):
    r = r_runs[case]
    assert float(np.linalg.norm(r["final_error"])) < 1e-3
    assert r["t_converge_s"] == pytest.approx(tconv, abs=0.5)


def test_r_setpoint_non_convergence(r_runs):
    assert r_runs["setpoint"]["final_error"] == pytest.approx((-0.634, -0.634, 0.565), abs=0.05)


# ---------------------------------------------------------------- §7.4 ZOH tolerances


def _zoh_paper_run(ts: float, case: str = "setpoint", t_end: float = 15.0):
    """Discrete paper-law controller, unsaturated, ω_c in v_c, robot stepped exactly per sample."""
    ctl = SlidingModeController(ControlParams.paper_gains("paper"))
    ctl.reset(*Q0, ref=(0.0, 0.0, 0.0))
    x, y, th = Q0
    f = SMC_CASES[case]
    n = int(round(t_end / ts))
    ts_rec, s1_rec, out = [], [], None
    for k in range(n + 1):
        vd, wd = f(k * ts)
        out = ctl.step(x, y, th, vd, wd, ts)
        ts_rec.append(k * ts)
        s1_rec.append(out.s1)
        if k == n:
            break
        x, y, th = integrate_unicycle(x, y, th, out.v_c_mps, out.omega_c_radps, ts)
    return np.array(ts_rec), np.array(s1_rec), (out.xe_m, out.ye_m, out.theta_e_rad)


@pytest.mark.parametrize("ts", [0.001, 0.005, 0.01])
def test_v0_setpoint_zoh_band(ts):
    _, _, (xe, ye, te) = _zoh_paper_run(ts)
    assert -0.962 - 1e-3 <= xe <= -0.876 + 1e-3
    assert -0.962 - 1e-3 <= ye <= -0.876 + 1e-3
    assert te == pytest.approx(0.0, abs=0.05)


# ---------------------------------------------------------------- §7.2 / §7.1 small items


def test_mu_tri_at_2m_pure_triangles():
    assert memberships(2.0, FuzzyParams(shape="triangles")) == pytest.approx((0.0, 0.333333, 0.666667), abs=1e-6)
    assert memberships(2.0) == pytest.approx((0.0, 0.333333, 0.666667), abs=1e-6)


def test_raycast_columns_and_normaliser():
    j = np.arange(630)
    assert np.array_equal(column_x_px(630), 315.0 - j - 0.5)
    assert WallGeometry().half_width_px == pytest.approx(314.9, abs=0.05)


# ---------------------------------------------------------------- §7.6


@pytest.mark.parametrize("loss,burst,tol", [(0.10, 5, 0.01), (0.30, 5, 0.01), (0.10, 20, 0.03), (0.30, 20, 0.03)])
@pytest.mark.parametrize("seed", [1, 2])
def test_ge_for_target_1e5_packets(loss, burst, tol, seed):
    ch = GilbertElliott.for_target(loss, burst, seed=seed)
    assert ch.p / (ch.p + ch.r) == pytest.approx(loss, abs=1e-12) and ch.mean_loss == pytest.approx(loss)
    assert ch.mean_burst == pytest.approx(burst)
    n = 100_000
    lost = ~np.fromiter((ch.deliver() for _ in range(n)), bool, n)
    assert lost.mean() == pytest.approx(loss, abs=tol)
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert runs.mean() == pytest.approx(burst, rel=0.10)


@pytest.mark.parametrize("p,r,loss", [(0.0222, 0.2, 0.10), (0.0857, 0.2, 0.30)])
def test_ge_printed_parameters(p, r, loss):
    ch = GilbertElliott(p, r)
    assert ch.mean_loss == pytest.approx(p / (p + r)) and ch.mean_loss == pytest.approx(loss, abs=1e-3)
    assert ch.mean_burst == pytest.approx(1 / r)
