"""`cpsnav status --port URL`: connect, watch the SIPs briefly, print one JSON object."""

from __future__ import annotations

import json

from cpsnav.cli._args import seconds
from cpsnav.cli._robotport import add_port_args, keep_alive, load_robot_model, prepare_url, warn_implausible


def register(sub) -> None:
    p = sub.add_parser("status", help="connect to the robot and print its state as one JSON object")
    add_port_args(p)
    p.add_argument("--seconds", type=seconds, default=1.0, metavar="S",
                   help="how long to listen to SIPs for sip_hz (default 1)")
    p.set_defaults(func=run)


def run(args) -> int:
    import p2os
    from p2os.connection import OdometryUpdated

    stamps: list[float] = []
    warn = warn_implausible("status")

    def on_event(ev):
        if isinstance(ev, OdometryUpdated):
            stamps.append(ev.odom.stamp_s)
        warn(ev)

    url = prepare_url(args.port)
    with p2os.connect(url, baud=args.baud, timeout_s=args.timeout, model=load_robot_model(args.robot),
                      on_event=on_event) as robot:
        n0 = len(stamps)
        keep_alive(robot, args.seconds)
        window = stamps[n0:]
        if len(window) >= 2:
            sip_hz = (len(window) - 1) / (window[-1] - window[0])
        else:
            sip_hz = 0.0
        od = robot.odometry
        info = robot.sync_info
        gates = robot.connection.cfg.gates
        out = {
            "name": info.name, "type": info.robot_class, "subtype": info.subclass,
            # an implausible reading (warned about above) is no reading
            "battery_v": od.battery_v if od and gates.battery_min_v <= od.battery_v <= gates.battery_max_v
            else None,
            "motors_enabled": bool(od.motors_enabled) if od else False,
            "estop": bool(od.estop) if od else False,
            "pose": {"x_m": od.x_m if od else 0.0, "y_m": od.y_m if od else 0.0,
                     "theta_rad": od.theta_rad if od else 0.0},
            "sip_hz": round(sip_hz, 2),
        }
    print(json.dumps(out))
    return 0
