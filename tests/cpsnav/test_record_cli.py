"""`cpsnav record` and `cpsnav frames` end to end, including SIGINT mid-recording."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
REAL = (ROOT / ".." / "shared" / "data" / "real-depth").resolve()


@pytest.fixture(scope="module")
def real():
    if not (REAL / "slambook2_ch5_rgbd_depth_1.pgm").is_file():
        pytest.skip(f"real depth frames not found in {REAL}")
    return REAL


def cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "cpsnav", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_frames_json_lines_and_png_dir(real, tmp_path):
    import cv2

    r = cli("frames", f"file:{real}/*.pgm", "--count", "2", "--png-dir", str(tmp_path / "png"))
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(rows) == 2
    assert set(rows[0]) == {"seq", "stamp_s", "width", "height", "valid_fraction", "min_m", "median_m"}
    assert rows[0]["median_m"] == pytest.approx(2.915, abs=1e-3) and rows[0]["min_m"] == pytest.approx(0.946, abs=1e-4)
    assert rows[1]["valid_fraction"] == pytest.approx(1 - 0.307, abs=1e-3)
    img = cv2.imread(str(tmp_path / "png" / "frame_000000.png"))
    assert img.shape == (480, 640, 3)
    src = cv2.imread(str(real / "slambook2_ch5_rgbd_depth_1.pgm"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(img.reshape(-1, 3).any(axis=1), (src > 0).reshape(-1))  # black = no data
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a colour map, not a flat image


@pytest.mark.parametrize("args, code, needle", [
    (["frames", "bag:/nonexistent/x.bag"], 1, "no such bag"),
    (["frames", "nosuch://0"], 1, "unknown depth source scheme"),
    (["frames", "/nonexistent.png", "--count", "0"], 2, "--count"),
    (["record", "--depth", "/nonexistent.png", "--out", "/tmp/never-written.bag", "--frames", "0"], 2, "--frames"),
    (["record", "--depth", "/nonexistent.png", "--out", "/tmp/never-written.bag"], 1, "no such file"),
])
def test_bad_input_one_line_errors(args, code, needle):
    r = cli(*args)
    assert r.returncode == code, (r.stdout, r.stderr)
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("out", ["r.bag", "r.mcap", "r.db3"])
def test_record_frames_then_replay(real, tmp_path, out):
    r = cli("record", "--depth", f"file:{real}/*.pgm?loop=1", "--out", str(tmp_path / out), "--frames", "5",
            "--encoding", "16UC1")
    assert r.returncode == 0, r.stderr
    assert "wrote 5 frames" in r.stderr
    r2 = cli("frames", f"bag:{tmp_path / out}")
    rows = [json.loads(line) for line in r2.stdout.splitlines()]
    assert [row["seq"] for row in rows] == [0, 1, 2, 3, 4]
    assert rows[3]["median_m"] == rows[0]["median_m"] == pytest.approx(2.915, abs=1e-3)
    again = cli("record", "--depth", f"file:{real}/*.pgm", "--out", str(tmp_path / out))
    assert again.returncode == 1 and "not overwriting" in again.stderr


def test_record_source_failure_leaves_readable_bag(real, tmp_path):
    d = tmp_path / "imgs"
    d.mkdir()
    for i, p in enumerate(sorted(real.glob("*.pgm"))):
        shutil.copy(p, d / f"{i}.pgm")
    (d / "9.pgm").write_bytes(b"P5 garbage")
    r = cli("record", "--depth", f"file:{d}", "--out", str(tmp_path / "f.mcap"))
    assert r.returncode == 1
    assert "not a readable" in r.stderr and "stopped after 3 frames" in r.stderr and "Traceback" not in r.stderr
    from cpsnav.record import read_recording

    assert len(read_recording(tmp_path / "f.mcap").depth) == 3


@pytest.mark.parametrize("out", ["s.bag", "s.mcap", "s.db3"])
def test_sigint_mid_recording_leaves_every_frame_readable(real, tmp_path, out):
    proc = subprocess.Popen(
        [sys.executable, "-m", "cpsnav", "record", "--depth", f"file:{real}/*.pgm?loop=1&rate=realtime&fps=60",
         "--out", str(tmp_path / out), "--encoding", "16UC1"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    started = threading.Event()

    def pump():
        for line in proc.stderr:
            lines.append(line)
            if "recording" in line and "frames" in line:
                started.set()

    t = threading.Thread(target=pump, daemon=True)
    t.start()
    try:
        assert started.wait(30), "".join(lines)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 130, "".join(lines)  # Ctrl-C: complete bag, exit 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    t.join(10)
    final = [ln for ln in lines if "wrote" in ln]
    assert final and "(interrupted)" in final[-1], "".join(lines)
    n = int(final[-1].split("wrote ")[1].split(" frames")[0])
    assert n >= 1
    from cpsnav.record import read_recording

    rec = read_recording(tmp_path / out)
    assert len(rec.depth) == n
    assert [f.seq for f in rec.depth] == list(range(n))
