"""Bag replay throughput: frames/s of ``bag:`` replay (read + decode to float32 metres, NaN = no
data) as a ratio to rosbags' own raw message iteration (``AnyReader.messages`` on the depth
topic, no decoding) on the same bag, in the same run, over the same frames (target >= 0.9), for
each format and encoding: 200 640x480 frames built from the real depth frames, warm page cache.
Each repetition times the reference and the replay back to back; the ratio is the median of the
per-repetition ratios, the rates are the best repetition.

Extra lines: ``bag_replay_kept_*`` keeps every frame (no buffer recycling: the cost of a fresh
1.2 MB array per frame), ``bag_replay_reuse_*`` is the opt-in single reused output buffer,
``bag_salvage_*`` replays the same bag with its index cut off (salvage reader)."""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = (ROOT / ".." / "shared" / "data" / "real-depth").resolve()
N = 200
REPS = 5


def _raw(path: Path, topic: str) -> tuple[int, float]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        t = time.perf_counter()
        n = sum(1 for _ in r.messages(connections=conns))
        return n, time.perf_counter() - t


def _replay(path: Path, keep: bool = False, **kw) -> tuple[int, float]:
    from cpsnav.sources.bag import BagSource

    with BagSource(path, on_damage=None, **kw) as src:
        t = time.perf_counter()
        if keep:
            n = len(list(src))
        else:
            n = sum(1 for _ in src)
        return n, time.perf_counter() - t


def _compare(ref, ours) -> tuple[float, float, float]:
    rates, ratios = ([], []), []
    for _ in range(REPS):
        (n0, t0), (n1, t1) = ref(), ours()
        if n0 != n1 or n0 == 0:
            raise RuntimeError(f"frame counts differ: rosbags {n0}, replay {n1}")
        rates[0].append(n0 / t0)
        rates[1].append(n1 / t1)
        ratios.append(t0 / t1)
    return max(rates[1]), max(rates[0]), statistics.median(ratios)


def main() -> None:
    from cpsnav.depth import open_source
    from cpsnav.record import Recorder

    frames = list(open_source(f"file:{REAL}/slambook2_ch5_rgbd_depth_*.pgm"))
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        for enc in ("16UC1", "32FC1"):
            topic = "/camera/depth/image" if enc == "32FC1" else "/camera/depth/image_raw"
            for suffix, compress in (("bag", False), ("mcap", False), ("db3", False), ("bag", True), ("mcap", True)):
                name = f"{suffix}{'_z' if compress else ''}_{enc}"
                out = tmp / f"{name}.{suffix}"
                t = time.perf_counter()
                with Recorder(out, depth_encoding=enc, compress=compress) as rec:
                    for i in range(N):
                        rec.write_depth(replace(frames[i % 3], seq=i, stamp_s=i / 30))
                write_fps = N / (time.perf_counter() - t)
                ours, raw, ratio = _compare(lambda: _raw(rec.path, topic), lambda: _replay(rec.path))
                print(f"bag_replay_{name}: {ours:.0f} frames/s (ratio {ratio:.2f}x vs rosbags raw read "
                      f"{raw:.0f} frames/s; target >= 0.9x)", flush=True)
                if suffix == "bag" and not compress:
                    for label, kw in (("kept", dict(keep=True)), ("reuse", dict(reuse_buffers=True))):
                        o, r, q = _compare(lambda: _raw(rec.path, topic), lambda: _replay(rec.path, **kw))
                        print(f"bag_replay_{label}_{name}: {o:.0f} frames/s (ratio {q:.2f}x vs rosbags raw "
                              f"read {r:.0f} frames/s)", flush=True)
                if suffix in ("bag", "mcap") and not compress:
                    cut = tmp / f"cut_{name}.{suffix}"
                    data = rec.storage_file.read_bytes()
                    cut.write_bytes(data[:len(data) - 4096])  # index / summary lost
                    o, r, q = _compare(lambda: _raw(rec.path, topic), lambda: _replay(cut))
                    print(f"bag_salvage_{name}: {o:.0f} frames/s (ratio {q:.2f}x vs rosbags raw read of the "
                          f"intact bag {r:.0f} frames/s)", flush=True)
                print(f"bag_record_{name}: {write_fps:.0f} frames/s (ratio {write_fps / 30:.1f}x vs 30 Hz sensor)",
                      flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
