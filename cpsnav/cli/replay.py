"""``cpsnav replay PATH``: run guidance and controller again over a recorded run.

Reads a recording made by ``cpsnav sim --record`` or ``cpsnav run --record``: the config record,
the ground model (``/cpsnav/ground``; for a lockstep sim recording the synthetic floor) and
goal, then for every tick the exact tick time, the depth message the tick used (by its recorded
index and stamp, else by order) and the odometry the loop saw, and feeds them to a fresh loop
on the recorded clock. Reports the largest deviation
between the new and the recorded commands (0 for an unchanged config: the loop is
deterministic). ``--out`` writes a new bag with the recorded depth/odometry and both command
streams (``/cmd_vel`` recorded, ``/cpsnav/cmd_replay`` new).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

__all__ = ["register", "run", "replay"]


def register(sub) -> None:
    p = sub.add_parser("replay", help="re-run guidance and control over a recorded run and compare commands",
                       description=__doc__.splitlines()[0])
    p.add_argument("path", type=Path, metavar="PATH", help="recording (.bag, .mcap, .db3 or ROS2 bag dir)")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="config to replay with (default: the one recorded in the bag)")
    p.add_argument("--out", type=Path, default=None, metavar="PATH", help="write a bag with both command streams")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    from cpsnav.cli._live import add_live_args

    add_live_args(p, lockstep=True)
    p.set_defaults(func=run)


def _sim_floor(config, seed):
    """Old lockstep recordings carry no ground model: the synthetic camera's analytic floor (it
    depends only on the camera, not on the obstacles)."""
    from hil.lockstep import make_camera, make_ground
    from hil.world import World

    return make_ground(make_camera(config, World.empty(), seed))


def replay(path: Path, config=None, sinks=()):
    """Returns (result dict, rows) where rows = [(t, frame|None, odometry dict|None, recorded (v, w), new (v, w))]
    (the replay configuration of :class:`cpsnav.runtime.Runner`). ``sinks``: more tick observers."""
    from cpsnav.runtime import replay_recording

    return replay_recording(path, config, ground_fallback=_sim_floor, sinks=sinks)


def run(args) -> int:
    from cpsnav.cli import CliError

    if not args.path.exists() and args.path.with_suffix("").is_dir():
        args.path = args.path.with_suffix("")   # NAME.mcap / NAME.db3 are written as bag dir NAME/
    if not args.path.exists():
        raise CliError(f"{args.path}: no such recording")
    config = None
    if args.config is not None:
        from cpsnav.config import load_config

        config = load_config(args.config)
    from cpsnav.cli._live import make_live_sinks, recorded_world_scene, report

    # a sim recording: odometry in world coordinates (its origin is the world start pose), so the
    # recorded world's obstacles and goal are drawn in the world frame
    live = make_live_sinks(args, scene_for=recorded_world_scene, lossless=args.mcap is not None, pace=True,
                           prog="cpsnav replay")
    try:
        result, rows = replay(args.path, config, sinks=live)
    finally:
        report(live, "cpsnav replay")
    if args.out is not None:
        from cpsnav.record import Recorder

        with Recorder(args.out) as out:
            last = None
            for t, frame, od, old, new in rows:
                if frame is not None:
                    out.write_depth(frame)
                if od and od["stamp_s"] != last:
                    out.write_odometry(od["stamp_s"], od["x_m"], od["y_m"], od["theta_rad"], od["v_mps"],
                                       od["omega_radps"])
                    last = od["stamp_s"]
                out.write_command(t, old[0], old[1])
                out.write_command(t, new[0], new[1], topic="/cpsnav/cmd_replay")
        result["out"] = str(args.out)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(f"{args.path}: {result['ticks']} ticks, {result['frames']} frames replayed "
              f"({result['guidance_mode']} guidance, law {result['control_law']}, ground model: {result['ground']})")
        if result["missing_frames"]:
            print(f"  warning: {result['missing_frames']} ticks' depth frames are not in the recording")
        print(f"  largest deviation from the recorded commands: |dv| {result['max_dv_mps']:.3g} m/s, "
              f"|dω| {result['max_domega_radps']:.3g} rad/s" + ("  (identical)" if result["identical"] else ""))
        if args.out is not None:
            print(f"  wrote {args.out}")
    return 0
