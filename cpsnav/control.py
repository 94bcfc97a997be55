"""The paper's sliding-mode tracking controller (Sec. V) as printed (`paper`) and corrected (`R`).

Conventions (docs/paper.md §2, §3.4): error convention "P", (xe, ye) = R(θ)·(x − xd, y − yd),
θe = θ − θd (third row of the transform 0 0 1); ω positive counter-clockwise.

- (19) reference: ẋd = vd cos θd, ẏd = vd sin θd, θ̇d = ω_d;
- (22) surfaces s1 = xe − ye, s2 = −xe + ye + θe (`paper`) or
  s2 = −xe + ye + θe + atan(λ·ye) with θe wrapped into (−π, π] (`R`);
- (30) ω_c = ω_slide − k2·tanh(s2) with ω_slide = ω_d·tanh(ω_d) (`paper`) or ω_d (`R`), computed
  first; v_c = −ω·(xe + ye) + vd·cos θe + vd·sin θe − k1·tanh(s1) with ω = ω_c (default) or
  the measured ω (``omega_in_v="measured"``);
- finally |v_c| <= v_max and |ω_c| <= ω_max (each clipped on its own).

:func:`smc_law` is the pure continuous-time law (used by the analysis' RK4 simulations);
:class:`SlidingModeController` is the discrete-time block for the loop: it holds the reference
pose, integrates (19) exactly over each step with the (v_d, ω_d) of that step (zero-order hold)
and unwraps the odometry heading so that the un-wrapped `paper` law sees a continuous θ.

The `paper` law does not converge (docs/paper.md §1): keep it for reproduction; use `R` on the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cpsnav.params import ControlParams

__all__ = [
    "wrap_angle",
    "tracking_error",
    "smc_law",
    "integrate_unicycle",
    "ControlOutput",
    "SlidingModeController",
]

_TWO_PI = 2.0 * math.pi


def wrap_angle(a: float) -> float:
    """Wrap into (−π, π]."""
    w = math.remainder(a, _TWO_PI)  # [−π, π]
    return math.pi if w == -math.pi else w


def tracking_error(x: float, y: float, theta: float, xd: float, yd: float, thetad: float) -> tuple[float, float, float]:
    """(xe, ye, θe) in the P convention: R(θ)·(q − qd) with the third row (0 0 1); θe unwrapped."""
    dx = x - xd
    dy = y - yd
    c = math.cos(theta)
    s = math.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy, theta - thetad


def smc_law(xe: float, ye: float, theta_e: float, vd: float, wd: float, law: str, k1: float, k2: float,
            lam: float = 1.0, omega_for_v: float | None = None) -> tuple[float, float, float, float]:
    """Unsaturated (v_c, ω_c, s1, s2) of law (30) (`paper`) or variant `R`."""
    if law == "R":
        te = wrap_angle(theta_e)
        s1 = xe - ye
        s2 = -xe + ye + te + math.atan(lam * ye)
        wc = wd - k2 * math.tanh(s2)
    elif law == "paper":
        te = theta_e
        s1 = xe - ye
        s2 = -xe + ye + te
        wc = wd * math.tanh(wd) - k2 * math.tanh(s2)
    else:
        raise ValueError(f"unknown control law {law!r} (known: paper, R)")
    w = wc if omega_for_v is None else omega_for_v
    vc = -w * (xe + ye) + vd * math.cos(te) + vd * math.sin(te) - k1 * math.tanh(s1)
    return vc, wc, s1, s2


def integrate_unicycle(x: float, y: float, theta: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """Exact solution of (1)/(19) over ``dt`` with constant (v, ω)."""
    if abs(w * dt) < 1e-9:
        th_mid = theta + 0.5 * w * dt
        return x + v * dt * math.cos(th_mid), y + v * dt * math.sin(th_mid), theta + w * dt
    th1 = theta + w * dt
    r = v / w
    return x + r * (math.sin(th1) - math.sin(theta)), y - r * (math.cos(th1) - math.cos(theta)), th1


@dataclass(frozen=True)
class ControlOutput:
    """One controller step: the saturated commands and the quantities behind them."""

    v_c_mps: float
    omega_c_radps: float
    xe_m: float
    ye_m: float
    theta_e_rad: float
    s1: float
    s2: float
    saturated: bool
    xd_m: float       # reference pose used for this step (before it is advanced)
    yd_m: float
    thetad_rad: float


class SlidingModeController:
    """Discrete-time SMC at the loop rate.

    ``reset(x, y, theta, ref=None)`` starts the reference at ``ref`` (xd, yd, θd) or, by default, at
    the robot's pose. ``step(x, y, theta, v_d, omega_d, dt, omega_meas=None)`` computes the
    commands against the current reference and then advances the reference by ``dt`` with
    (v_d, ω_d). Inputs must be finite; outputs are finite and within the limits.
    """

    def __init__(self, params: ControlParams | None = None):
        self.params = params or ControlParams()
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, theta: float, ref: tuple[float, float, float] | None = None) -> None:
        _check_finite(x=x, y=y, theta=theta)
        self._theta_unwrapped = float(theta)
        self._theta_raw = float(theta)
        if ref is None:
            ref = (x, y, theta)
        _check_finite(xd=ref[0], yd=ref[1], thetad=ref[2])
        self._ref = (float(ref[0]), float(ref[1]), float(ref[2]))

    @property
    def reference(self) -> tuple[float, float, float]:
        """(xd, yd, θd) that the next step will track (θd is not wrapped)."""
        return self._ref

    def _unwrap(self, theta: float) -> float:
        self._theta_unwrapped += wrap_angle(theta - self._theta_raw)
        self._theta_raw = theta
        return self._theta_unwrapped

    def step(self, x: float, y: float, theta: float, v_d: float, omega_d: float, dt: float,
             omega_meas: float | None = None) -> ControlOutput:
        _check_finite(x=x, y=y, theta=theta, v_d=v_d, omega_d=omega_d, dt=dt)
        if dt < 0:
            raise ValueError(f"controller: dt must be >= 0, got {dt}")
        p = self.params
        th = self._unwrap(float(theta))
        xd, yd, thd = self._ref
        xe, ye, te = tracking_error(x, y, th, xd, yd, thd)
        w_for_v = None
        if p.omega_in_v == "measured" and omega_meas is not None:
            _check_finite(omega_meas=omega_meas)
            w_for_v = float(omega_meas)
        vc, wc, s1, s2 = smc_law(xe, ye, te, v_d, omega_d, p.law, p.k1_mps, p.k2_radps, p.lambda_per_m, w_for_v)
        if not (math.isfinite(vc) and math.isfinite(wc)):  # only with absurd inputs; stay safe
            vc, wc = 0.0, 0.0
        v_sat = max(-p.v_max_mps, min(p.v_max_mps, vc))
        w_sat = max(-p.omega_max_radps, min(p.omega_max_radps, wc))
        out = ControlOutput(v_sat, w_sat, xe, ye, wrap_angle(te) if p.law == "R" else te, s1, s2,
                            v_sat != vc or w_sat != wc, xd, yd, thd)
        self._ref = integrate_unicycle(xd, yd, thd, float(v_d), float(omega_d), float(dt))
        return out


def _check_finite(**vals: float) -> None:
    for k, v in vals.items():
        if not math.isfinite(v):
            raise ValueError(f"controller: {k} must be finite, got {v!r}")
