"""Recordings survive their writer: SIGKILL mid-recording leaves frames that the salvage reader
recovers in every bag format (sqlite3 commits as it goes), and run recordings replay in every
format (also without a ground model)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _poll import wait_until

from cpsnav.cli import main
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.record import Recorder, read_ground, read_recording

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "PYTHONUNBUFFERED": "1"}


# The writer: full-size (640x480 32FC1, 1.2 MB) frames into a Recorder as fast as it goes,
# printing the count of frames handed over (and returned from write_depth) after each one.
WRITER = """
import sys, numpy as np
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.record import Recorder
rec = Recorder(sys.argv[1])
intr = Intrinsics.kinect_v1()
for i in range(10 ** 6):
    d = np.full((480, 640), 1.0 + (i % 100) * 0.01, np.float32)
    rec.write_depth(DepthFrame(0.05 * i, d, intr, i))
    rec.write_command(0.05 * i, 0.1, 0.0)
    print(i + 1, flush=True)
"""


def _written(out: Path) -> int:
    lines = out.read_text().split()
    return int(lines[-1]) if lines else 0


def test_sigkill_mid_recording_every_format_frames_recovered(tmp_path):
    procs = {}
    for name in ("k.bag", "k.mcap", "k.db3"):
        d = tmp_path / name.replace(".", "_")
        d.mkdir()
        with open(d / "out", "wb") as fh:
            procs[name] = (subprocess.Popen([sys.executable, "-c", WRITER, str(d / name)], cwd=d, env=ENV,
                                            stdin=subprocess.DEVNULL, stdout=fh), d)
    try:
        for name, (p, d) in procs.items():
            wait_until(lambda: _written(d / "out") >= 12 or p.poll() is not None, 60.0, every_s=0.01)
            assert p.poll() is None and _written(d / "out") >= 12, name
            p.send_signal(signal.SIGKILL)  # mid-recording: somewhere inside the next frames
        for p, _ in procs.values():
            assert p.wait(timeout=10) == -signal.SIGKILL
    finally:
        for p, _ in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    for name, (p, d) in procs.items():
        seen = _written(d / "out")
        path = d / name if (d / name).is_file() else d / "k"  # .db3: a ROS 2 bag directory
        if path.is_dir():
            assert not (path / "metadata.yaml").exists()  # killed: no metadata, salvage reads it
        damage = []
        got = read_recording(path, on_damage=damage.append)
        assert damage and damage[0].salvaged, name
        n = len(got.depth)
        if name.endswith(".db3"):
            assert n >= seen, (name, n, seen)  # committed with every frame
        else:  # the chunk being filled (~1 MB, one frame) dies with the process
            assert n >= seen - 2 and n >= 10, (name, n, seen)
        assert [f.seq for f in got.depth] == list(range(n))
        assert all(f.depth_m.shape == (480, 640) and f.depth_m[0, 0] == np.float32(1.0 + (f.seq % 100) * 0.01)
                   for f in got.depth)


def _frame(i: int) -> DepthFrame:
    d = np.full((24, 32), 2.0, np.float32)
    d[:, :8] = 1.0 + 0.01 * i
    return DepthFrame(0.1 * i, d, Intrinsics(28.0, 28.0, 16.0, 12.0, 32, 24), i)


def test_sqlite_bag_closed_normally_is_plain_and_strict_readable(tmp_path):
    with Recorder(tmp_path / "ok.db3") as rec:
        for i in range(3):
            rec.write_depth(_frame(i))
    assert sorted(os.listdir(rec.path)) == ["metadata.yaml", "ok.db3"]  # no -wal / -shm left behind
    with open(rec.storage_file, "rb") as fh:
        assert fh.read(20)[18:20] == b"\x01\x01"  # rollback journal again (WAL would be 2, 2)
    assert len(read_recording(rec.path, strict=True).depth) == 3


@pytest.mark.parametrize("name", ["run.bag", "run.mcap", "run.db3"])
def test_replay_of_run_recordings_every_format_without_ground(tmp_path, capsys, name):
    src = tmp_path / "src.bag"
    with Recorder(src) as rec:
        for i in range(40):
            rec.write_depth(_frame(i))
    out = tmp_path / name
    assert main(["run", "--port", "emu://", "--depth", f"bag:{src}?rate=realtime", "--seconds", "1.0",
                 "--record", str(out), "--quiet"]) == 0
    path = out if out.exists() else out.with_suffix("")
    assert read_ground(path) is None  # the run had no ground model: nothing on /cpsnav/ground
    capsys.readouterr()
    assert main(["replay", str(path), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ground"] == "none" and r["frames"] >= 1 and r["ticks"] >= 1 and r["identical"], r
