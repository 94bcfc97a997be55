"""Bad input on every door of the CLI: one line on stderr, the documented exit code, no traceback.

In-process (``cpsnav.cli.main``) where possible; each case is a regression of a QA finding.
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from cpsnav.cli import main

cv2 = pytest.importorskip("cv2")


def _run(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    return rc, err


def _one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture()
def depth_png(tmp_path):
    img = np.full((48, 64), 1500, np.uint16)
    img[:4] = 0
    path = tmp_path / "d.png"
    assert cv2.imwrite(str(path), img)
    return path


@pytest.mark.parametrize("url, words", [
    ("socket://127.0.0.1:99999", "port must be 1..65535"),
    ("socket://127.0.0.1", "expected socket://HOST:PORT"),
    ("socket://:8101", "expected socket://HOST:PORT"),
    ("emu://?model=p3dx", "baud rate must be a positive integer"),  # with --baud 0
])
def test_port_urls_rejected_clearly(capsys, url, words):
    argv = ["status", "--port", url, "--timeout", "1"]
    if url.startswith("emu://"):
        argv += ["--baud", "0"]
    rc, err = _run(capsys, argv)
    assert rc == 1
    assert words in _one_line(err)


def test_wait_for_huge_timeout_does_not_overflow():
    """`status --seconds 1e300` raised OverflowError from threading (time_t)."""
    from p2os.robot import Robot, _wait_s

    assert _wait_s(1e300) == threading.TIMEOUT_MAX
    assert _wait_s(-1.0) == 0.0
    fake = SimpleNamespace(_lock=threading.RLock())
    fake._cond = threading.Condition(fake._lock)
    assert Robot.wait_for(fake, lambda r: True, 1e300) is True


@pytest.mark.parametrize("extra, words", [
    (["--v", "100", "--w", "0"], "beyond this robot's limit"),
    (["--v", "0.1", "--w", "1e9"], "beyond this robot's limit"),
])
def test_drive_refuses_speeds_beyond_limits(capsys, extra, words):
    rc, err = _run(capsys, ["drive", "--port", "emu://?model=p3dx", "--seconds", "0.2", *extra])
    assert rc == 2
    assert words in _one_line(err)


@pytest.mark.parametrize("rate", ["0.001", "1e9"])
def test_drive_rate_bounded(capsys, rate):
    with pytest.raises(SystemExit) as ei:
        main(["drive", "--port", "emu://", "--v", "0", "--w", "0", "--seconds", "1", "--rate", rate])
    assert ei.value.code == 2
    assert "--rate" in _one_line(capsys.readouterr().err)


def test_emulate_unknown_host_names_the_resolver_error(capsys):
    rc, err = _run(capsys, ["emulate", "--tcp", "no-such-host.invalid:0"])
    assert rc == 1
    line = _one_line(err)
    assert "cannot listen on no-such-host.invalid:0" in line and "Unknown error" not in line


def test_guide_scale_overflow(capsys, depth_png):
    rc, err = _run(capsys, ["guide", str(depth_png), "--scale", "1e300"])
    assert rc == 2
    assert "--scale" in _one_line(err)


@pytest.mark.parametrize("name", ["binary", "yaml12"])
def test_guide_config_binary_and_yaml12(capsys, tmp_path, depth_png, name):
    cfg = tmp_path / "g.yaml"
    if name == "binary":
        cfg.write_bytes(depth_png.read_bytes())
        rc, err = _run(capsys, ["guide", str(depth_png), "--config", str(cfg)])
        assert rc == 2
        assert "not a YAML text file" in _one_line(err)
    else:
        cfg.write_text("kappa1_radps: 1e-3\n")  # YAML 1.1 would read a string
        rc, err = _run(capsys, ["guide", str(depth_png), "--config", str(cfg)])
        assert rc == 0, err


@pytest.mark.parametrize("argv_fn, words", [
    (lambda d, f: ["sim", "--seconds", "1", "--plot", str(d)], "is a directory"),
    (lambda d, f: ["sim", "--seconds", "1", "--plot", str(d / "x.txt")], "expected a file name ending"),
    (lambda d, f: ["sim", "--seconds", "1", "--plot", str(d / "no" / "p.png")], "does not exist"),
    (lambda d, f: ["analyze", "wall", "--plot", str(d)], "is a directory"),
    (lambda d, f: ["analyze", "smc", "--case", "line", "--plot", str(d / "no" / "p.png")], "does not exist"),
    (lambda d, f: ["guide", str(f), "--debug", str(d)], "is a directory"),
    (lambda d, f: ["calibrate-ground", str(f), "--frames", "1", "--out", str(d / "no" / "g.npz")],
     "does not exist"),
])
def test_output_paths_checked_before_work(capsys, tmp_path, depth_png, argv_fn, words):
    rc, err = _run(capsys, argv_fn(tmp_path, depth_png))
    assert rc == 2
    assert words in _one_line(err)
    assert not list(tmp_path.glob("*.png.png")) and not (tmp_path.parent / f"{tmp_path.name}.png").exists()


def test_record_interrupted_exits_130_with_complete_bag(capsys, tmp_path, monkeypatch):
    """Ctrl-C in `record`: the bag is finished, and the exit code is 130 (not 0)."""
    import signal

    import cpsnav.depth as depth
    from cpsnav.depth import DepthFrame, Intrinsics

    intr = Intrinsics.kinect_v1()

    class Src:
        n = 0

        def read(self):
            Src.n += 1
            if Src.n == 3:
                signal.raise_signal(signal.SIGINT)  # handled by record's _Stop: stop after this frame
            return DepthFrame(Src.n / 30, np.full((intr.height, intr.width), 2.0, np.float32), intr, Src.n)

        def close(self):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()

    monkeypatch.setattr(depth, "open_source", lambda url: Src())
    out = tmp_path / "r.bag"
    rc = main(["record", "--depth", "fake:", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 130
    assert "(interrupted)" in err and "Traceback" not in err
    from cpsnav.record import read_recording

    assert len(list(read_recording(out).depth)) == 3


def test_replay_matches_frames_by_order_not_seq(capsys, tmp_path):
    """`cpsnav run` drops frames in its reader thread (source seq 3, 7, 19, ...) while the bag
    numbers its depth messages 0, 1, 2: replay used to report nearly every frame missing."""
    import json

    out = tmp_path / "run.bag"
    rc = main(["run", "--port", "emu://?model=p3dx", "--depth", "sim:builtin:two_boxes", "--seconds", "1",
               "--quiet", "--record", str(out)])
    capsys.readouterr()
    assert rc == 0
    assert main(["replay", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["frames"] > 0 and res["missing_frames"] == 0, res


def test_missing_kinect_is_one_clean_line():
    """libfreenect prints its own diagnostics (no newline) to fds 1/2 while failing to open:
    they are captured into the one error line, nothing else reaches the terminal."""
    import subprocess
    import sys

    from cpsnav.sources import freenect1

    try:
        freenect1.load_sync_library()
    except Exception as exc:  # noqa: BLE001 - any reason the library is absent
        pytest.skip(f"libfreenect_sync not installed: {exc}")
    r = subprocess.run([sys.executable, "-m", "cpsnav", "frames", "freenect://7", "--count", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stdout == ""
    assert _one_line(r.stderr).startswith("cpsnav frames: error: freenect://7: no Kinect v1 at index 7")


@pytest.mark.parametrize("yaml_text, key", [
    ("guidance: {kappa1_radps: .inf}\n", "guidance.kappa1_radps"),
    ("guidance: {threshold_m: .nan}\n", "guidance.threshold_m"),
    ("loop: {stale_s: .inf}\n", "loop.stale_s"),
])
def test_non_finite_config_values_are_rejected(tmp_path, yaml_text, key):
    from cpsnav.config import load_config
    from cpsnav.errors import ConfigError

    p = tmp_path / "c.yaml"
    p.write_text(yaml_text)
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        load_config(p)


@pytest.mark.parametrize("argv, words", [
    (["sim", "--lost-link-timeout", "2"], "is for --realtime"),
    (["sim", "--realtime", "--lost-link-timeout", "0.1"], "0.2..10 s"),
    (["run", "--port", "emu://", "--depth", "sim:", "--lost-link-timeout", "11"], "0.2..10 s"),
])
def test_lost_link_timeout_is_bounded_and_for_a_real_link_only(capsys, argv, words):
    rc, err = _run(capsys, argv)
    assert rc == 2 and words in _one_line(err), err
