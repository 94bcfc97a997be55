"""`cpsnav drive --port URL --v MPS --w RADPS --seconds S`: enable, drive, stop, disable,
close; print the final odometry as one JSON object."""

from __future__ import annotations

import json
import sys
import time

from cpsnav.cli import CliError
from cpsnav.cli._args import seconds
from cpsnav.cli._robotport import add_port_args, finite, load_robot_model, positive, prepare_url, warn_implausible


# The lease is 3 command periods: below 2 Hz a hung process would keep the wheels turning for
# seconds; above 50 Hz the serial link (9600 baud) cannot carry the commands.
RATE_HZ = (2.0, 50.0)
# From 1.2 m/s at the P3DX-SH's 0.3 m/s^2 a robot is at rest after 4 s: 5 s is generous.
REST_S = 5.0


def _rate(text: str) -> float:
    import argparse

    v = positive(text)
    if not RATE_HZ[0] <= v <= RATE_HZ[1]:
        raise argparse.ArgumentTypeError(f"must be {RATE_HZ[0]:g}..{RATE_HZ[1]:g} Hz, got {text!r}")
    return v


def _check_limits(robot, v: float, w: float) -> None:
    """Refuse speeds beyond the robot's CONFIG limits instead of silently saturating them."""
    lim = robot.limits
    vmax = getattr(lim, "v_mps", None) if lim is not None else None
    wmax = getattr(lim, "omega_radps", None) if lim is not None else None
    if vmax and abs(v) > vmax:
        raise CliError(f"--v {v:g} m/s is beyond this robot's limit of {vmax:g} m/s")
    if wmax and abs(w) > wmax:
        raise CliError(f"--w {w:g} rad/s is beyond this robot's limit of {wmax:g} rad/s")


def register(sub) -> None:
    p = sub.add_parser("drive", help="enable the motors, drive at (v, w) for S seconds, stop, print odometry")
    add_port_args(p)
    p.add_argument("--v", type=finite, required=True, metavar="MPS", help="translational velocity, m/s")
    p.add_argument("--w", type=finite, required=True, metavar="RADPS", help="rotational velocity, rad/s (+ = CCW)")
    p.add_argument("--seconds", type=seconds, required=True, metavar="S", help="how long to drive")
    p.add_argument("--rate", type=_rate, default=10.0, metavar="HZ",
                   help=f"command (lease renewal) rate, {RATE_HZ[0]:g}..{RATE_HZ[1]:g} Hz (default 10)")
    p.set_defaults(func=run)


def run(args) -> int:
    import p2os
    from cpsnav import signals

    url = prepare_url(args.port)
    period = 1.0 / args.rate
    with p2os.connect(url, baud=args.baud, timeout_s=args.timeout, model=load_robot_model(args.robot),
                      on_event=warn_implausible("drive")) as robot:
        # A terminating signal is a stop request (cpsnav.signals): the waits below re-check it at
        # the next SIP (100 ms) or command period, whichever comes first; then the robot is closed
        # (zero, ENABLE 0, CLOSE) and the exit code is 128 + signo. Inside the block no signal
        # raises, so nothing can cut the close short.
        with signals.cooperative():
            try:
                _check_limits(robot, args.v, args.w)
                robot.enable()
                t_end = time.monotonic() + args.seconds
                nxt = time.monotonic()
                while not signals.stop_requested():
                    now = time.monotonic()
                    if now >= t_end:
                        break
                    robot.command(args.v, args.w, lease_s=max(0.5, 3 * period))
                    nxt += period
                    robot.wait_for(lambda r: not r.connected or signals.stop_requested(),
                                   max(0.0, min(nxt, t_end) - time.monotonic()))
                    if not robot.connected:
                        raise p2os.ConnectionLostError("link lost while driving")
                if not signals.stop_requested():
                    robot.stop()
                    # let the robot come to rest so the printed pose is final
                    at_rest = robot.wait_for(lambda r: signals.stop_requested() or (
                        r.odometry is not None and r.odometry.stamp_s > now + 0.05
                        and r.odometry.raw_lvel == 0 and r.odometry.raw_rvel == 0), REST_S)
                    robot.disable()
                    od = robot.odometry
            finally:
                robot.close()
            if signals.stop_requested():
                print(f"cpsnav drive: {signals.signal_name(signals.first_signal())}: robot stopped",
                      file=sys.stderr)
                return signals.exit_code()
            if not at_rest:   # closed: ENABLE 0 and CLOSE 1 sent
                wheels = f" (wheels {od.raw_lvel}, {od.raw_rvel})" if od is not None else ""
                raise p2os.P2OSError(f"the robot did not report rest within {REST_S:g} s of the stop "
                                     f"command{wheels}: motors disabled, pose not final")
    print(json.dumps({"x_m": od.x_m, "y_m": od.y_m, "theta_rad": od.theta_rad}))
    return 0
