"""``--live [HOST:PORT]``, ``--live-rate``, ``--mcap PATH``: the Foxglove sink for sim, run and replay
(:mod:`cpsnav.live`; the world geometry is handed over as plain data from here)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_live_args", "make_live_sinks", "world_scene", "recorded_world_scene", "report"]


def add_live_args(p, *, lockstep: bool = False) -> None:
    p.add_argument("--live", nargs="?", const="", default=None, metavar="HOST:PORT",
                   help="stream the run to Foxglove over its WebSocket protocol (default 127.0.0.1:8765; "
                        "port 0: any free port); needs `pip install 'cpsnav[live]'`")
    p.add_argument("--mcap", type=Path, default=None, metavar="PATH",
                   help="write the Foxglove channels (the same as --live) to one MCAP file")
    if lockstep:
        p.add_argument("--live-rate", default=None, metavar="X|max",
                       help="with --live in lockstep: pace to X times real time (default 1), or 'max' (no pacing)")


def _rate(text: str | None) -> float | None:
    from cpsnav.cli import CliError

    if text is None:
        return 1.0
    if str(text).strip().lower() == "max":
        return None
    try:
        r = float(text)
    except ValueError:
        r = math.nan
    if not (r > 0 and math.isfinite(r)):
        raise CliError(f"--live-rate: expected a positive number or 'max', got {text!r}")
    return r


def world_scene(world: Any):
    """A :class:`cpsnav.live.WorldScene` from a ``hil.world.World``."""
    from cpsnav.live import WorldScene

    boxes = tuple((b.x_m, b.y_m, b.length_m, b.width_m, b.yaw_rad, b.height_m) for b in world.solid_boxes())
    cyl = tuple((c.x_m, c.y_m, c.radius_m, c.height_m) for c in world.cylinders)
    g, b = world.goal, world.bounds
    return WorldScene(world.name, boxes, cyl, None if g is None else (g.x_m, g.y_m, g.radius_m),
                      None if b is None else (b.x_min_m, b.x_max_m, b.y_min_m, b.y_max_m))


def recorded_world_scene(info: Any):
    """Replay: the scene of the recorded world (``RunInfo.world``, a shipped world's name or a
    world file), None if it is not known here."""
    if not info.world:
        return None
    from cpsnav.errors import CpsnavError
    from hil.lockstep import resolve_world

    try:
        return world_scene(resolve_world(info.world, info.config))
    except (CpsnavError, OSError, ValueError):
        return None


def make_live_sinks(args, *, scene: Any = None, scene_for: Any = None, world_frame: bool = False,
                    lossless: bool = False, pace: bool = False, prog: str = "cpsnav") -> list:
    """The sinks for ``--live`` / ``--mcap`` (empty if neither): a :class:`cpsnav.live.FoxgloveSink`
    and, in lockstep with ``--live``, a :class:`cpsnav.live.Pacer`. Prints where to connect.
    ``scene`` / ``scene_for(info)``: the world's geometry, or how to find it at the start."""
    from cpsnav.cli import CliError

    live = getattr(args, "live", None)
    mcap = getattr(args, "mcap", None)
    if live is None and mcap is None:
        if getattr(args, "live_rate", None) is not None:
            raise CliError("--live-rate needs --live")
        return []
    from cpsnav import live as lv

    addr = None
    if live is not None:
        try:
            addr = lv.parse_live_address(live)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        if addr[0] in ("0.0.0.0", "::"):
            print(f"{prog}: note: --live {addr[0]} listens on every network interface", file=sys.stderr)
    if mcap is not None:
        from cpsnav.cli._paths import check_output_file

        check_output_file(mcap, "--mcap", (".mcap",))
    rate = _rate(getattr(args, "live_rate", None)) if pace and live is not None else None
    sink = lv.FoxgloveSink(live=addr, mcap=mcap, scene=scene, scene_for=scene_for, world_frame=world_frame,
                           lossless=lossless, allow_overwrite=True, image_hz=lv.LIVE_IMAGE_HZ)
    if sink.port is not None:
        print(f"{prog}: Foxglove live view on ws://{addr[0]}:{sink.port} (open connection -> Foxglove WebSocket; "
              f"layout: docs/foxglove-layout.json)", file=sys.stderr, flush=True)
    sinks: list = [sink]
    if rate is not None:
        sinks.append(lv.Pacer(rate))
    return sinks


def report(sinks: list, prog: str = "cpsnav") -> None:
    """One line on stderr: what the live sink streamed and dropped, and a worker error if any."""
    from cpsnav import live as lv

    for s in sinks:
        if hasattr(s, "published"):
            s.close()
            where = []
            if s.port is not None:
                where.append(f"live :{s.port}")
            if s.mcap_path is not None:
                where.append(f"mcap {s.mcap_path}")
            print(f"{prog}: foxglove ({', '.join(where)}): {s.published} ticks published, {s.dropped} dropped, "
                  f"{s.images_skipped} frames not imaged (images at most {lv.LIVE_IMAGE_HZ:g} Hz)"
                  + (f"; error: {s.error}" if s.error is not None else ""), file=sys.stderr)
