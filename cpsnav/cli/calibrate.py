"""`cpsnav calibrate-ground SOURCE --frames N --out FILE`: record the empty-floor ground model."""

from __future__ import annotations

import sys

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("calibrate-ground", aliases=["calibrate"],
                       help="build the ground model (paper Sec. III-A) from N frames of empty floor")
    p.add_argument("source", metavar="SOURCE", help="depth URL (freenect://0, bag:..., sim:...) or image file/dir/glob")
    p.add_argument("--frames", type=int, default=30, help="frames to combine (per-pixel median, bounded memory for any N; default 30)")
    p.add_argument("--out", required=True, metavar="FILE", help="where to write the model (.npz)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scale", type=float, metavar="MM_PER_UNIT", help="for image files: millimetres per unit")
    g.add_argument("--tum", action="store_true", help="for image files: TUM units (5000 per metre)")
    p.add_argument("--min-valid", type=float, default=0.5,
                   help="share of frames a pixel must be valid in, else it is 'no ground' (default 0.5)")
    p.add_argument("--force", action="store_true", help="overwrite FILE")
    p.set_defaults(func=run)


def _frames_from(source: str, n: int, args):
    """Yield up to ``n`` frames from ``source``, one at a time (never all in memory)."""
    from pathlib import Path

    from cpsnav.cli._depthio import read_image_frame, unit_scale
    import hil  # noqa: F401 - registers the sim: depth scheme
    from cpsnav.depth import open_source

    mm = unit_scale(args)
    p = Path(source)
    scheme_less = ":" not in source or p.exists()
    if scheme_less and p.is_file():  # one image: read it directly
        yield read_image_frame(source, mm)
        return
    url = source
    if scheme_less and (args.tum or args.scale is not None):
        url = f"file:{source}?" + ("tum=1" if args.tum else f"scale={mm}")
    with open_source(url) as src:
        for _ in range(n):
            f = src.read()
            if f is None:
                return
            yield f


def run(args) -> int:
    from pathlib import Path

    from cpsnav.cli import CliError
    from cpsnav.guidance import GroundModel

    if args.frames < 1:
        raise CliError(f"--frames must be >= 1, got {args.frames}")
    if not 0.0 < args.min_valid <= 1.0:
        raise CliError(f"--min-valid must be in (0, 1], got {args.min_valid}")
    out = Path(args.out)
    if out.exists() and not args.force:
        raise CliError(f"{out} exists (use --force to overwrite)")
    from cpsnav.cli._paths import check_output_file

    check_output_file(out, "--out")
    from cpsnav.groundcal import GroundAccumulator

    acc = GroundAccumulator()  # running per-pixel median: bounded memory whatever --frames is
    for frame in _frames_from(args.source, args.frames, args):
        acc.add(frame)
    if not acc.count:
        raise CliError(f"{args.source}: the source delivered no frames")
    model = GroundModel(acc.median(args.min_valid), acc.count)
    model.save(out)
    valid = float((model.depth_m == model.depth_m).mean())
    n = acc.count
    note = "" if n >= args.frames else f" (source ended after {n} of {args.frames})"
    print(f"ground model: {n} frames{note}, {model.shape[1]}x{model.shape[0]}, "
          f"{100 * valid:.1f}% valid pixels -> {out}", file=sys.stderr)
    return 0
