"""How fast the robot stops on each exit path of the command line, with real processes.

A ``cpsnav emulate --pty --truth FILE`` process is the robot; ``cpsnav drive`` (0.5 m/s) or
``cpsnav run`` (the closed loop on ``sim:builtin:empty``) drives it; once it moves the exit path
is triggered and the emulator's truth log (one line per 100 ms SIP, CLOCK_MONOTONIC) gives the
first moment the wheels are at rest (v = ω = 0). Printed: seconds from the trigger to rest, the
robot's distance travelled meanwhile, and the ratio to the killed-process path (only the ARCOS
watchdog stops it) measured in the same run. SIP granularity: 0.1 s.

Exit paths: SIGINT/SIGTERM/SIGHUP/SIGQUIT (the one stop path of :mod:`cpsnav.signals`) and
SIGKILL (nothing in the process runs: the emulator's 2 s watchdog, then its 0.3 m/s² ramp). An
exception takes the same ``Robot.close`` as a signal, without the wait for the next tick (see
the lockstep table in docs/driver.md).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), "PYTHONUNBUFFERED": "1"}
REPEATS = 3


def _cpsnav(tmp: Path, tag: str, *args: str) -> subprocess.Popen:
    log = open(tmp / f"{tag}.log", "wb")
    return subprocess.Popen([sys.executable, "-m", "cpsnav", *args], cwd=tmp, env=ENV, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE if tag.startswith("emu") else log, stderr=log)


def _lines(truth: Path) -> list[dict]:
    out = []
    for ln in truth.read_text().splitlines() if truth.exists() else []:
        if ln.endswith("}"):
            out.append(json.loads(ln))
    return out


def _until(cond, limit_s: float):
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.01)
    raise RuntimeError("timed out")


def _one(tmp: Path, tag: str, client_args, trigger) -> tuple[float, float]:
    truth = tmp / f"{tag}.jsonl"
    emu = _cpsnav(tmp, f"emu-{tag}", "emulate", "--pty", "--truth", str(truth))
    try:
        pty = emu.stdout.readline().decode().split()[-1]
        client = _cpsnav(tmp, tag, *client_args(pty))
        try:
            _until(lambda: any(abs(r["v_mps"]) > 0.25 for r in _lines(truth)), 60.0)
            t0 = trigger(client)
            rest = _until(lambda: next((r for r in _lines(truth) if r["t"] >= t0 and r["v_mps"] == 0
                                        and r["omega_radps"] == 0), None), 20.0)
            before = [r for r in _lines(truth) if r["t"] < t0][-1]
            return rest["t"] - t0, float(np.hypot(rest["x_m"] - before["x_m"], rest["y_m"] - before["y_m"]))
        finally:
            if client.poll() is None:
                client.kill()
            client.wait()
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait()


def _signal(sig: int):
    def trigger(p: subprocess.Popen) -> float:
        t0 = time.monotonic()
        p.send_signal(sig)
        return t0
    return trigger


def _drive(pty: str):
    return ["drive", "--port", pty, "--v", "0.5", "--w", "0", "--seconds", "60"]


def _run_sim(pty: str):
    return ["run", "--port", pty, "--depth", "sim:builtin:empty?realtime=1&fps=10&noise=0", "--seconds", "60", "--quiet"]


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="cpsnav-bench-stop-") as t:
        tmp = Path(t)
        cases: dict[str, list[tuple[float, float]]] = {}
        for k in range(REPEATS):
            cases.setdefault("drive SIGKILL (watchdog)", []).append(_one(tmp, f"kill{k}", _drive, _signal(signal.SIGKILL)))
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
                cases.setdefault(f"drive {sig.name}", []).append(_one(tmp, f"d{sig.name}{k}", _drive, _signal(sig)))
                cases.setdefault(f"run {sig.name}", []).append(_one(tmp, f"r{sig.name}{k}", _run_sim, _signal(sig)))
        ref = float(np.median([s for s, _ in cases["drive SIGKILL (watchdog)"]]))
        for name, got in cases.items():
            s = np.array([g[0] for g in got])
            m = np.array([g[1] for g in got])
            print(f"stop {name}: median {np.median(s):.2f} s, max {s.max():.2f} s to rest, {np.median(m):.2f} m "
                  f"travelled ({np.median(s) / ref:.3f}x the killed-process watchdog path, {REPEATS} runs)")


if __name__ == "__main__":
    main()
