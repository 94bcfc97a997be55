"""A built wheel works on its own: installed (not editable) into a fresh venv and run from a
directory that is not the checkout, it finds its robot models, worlds, default config and the
sample depth image as package data."""

from __future__ import annotations

import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import time
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, timeout=120.0, env=None):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _first_line(proc: subprocess.Popen, deadline_s: float) -> str:
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    end = time.monotonic() + deadline_s
    buf = b""
    while b"\n" not in buf:
        left = end - time.monotonic()
        if left <= 0 or proc.poll() is not None:
            break
        if sel.select(timeout=left):
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break
            buf += chunk
    return buf.decode(errors="replace").splitlines()[0] if buf else ""


def _setuptools_major() -> int:
    try:
        import setuptools
    except ImportError:
        return 0
    return int(setuptools.__version__.split(".")[0])


def test_wheel_installs_and_runs_from_another_directory(tmp_path):
    # build from a copy of the sources so the checkout gets no build/ or egg-info litter
    src = tmp_path / "src"
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc")
    for name in ("p2os", "cpsnav", "hil"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    wheels = tmp_path / "wheels"
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)]
    if _setuptools_major() >= 77:  # the test extra brings it: build offline, no isolated env
        build.insert(4, "--no-build-isolation")
    r = _run(build, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = wheels.glob("cpsnav-*.whl")

    # A fresh venv holding only the wheel. Its dependencies (numpy, OpenCV, rosbags, ...) are
    # this environment's installed distributions, put on the fresh venv's path *after* its own
    # site-packages by a .pth line: resolving them again from an index would take minutes on a
    # loaded machine and tests pip, not our packaging. A .pth path line does not run the .pth
    # files of that directory, so this checkout's editable install stays invisible.
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    (site_new,) = (env_dir / "lib").glob("python3*/site-packages")
    site_dev = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    (site_new / "_deps_from_test_env.pth").write_text("\n".join(site_dev) + "\n")
    r = _run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps",
              "--disable-pip-version-check", str(whl)], cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    # the wheel's declared dependencies are all satisfied by what the fresh venv sees
    r = _run([sys.executable, "-m", "pip", "--python", str(py), "check"], cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    cpsnav = str(env_dir / "bin" / "cpsnav")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "CPSNAV_CONFIG_DIR", "P2OS_ROBOTS_DIR", "VIRTUAL_ENV")}

    # the installed package is the wheel's, not this checkout
    r = _run([str(py), "-c", "import cpsnav, hil, p2os; print(cpsnav.__file__, hil.__file__, p2os.__file__)"],
             cwd=elsewhere, env=env)
    assert r.returncode == 0 and str(ROOT) not in r.stdout and "site-packages" in r.stdout, r.stdout + r.stderr

    # the lockstep on the kernels' numpy twins (bit-identical, CPSNAV_NUMBA=0): the wheel's kernels
    # have no numba cache yet, and compiling all of them took 36 s of CPU (90 s wall at a load of
    # 5-7) against 2 s; `guide` below still compiles and runs the guidance kernels from the wheel
    r = _run([cpsnav, "sim", "--seconds", "3", "--json"], cwd=elsewhere, env={**env, "CPSNAV_NUMBA": "0"})
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["world"] == "two_boxes" and summary["ticks"] == 90 and not summary["collided"]
    assert summary["guidance_mode"] == "robust"   # the shipped cpsnav.yaml, not a fallback

    r = _run([str(py), "-c", "import importlib.resources as r; "
              "print(r.files('cpsnav') / 'defaults' / 'two_boxes_depth_mm.png')"], cwd=elsewhere, env=env)
    image = r.stdout.strip()
    assert r.returncode == 0 and Path(image).is_file(), r.stderr
    r = _run([cpsnav, "guide", image, "--mode", "robust"], cwd=elsewhere, env=env)
    assert r.returncode == 0, r.stderr
    decision = json.loads(r.stdout)
    assert decision["facing"] and decision["valid_fraction"] > 0.5

    em = subprocess.Popen([cpsnav, "emulate", "--tcp", "127.0.0.1:0"], cwd=elsewhere, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        line = _first_line(em, 30.0)
        assert line.startswith("listening tcp://"), (line, em.poll())
        url = "socket://" + line.split("tcp://", 1)[1]
        r = _run([cpsnav, "status", "--port", url], cwd=elsewhere, env=env, timeout=60)
        assert r.returncode == 0, r.stderr
        status = json.loads(r.stdout)
        assert status["subtype"] == "p3dx-sh" and status["motors_enabled"] is False
    finally:
        em.send_signal(signal.SIGINT)
        try:
            em.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - diagnostic path
            em.kill()
            em.wait()
            pytest.fail("cpsnav emulate did not stop on SIGINT")
