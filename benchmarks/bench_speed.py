"""Speed of one lockstep run (issue 11 targets: >= 30x real time at 640x480, >= 60x at 320x240,
single core, noise on, default world) and the per-stage cost of one tick as a fraction of the
33.3 ms tick budget at 30 Hz.

The machine may be shared: every figure is given both as wall-clock and as this process's CPU
time (``time.process_time``; the CPU time is what one free core would take), with the load
average, and the numba kernels are compared with the numpy fallback in the same run.
"""

from __future__ import annotations

import math
import os
import time

TICK_MS = 1000.0 / 30.0
TARGETS = {(640, 480): 30.0, (320, 240): 60.0, (160, 120): None}


def _cfg(width: int, height: int):
    from dataclasses import replace

    from cpsnav.config import load_config

    cfg = load_config()
    return cfg.replace(camera=replace(cfg.camera, width=width, height=height))


def lockstep_speed(width: int, height: int, seconds: float = 10.0) -> tuple[float, float, int]:
    """(x real time by wall clock, x real time by CPU time, ticks) of two_boxes for ``seconds``."""
    from hil.lockstep import Lockstep

    ls = Lockstep(_cfg(width, height), "two_boxes", seconds=seconds, keep_trace=False)
    w0, c0 = time.perf_counter(), time.process_time()
    r = ls.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return r.summary.sim_time_s / wall, r.summary.sim_time_s / cpu, r.summary.ticks


def stage_costs_ms(width: int, height: int, n: int = 90) -> dict[str, float]:
    """Median CPU time [ms] per tick of each stage on a drive through two_boxes (thread CPU
    time, so other processes on the machine do not count)."""
    from benchmarks.bench_loop import tick_components_ms

    return tick_components_ms(n, width, height, clock=time.thread_time, split_render=True)


def _numpy_path():
    from hil import _kernels

    class _Off:
        def __enter__(self):
            self.was = _kernels.ENABLED
            _kernels.ENABLED = False

        def __exit__(self, *exc):
            _kernels.ENABLED = self.was

    return _Off()


def main() -> None:
    from hil import _kernels

    load0 = os.getloadavg()[0]
    print(f"machine: load average {load0:.1f} on {os.cpu_count()} cores at start; numba kernels "
          f"{'on' if _kernels.ENABLED else 'OFF (numpy fallback)'}")
    lockstep_speed(160, 120, seconds=1.0)   # warm up: imports, kernel cache
    for (w, h), target in TARGETS.items():
        xw, xc, ticks = lockstep_speed(w, h)
        tgt = f"; ratio {xc / target:.2f}x vs reference {target:.0f}x target (CPU time)" if target else ""
        print(f"lockstep_two_boxes_{w}x{h}: {xc:.1f} x real time by CPU time, {xw:.1f} x by wall clock "
              f"({ticks} ticks, {TICK_MS * 1 / xc:.2f} ms CPU per tick){tgt}")
    with _numpy_path():
        xw_np, xc_np, _ = lockstep_speed(640, 480, seconds=5.0)
    xw_nb, xc_nb, _ = lockstep_speed(640, 480, seconds=5.0)
    print(f"lockstep_two_boxes_640x480_kernels_vs_numpy: {xc_nb:.1f} x real time (ratio {xc_nb / xc_np:.2f}x vs "
          f"reference numpy fallback {xc_np:.1f} x, CPU time, same run)")
    for w, h in ((640, 480), (320, 240)):
        nb = stage_costs_ms(w, h)
        with _numpy_path():
            npc = stage_costs_ms(w, h, n=30)
        xw, xc, ticks = lockstep_speed(w, h, seconds=5.0)
        tick = TICK_MS / xc
        print(f"-- per-stage CPU cost of one {w}x{h} tick (two_boxes, noise on), as a fraction of the "
              f"{TICK_MS:.1f} ms tick budget")
        print(f"   {'stage':<18} {'ms':>7} {'of tick':>8} {'numpy ms':>9} {'speed-up':>8}")
        for k, v in nb.items():
            sp = f"{npc[k] / v:7.1f}x" if k.startswith("render") and v > 0 else "       -"
            print(f"   {k:<18} {v:7.3f} {v / TICK_MS:8.3f} {npc.get(k, math.nan):9.3f} {sp}")
        rest = tick - sum(nb.values())
        print(f"   {'rest (driver, emulator, loop, referee)':<18} {rest:7.3f} {rest / TICK_MS:8.3f}")
        print(f"   {'whole tick':<18} {tick:7.3f} {tick / TICK_MS:8.3f}")
        for k, v in nb.items():
            print(f"tick_{k}_{w}x{h}: {v:.3f} ms CPU (ratio {TICK_MS / v:.1f}x vs reference {TICK_MS:.1f} ms tick budget)")
        r = nb["render_geometry"] + nb["render_noise"]
        print(f"tick_render_{w}x{h}: {r:.3f} ms CPU (ratio {TICK_MS / r:.1f}x vs reference {TICK_MS:.1f} ms tick "
              f"budget; {(npc['render_geometry'] + npc['render_noise']) / r:.1f}x faster than the numpy fallback)")
    print(f"machine: load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
