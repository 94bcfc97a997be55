"""Bag replay throughput: frames/s of ``bag:`` replay (read + decode to float32 metres) as a ratio
to rosbags' own raw message iteration on the same bag (target >= 0.9), for each format and
encoding, 200 640x480 frames built from the real depth frames; warm page cache, best of 3."""

from __future__ import annotations

import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = (ROOT / ".." / "shared" / "data" / "real-depth").resolve()
N = 200


def _raw_rate(path: Path, topic: str) -> float:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        t = time.perf_counter()
        n = sum(1 for _ in r.messages(connections=conns))
        return n / (time.perf_counter() - t)


def _replay_rate(url: str) -> float:
    from cpsnav.depth import open_source

    with open_source(url) as src:
        t = time.perf_counter()
        n = sum(1 for _ in src)
        return n / (time.perf_counter() - t)


def main() -> None:
    from cpsnav.depth import open_source
    from cpsnav.record import Recorder

    frames = list(open_source(f"file:{REAL}/slambook2_ch5_rgbd_depth_*.pgm"))
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        for enc in ("32FC1", "16UC1"):
            for suffix, compress in (("bag", False), ("mcap", False), ("db3", False), ("bag", True), ("mcap", True)):
                name = f"{suffix}{'_z' if compress else ''}_{enc}"
                out = tmp / f"{name}.{suffix}"
                t = time.perf_counter()
                with Recorder(out, depth_encoding=enc, compress=compress) as rec:
                    for i in range(N):
                        rec.write_depth(replace(frames[i % 3], seq=i, stamp_s=i / 30))
                write_fps = N / (time.perf_counter() - t)
                topic = "/camera/depth/image" if enc == "32FC1" else "/camera/depth/image_raw"
                raw = max(_raw_rate(rec.path, topic) for _ in range(3))
                ours = max(_replay_rate(f"bag:{out}") for _ in range(3))
                print(f"bag_replay_{name}: {ours:.0f} frames/s (ratio {ours / raw:.2f}x vs rosbags raw read "
                      f"{raw:.0f} frames/s; target >= 0.9x)")
                print(f"bag_record_{name}: {write_fps:.0f} frames/s (ratio {write_fps / 30:.1f}x vs 30 Hz sensor)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
