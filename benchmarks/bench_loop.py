"""Closed-loop figures: lockstep speed at 640x480/30 Hz (target >= 100x real time), frame-to-
command-bytes latency (target <= 2 ms), and CPU share of the real-time loop against an emulated
robot at 30 Hz (target < 25 % of one core)."""

from __future__ import annotations

import math
import statistics
import time

from cpsnav.config import load_config


def lockstep_speed(seconds: float = 10.0, width: int = 640, height: int = 480) -> tuple[float, float]:
    from dataclasses import replace

    from hil.lockstep import simulate

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=width, height=height))
    t0 = time.perf_counter()
    r = simulate(cfg, "two_boxes", seconds=seconds, keep_trace=False)
    wall = time.perf_counter() - t0
    return r.summary.sim_time_s / wall, wall


def latency_ms(n: int = 200, mode: str | None = None) -> tuple[float, float]:
    """Frame in -> VEL/RVEL bytes out: guidance + controller + channels + Connection.command +
    Connection.tick, on an already connected lockstep pair (the frame is pre-rendered).
    ``mode``: guidance mode (default: the shipped config's, robust, which adds the guard)."""
    from dataclasses import replace

    from hil.lockstep import Lockstep

    cfg = load_config()
    if mode is not None:
        cfg = cfg.replace(guidance=replace(cfg.guidance, mode=mode))
    ls = Lockstep(cfg, "two_boxes", seconds=5.0)
    ls.connect()
    frames = [ls.camera.render((0.05 * i, 0.0, 0.0), stamp_s=0.0, seq=i) for i in range(20)]
    lat = []
    t = ls.t
    for i in range(n):
        t += ls.config.loop.period_s
        lat.append(timed_tick(ls, t, frames[i % len(frames)])[1])
    ls.safe_stop()
    return statistics.median(lat), sorted(lat)[int(0.99 * len(lat)) - 1]


def timed_tick(ls, t: float, frame) -> tuple:
    """One tick of a connected :class:`hil.lockstep.Lockstep` at ``t``: returns (decision, ms from
    the frame in to the VEL/RVEL bytes out); the bytes then go to the emulator."""
    from cpsnav.loop import apply_decision

    ls.pump.advance(t)
    t0 = time.perf_counter()
    d = ls.loop.tick(t, frame, ls.conn.odometry)
    apply_decision(ls.conn, d, t, 0.5)
    out = ls.conn.tick(t)
    ms = (time.perf_counter() - t0) * 1e3
    ls.emu.feed(out, t)
    return d, ms


def tick_components_ms(n: int = 150, width: int = 640, height: int = 480, clock=time.perf_counter,
                       split_render: bool = False) -> dict[str, float]:
    """Median per-tick cost [ms] of each stage of the lockstep tick on a drive through
    two_boxes: the synthetic render (with ``split_render``: its geometry and its sensor-noise
    halves), the guidance, the guard's memory update and the two governor calls. render +
    guidance bound the lockstep speed from above (1/30 s over their sum) whatever the rest costs.
    ``clock``: wall clock by default; ``time.thread_time`` counts this thread's CPU only."""
    from dataclasses import replace

    from cpsnav.depth import DepthFrame
    from hil.lockstep import Lockstep

    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=width, height=height))
    ls = Lockstep(cfg, "two_boxes", seconds=5.0)
    cam, guard = ls.camera, ls.loop.guard
    names = (("render_geometry", "render_noise") if split_render else ("render",)) + (
        "guidance", "guard_observe", "guard_govern_x2")
    cost: dict[str, list[float]] = {k: [] for k in names}
    pc = clock
    for i in range(n):
        pose = (0.02 * i, 0.1 * math.sin(0.05 * i), 0.2 * math.sin(0.03 * i))
        t0 = pc()
        if split_render:   # SimDepthCamera.render in its two halves
            w = cam._inverse_depth_into(cam._wbuf, pose)
            tg = pc()
            f = DepthFrame(stamp_s=i / 30.0, depth_m=cam._apply_noise(w), intrinsics=cam.intrinsics, seq=i)
        else:
            f = cam.render(pose, stamp_s=i / 30.0, seq=i)
        t1 = pc()
        ls.loop.guidance.step(f)
        t2 = pc()
        if split_render:
            cost["render_geometry"].append(tg - t0)
            cost["render_noise"].append(t1 - tg)
        else:
            cost["render"].append(t1 - t0)
        cost["guidance"].append(t2 - t1)
        if guard is not None:
            guard.observe(f, pose, i / 30.0)
            t3 = pc()
            guard.govern(0.3, 0.1, pose, 0.3)
            guard.govern(0.28, 0.12, pose, 0.3, escape=False)
            cost["guard_observe"].append(t3 - t2)
            cost["guard_govern_x2"].append(pc() - t3)
    return {k: 1e3 * statistics.median(v) for k, v in cost.items() if v}


def _spawn_emulator():
    """`cpsnav emulate --tcp 127.0.0.1:0` in its own process; returns (process, socket URL)."""
    import subprocess
    import sys

    emu = subprocess.Popen([sys.executable, "-m", "cpsnav", "emulate", "--tcp", "127.0.0.1:0"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = emu.stdout.readline().strip()  # "listening tcp://127.0.0.1:PORT"
    if not line.startswith("listening tcp://"):
        emu.kill()
        raise RuntimeError(f"emulator did not start: {line!r}")
    return emu, "socket://" + line.split("tcp://", 1)[1]


def _proc_cpu_s(pid: int) -> float:
    """utime + stime of a process (all threads), in seconds, from /proc."""
    import os

    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_cpu(depth_url: str, warmup_s: float = 2.5, window_s: float = 4.0) -> float:
    """Steady-state CPU share of a `cpsnav run` process (all its threads) at 30 Hz against
    `cpsnav emulate` over TCP in another process (the emulator's own CPU is not counted).
    Start-up (imports, connect) is excluded: CPU is sampled over a window after ``warmup_s``."""
    import signal
    import subprocess
    import sys

    emu, url = _spawn_emulator()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "cpsnav", "run", "--port", url, "--depth", depth_url,
                                 "--seconds", str(warmup_s + window_s + 1.5), "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            time.sleep(warmup_s)  # a benchmark's measurement window, not synchronisation
            c0, w0 = _proc_cpu_s(proc.pid), time.perf_counter()
            time.sleep(window_s)
            c1, w1 = _proc_cpu_s(proc.pid), time.perf_counter()
        except FileNotFoundError:
            raise RuntimeError(f"cpsnav run ended early: {proc.communicate()[1].decode()[-300:]}") from None
        if proc.wait(timeout=30) != 0:
            raise RuntimeError(f"cpsnav run exited {proc.returncode}: {proc.stderr.read().decode()[-300:]}")
        return (c1 - c0) / (w1 - w0)
    finally:
        emu.send_signal(signal.SIGINT)
        try:
            emu.wait(timeout=5)
        except subprocess.TimeoutExpired:
            emu.kill()
            emu.wait()


def main() -> None:
    x, wall = lockstep_speed()
    print(f"lockstep_speed_640x480: {x:.1f} x realtime (ratio {x / 100:.2f}x vs reference 100x target)")
    x2, _ = lockstep_speed(width=160, height=120)
    print(f"lockstep_speed_160x120: {x2:.1f} x realtime (ratio {x2 / 100:.2f}x vs reference 100x target)")
    comp = tick_components_ms()
    for k, v in comp.items():
        print(f"tick_{k}_640x480: {v:.3f} ms (ratio {33.333 / v:.1f}x vs reference 33.3 ms tick at 30 Hz)")
    bound = 1000.0 / 30.0 / (comp["render"] + comp["guidance"])
    print(f"lockstep_bound_render_guidance_640x480: {bound:.1f} x realtime (ratio {bound / 100:.2f}x vs reference "
          f"100x target; upper bound of lockstep_speed_640x480 from render + guidance alone)")
    med, p99 = latency_ms()
    print(f"frame_to_command_latency_median: {med:.3f} ms (ratio {2.0 / med:.2f}x vs reference 2 ms target)")
    print(f"frame_to_command_latency_p99: {p99:.3f} ms (ratio {2.0 / p99:.2f}x vs reference 2 ms target)")
    med, p99 = latency_ms(mode="paper")
    print(f"frame_to_command_latency_median_paper_mode: {med:.3f} ms, p99 {p99:.3f} ms (ratio {2.0 / med:.2f}x vs "
          f"reference 2 ms target; no collision guard)")
    from hil.paths import worlds_dir

    sim_url = f"sim:{worlds_dir() / 'two_boxes.yaml'}?realtime=1"
    cpu = run_cpu(sim_url)
    print(f"run_cpu_30hz_tcp_sim_depth: {100 * cpu:.1f} % of one core, `cpsnav run` process incl. rendering "
          f"the synthetic 640x480 camera (ratio {0.25 / cpu:.2f}x vs reference 25 % target)")
    from pathlib import Path

    tum = Path(__file__).resolve().parents[1].parent / "shared/data/real-depth/tum_fr2_desk_slambook2_ch7_1_depth.png"
    if tum.is_file():
        cpu = run_cpu(f"file:{tum}?tum=1&loop=1&rate=realtime&fps=30")
        print(f"run_cpu_30hz_tcp_real_frames: {100 * cpu:.1f} % of one core, `cpsnav run` process on the real "
              f"TUM PNG replayed at 30 Hz, incl. ~6 ms of PNG decoding per frame (ratio {0.25 / cpu:.2f}x vs reference 25 % target)")


if __name__ == "__main__":
    main()
