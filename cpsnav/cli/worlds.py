"""``cpsnav worlds generate|check``: seeded fresh worlds, and what a world's goal needs.

``generate --kind clutter|maze|office --seed N [--out FILE]`` writes a world that depends only on
the kind, the seed and the options (YAML on stdout without ``--out``). Every generated world is
valid: the start and the goal are free for the robot disc and the goal is reachable on the true
geometry (draws that fail are redrawn; the description says which attempt and the shortest path).

``check WORLD...`` prints, for each world file or built-in name, whether its goal is reachable by
the robot disc and the length of the shortest collision-free path (the reference of the SPL
metric of ``cpsnav sim``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

__all__ = ["register", "run_generate", "run_check"]


def register(sub) -> None:
    p = sub.add_parser("worlds", help="generate seeded worlds; check a world's goal reachability",
                       description=__doc__.splitlines()[0])
    wsub = p.add_subparsers(dest="worlds_command", metavar="ACTION")
    g = wsub.add_parser("generate", help="a fresh seeded world (clutter, maze or office)",
                        description="Write a seeded world: the same kind, seed and options give the same file.")
    g.add_argument("--kind", required=True, choices=("clutter", "maze", "office"), help="kind of world")
    g.add_argument("--seed", required=True, type=int, metavar="N", help="seed (>= 0)")
    g.add_argument("--out", type=Path, default=None, metavar="FILE", help="write here (.yaml); default stdout")
    g.add_argument("--width", type=float, default=None, metavar="M", help="arena width along x [m] (3-40)")
    g.add_argument("--height", type=float, default=None, metavar="M", help="arena height along y [m] (3-40)")
    g.add_argument("--density", type=float, default=1.0, metavar="D",
                   help="obstacle density scale (0-4; clutter: about 4 x D obstacles per 10 m^2)")
    g.add_argument("--cell", type=float, default=1.3, metavar="M", help="maze cell pitch [m] (0.9-4)")
    g.add_argument("--radius", type=float, default=0.26, metavar="M",
                   help="robot disc radius for the validity checks [m] (default 0.26, a P3-DX)")
    g.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="time limit [s] (default: about 3.3 x the shortest path at 0.3 m/s, >= 60 s)")
    g.set_defaults(func=run_generate)
    c = wsub.add_parser("check", help="goal reachability and shortest path of worlds")
    c.add_argument("worlds", nargs="+", metavar="WORLD", help="world file or built-in world name")
    c.add_argument("--radius", type=float, default=0.26, metavar="M", help="robot disc radius [m]")
    c.set_defaults(func=run_check)
    p.set_defaults(func=lambda args: _no_action(p))


def _no_action(p) -> int:
    p.print_help(sys.stderr)
    return 2


def run_generate(args) -> int:
    from cpsnav.cli import CliError
    from hil.worldgen import GenerationError, GenOptions, generate, to_yaml

    if args.seed < 0:
        raise CliError(f"--seed: must be >= 0, got {args.seed}")
    if args.out is not None:
        from cpsnav.cli._paths import check_output_file

        check_output_file(args.out, "--out", (".yaml", ".yml"))
    opts = GenOptions(width_m=args.width, height_m=args.height, density=args.density, cell_m=args.cell,
                      radius_m=args.radius, time_limit_s=args.time_limit)
    try:
        opts.check()
    except GenerationError as exc:
        flag = {"width_m": "--width", "height_m": "--height", "density": "--density", "cell_m": "--cell",
                "radius_m": "--radius", "time_limit_s": "--time-limit"}
        msg = str(exc)
        key = msg.split(":", 1)[0]
        raise CliError(f"{flag.get(key, key)}:{msg.split(':', 1)[1]}") from None
    text = to_yaml(generate(args.kind, args.seed, opts))
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text, encoding="utf-8")
        print(f"wrote {args.out} ({args.kind}, seed {args.seed})", file=sys.stderr)
    return 0


def run_check(args) -> int:
    from cpsnav.cli import CliError
    from hil.lockstep import resolve_world
    from hil.reach import goal_field

    if not (0.05 <= args.radius <= 1.0):
        raise CliError(f"--radius: must be between 0.05 and 1 m, got {args.radius:g}")
    for spec in args.worlds:
        w = resolve_world(spec)
        f = goal_field(w, radius_m=args.radius)
        if f is None:
            print(f"{w.name}: no goal")
            continue
        r = w.robot
        x, y = (r.x_m, r.y_m) if r is not None else (0.0, 0.0)
        sp = f.shortest_path_m(x, y)
        straight = max(0.0, math.hypot(w.goal.x_m - x, w.goal.y_m - y) - w.goal.radius_m)
        if math.isfinite(sp):
            print(f"{w.name}: goal reachable, shortest collision-free path {sp:.2f} m "
                  f"(straight line {straight:.2f} m) for a {args.radius:.2f} m disc")
        else:
            print(f"{w.name}: goal UNREACHABLE for a {args.radius:.2f} m disc (straight line {straight:.2f} m)")
    return 0
