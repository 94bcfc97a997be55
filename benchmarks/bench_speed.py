"""Speed of one lockstep run (issue 11 targets: >= 30x real time at 640x480, >= 60x at 320x240,
single core, noise on, default world) and the per-stage cost of one tick as a fraction of the
33.3 ms tick budget at 30 Hz.

The machine may be shared: every figure is given both as wall-clock and as this process's CPU
time (``time.process_time``; the CPU time is what one free core would take), with the load
average, and the numba kernels (the camera's ``hil._kernels``, the guidance's and guard's
``cpsnav._kernels``, the navigator's ``cpsnav.nav._kernels``) are compared with their numpy
fallback in the same run. ``python -m benchmarks speed --against DIR [--rounds N]`` compares this
tree with another checkout instead
(alternating processes, CPU time: a before/after on a loaded machine); with ``--stages`` it
compares the per-stage tables (the ratio per stage: other / this).

The per-stage table comes from a real lockstep run of the default world: each stage's method on
that run's own objects is wrapped with a thread-CPU timer (``time.thread_time``), so the stages
add up to the measured tick (``rest``: the runner, the truth/tick records and the sinks).
"""

from __future__ import annotations

import contextlib
import os
import time

TICK_MS = 1000.0 / 30.0
TARGETS = {(640, 480): 30.0, (320, 240): 60.0, (160, 120): None}
WORLD = "two_boxes"

#: (stage, object attribute path on the Lockstep, method); nested stages are listed after their
#: parent and reported inside it (the table's indentation)
STAGES = (
    ("render (camera)", "camera", "render"),
    ("loop tick", "loop", "tick"),
    ("  guidance", "loop.guidance", "step"),
    ("  guard observe", "loop.guard", "observe"),
    ("  guard govern (x2)", "loop.guard", "govern"),
    ("  nav observe", "loop.nav", "observe"),
    ("  nav command", "loop.nav", "command"),
    ("  controller", "loop.controller", "step"),
    ("driver: pump (emulator + driver core)", "driver", "advance"),
    ("driver: command -> bytes", "driver", "apply"),
)


def _cfg(width: int, height: int):
    from dataclasses import replace

    from cpsnav.config import load_config

    cfg = load_config()
    return cfg.replace(camera=replace(cfg.camera, width=width, height=height))


def lockstep_speed(width: int, height: int, seconds: float = 10.0) -> tuple[float, float, int]:
    """(x real time by wall clock, x real time by CPU time, ticks) of the default world for
    ``seconds``."""
    from hil.lockstep import Lockstep

    ls = Lockstep(_cfg(width, height), WORLD, seconds=seconds, keep_trace=False)
    w0, c0 = time.perf_counter(), time.process_time()
    r = ls.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return r.summary.sim_time_s / wall, r.summary.sim_time_s / cpu, r.summary.ticks


def _resolve(obj, path: str):
    for name in path.split("."):
        obj = getattr(obj, name, None)
        if obj is None:
            return None
    return obj


def stage_costs_ms(width: int, height: int, seconds: float = 10.0) -> tuple[dict[str, float], float, int]:
    """CPU time [ms] per tick of every stage of one lockstep run of the default world (thread
    CPU time of the wrapped methods; ``rest`` is the tick minus the top-level stages), the whole
    tick [ms CPU] and the number of ticks."""
    from hil.lockstep import Lockstep

    ls = Lockstep(_cfg(width, height), WORLD, seconds=seconds, keep_trace=False)
    acc: dict[str, float] = {}
    clk = time.thread_time
    for label, path, meth in STAGES:
        obj = _resolve(ls, path)
        if obj is None:      # e.g. no guard or navigator in this mode
            continue
        fn = getattr(obj, meth)

        def timed(*a, _fn=fn, _label=label, **k):
            t0 = clk()
            try:
                return _fn(*a, **k)
            finally:
                acc[_label] = acc.get(_label, 0.0) + clk() - t0

        setattr(obj, meth, timed)     # an instance attribute: this run's objects only
    c0 = clk()
    r = ls.run()
    cpu = clk() - c0
    n = max(1, r.summary.ticks)
    out = {label: 1e3 * acc[label] / n for label, _, _ in STAGES if label in acc}
    top = sum(v for k, v in out.items() if not k.startswith(" "))
    tick = 1e3 * cpu / n
    out["rest (runner, records, referee, sinks)"] = tick - top
    return out, tick, r.summary.ticks


@contextlib.contextmanager
def numpy_path():
    """Every numba kernel switched off (the CPSNAV_NUMBA=0 fallback) inside the block."""
    import cpsnav._kernels as ck
    import cpsnav.nav._kernels as nk
    import hil._kernels as hk

    mods = (hk, ck, nk)
    was = [m.ENABLED for m in mods]
    try:
        for m in mods:
            m.ENABLED = False
        yield
    finally:
        for m, w in zip(mods, was):
            m.ENABLED = w


def _print_table(w: int, h: int, stages: dict[str, float], tick: float, ref: dict[str, float] | None) -> None:
    print(f"-- per-stage CPU cost of one {w}x{h} tick ({WORLD}, noise on, one lockstep run), as a fraction "
          f"of the {TICK_MS:.1f} ms tick budget" + ("; numpy: the same with every kernel off" if ref else ""))
    print(f"   {'stage':<40} {'ms':>7} {'of tick':>8} {'of budget':>9}" + (f" {'numpy ms':>9}" if ref else ""))
    for k, v in stages.items():
        extra = f" {ref.get(k, float('nan')):9.3f}" if ref else ""
        print(f"   {k:<40} {v:7.3f} {v / tick:8.1%} {v / TICK_MS:9.3f}{extra}")
    extra = f" {sum(x for k, x in ref.items() if not k.startswith(' ')):9.3f}" if ref else ""
    print(f"   {'whole tick':<40} {tick:7.3f} {1:8.1%} {tick / TICK_MS:9.3f}{extra}")
    for k, v in stages.items():
        key = k.strip().split(" (")[0].replace(" ", "_").replace(":", "").replace("->", "to")
        print(f"tick_{key}_{w}x{h}: {v:.3f} ms CPU (ratio {v / TICK_MS:.3f} of reference {TICK_MS:.1f} ms tick budget)")


_ONE_RUN = """
import sys, time
from dataclasses import replace
from cpsnav.config import load_config
from hil.lockstep import Lockstep
cfg = load_config()
w, h, secs, reps = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[5])
cfg = cfg.replace(camera=replace(cfg.camera, width=w, height=h))
Lockstep(cfg, sys.argv[4], seconds=secs, keep_trace=False).run()    # imports, every kernel compiled or loaded
best = 0.0
for _ in range(reps):
    ls = Lockstep(cfg, sys.argv[4], seconds=secs, keep_trace=False)
    c0 = time.process_time()
    r = ls.run()
    best = max(best, r.summary.sim_time_s / (time.process_time() - c0))
print(best)
"""


def _alternate(other: str, rounds: int, script: str, args: tuple, parse) -> tuple[str, dict[str, list]]:
    """Run ``script`` (``python -c``, with ``args``) in the tree ``other`` and in this one, each in
    its own process, alternating ``rounds`` times; per tree the parsed last line of each run.
    Returns (this tree's root, {tree: [results]})."""
    import subprocess
    import sys

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    got: dict[str, list] = {here: [], other: []}
    for _ in range(rounds):
        for tree in (other, here):
            out = subprocess.run([sys.executable, "-c", script, *map(str, args)], env=dict(os.environ, PYTHONPATH=tree),
                                 cwd=tree, capture_output=True, text=True, check=True)
            got[tree].append(parse(out.stdout.strip().splitlines()[-1]))
    return here, got


def compare(other: str, rounds: int = 4, seconds: float = 10.0, reps: int = 3) -> None:
    """x real time (CPU time) of this tree and of the tree ``other`` (a checkout's root), each
    in its own process (a warm-up run, then the best of ``reps`` runs: load only adds CPU time),
    alternating ``rounds`` times: the medians and the median of the per-round ratios (the
    machine's load drifts between rounds)."""
    import statistics

    for w, h in ((640, 480), (320, 240)):
        here, got = _alternate(other, rounds, _ONE_RUN, (w, h, seconds, WORLD, reps), float)
        ratios = [a / b for a, b in zip(got[here], got[other])]
        print(f"lockstep_{WORLD}_{w}x{h}_vs_other: {statistics.median(got[here]):.1f} x real time (CPU time; ratio "
              f"{statistics.median(ratios):.2f}x vs reference {other} {statistics.median(got[other]):.1f} x; median of "
              f"{rounds} alternating rounds, each the best of {reps} runs; ratios {min(ratios):.2f}..{max(ratios):.2f}; "
              f"best {max(got[here]):.1f} x vs {max(got[other]):.1f} x; load {os.getloadavg()[0]:.1f})", flush=True)


_ONE_STAGES = """
import json, sys
from benchmarks.bench_speed import _cfg, stage_costs_ms
from hil.warm import warm_kernels
warm_kernels(_cfg(640, 480))
w, h, secs, reps = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
stage_costs_ms(w, h, seconds=1.0)        # imports, noise banks
best = None
for _ in range(reps):
    st, tick, _n = stage_costs_ms(w, h, seconds=secs)
    st["whole tick"] = tick
    if best is None or tick < best["whole tick"]:
        best = st
print(json.dumps(best))
"""


def compare_stages(other: str, rounds: int = 4, seconds: float = 10.0, reps: int = 3) -> None:
    """The per-stage table (:func:`stage_costs_ms`, ms CPU per tick) of this tree and of the
    tree ``other``, each in its own process (the run with the smallest tick of ``reps``),
    alternating ``rounds`` times: per stage the medians over the rounds and their ratio."""
    import json
    import statistics

    for w, h in ((640, 480), (320, 240)):
        here, got = _alternate(other, rounds, _ONE_STAGES, (w, h, seconds, reps), json.loads)
        print(f"-- per-stage CPU ms per {w}x{h} tick ({WORLD}), this tree vs {other}: medians of {rounds} alternating "
              f"rounds (each the run with the smallest tick of {reps}); load {os.getloadavg()[0]:.1f}")
        print(f"   {'stage':<40} {'this':>7} {'other':>7} {'ratio':>6} {'of budget':>9}")
        for k in got[here][0]:
            a = statistics.median(r.get(k, float("nan")) for r in got[here])
            b = statistics.median(r.get(k, float("nan")) for r in got[other])
            print(f"   {k:<40} {a:7.3f} {b:7.3f} {b / a if a > 0 else float('nan'):5.2f}x {a / TICK_MS:9.3f}")


def main() -> None:
    import sys

    if "--against" in sys.argv:
        # python -m benchmarks speed --against /path/to/other/checkout [--rounds N]: before/after
        i = sys.argv.index("--against")
        if i + 1 >= len(sys.argv) or not os.path.isdir(sys.argv[i + 1]):
            raise SystemExit("bench_speed: --against needs the root directory of another checkout")
        rounds = 4
        if "--rounds" in sys.argv:
            j = sys.argv.index("--rounds") + 1
            try:
                rounds = int(sys.argv[j])
            except (IndexError, ValueError):
                rounds = 0
            if rounds < 1:
                raise SystemExit("bench_speed: --rounds needs a whole number >= 1")
        if "--stages" in sys.argv:
            compare_stages(os.path.abspath(sys.argv[i + 1]), rounds=rounds)
        else:
            compare(os.path.abspath(sys.argv[i + 1]), rounds=rounds)
        return
    from hil import _kernels

    load0 = os.getloadavg()[0]
    print(f"machine: load average {load0:.1f} on {os.cpu_count()} cores at start; numba kernels "
          f"{'on' if _kernels.ENABLED else 'OFF (numpy fallback)'}")
    from hil.warm import warm_kernels

    # every kernel loaded (or compiled) before anything is timed: a kernel that first runs in a
    # measured run (the guard's nearest/admissible ones only once an obstacle is near) would put
    # its load (~0.1 s) or its compile (seconds, on a cold cache) into that run's figure
    warm_kernels(_cfg(640, 480))
    lockstep_speed(160, 120, seconds=1.0)   # imports, noise banks
    for (w, h), target in TARGETS.items():
        xw, xc, ticks = lockstep_speed(w, h)
        tgt = f"; ratio {xc / target:.2f}x vs reference {target:.0f}x target (CPU time)" if target else ""
        print(f"lockstep_{WORLD}_{w}x{h}: {xc:.1f} x real time by CPU time, {xw:.1f} x by wall clock "
              f"({ticks} ticks, {TICK_MS * 1 / xc:.2f} ms CPU per tick){tgt}")
    with numpy_path():
        xw_np, xc_np, _ = lockstep_speed(640, 480, seconds=5.0)
    xw_nb, xc_nb, _ = lockstep_speed(640, 480, seconds=5.0)
    print(f"lockstep_{WORLD}_640x480_kernels_vs_numpy: {xc_nb:.1f} x real time (ratio {xc_nb / xc_np:.2f}x vs "
          f"reference numpy fallback {xc_np:.1f} x, CPU time, same run)")
    for w, h in ((640, 480), (320, 240)):
        with numpy_path():
            ref, _, _ = stage_costs_ms(w, h, seconds=5.0)
        stages, tick, _ = stage_costs_ms(w, h)
        _print_table(w, h, stages, tick, ref)
    print(f"machine: load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
