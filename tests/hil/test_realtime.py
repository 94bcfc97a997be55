"""`cpsnav sim --realtime`: the loop in real time over a pty to a `cpsnav emulate` child process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpsnav.config import load_config
from hil.lockstep import SimFault, SimSummary
from hil.realtime import EmulatorProcess, TruthTail, run_realtime

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "PYTHONUNBUFFERED": "1"}
LOCKSTEP_KEYS = set(SimSummary.__dataclass_fields__)
#: hang guard for a `cpsnav sim --realtime` process to get the robot moving: it imports, loads
#: (on a cold cache compiles) the numba kernels and runs its warm-up simulations (hil.warm) before
#: it connects; 10 s was not enough beside the suite at a load average of 4-6 on 2 cores
START_S = 120.0


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _truth(path: Path) -> list[dict]:
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]


@pytest.fixture(scope="module")
def cfg():
    return load_config(None)


def test_short_run_over_the_pty(tmp_path, cfg):
    seen = {}
    truth_copy = tmp_path / "truth.jsonl"
    s = run_realtime(cfg, "single_box", seconds=2.0, seed=0, truth_out=truth_copy,
                     on_started=lambda emu: seen.update(emu=emu, pid=emu.pid, tmpdir=emu.tmpdir, pty=emu.pty_path))
    d = s.to_dict()
    assert LOCKSTEP_KEYS <= set(d)
    json.dumps(d)
    assert seen["pty"].startswith("/dev/")
    # the robot drove towards the box, in real time, through the real driver
    assert d["end_reason"] == "time" and not d["collided"]
    assert d["distance_m"] > 0.1     # lockstep drives 0.16 m in these 2 s (the navigator's ramp)
    assert 1.9 <= d["sim_time_s"] <= 2.5 and d["wall_time_s"] >= d["sim_time_s"]
    assert 45 <= d["ticks"] <= 65                      # 30 Hz for 2 s
    assert 0.0 < d["min_clearance_m"] < 1.5 - cfg.sim.robot_radius_m + 1e-6
    assert d["commands_lost"] == 0 and d["frames_lost"] == 0
    assert d["robot_stopped"] is True
    # navigation metrics from the truth tail (path) and the commanded turn rates
    assert d["goal_reachable"] is True and d["shortest_path_m"] > 4.0
    assert d["path_length_m"] == pytest.approx(d["distance_m"], abs=0.02)
    assert d["spl"] == 0.0 and d["max_stall_s"] < 2.0 and d["omega_reversals_per_min"] >= 0.0
    # the child is gone (it ended on SIGINT, exit 0, not killed), its temporary files too
    assert seen["emu"].returncode == 0 and not seen["emu"].killed
    assert _gone(seen["pid"])
    assert not Path(seen["tmpdir"]).exists()
    # the emulated robot's own record: it moved, and was left at rest with the motors off
    lines = _truth(truth_copy)
    assert max(ln["x_m"] for ln in lines) > 0.08
    assert lines[-1]["v_mps"] == 0 and lines[-1]["omega_radps"] == 0 and lines[-1]["motors"] is False
    assert d["final_pose"] == pytest.approx([lines[-1]["x_m"], lines[-1]["y_m"], lines[-1]["theta_rad"]], abs=1e-5)


def test_a_fault_mid_run_still_stops_the_robot_and_ends_the_child(tmp_path, cfg, monkeypatch):
    import hil.realtime as rt

    real_read = rt.TruthCameraSource.read

    def failing_read(self):
        if self.seq >= 20:  # ~0.7 s in, the robot moving
            raise RuntimeError("camera fault")
        return real_read(self)

    monkeypatch.setattr(rt.TruthCameraSource, "read", failing_read)
    seen = {}
    truth_copy = tmp_path / "truth.jsonl"
    with pytest.raises(RuntimeError, match="camera fault"):
        run_realtime(cfg, "empty", seconds=10.0, truth_out=truth_copy,
                     on_started=lambda emu: seen.update(emu=emu, pid=emu.pid, tmpdir=emu.tmpdir))
    assert _gone(seen["pid"]) and not Path(seen["tmpdir"]).exists()
    assert seen["emu"].returncode == 0 and not seen["emu"].killed
    lines = _truth(truth_copy)
    assert max(abs(ln["v_mps"]) for ln in lines) > 0      # it was moving when the fault hit
    assert lines[-1]["v_mps"] == 0 and lines[-1]["omega_radps"] == 0


def test_emulator_that_fails_to_start_is_a_clear_error():
    emu = EmulatorProcess(None, "no-such-model", startup_timeout_s=10.0)
    with pytest.raises(SimFault, match="exited with status 2 before listening: .*no-such-model"):
        emu.start()
    assert emu.proc is not None and emu.proc.poll() is not None
    assert emu.tmpdir is None


def test_truth_tail_reads_complete_lines_and_maps_the_frame(tmp_path):
    p = tmp_path / "t.jsonl"
    p.write_text('{"t": 1.0, "x_m": 1.0, "y_m": 0.0, "theta_rad": 0.0, "v_mps": 0.5, "omega_radps": 0.0}\n{"t": 1.1,')
    tail = TruthTail(str(p), origin=(2.0, 1.0, 1.5707963267948966))
    got = tail.poll()
    assert len(got) == 1 and got[0]["x_m"] == pytest.approx(2.0) and got[0]["y_m"] == pytest.approx(2.0)
    with p.open("a") as f:
        f.write(' "x_m": 2.0, "y_m": 0.0, "theta_rad": 0.0, "v_mps": 0.0, "omega_radps": 0.0}\n')
    got = tail.poll()
    assert len(got) == 1 and got[0]["t"] == 1.1 and tail.lines == 2
    # extrapolation from the newest line: at rest, the pose stays
    assert tail.pose_at(5.0) == pytest.approx((2.0, 3.0, 1.5707963267948966))
    tail.close()


def _emulator_child(pid: int) -> tuple[int, Path] | None:
    for c in _children(pid):
        try:
            argv = Path(f"/proc/{c}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        if "emulate" in argv and "--truth" in argv:
            return c, Path(argv[argv.index("--truth") + 1])
    return None


def _moving(truth: Path) -> bool:
    try:
        return any(ln["x_m"] > 0.05 for ln in _truth(truth))
    except (OSError, ValueError):  # not there yet, or a line half-written
        return False


def test_cli_realtime_ctrl_c_stops_the_robot_and_leaves_no_process(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "cpsnav", "sim", "empty", "--realtime", "--seconds", "30",
                             "--json"], cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + START_S
        child = None
        while time.monotonic() < deadline and proc.poll() is None:
            child = child or _emulator_child(proc.pid)
            if child is not None and _moving(child[1]):
                break
            try:
                proc.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                pass
        if not (child is not None and _moving(child[1])):
            why = f"exited {proc.returncode}: {proc.stderr.read()[-1500:]}" if proc.poll() is not None else \
                f"still running after {START_S:g} s, emulator child {child}"
            raise AssertionError(f"the emulated robot never started moving ({why})")
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10.0)
        assert time.monotonic() - t0 < 5.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert _gone(child[0]) and not child[1].exists()
    d = json.loads(out)
    assert d["end_reason"] == "interrupted" and d["robot_stopped"] is True and d["distance_m"] > 0, out


def test_truth_monitor_judges_collision_goal_and_bounds_on_truth_lines(cfg):
    from hil.realtime import TruthMonitor
    from hil.world import World

    w = World.from_mapping({
        "robot": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0},
        "goal": {"x_m": 0.0, "y_m": 2.0, "radius_m": 0.3},
        "bounds": {"x_min_m": -1.0, "x_max_m": 3.0, "y_min_m": -1.0, "y_max_m": 3.0},
        "obstacles": [{"box": {"x_m": 2.0, "y_m": 0.0, "length_m": 0.5, "width_m": 0.5, "height_m": 0.5}}],
    })
    ended = []
    m = TruthMonitor(w, cfg, on_end=ended.append)
    m.t_start = 10.0
    line = lambda t, x, y, om=0.0: {"t": t, "x_m": x, "y_m": y, "theta_rad": 0.0, "omega_radps": om}  # noqa: E731
    m.feed([line(9.9, 1.9, 0.0)])                       # before the run: ignored
    assert m.samples == 0 and not m.collided
    m.feed([line(10.0, 0.0, 0.0, 0.2), line(10.1, 1.0, 0.0, -0.4)])
    assert m.distance == pytest.approx(1.0) and m.abs_omega_sum == pytest.approx(0.6) and not ended
    assert m.min_clearance == pytest.approx(0.75 - cfg.sim.robot_radius_m)
    m.feed([line(10.2, 1.6, 0.0)])                      # 0.15 m from the box face: inside the radius
    assert m.collided and m.collision_t == pytest.approx(0.2)
    assert ended == ["collision"] and m.end_reason == "collision"

    m2 = TruthMonitor(w, cfg, on_end=ended.append)
    m2.t_start, m2.t_end = 0.0, 5.0
    m2.feed([line(1.0, 0.0, 1.9), line(2.0, 0.0, 3.5), line(6.0, 2.0, 0.0)])
    assert m2.reached and m2.goal_t == pytest.approx(1.0) and m2.end_reason == "goal"
    assert not m2.collided and m2.samples == 2          # the line after t_end is not counted
    assert ended == ["collision", "goal"]               # on_end once per monitor
