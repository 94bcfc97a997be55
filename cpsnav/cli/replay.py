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
import math
import sys
from pathlib import Path
from types import SimpleNamespace

__all__ = ["register", "run", "replay"]


def register(sub) -> None:
    p = sub.add_parser("replay", help="re-run guidance and control over a recorded run and compare commands",
                       description=__doc__.splitlines()[0])
    p.add_argument("path", type=Path, metavar="PATH", help="recording (.bag, .mcap, .db3 or ROS2 bag dir)")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="config to replay with (default: the one recorded in the bag)")
    p.add_argument("--out", type=Path, default=None, metavar="PATH", help="write a bag with both command streams")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def replay(path: Path, config=None):
    """Returns (result dict, rows) where rows = [(t, frame|None, odometry-ns|None, recorded (v, w), new (v, w))]."""
    from cpsnav.config import CpsnavConfig
    from cpsnav.errors import BagError
    from cpsnav.record import read_ground, read_recording
    from cpsnav.sources import rosmsg
    from hil.lockstep import build_loop

    rec = read_recording(path)
    cfg_rec = None
    run_rec = None
    ticks = []
    for d in rec.diagnostics:
        kind = d.values.get("kind")
        if kind == "config" and cfg_rec is None:
            cfg_rec = d.values
        elif kind == "run" and run_rec is None:
            run_rec = d.values
        elif kind == "tick":
            ticks.append(d.values)
    if not ticks:
        raise BagError(f"{path}: no cpsnav tick records (/cpsnav/diagnostics): not a cpsnav sim/run recording")
    if config is None:
        if cfg_rec is None:
            raise BagError(f"{path}: no config record; pass --config")
        config = CpsnavConfig.from_mapping(cfg_rec["config"])
    seed = int(cfg_rec.get("seed", 0)) if cfg_rec else 0
    frame_list = list(rec.depth)
    # The ground model: the one the run recorded (/cpsnav/ground: `cpsnav run`, real-time sim),
    # else for a lockstep sim recording the synthetic camera's analytic floor (it depends only
    # on the camera, not on the obstacles), else none.
    ground = None
    ground_from = "none"
    g = read_ground(path)
    if g is not None:
        from cpsnav.guidance import GroundModel

        ground, ground_from = GroundModel(g), "recorded"
    elif cfg_rec is not None and cfg_rec.get("world"):
        from hil.lockstep import make_camera, make_ground
        from hil.world import World

        ground, ground_from = make_ground(make_camera(config, World.empty(), seed)), "sim floor"
    intr = frame_list[0].intrinsics if frame_list else None
    loop = build_loop(config, ground=ground, intrinsics=intr, seed=seed)
    goal = (run_rec or {}).get("goal") or (cfg_rec or {}).get("goal")
    if goal is not None:
        loop.set_goal((float(goal[0]), float(goal[1])))
    # Which depth message each tick used. `cpsnav run` records it (frame_index, frame_stamp_ns):
    # its reader thread drops frames, so source seq numbers have gaps. Older/lockstep recordings
    # write one depth message per tick that had a frame, so the k-th such tick used the k-th one.
    stamps = [rosmsg.stamp_to_ns(f.stamp_s) for f in frame_list]
    by_stamp: dict[int, int] = {}
    for i, ns in enumerate(stamps):
        by_stamp.setdefault(ns, i)
    recorded = {round(c.stamp_s, 6): c for c in rec.commands.get("/cmd_vel", [])}
    rows = []
    dv = dw = 0.0
    n_cmp = 0
    missing = 0
    k = 0
    for tk in ticks:
        t = float(tk["t_exact"])
        frame = None
        if tk.get("frame_seq") is not None:
            idx = tk.get("frame_index")
            if idx is None:
                idx = k
            ns = tk.get("frame_stamp_ns")
            if ns is not None and not (0 <= idx < len(frame_list) and abs(stamps[idx] - int(ns)) <= 1000):
                idx = by_stamp.get(int(ns))  # salvaged bag with frames lost: find it by stamp
                if idx is None:  # ns -> s -> ns may be off by a few ns for epoch stamps
                    near = min(range(len(stamps)), key=lambda i: abs(stamps[i] - int(ns)), default=None)
                    idx = near if near is not None and abs(stamps[near] - int(ns)) <= 1000 else None
            frame = frame_list[idx] if idx is not None and 0 <= idx < len(frame_list) else None
            k += 1
            if frame is None:
                missing += 1
        od = tk.get("odometry")
        odo = SimpleNamespace(**od) if od else None
        d = loop.tick(t, frame, odo)
        c = recorded.get(round(t, 6))
        old = (float(tk["v"]), float(tk["omega"]))
        if c is not None:
            n_cmp += 1
        dv = max(dv, abs(d.v_mps - old[0]))
        dw = max(dw, abs(d.omega_radps - old[1]))
        rows.append((t, frame, od, old, (d.v_mps, d.omega_radps)))
    result = {"ticks": len(ticks), "frames": len(frame_list), "missing_frames": missing,
              "max_dv_mps": dv, "max_domega_radps": dw, "identical": dv == 0.0 and dw == 0.0,
              "commands_in_bag": n_cmp, "guidance_mode": config.guidance.mode, "control_law": config.control.law,
              "ground": ground_from, "goal": None if goal is None else [float(goal[0]), float(goal[1])]}
    return result, rows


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
    result, rows = replay(args.path, config)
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
