"""Fixtures for the depth-source tests: the real frames of ../shared/data/real-depth and a
fakenect dump synthesised from them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
REAL = (ROOT / ".." / "shared" / "data" / "real-depth").resolve()
PGMS = sorted(REAL.glob("slambook2_ch5_rgbd_depth_*.pgm"))
TUM = REAL / "tum_fr2_desk_slambook2_ch7_1_depth.png"
FAKENECT_DIR = Path("/usr/lib/x86_64-linux-gnu/fakenect")
#: recorded time between the frames of the synthetic fakenect dump [s]
FAKENECT_FRAME_S = 0.25
#: length of the dump's playback [s]: beyond any test's hang guard
FAKENECT_PLAYBACK_S = 90.0


@pytest.fixture(scope="session")
def real_dir() -> Path:
    if len(PGMS) != 3 or not TUM.is_file():
        pytest.skip(f"real depth frames not found in {REAL}")
    return REAL


@pytest.fixture(scope="session")
def real_frames(real_dir):
    """The three ch5 frames (mm) and the TUM frame, as DepthFrames with ns-exact stamps."""
    from cpsnav.depth import open_source

    frames = list(open_source(f"file:{real_dir}/slambook2_ch5_rgbd_depth_*.pgm?fps=30"))
    frames += [f for f in open_source(f"file:{TUM}?tum=1")]
    from dataclasses import replace

    return [replace(f, seq=i, stamp_s=round(i * 1e9 / 30) / 1e9) for i, f in enumerate(frames)]


def raw_from_metres(z_m: np.ndarray) -> np.ndarray:
    """Metric depth -> Kinect v1 raw 11-bit via the inverse of the inverse-linear fit."""
    raw = np.full(z_m.shape, 2047, np.uint16)
    ok = np.isfinite(z_m) & (z_m > 0.5) & (z_m < 8.0)
    raw[ok] = np.clip(np.round((3.3309495161 - 1.0 / z_m[ok]) / 0.0030711016), 0, 1080).astype(np.uint16)
    return raw


@pytest.fixture
def fakenect_dump(tmp_path, real_frames):
    """A fakenect dump directory (INDEX.txt + native-endian P5 depth files): 8 files cycling
    through the three ch5 frames, then symlinks to them for FAKENECT_PLAYBACK_S of playback in
    all. Returns (dir, list of the 8 raw uint16 arrays in order).

    fakenect plays the dump on the wall clock at its recorded times, whether or not anyone reads
    it, and Debian's 0.5.3 does not loop: at the end of the index its sync thread stops and a
    reader waits for ever. So the frames are FAKENECT_FRAME_S apart (a reader on a loaded machine
    must get each frame before the next replaces it) and the index runs far longer than any test
    reads (a slow reader must not run off its end)."""
    d = tmp_path / "dump"
    d.mkdir()
    names, raws = [], []
    n = int(FAKENECT_PLAYBACK_S / FAKENECT_FRAME_S)
    for i in range(n):
        name = f"d-{1000.0 + i * FAKENECT_FRAME_S:f}-{(i + 1) * 2000000}.pgm"
        if i < 8:
            raw = raw_from_metres(real_frames[i % 3].depth_m.astype(np.float64))
            (d / name).write_bytes(b"P5 640 480 65535\n" + raw.astype("<u2").tobytes())
            raws.append(raw)
        else:
            (d / name).symlink_to(names[i % 8])
        names.append(name)
    (d / "INDEX.txt").write_text("\n".join(names) + "\n")
    return d, raws


def run_cli(*args: str, env: dict | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "cpsnav", *args], cwd=ROOT, env=e, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli
