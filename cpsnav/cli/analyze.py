"""`cpsnav analyze wall|smc`: the paper's infinite-wall study and SMC simulation cases."""

from __future__ import annotations

import json
import math
import sys

from cpsnav.cli import CliError

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("analyze", help="reproduce the paper's wall study (Fig. 11) and SMC cases (Figs. 12-15)")
    asub = p.add_subparsers(dest="analysis", metavar="ANALYSIS", parser_class=type(p))
    w = asub.add_parser("wall", help="infinite wall: analytic eq. (16)/(17) and a ray-cast wall")
    w.add_argument("--json", action="store_true", help="print one JSON object")
    w.add_argument("--plot", metavar="PNG", help="write a Fig. 11-style plot (needs matplotlib)")
    w.add_argument("--kappa1", type=float, default=0.0876, help="κ1 of the (16) run [rad/s] (default 0.0876)")
    w.add_argument("--kappa2", type=float, default=0.1, help="κ2 for the ray-cast runs [rad/s]")
    w.add_argument("--rmax", type=float, default=4.5, help="sensor range of the ray-cast runs [m] (default 4.5)")
    w.add_argument("--theta0-deg", type=float, default=2.0)
    w.add_argument("--x-rel", type=float, default=5.0, help="initial distance to the wall [m]")
    w.add_argument("--speed", type=float, default=0.3, help="constant speed [m/s]")
    w.add_argument("--trajectory", action="store_true", help="include the trajectories in the JSON")
    w.set_defaults(func=run_wall)
    s = asub.add_parser("smc", help="the SMC cases of Sec. VII and their P3-DX-feasible versions")
    s.add_argument("--case", required=True, choices=["setpoint", "line", "circle", "random", "random-b"])
    s.add_argument("--law", choices=["paper", "R"], default="R")
    s.add_argument("--gains", choices=["paper", "p3dx"], default="paper",
                   help="paper: k1 5, k2 2, 15 s, unsaturated; p3dx: k1 0.6, k2 1, λ 2, 60 s, saturated, 20 Hz")
    s.add_argument("--q0", type=float, nargs=3, metavar=("X", "Y", "THETA"), help="initial pose")
    s.add_argument("--t-end", type=float, help="run length [s]")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--plot", metavar="PNG", help="write a Figs. 12-15-style plot (needs matplotlib)")
    s.set_defaults(func=run_smc)
    p.set_defaults(func=_need_analysis)


def _need_analysis(args) -> int:
    raise CliError("choose an analysis: wall or smc")


def _positive(name: str, v: float) -> None:
    if not (math.isfinite(v) and v > 0):
        raise CliError(f"--{name} must be a positive number, got {v}")


def run_wall(args) -> int:
    from cpsnav import analysis

    _positive("rmax", args.rmax)
    _positive("x-rel", args.x_rel)
    _positive("speed", args.speed)
    if not (math.isfinite(args.kappa1) and args.kappa1 >= 0 and math.isfinite(args.kappa2) and args.kappa2 >= 0):
        raise CliError("--kappa1/--kappa2 must be >= 0")
    if not (math.isfinite(args.theta0_deg) and abs(args.theta0_deg) < 90):
        raise CliError("--theta0-deg must be within (-90, 90)")
    _check_plot(args)
    study = analysis.wall_study(kappa1=args.kappa1, kappa2=args.kappa2, r_max=args.rmax,
                                theta0_deg=args.theta0_deg, x_rel0=args.x_rel, v=args.speed)
    if args.plot:
        analysis.plot_wall(study, args.plot)
    if args.json:
        out = dict(study)
        if not args.trajectory:
            out["runs"] = {k: {kk: vv for kk, vv in r.items() if kk != "trajectory"} for k, r in study["runs"].items()}
        json.dump(out, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    print(f"wall: x_rel0 {args.x_rel} m, theta0 {args.theta0_deg} deg, v {args.speed} m/s")
    for name, r in study["runs"].items():
        end = "collision" if r["collided"] else ("reached 90 deg" if r["reached_90"] else
                                                 ("model singular" if r["singular"] else "end of run"))
        print(f"  {name:22s} {end:15s} t {r['t_s']:6.2f} s  theta {r['theta_end_deg']:7.2f} deg  "
              f"x_rel {r['x_rel_end_m']:6.3f} m  y_rel {r['y_rel_end_m']:7.3f} m  min x_rel {r['min_x_rel_m']:.3f} m")
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


def _check_plot(args) -> None:
    if args.plot:
        from cpsnav.cli._paths import PLOT_SUFFIXES, check_output_file

        check_output_file(args.plot, "--plot", PLOT_SUFFIXES)


def run_smc(args) -> int:
    from cpsnav import analysis

    if args.t_end is not None:
        _positive("t-end", args.t_end)
        if args.t_end > 600:
            raise CliError("--t-end must be <= 600 s")
    if args.q0 is not None and not all(math.isfinite(q) for q in args.q0):
        raise CliError("--q0 must be finite")
    _check_plot(args)
    res = analysis.smc_study(args.case, args.law, args.gains, q0=args.q0, t_end=args.t_end)
    if args.plot:
        analysis.plot_smc(res, args.plot)
    keys = ["case", "law", "gains", "k1", "k2", "lam", "q0", "t_end", "final_error", "final_position_error_m",
            "t_converge_s", "max_abs_v", "max_abs_omega", "saturated"]
    out = {k: res[k] for k in keys}
    if args.json:
        json.dump(out, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    fe = out["final_error"]
    tc = out["t_converge_s"]
    print(f"smc {args.case}, law {args.law}, gains {args.gains} (k1 {out['k1']}, k2 {out['k2']}, lambda {out['lam']}), "
          f"q0 {tuple(out['q0'])}, {out['t_end']} s")
    print(f"  final error (xe, ye, theta_e) = ({fe[0]:+.4f}, {fe[1]:+.4f}, {fe[2]:+.4f}), |p| = {out['final_position_error_m']:.4f} m")
    print(f"  t_conv (max|e| < 0.02 for good) = {'never' if tc is None else f'{tc:.2f} s'}")
    print(f"  max|v| = {out['max_abs_v']:.3f} m/s, max|omega| = {out['max_abs_omega']:.3f} rad/s")
    if args.plot:
        print(f"plot: {args.plot}")
    return 0
