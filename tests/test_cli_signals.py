"""Signal matrix: {INT, TERM, HUP, QUIT} x {drive, run, record, sim --realtime, emulate}, with
real processes. Every signal is sent as a burst of five (the first, then four more while the
process is stopping): each must be one clean stop -- the emulated robot's truth log shows it at
rest, motors off and the link closed promptly, recordings read back whole (strict, with their
index), exit code 128 + signo (emulate: 0), no traceback.

The four signals of one command run in parallel (one test per command) to keep the matrix fast.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _poll import poll

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "PYTHONUNBUFFERED": "1"}
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT]
BURST = 5
START_S = 40.0      # deadline for a process to get going (2 shared cores, many processes)
STOP_S = 3.0        # signal -> emulated robot at rest, motors off, link closed: 0.06-0.19 s measured
                    # (benchmarks/bench_stop); 2.2 s seen with the whole suite running beside it on
                    # 2 cores. The old bug (process dead at once) never gets there: link left OPEN.
EXIT_S = 8.0        # signal -> process exit
#: the robot's lost-link limit in `run` (the driver's default 0.5 s: four runs, four emulators and
#: the suite on 2 loaded cores went that long without processing a SIP, and the run ended on the
#: lost link instead of the signal). The stop on a signal does not depend on it.
LOST_LINK_S = "5"

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="ptys, /proc and POSIX signals")


class Proc:
    """A `python -m cpsnav ...` child with its output in files (no pipe can fill up)."""

    def __init__(self, tmp: Path, name: str, *args: str) -> None:
        self.out_path, self.err_path = tmp / f"{name}.out", tmp / f"{name}.err"
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.p = subprocess.Popen([sys.executable, "-m", "cpsnav", *args], cwd=tmp, env=ENV,
                                      stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        self.t_signal: float | None = None
        self.t_exit: float | None = None

    def out(self) -> str:
        return self.out_path.read_text(errors="replace")

    def err(self) -> str:
        return self.err_path.read_text(errors="replace")

    def burst(self, sig: int) -> None:
        """The signal, then BURST - 1 more 40 ms apart while the process is still there."""
        self.t_signal = time.monotonic()
        self.p.send_signal(sig)
        for _ in range(BURST - 1):
            try:
                self.p.wait(timeout=0.04)
                break
            except subprocess.TimeoutExpired:
                self.p.send_signal(sig)

    def finish(self) -> int:
        rc = self.p.wait(timeout=EXIT_S)
        self.t_exit = time.monotonic()
        return rc

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()


def _truth(path: Path) -> list[dict]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    return [json.loads(ln) for ln in text.splitlines() if ln.endswith("}")]


def _emulator(tmp: Path, name: str) -> tuple[Proc, str, Path]:
    truth = tmp / f"{name}.truth.jsonl"
    emu = Proc(tmp, name, "emulate", "--pty", "--truth", str(truth))
    line = poll(lambda: emu.out().strip() or (emu.p.poll() is not None and "exited"), START_S, f"{name} listening")
    assert line.startswith("listening pty /dev/"), (line, emu.err())
    return emu, line.split(" ", 2)[2], truth


def _at_rest_after(truth: Path, t0: float):
    """The first truth line at or after t0 with the wheels at rest, motors off and no client."""
    for r in _truth(truth):
        if r["t"] >= t0 and r["v_mps"] == 0 and r["omega_radps"] == 0 and not r["motors"] and r["client"] != "open":
            return r
    return None


def _moving(truth: Path, v: float = 0.1) -> bool:
    return any(abs(r["v_mps"]) >= v for r in _truth(truth))


def _clean(proc: Proc, rc: int, want: int) -> None:
    err = proc.err()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert rc == want, (rc, want, err)


def _check_robot_stopped(truth: Path, proc: Proc, sig: int) -> float:
    """-> seconds from the signal to the truth line showing the robot at rest, link closed."""
    rest = poll(lambda: _at_rest_after(truth, proc.t_signal), 5.0, f"{sig.name}: robot at rest in the truth log")
    dt = rest["t"] - proc.t_signal
    assert dt < STOP_S, f"{sig.name}: at rest only {dt:.2f} s after the signal"
    later = [r for r in _truth(truth) if r["t"] > rest["t"]]
    assert all(r["v_mps"] == 0 and not r["motors"] for r in later), f"{sig.name}: moved again"
    return dt


def test_drive_and_emulate_every_signal(tmp_path):
    procs: list[Proc] = []
    try:
        cells = []
        for sig in SIGNALS:
            emu, pty, truth = _emulator(tmp_path, f"emu-{sig.name}")
            drive = Proc(tmp_path, f"drive-{sig.name}", "drive", "--port", pty, "--v", "0.5", "--w", "0.1",
                         "--seconds", "60")
            procs += [emu, drive]
            cells.append((sig, emu, drive, truth))
        for sig, emu, drive, truth in cells:
            poll(lambda: _moving(truth, 0.3) or drive.p.poll() is not None, START_S, f"drive {sig.name} moving")
            assert drive.p.poll() is None, drive.err()
            drive.burst(sig)
        for sig, emu, drive, truth in cells:
            _clean(drive, drive.finish(), 128 + sig)
            assert drive.t_exit - drive.t_signal < EXIT_S
            _check_robot_stopped(truth, drive, sig)
            # the emulator itself: the same burst ends it cleanly, truth file complete
            n = len(_truth(truth))
            emu.burst(sig)
            _clean(emu, emu.finish(), 0)
            lines = truth.read_text().splitlines()
            assert len(lines) >= n and all(json.loads(ln) for ln in lines)
    finally:
        for p in procs:
            p.kill()


def test_run_every_signal_stops_the_robot_and_closes_the_recording(tmp_path):
    from cpsnav.record import read_recording

    bags = {signal.SIGINT: "run.bag", signal.SIGTERM: "run.db3", signal.SIGHUP: "run.mcap",
            signal.SIGQUIT: "run2.bag"}
    procs: list[Proc] = []
    try:
        cells = []
        for sig in SIGNALS:
            emu, pty, truth = _emulator(tmp_path, f"emu-{sig.name}")
            out = tmp_path / sig.name / bags[sig]
            out.parent.mkdir()
            run = Proc(tmp_path, f"run-{sig.name}", "run", "--port", pty, "--depth", "sim:builtin:empty?realtime=1&fps=10&noise=0",
                       "--seconds", "60", "--record", str(out), "--quiet", "--lost-link-timeout", LOST_LINK_S)
            procs += [emu, run]
            cells.append((sig, run, truth, out))
        for sig, run, truth, out in cells:
            poll(lambda: _moving(truth) or run.p.poll() is not None, START_S, f"run {sig.name} moving")
            assert run.p.poll() is None, run.err()
            run.burst(sig)
        for sig, run, truth, out in cells:
            _clean(run, run.finish(), 128 + sig)
            _check_robot_stopped(truth, run, sig)
            assert "robot stopped" in run.err()
            # strict: complete, with its index/metadata
            got = read_recording(out if out.exists() else out.with_suffix(""), strict=True)
            ticks = [d for d in got.diagnostics if d.values.get("kind") == "tick"]
            assert got.depth and ticks and got.commands["/cmd_vel"], sig.name
    finally:
        for p in procs:
            p.kill()


def test_record_every_signal_leaves_a_complete_bag(tmp_path):
    from cpsnav.record import read_recording

    names = {signal.SIGINT: "r.db3", signal.SIGTERM: "r.mcap", signal.SIGHUP: "r.bag", signal.SIGQUIT: "r2.db3"}
    procs, cells = [], []
    try:
        for sig in SIGNALS:
            out = tmp_path / sig.name / names[sig]
            out.parent.mkdir()
            rec = Proc(tmp_path, f"record-{sig.name}", "record", "--depth", "sim:builtin:empty?realtime=1&fps=10&noise=0",
                       "--out", str(out))
            procs.append(rec)
            cells.append((sig, rec, out))

        def frames_so_far(p: Proc) -> int:
            n = [int(ln.split(": ", 1)[1].split()[0]) for ln in p.err().splitlines() if ln.startswith("recording ")]
            return max(n, default=0)

        for sig, rec, out in cells:
            poll(lambda: frames_so_far(rec) >= 2 or rec.p.poll() is not None, START_S, f"record {sig.name}")
            assert rec.p.poll() is None, rec.err()
            rec.burst(sig)
        for sig, rec, out in cells:
            _clean(rec, rec.finish(), 128 + sig)
            last = rec.err().strip().splitlines()[-1]
            assert "(interrupted)" in last, last
            wrote = int(last.split("wrote ", 1)[1].split()[0])
            got = read_recording(out if out.exists() else out.with_suffix(""), strict=True)
            assert len(got.depth) == wrote >= 2, (sig.name, wrote, len(got.depth))
    finally:
        for p in procs:
            p.kill()


def _child_emulator(pid: int) -> tuple[int, Path] | None:
    """The `cpsnav emulate` child of process ``pid`` (by its parent pid in /proc) and its truth file."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) != pid:
                continue
            argv = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if b"emulate" in argv and b"--truth" in argv:
            return int(stat.parent.name), Path(argv[argv.index(b"--truth") + 1].decode())
    return None


def test_sim_realtime_every_signal(tmp_path):
    procs, cells = [], []
    try:
        small = tmp_path / "small.yaml"
        small.write_text("camera: {width: 160, height: 120}\n")
        for sig in SIGNALS:
            sim = Proc(tmp_path, f"sim-{sig.name}", "sim", "empty", "--realtime", "--seconds", "60", "--json",
                       "--config", str(small))
            procs.append(sim)
            cells.append([sig, sim, None])
        for cell in cells:
            sig, sim, _ = cell

            def ready():
                child = _child_emulator(sim.p.pid)
                return (child if child and _moving(child[1]) else None) or (sim.p.poll() is not None and "exited")

            child = poll(ready, START_S, f"sim --realtime {sig.name} moving")
            assert child != "exited", sim.err()
            cell[2] = child
            sim.burst(sig)
        for sig, sim, (child_pid, _truth_file) in cells:
            _clean(sim, sim.finish(), 128 + sig)
            d = json.loads(sim.out())
            assert d["end_reason"] == "interrupted" and d["robot_stopped"] is True, d
            assert not Path(f"/proc/{child_pid}").exists() or "zombie" in Path(f"/proc/{child_pid}/status").read_text()
    finally:
        for p in procs:
            p.kill()
