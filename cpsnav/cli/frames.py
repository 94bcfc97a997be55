"""``cpsnav frames URL``: one JSON line per depth frame, optionally colour-mapped PNGs."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

__all__ = ["register", "run", "frame_stats", "colorize"]


def register(sub) -> None:
    p = sub.add_parser("frames", help="print one JSON line per frame of a depth source",
                       description="Read a depth source (freenect://0, openni2://, freenect2://, "
                                   "bag:PATH?topic=.., sim:WORLD.yaml, or an image path) and print one JSON "
                                   "line per frame: seq, stamp_s, width, height, valid_fraction, min_m, median_m.")
    p.add_argument("url", help="depth source URL")
    p.add_argument("--count", type=int, default=None, metavar="N", help="stop after N frames (default: all)")
    p.add_argument("--png-dir", type=Path, default=None, metavar="DIR",
                   help="also write colour-mapped frames DIR/frame_SEQ.png (near = red, far = blue, no data = black)")
    p.add_argument("--max-m", type=float, default=5.0, help="far end of the colour scale in metres (default 5)")
    p.set_defaults(func=run)


def frame_stats(frame) -> dict:
    import numpy as np

    d = frame.depth_m
    valid = d[np.isfinite(d)]
    n = d.size
    return {
        "seq": int(frame.seq),
        "stamp_s": float(frame.stamp_s),
        "width": int(frame.width),
        "height": int(frame.height),
        "valid_fraction": round(valid.size / n, 6) if n else 0.0,
        "min_m": round(float(valid.min()), 4) if valid.size else None,
        "median_m": round(float(np.median(valid)), 4) if valid.size else None,
    }


def colorize(depth_m, min_m: float = 0.4, max_m: float = 5.0):
    """float metres -> BGR uint8 image (TURBO colour map, near = red, far = blue, NaN = black)."""
    import cv2
    import numpy as np

    d = np.asarray(depth_m, np.float32)
    ok = np.isfinite(d)
    t = np.zeros(d.shape, np.float64)  # float64: any finite scale (--max-m 1e300) stays finite
    t[ok] = (d[ok].astype(np.float64) - min_m) / max(max_m - min_m, 1e-6)
    u8 = (255 - np.clip(t, 0, 1) * 255).astype(np.uint8)
    img = cv2.applyColorMap(u8, cv2.COLORMAP_TURBO)
    img[~ok] = 0
    return img


def run(args) -> int:
    from cpsnav.cli import CliError

    if args.count is not None and args.count < 1:
        raise CliError("--count must be >= 1")
    if not (args.max_m > 0 and math.isfinite(args.max_m)):
        raise CliError("--max-m must be a positive number of metres")
    if args.png_dir is not None:
        try:
            args.png_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CliError(f"--png-dir {args.png_dir}: {exc.strerror or exc}") from None
        if not os.access(args.png_dir, os.W_OK):
            raise CliError(f"--png-dir {args.png_dir}: not writable")
    import hil  # noqa: F401 - registers the sim: depth scheme
    from cpsnav.depth import open_source

    n = 0
    with open_source(args.url) as src:
        for frame in src:
            print(json.dumps(frame_stats(frame)), flush=True)
            if args.png_dir is not None:
                import cv2

                out = args.png_dir / f"frame_{frame.seq:06d}.png"
                if not cv2.imwrite(str(out), colorize(frame.depth_m, max_m=args.max_m)):
                    raise OSError(f"{out}: cannot write PNG")
            n += 1
            if args.count is not None and n >= args.count:
                break
    if n == 0:
        print(f"cpsnav frames: {args.url}: no frames", file=sys.stderr)
        return 1
    return 0
