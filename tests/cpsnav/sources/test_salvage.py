"""Damaged bags: truncated files, killed writers, corrupt chunks, garbage and wrong file types.

Bags are recorded in tmp_path from the real frames with the Recorder, then cut or corrupted; the
frames before the damage must come back bit-exact, with exactly one damage report."""

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from cpsnav.errors import BagError
from cpsnav.record import Recorder, read_recording
from cpsnav.sources.bag import BagDamage, BagSource
from cpsnav.sources.salvage import SalvageError, SalvageReader

N = 8


@pytest.fixture(scope="module")
def mm_frames(real_dir):
    """N 640x480 frames cycling through the three millimetre frames (exact in 16UC1)."""
    from cpsnav.depth import open_source

    base = list(open_source(f"file:{real_dir}/slambook2_ch5_rgbd_depth_*.pgm"))
    return [replace(base[i % 3], seq=i, stamp_s=round(i * 1e9 / 30) / 1e9) for i in range(N)]


def _record(path, frames, **kw):
    with Recorder(path, depth_encoding="16UC1", **kw) as rec:
        for f in frames:
            rec.write_depth(f)
            rec.write_odometry(f.stamp_s, 0.5 * f.seq, 0.0, 0.0, 0.1, 0.0)
    return rec


def _cut(rec, tmp_path, n, name):
    """A copy of the recording's storage file cut to ``n`` bytes, under the same suffix."""
    data = rec.storage_file.read_bytes()
    out = tmp_path / f"{name}{rec.storage_file.suffix}"
    out.write_bytes(data[:n])
    return out


def _replay(path, **kw):
    damages = []
    with BagSource(path, on_damage=damages.append, **kw) as src:
        frames = list(src)
    return frames, damages


def _assert_prefix(got, frames):
    assert len(got) <= len(frames)
    for g, f in zip(got, frames):
        assert np.array_equal(g.depth_m, f.depth_m, equal_nan=True)
        assert g.stamp_s == f.stamp_s and g.seq == f.seq
        assert g.intrinsics == f.intrinsics  # from the salvaged CameraInfo


def _payload_spans(data: bytes, frames):
    """(start, end) of each frame's 16UC1 pixel bytes in an uncompressed bag file. The pixels
    are the last field of sensor_msgs/Image, so a message is complete iff its end is in the file."""
    spans, pos = [], 0
    for f in frames:
        px = np.rint(np.nan_to_num(f.depth_m, nan=0.0) * 1000).astype("<u2").tobytes()
        start = data.index(px, pos)
        spans.append((start, start + len(px)))
        pos = start + len(px)
    return spans


@pytest.mark.parametrize("suffix", ["bag", "mcap"])
def test_truncated_uncompressed_bag_yields_exactly_the_complete_frames(tmp_path, mm_frames, suffix):
    rec = _record(tmp_path / f"full.{suffix}", mm_frames)
    data = rec.storage_file.read_bytes()
    spans = _payload_spans(data, mm_frames)
    cuts = {
        "inside the first message": (spans[0][0] + 1000, 0),
        "mid-message": ((spans[3][0] + spans[3][1]) // 2, 3),
        "one byte short of a message": (spans[3][1] - 1, 3),
        "right after a message": (spans[3][1], 4),
        "between the first chunks": (spans[2][0] - 40, 2),
        "mid-chunk, last frame": (spans[-1][0] + 5, N - 1),
        "summary/index lost": (len(data) - 7, N),
    }
    for what, (n, want) in cuts.items():
        path = _cut(rec, tmp_path, n, what.replace(" ", "_").replace("/", "_").replace(",", ""))
        if want == 0:
            with pytest.raises(BagError) as ei:
                _replay(path)
            msg = str(ei.value)
            assert "\n" not in msg and "damaged bag" in msg and f"of {n}" in msg, (what, msg)
            continue
        got, damages = _replay(path)
        assert len(got) == want, what
        _assert_prefix(got, mm_frames)
        assert len(damages) == 1 and damages[0].salvaged and damages[0].frames == want, what
        text = str(damages[0])
        assert "\n" not in text and f"salvaged {want} depth frame" in text and str(n) in text


@pytest.mark.parametrize("suffix", ["bag", "mcap"])
def test_truncated_compressed_bag_yields_a_growing_exact_prefix(tmp_path, mm_frames, suffix):
    rec = _record(tmp_path / f"z.{suffix}", mm_frames, compress=True)  # ROS1 lz4 / MCAP zstd chunks
    size = rec.storage_file.stat().st_size
    counts = []
    for frac in (0.3, 0.55, 0.8):
        got, damages = _replay(_cut(rec, tmp_path, int(size * frac), f"c{int(frac * 100)}"))
        _assert_prefix(got, mm_frames)
        assert len(damages) == 1 and damages[0].frames == len(got)
        counts.append(len(got))
    # compressed frames shrink to ~1/3: a cut at 30 % leaves whole chunks, and more file -> more frames
    assert counts[0] >= 1 and counts == sorted(counts) and counts[-1] > counts[0]
    got, _ = _replay(_cut(rec, tmp_path, size - 7, "nosummary"))
    assert len(got) == N
    _assert_prefix(got, mm_frames)


def test_truncated_sqlite_bag_yields_the_readable_rows(tmp_path, mm_frames):
    rec = _record(tmp_path / "s.db3", mm_frames)
    size = rec.storage_file.stat().st_size
    counts = []
    # rows are reached through sqlite's B-tree: a row whose tree page was moved to the end of the
    # file by a later page split is lost with the tail even though its data is still there
    for frac in (0.5, 0.8):
        path = _cut(rec, tmp_path, int(size * frac), f"s{int(frac * 100)}")
        got, damages = _replay(path)
        _assert_prefix(got, mm_frames)
        assert len(damages) == 1 and "sqlite" in damages[0].where
        counts.append(len(got))
    assert 1 <= counts[0] < counts[1] < N
    # the cut file itself is untouched (read-only, immutable)
    assert path.stat().st_size == int(size * 0.8) and not list(tmp_path.glob("*-journal"))


def test_salvaged_recording_keeps_odometry_and_reports_once(tmp_path, mm_frames):
    rec = _record(tmp_path / "r.bag", mm_frames)
    spans = _payload_spans(rec.storage_file.read_bytes(), mm_frames)
    damages = []
    r = read_recording(_cut(rec, tmp_path, spans[5][0] + 10, "r5"), on_damage=damages.append)
    assert len(r.depth) == 5 and len(damages) == 1
    _assert_prefix(r.depth, mm_frames)
    assert [o.x_m for o in r.odometry] == [0.5 * i for i in range(5)]  # odometry follows each frame
    with pytest.raises(BagError, match="cannot read bag"):
        read_recording(tmp_path / "r5.bag", strict=True)


def test_corrupt_chunk_with_intact_index_stops_at_the_damage(tmp_path, mm_frames):
    rec = _record(tmp_path / "x.bag", mm_frames, compress=True)
    data = bytearray(rec.storage_file.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4000] = b"\xa5" * 4000
    (tmp_path / "x2.bag").write_bytes(bytes(data))
    got, damages = _replay(tmp_path / "x2.bag")  # rosbags opens it; a chunk fails to decompress
    assert 1 <= len(got) < N
    _assert_prefix(got, mm_frames)
    assert len(damages) == 1 and not damages[0].salvaged and damages[0].frames == len(got)
    with pytest.raises(BagError, match="damaged after"):
        _replay(tmp_path / "x2.bag", strict=True)


_KILLED_WRITER = """
import os, sys
from dataclasses import replace
from cpsnav.depth import open_source
from cpsnav.record import Recorder
frames = list(open_source(sys.argv[2] + "/slambook2_ch5_rgbd_depth_*.pgm"))
rec = Recorder(sys.argv[1], depth_encoding="16UC1")
for i in range(int(sys.argv[3])):
    rec.write_depth(replace(frames[i % 3], seq=i, stamp_s=round(i * 1e9 / 30) / 1e9))
    rec.write_odometry(i / 30, 0.1 * i, 0.0, 0.0, 0.0, 0.0)
sys.stdout.flush()
os._exit(0)  # no close(): no index, no summary, no metadata.yaml
"""


@pytest.mark.parametrize("suffix", ["bag", "mcap", "db3"])
def test_killed_writer(tmp_path, real_dir, mm_frames, suffix):
    out = tmp_path / f"killed.{suffix}"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(out), str(real_dir), str(N)], check=True,
                   cwd=root, timeout=60)
    got, damages = _replay(out)  # db3 too: the recorder commits as it goes (WAL)
    assert len(got) >= N - 2  # at most the writer's unflushed tail is lost
    _assert_prefix(got, mm_frames)
    assert len(damages) == 1 and damages[0].salvaged


@pytest.mark.parametrize("name, content", [
    ("empty.bag", b""),
    ("empty.mcap", b""),
    ("empty.db3", b""),
    ("garbage.bag", bytes(range(256)) * 40),
    ("garbage.mcap", b"\x89MCAP0\r\n" + bytes(range(200, 256)) * 10),
    ("garbage.db3", b"SQLite format 3\x00" + b"\xff" * 5000),
    ("header-only.bag", b"#ROSBAG V2.0\n"),
    ("old.bag", b"#ROSBAG V1.2\n" + b"\0" * 100),
])
def test_garbage_and_empty_files_are_one_line_errors(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(BagError) as ei:
        _replay(tmp_path / name)
    msg = str(ei.value)
    assert "\n" not in msg and name in msg and "cannot read bag" in msg


def test_wrong_file_types(tmp_path, real_dir, mm_frames):
    (tmp_path / "png.bag").write_bytes((real_dir / "tum_fr2_desk_slambook2_ch7_1_depth.png").read_bytes())
    with pytest.raises(BagError, match="not a ROS1 bag, MCAP or sqlite3 file"):
        _replay(tmp_path / "png.bag")
    rec = _record(tmp_path / "m.mcap", mm_frames[:2])
    (tmp_path / "m.bag").write_bytes(rec.storage_file.read_bytes())
    with pytest.raises(BagError, match=r"the file is mcap, not ros1 .*rename it to m\.mcap"):
        _replay(tmp_path / "m.bag")
    with pytest.raises(SalvageError, match="empty file"):
        (tmp_path / "e.bag").write_bytes(b"")
        SalvageReader(tmp_path / "e.bag")


def test_cli_salvage_exit_codes(tmp_path, mm_frames, cli):
    rec = _record(tmp_path / "c.bag", mm_frames)
    spans = _payload_spans(rec.storage_file.read_bytes(), mm_frames)
    path = _cut(rec, tmp_path, spans[4][1] + 3, "c4")
    r = cli("frames", f"bag:{path}")
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) == 5
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "damaged bag" in err[0] and "salvaged 5 depth frames" in err[0]
    for args, needle in ((f"bag:{path}?strict=1", "cannot read bag"),
                         (f"bag:{_cut(rec, tmp_path, 300, 'c0')}", "no complete message before the damage")):
        r = cli("frames", args)
        assert r.returncode == 1 and r.stdout == ""
        err = r.stderr.strip().splitlines()
        assert len(err) == 1 and needle in err[0] and "Traceback" not in r.stderr, r.stderr


def test_damage_report_text():
    d = BagDamage(path=__import__("pathlib").Path("/x/y.bag"), frames=1, messages=3,
                  where="truncated record at byte 10 of 20", salvaged=True)
    assert str(d) == ("warning: /x/y.bag: damaged bag (truncated record at byte 10 of 20); salvaged 1 depth "
                      "frame (3 messages) from before the damage")


@pytest.mark.parametrize("suffix, compress", [("bag", False), ("bag", True), ("mcap", False), ("mcap", True),
                                              ("db3", False)])
def test_random_damage_is_frames_or_one_bag_error(tmp_path, suffix, compress):
    """Seeded random cuts and byte flips of small bags: never anything but a prefix of frames
    (with one damage report) or one BagError line."""
    from cpsnav.depth import Intrinsics
    from cpsnav.depth import DepthFrame

    rng = np.random.default_rng(11)
    intr = Intrinsics(40.0, 40.0, 16.0, 12.0, 32, 24)
    small = [DepthFrame(i / 30, rng.integers(0, 5000, (24, 32)).astype(np.float32) / 1000, intr, i) for i in range(12)]
    for f in small:
        f.depth_m[f.depth_m == 0] = np.nan
    rec = _record(tmp_path / f"f.{suffix}", small, compress=compress)
    data = rec.storage_file.read_bytes()
    for k in range(12):
        d = bytearray(data[:int(rng.integers(1, len(data)))] if k % 2 == 0 else data)
        for _ in range(int(rng.integers(0, 4))):
            i = int(rng.integers(0, len(d)))
            d[i:i + 8] = rng.integers(0, 256, len(d[i:i + 8]), dtype=np.uint8).tobytes()
        path = tmp_path / f"fz{k}.{suffix}"
        path.write_bytes(bytes(d))
        try:
            got, damages = _replay(path)
        except BagError as exc:
            assert "\n" not in str(exc)
            continue
        assert len(damages) <= 1 and len(got) <= len(small)
        for g, f in zip(got, small):
            assert g.depth_m.shape == (24, 32)
