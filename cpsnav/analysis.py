"""Reproductions of the paper's analyses (docs/paper.md §6, §7): the infinite wall (Sec. IV, Fig. 11)
and the SMC simulation cases (Sec. VII, Figs. 12-15), plus the P3-DX-feasible variants.

Everything here is pure numpy/math; the ``plot_*`` functions import matplotlib lazily (the
``plot`` extra) and raise :class:`PlotUnavailable` with a one-line message when it is missing.

Wall (§6.2, §7.1): explicit Euler, dt = 0.01 s, x_rel −= v cos θ·dt, y_rel −= v sin θ·dt,
θ += ω_d·dt. Centroid models: ``eq16`` (best reading of (16)), ``eq13`` ((13) with the disparity
depth (9)/(10), numerically), ``raycast`` (630 columns of true z-depth with an optional range
limit, centroid (12)). The ``eq16``/``eq13`` runs use law (2) throughout and stop at θ >= 90°;
ray-cast runs pick (2) when the centre ray hits within R_max, otherwise (3), and run for ``t_max``.

SMC (§6.1, §7.4-7.5): ``paper`` gains run the continuous law on the kinematic model with RK4
(h = 0.5 ms, law re-evaluated at every stage, (19) integrated alongside, unsaturated, ω in v_c =
ω_c); ``p3dx`` gains run the discrete :class:`cpsnav.control.SlidingModeController` at 20 Hz
against a robot with a first-order actuator lag (τ = 0.1 s, 5 RK4 substeps), saturated to the
P3-DX limits, with the measured ω in v_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cpsnav.control import SlidingModeController, smc_law, tracking_error, wrap_angle
from cpsnav.errors import CpsnavError
from cpsnav.guidance import centroid_px, column_x_px, law_facing, law_open
from cpsnav.params import ControlParams

__all__ = [
    "PlotUnavailable",
    "WallGeometry",
    "centroid_eq16",
    "centroid_eq13",
    "centroid_true_continuous",
    "raycast_row",
    "simulate_wall",
    "wall_study",
    "SMC_CASES",
    "P3DX_CASES",
    "simulate_smc",
    "simulate_smc_p3dx",
    "smc_study",
    "convergence_time",
    "plot_wall",
    "plot_smc",
]


class PlotUnavailable(CpsnavError):
    """matplotlib (the `plot` extra) is not installed."""


# =========================================================================== wall


@dataclass(frozen=True)
class WallGeometry:
    """Kinect v1 analysis constants (docs/paper.md §2): f [px], b [m], α [rad], x0 [m]."""

    f_px: float = 580.0
    b_m: float = 0.075
    fov_rad: float = math.radians(57.0)
    x0_m: float = 1.0

    @property
    def half_width_px(self) -> float:
        return self.f_px * math.tan(self.fov_rad / 2.0)  # 314.9


def centroid_eq16(theta: float, x_rel: float, g: WallGeometry = WallGeometry(), variant: str = "base") -> float:
    """Best reading of (16) in px (docs/paper.md §3.3): xc = −F for |θ| < 90° − α/2, else ±(−f ln cos(α/2)).
    ``variant`` "cos2" uses ln cos², "exp" uses e^α in the denominator (other readings, §6.2)."""
    a = g.fov_rad
    lim = math.pi / 2 - a / 2
    lncos = math.log(math.cos(a / 2))
    if variant == "cos2":
        lncos *= 2.0
    if abs(theta) >= lim:
        return math.copysign(-g.f_px * math.log(math.cos(a / 2)), theta)
    L = math.log(math.cos(theta - a / 2) / math.cos(theta + a / 2))
    aa = math.exp(a) if variant == "exp" else a
    F = x_rel * g.x0_m * g.f_px * lncos * L / (0.5 * g.f_px * g.b_m * aa + g.x0_m * x_rel * L)
    return -F


_GL_X, _GL_W = np.polynomial.legendre.leggauss(400)


def _integrate(fun: Callable[[np.ndarray], np.ndarray], a: float, b: float) -> float:
    u = 0.5 * (b - a) * _GL_X + 0.5 * (b + a)
    return float(0.5 * (b - a) * np.dot(_GL_W, fun(u)))


def centroid_eq13(theta: float, x_rel: float, g: WallGeometry = WallGeometry()) -> float:
    """(13) with the disparity depth of (9)/(10), numerically (docs/paper.md §7.1), in px;
    NaN where the model is singular (its denominator reaches 0 inside the field of view)."""
    k = g.x0_m * x_rel / (g.f_px * g.b_m)
    h = g.fov_rad / 2

    def depth(u):
        return g.x0_m / (1.0 + k * np.tan(theta + u))

    uu = np.linspace(-h, h, 2001)
    den = 1.0 + k * np.tan(theta + uu)
    if np.any(den <= 0) or abs(theta) + h >= math.pi / 2:
        return float("nan")
    num = _integrate(lambda u: g.f_px * np.tan(u) * depth(u), -h, h)
    return num / _integrate(depth, -h, h)


def centroid_true_continuous(theta: float, x_rel: float = 1.0, g: WallGeometry = WallGeometry()) -> float:
    """(13) with the true z-depth Z(u) = x_rel·cos u / cos(θ + u) (range unlimited), in px."""
    h = g.fov_rad / 2

    def depth(u):
        return x_rel * np.cos(u) / np.cos(theta + u)

    if abs(theta) + h >= math.pi / 2:
        return float("nan")
    return _integrate(lambda u: g.f_px * np.tan(u) * depth(u), -h, h) / _integrate(depth, -h, h)


def raycast_row(theta: float, x_rel: float, n_cols: int = 630, f_px: float = 580.0,
                r_max: float = math.inf) -> np.ndarray:
    """z-depth per column of a wall at perpendicular distance x_rel seen at heading θ (from the
    wall normal, CCW): Z_j = x_rel/(cos θ − (x_j/f)·sin θ), x_j = n/2 − j − 0.5 (+ = left); 0 where
    the ray misses (denominator <= 0) or its range Z·√(1 + (x_j/f)²) exceeds r_max."""
    xj = column_x_px(n_cols)
    den = math.cos(theta) - (xj / f_px) * math.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(den > 0, x_rel / np.where(den > 0, den, 1.0), 0.0)
    if math.isfinite(r_max):
        z[z * np.sqrt(1.0 + (xj / f_px) ** 2) > r_max] = 0.0
    return z


def simulate_wall(model: str = "eq16", *, normalised: bool = True, kappa1: float = 0.0876,
                  kappa2: float = 0.1, mode: str = "paper", r_max: float = math.inf,
                  theta0_deg: float = 2.0, x_rel0: float = 5.0, v: float = 0.3, dt: float = 0.01,
                  t_max: float = 60.0, g: WallGeometry = WallGeometry(), n_cols: int = 630,
                  robust_weight: str = "inverse", record_every: int = 1) -> dict:
    """One wall run (§7.1). Returns the end state (``collided``, ``theta_end_deg``, ``min_x_rel_m``,
    ``t_s``, ``x_rel_end_m``, ``y_rel_end_m``, ``reached_90``) and the recorded trajectory."""
    if model not in ("eq16", "eq13", "raycast"):
        raise ValueError(f"unknown wall model {model!r} (known: eq16, eq13, raycast)")
    if mode not in ("paper", "robust"):
        raise ValueError(f"unknown guidance mode {mode!r}")
    norm = g.half_width_px if normalised else 1.0
    xj = column_x_px(n_cols)
    x_rel, y_rel, th, t = float(x_rel0), 0.0, math.radians(theta0_deg), 0.0
    stop_at_90 = model != "raycast"
    min_x = x_rel
    tr_t, tr_x, tr_y, tr_th, tr_w = [], [], [], [], []
    collided = reached_90 = singular = False
    n_steps = int(round(t_max / dt))
    for k in range(n_steps + 1):
        if stop_at_90 and th >= math.pi / 2:
            reached_90 = True
            break
        if model == "eq16":
            xc = centroid_eq16(th, x_rel, g)
            w = law_facing(xc / norm, kappa1)
        elif model == "eq13":
            xc = centroid_eq13(th, x_rel, g)
            if not math.isfinite(xc):
                singular = True
                break
            w = law_facing(xc / norm, kappa1)
        else:
            z = raycast_row(th, x_rel, n_cols, g.f_px, r_max)
            hit = z > 0
            if mode == "paper":
                wts = z
            elif robust_weight == "inverse":
                wts = np.where(hit, 1.0 / np.where(hit, z, 1.0), 0.0)
            else:
                wts = np.where(hit, r_max - z, 0.0) if math.isfinite(r_max) else np.where(hit, 1.0 / np.where(hit, z, 1.0), 0.0)
            xc = centroid_px(wts, xj)
            centre_hit = bool(z[n_cols // 2 - 1] > 0 or z[n_cols // 2] > 0)
            sgn = 1.0 if mode == "paper" else -1.0
            xn = xc / norm
            w = sgn * (law_facing(xn, kappa1) if centre_hit else law_open(xn, kappa2))
        if k % record_every == 0:
            tr_t.append(t), tr_x.append(x_rel), tr_y.append(y_rel), tr_th.append(th), tr_w.append(w)
        if k == n_steps:
            break
        nx = x_rel - v * math.cos(th) * dt
        ny = y_rel - v * math.sin(th) * dt
        nth = th + w * dt
        if nx <= 0:
            t += dt
            x_rel, y_rel, th = nx, ny, nth
            collided = True
            min_x = 0.0
            tr_t.append(t), tr_x.append(max(nx, 0.0)), tr_y.append(ny), tr_th.append(nth), tr_w.append(w)
            break
        if stop_at_90 and nth >= math.pi / 2:
            reached_90 = True
            break
        x_rel, y_rel, th = nx, ny, nth
        t += dt
        min_x = min(min_x, x_rel)
    return {
        "model": model, "mode": mode, "normalised": normalised, "kappa1_radps": kappa1, "kappa2_radps": kappa2,
        "r_max_m": None if not math.isfinite(r_max) else r_max,
        "collided": collided, "reached_90": reached_90, "singular": singular,
        "t_s": round(t, 6), "theta_end_deg": math.degrees(th), "x_rel_end_m": max(x_rel, 0.0),
        "y_rel_end_m": y_rel, "min_x_rel_m": min_x,
        "trajectory": {"t_s": tr_t, "x_rel_m": tr_x, "y_rel_m": tr_y, "theta_rad": tr_th, "omega_radps": tr_w},
    }


def wall_study(kappa1: float = 0.0876, kappa2: float = 0.1, r_max: float = 4.5, theta0_deg: float = 2.0,
               x_rel0: float = 5.0, v: float = 0.3, t_max: float = 60.0) -> dict:
    """The §6.2 study: centroid table and the headline runs. The top-level end fields are those of
    the analytic (16) normalised run (the Fig. 11 reproduction)."""
    g = WallGeometry()
    table = []
    for th_deg, xr in [(0, 5), (2, 5), (10, 5), (30, 5), (2, 1.5), (10, 1.5), (45, 1.5)]:
        th = math.radians(th_deg)
        rc = centroid_px(raycast_row(th, xr))
        table.append({"theta_deg": th_deg, "x_rel_m": xr, "eq16_px": centroid_eq16(th, xr, g),
                      "eq13_px": _nan_none(centroid_eq13(th, xr, g)), "raycast_px": rc,
                      "true_continuous_px": centroid_true_continuous(th, xr, g),
                      "raycast_n": rc / g.half_width_px})
    common = dict(theta0_deg=theta0_deg, x_rel0=x_rel0, v=v, t_max=t_max)
    runs = {
        "eq16_normalised": simulate_wall("eq16", normalised=True, kappa1=kappa1, **common),
        "eq16_pixel": simulate_wall("eq16", normalised=False, kappa1=0.1, **common),
        "eq13_normalised": simulate_wall("eq13", normalised=True, kappa1=0.1, **common),
        "raycast_paper_inf": simulate_wall("raycast", kappa1=0.1, kappa2=kappa2, **common),
        "raycast_paper_rmax": simulate_wall("raycast", kappa1=0.1, kappa2=kappa2, r_max=r_max, **common),
        "raycast_robust_rmax": simulate_wall("raycast", kappa1=0.1, kappa2=kappa2, r_max=r_max, mode="robust", **common),
    }
    head = runs["eq16_normalised"]
    return {
        "scenario": {"x_rel0_m": x_rel0, "theta0_deg": theta0_deg, "v_mps": v, "dt_s": 0.01, "t_max_s": t_max,
                     "f_px": g.f_px, "b_m": g.b_m, "fov_deg": math.degrees(g.fov_rad), "x0_m": g.x0_m,
                     "r_max_m": r_max},
        "collided": head["collided"], "theta_end_deg": head["theta_end_deg"], "min_x_rel_m": head["min_x_rel_m"],
        "t_s": head["t_s"], "x_rel_end_m": head["x_rel_end_m"], "y_rel_end_m": head["y_rel_end_m"],
        "centroid_table": table,
        "runs": runs,
    }


def _nan_none(x: float):
    return None if not math.isfinite(x) else x


# =========================================================================== SMC

Ref = Callable[[float], tuple[float, float]]

# paper cases (§6.1): name -> (vd(t), ω_d(t))
SMC_CASES: dict[str, Ref] = {
    "setpoint": lambda t: (0.0, 0.0),
    "line": lambda t: (2.0, 0.0),
    "circle": lambda t: (2.0, 1.0),
    "random": lambda t: (1.5 + 0.5 * math.sin(0.4 * t), 0.4 + 0.6 * math.sin(0.3 * t + 0.3)),
    "random-b": lambda t: (1.5 + 0.5 * math.sin(0.4 * t), 0.8 * math.sin(0.3 * t) + 0.3 * math.sin(0.9 * t + 1.0)),
}
# P3-DX-feasible references (§6.4)
P3DX_CASES: dict[str, Ref] = {
    "setpoint": lambda t: (0.0, 0.0),
    "line": lambda t: (0.3, 0.0),
    "circle": lambda t: (0.3, 0.15),
    "random": lambda t: (0.25 + 0.05 * math.sin(0.2 * t), 0.2 * math.sin(0.1 * t) + 0.1 * math.sin(0.27 * t + 1.0)),
    "random-b": lambda t: (0.25 + 0.05 * math.sin(0.2 * t), 0.2 * math.sin(0.1 * t) + 0.1 * math.sin(0.27 * t + 1.0)),
}


_SERIES = ["t", "x", "y", "theta", "xd", "yd", "thetad", "xe", "ye", "theta_e", "s1", "s2", "v", "omega"]


def _smc_summary(a: np.ndarray) -> dict:
    """The common result of an SMC run from its per-step rows (columns: ``_SERIES``)."""
    emax = np.max(np.abs(a[:, 7:10]), axis=1)
    fin = a[-1]
    return {
        "final_error": [float(fin[7]), float(fin[8]), float(fin[9])],
        "final_position_error_m": float(math.hypot(fin[1] - fin[4], fin[2] - fin[5])),
        "t_converge_s": convergence_time(a[:, 0], emax),
        "t_end_reached": float(fin[0]),
        "series": {n: a[:, i] for i, n in enumerate(_SERIES)},
    }


def convergence_time(t: np.ndarray, err_max: np.ndarray, tol: float = 0.02) -> float | None:
    """The time after which err_max stays below tol for the rest of the run (None if never)."""
    above = np.flatnonzero(err_max >= tol)
    if above.size == 0:
        return float(t[0])
    i = int(above[-1])
    if i + 1 >= len(t):
        return None
    return float(t[i + 1])


def simulate_smc(ref: Ref | str, law: str = "paper", k1: float = 5.0, k2: float = 2.0, lam: float = 1.0,
                 q0: tuple[float, float, float] = (3.0, -3.0, -1.0), qd0: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 t_end: float = 15.0, h: float = 5e-4, record_dt: float = 0.01) -> dict:
    """Continuous law on the kinematic unicycle, RK4 with the law re-evaluated at every stage."""
    f_ref = SMC_CASES[ref] if isinstance(ref, str) else ref
    tanh, cos, sin, atan = math.tanh, math.cos, math.sin, math.atan
    paper = law == "paper"
    if law not in ("paper", "R"):
        raise ValueError(f"unknown control law {law!r} (known: paper, R)")

    def deriv(t, s):
        x, y, th, xd, yd, thd = s
        vd, wd = f_ref(t)
        c, sn = cos(th), sin(th)
        dx, dy = x - xd, y - yd
        xe = c * dx + sn * dy
        ye = -sn * dx + c * dy
        te = th - thd
        if paper:
            s1 = xe - ye
            s2 = -xe + ye + te
            wc = wd * tanh(wd) - k2 * tanh(s2)
        else:
            te = wrap_angle(te)
            s1 = xe - ye
            s2 = -xe + ye + te + atan(lam * ye)
            wc = wd - k2 * tanh(s2)
        vc = -wc * (xe + ye) + vd * cos(te) + vd * sin(te) - k1 * tanh(s1)
        return (vc * c, vc * sn, wc, vd * cos(thd), vd * sin(thd), wd), vc, wc

    n = int(round(t_end / h))
    every = max(1, int(round(record_dt / h)))
    s = (*q0, *qd0)
    rec = _Recorder()
    max_v = max_w = 0.0
    t = 0.0
    for k in range(n + 1):
        k1d, vc, wc = deriv(t, s)
        max_v = max(max_v, abs(vc))
        max_w = max(max_w, abs(wc))
        if k % every == 0 or k == n:
            rec.add(t, s, vc, wc, law, lam)
        if k == n:
            break
        if not all(math.isfinite(z) for z in s) or abs(s[0]) > 1e7:
            rec.add(t, s, vc, wc, law, lam)
            break
        a = k1d
        s2_ = tuple(si + 0.5 * h * ai for si, ai in zip(s, a))
        b = deriv(t + 0.5 * h, s2_)[0]
        s3_ = tuple(si + 0.5 * h * bi for si, bi in zip(s, b))
        c_ = deriv(t + 0.5 * h, s3_)[0]
        s4_ = tuple(si + h * ci for si, ci in zip(s, c_))
        d = deriv(t + h, s4_)[0]
        s = tuple(si + h / 6.0 * (ai + 2 * bi + 2 * ci + di) for si, ai, bi, ci, di in zip(s, a, b, c_, d))
        t = (k + 1) * h
    out = rec.result()
    out.update(law=law, k1=k1, k2=k2, lam=lam, q0=list(q0), t_end=t_end, h=h,
               max_abs_v=max_v, max_abs_omega=max_w, saturated=False)
    return out


class _Recorder:
    def __init__(self):
        self.rows: list[tuple] = []

    def add(self, t, s, vc, wc, law, lam):
        x, y, th, xd, yd, thd = s
        xe, ye, te = tracking_error(x, y, th, xd, yd, thd)
        if law == "R":
            te = wrap_angle(te)
            s2 = -xe + ye + te + math.atan(lam * ye)
        else:
            s2 = -xe + ye + te
        self.rows.append((t, x, y, th, xd, yd, thd, xe, ye, te, xe - ye, s2, vc, wc))

    def result(self) -> dict:
        return _smc_summary(np.array(self.rows, dtype=np.float64))


def simulate_smc_p3dx(ref: Ref | str, params: ControlParams | None = None, q0=(0.5, -0.5, -0.5),
                      t_end: float = 60.0, ts: float = 0.05, substeps: int = 5, tau: float = 0.1) -> dict:
    """The discrete controller at 1/ts Hz on a unicycle with first-order actuator lag τ (state v, ω),
    commands saturated before the lag, measured ω = lag state at the sample instant (§6.4)."""
    p = params or ControlParams(omega_in_v="measured")
    f_ref = P3DX_CASES[ref] if isinstance(ref, str) else ref
    ctl = SlidingModeController(p)
    ctl.reset(*q0, ref=(0.0, 0.0, 0.0))
    x, y, th, v, w = float(q0[0]), float(q0[1]), float(q0[2]), 0.0, 0.0
    rec: list[tuple] = []
    n = int(round(t_end / ts))
    h = ts / substeps
    max_v = max_w = 0.0

    def f(st, vc, wc):
        _, _, th_, v_, w_ = st
        return (v_ * math.cos(th_), v_ * math.sin(th_), w_, (vc - v_) / tau, (wc - w_) / tau)

    for k in range(n + 1):
        t = k * ts
        vd, wd = f_ref(t)
        out = ctl.step(x, y, th, vd, wd, ts, omega_meas=w)
        max_v = max(max_v, abs(out.v_c_mps))
        max_w = max(max_w, abs(out.omega_c_radps))
        rec.append((t, x, y, th, out.xd_m, out.yd_m, out.thetad_rad, out.xe_m, out.ye_m,
                    wrap_angle(out.theta_e_rad), out.s1, out.s2, out.v_c_mps, out.omega_c_radps))
        if k == n:
            break
        st = (x, y, th, v, w)
        for _ in range(substeps):
            a = f(st, out.v_c_mps, out.omega_c_radps)
            b = f(tuple(s_ + 0.5 * h * d_ for s_, d_ in zip(st, a)), out.v_c_mps, out.omega_c_radps)
            c = f(tuple(s_ + 0.5 * h * d_ for s_, d_ in zip(st, b)), out.v_c_mps, out.omega_c_radps)
            d = f(tuple(s_ + h * d_ for s_, d_ in zip(st, c)), out.v_c_mps, out.omega_c_radps)
            st = tuple(s_ + h / 6.0 * (a_ + 2 * b_ + 2 * c_ + d_) for s_, a_, b_, c_, d_ in zip(st, a, b, c, d))
        x, y, th, v, w = st
    return {
        **_smc_summary(np.array(rec)),
        "law": p.law, "k1": p.k1_mps, "k2": p.k2_radps, "lam": p.lambda_per_m, "q0": list(q0), "t_end": t_end,
        "max_abs_v": max_v, "max_abs_omega": max_w, "saturated": True, "ts": ts, "tau": tau,
        "v_max_mps": p.v_max_mps, "omega_max_radps": p.omega_max_radps,
    }


def smc_study(case: str, law: str = "R", gains: str = "paper", q0=None, t_end: float | None = None) -> dict:
    """One §7 case: ``gains="paper"`` (k1 5, k2 2, λ 1, q0 (3, −3, −1), 15 s, continuous, unsaturated)
    or ``"p3dx"`` (k1 0.6, k2 1, λ 2, q0 (0.5, −0.5, −0.5), 60 s, 20 Hz, saturated, lagged)."""
    if case not in SMC_CASES:
        raise ValueError(f"unknown case {case!r} (known: {', '.join(SMC_CASES)})")
    if gains == "paper":
        res = simulate_smc(case, law, 5.0, 2.0, 1.0, q0=tuple(q0 or (3.0, -3.0, -1.0)), t_end=t_end or 15.0)
    elif gains == "p3dx":
        p = ControlParams(law=law, k1_mps=0.6, k2_radps=1.0, lambda_per_m=2.0, omega_in_v="measured")
        res = simulate_smc_p3dx(case, p, q0=tuple(q0 or (0.5, -0.5, -0.5)), t_end=t_end or 60.0)
    else:
        raise ValueError(f"unknown gain set {gains!r} (known: paper, p3dx)")
    res["case"] = case
    res["gains"] = gains
    return res


# =========================================================================== plots


def _plt():
    try:
        import matplotlib
    except ImportError as exc:
        raise PlotUnavailable("plotting needs matplotlib: pip install 'cpsnav[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_wall(study: dict, path: str) -> None:
    """Fig. 11: (a) y_rel against x_rel, (b) heading against x_rel, for the wall runs."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"eq16_normalised": ("(16), normalised xc, κ1=%.4g" % study["runs"]["eq16_normalised"]["kappa1_radps"], "-", "C0"),
              "eq16_pixel": ("(16), pixel xc (as printed), κ1=0.1", "--", "C3"),
              "raycast_paper_rmax": ("ray-cast, paper mode, R_max=%.1f m" % study["scenario"]["r_max_m"], ":", "C1"),
              "raycast_robust_rmax": ("ray-cast, robust mode, R_max=%.1f m" % study["scenario"]["r_max_m"], "-.", "C2")}
    for key, (label, ls, col) in styles.items():
        r = study["runs"][key]["trajectory"]
        x = np.array(r["x_rel_m"])
        ax1.plot(x, r["y_rel_m"], ls, color=col, label=label)
        ax2.plot(x, np.degrees(r["theta_rad"]), ls, color=col, label=label)
    ax1.axvline(0.0, color="k", lw=3)
    ax1.text(0.05, 0.1, "wall", rotation=90, transform=ax1.get_xaxis_transform())
    ax1.set_xlabel("x_rel, m"), ax1.set_ylabel("y_rel, m"), ax1.set_title("(a) trajectory")
    ax2.set_xlabel("x_rel, m"), ax2.set_ylabel("θ, deg"), ax2.set_title("(b) heading")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.4)
        ax.invert_xaxis() if False else None
    ax2.legend(fontsize=7, loc="best")
    fig.suptitle("Infinite wall: x_rel(0) = 5 m, θ0 = 2°, v = 0.3 m/s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_smc(res: dict, path: str) -> None:
    """Figs. 12-15: trajectory, errors, s1/s2, v and ω against time."""
    plt = _plt()
    s = res["series"]
    fig, ax = plt.subplots(2, 3, figsize=(13, 7))
    a = ax[0, 0]
    a.plot(s["x"], s["y"], label="robot")
    a.plot(s["xd"], s["yd"], "--", label="reference")
    a.plot(s["x"][0], s["y"][0], "o", color="C0")
    a.set_xlabel("x, m"), a.set_ylabel("y, m"), a.set_title("trajectory"), a.axis("equal"), a.legend(fontsize=8)
    a = ax[0, 1]
    for k, lab in (("xe", "x_e"), ("ye", "y_e"), ("theta_e", "θ_e")):
        a.plot(s["t"], s[k], label=lab)
    a.set_title("errors"), a.set_xlabel("t, s"), a.legend(fontsize=8)
    a = ax[0, 2]
    a.plot(s["t"], s["s1"], label="s1"), a.plot(s["t"], s["s2"], label="s2")
    a.set_title("sliding surfaces"), a.set_xlabel("t, s"), a.legend(fontsize=8)
    ax[1, 0].plot(s["t"], s["v"]), ax[1, 0].set_title("v_c, m/s"), ax[1, 0].set_xlabel("t, s")
    ax[1, 1].plot(s["t"], s["omega"], color="C1"), ax[1, 1].set_title("ω_c, rad/s"), ax[1, 1].set_xlabel("t, s")
    a = ax[1, 2]
    a.axis("off")
    fe = res["final_error"]
    tc = res["t_converge_s"]
    a.text(0.0, 0.95, "\n".join([
        f"case {res.get('case', '?')}, law {res['law']}, gains {res.get('gains', '?')}",
        f"k1 = {res['k1']}, k2 = {res['k2']}, λ = {res['lam']}",
        f"q0 = {tuple(round(q, 3) for q in res['q0'])}",
        f"final e = ({fe[0]:+.3f}, {fe[1]:+.3f}, {fe[2]:+.3f})",
        f"t_conv = {'never' if tc is None else f'{tc:.2f} s'}",
        f"max|v| = {res['max_abs_v']:.2f} m/s, max|ω| = {res['max_abs_omega']:.2f} rad/s",
    ]), va="top", family="monospace", fontsize=9)
    for a in ax.flat[:5]:
        a.grid(True, alpha=0.4)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
