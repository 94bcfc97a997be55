"""`cpsnav sweep` throughput: runs per minute on 1 and on 2 Dask worker processes (issue 11 target:
2 workers >= 1.8x one worker on this 2-core machine).

One ``LocalCluster`` of 2 worker processes (1 thread each) is started and warmed up first: every
worker imports the stack and loads every numba kernel (:func:`hil.warm.warm_kernels`, then one
short run of each world and mode of the spec), so no compile or cache load is timed. Then blocks
alternate, 1-2-1-2...: a *1-worker block* runs ``RUNS_PER_BLOCK`` runs on one worker (the other
idles), a *2-worker block* runs twice as many on both (the scheduler places them, as in a real
sweep); the runs are the spec's 12 (two_boxes and wall, both modes, three loss settings; 160x120,
8 s simulated each, ~0.7 s of CPU), taken in turn. Each 2-worker block's ratio is its rate over
the mean rate of the 1-worker blocks either side of it (a drift of the machine's load shows in
both), and the figure is the **median** of those ratios; the spread (min..max) is printed.

The machine may be shared: the load average is printed per block, and so is the worker CPU time
(``time.process_time`` summed over the workers): ``cores`` = worker CPU seconds per wall second
(what the block got: ~1 and ~2 on a quiet machine) and ``CPU/run``, whose ratio between the two
kinds of block shows whether a run costs more CPU on 2 workers (memory bandwidth, a shared
cache) or the ratio was only short of cores. About 1.5 minutes in all.
"""

from __future__ import annotations

import logging
import os
import statistics
import time
from pathlib import Path

SPEC = """\
worlds: [two_boxes, wall]
modes: [paper, robust]
losses: [none, 10%/b5, 30%/b20]
seconds: 8
camera: [160, 120]
"""
PAIRS = 5              # 1-worker blocks: PAIRS + 1; 2-worker blocks: PAIRS
RUNS_PER_BLOCK = 6     # per worker


def _warm(_: int = 0) -> int:
    import hil.lockstep  # noqa: F401
    import hil.sweep  # noqa: F401
    from cpsnav.config import load_config
    from hil.warm import warm_kernels

    warm_kernels(load_config())
    return os.getpid()


def _block(client, runs: list[dict], workers: list[str], tag: str) -> dict:
    """Run ``runs`` (on ``workers`` only if one is given) and measure wall, worker CPU and load."""
    from dask.distributed import wait

    from hil.sweep import execute

    load0 = os.getloadavg()[0]
    c0 = client.run(time.process_time)
    t0 = time.perf_counter()
    kw = {"workers": workers, "allow_other_workers": False} if len(workers) == 1 else {}
    futs = [client.submit(execute, r, key=f"{tag}-{i}-{r['key']}", pure=False, **kw) for i, r in enumerate(runs)]
    wait(futs)
    wall = time.perf_counter() - t0
    c1 = client.run(time.process_time)
    rows = client.gather(futs)
    bad = [r["error"] for r in rows if r["error"]]
    if bad:
        raise RuntimeError(f"sweep runs failed: {bad[0]}")
    cpu = sum(c1[w] - c0[w] for w in c1)
    return {"n": len(runs), "wall": wall, "cpu": cpu, "rate": 60.0 * len(runs) / wall,
            "load": 0.5 * (load0 + os.getloadavg()[0])}


def measure(runs: list[dict], pairs: int = PAIRS, per_block: int = RUNS_PER_BLOCK) -> tuple[list[dict], list[dict]]:
    """The alternating blocks: (1-worker blocks, 2-worker blocks)."""
    from dask.distributed import Client, LocalCluster, wait

    from hil.sweep import execute

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.wait_for_workers(2)
        addrs = sorted(client.scheduler_info()["workers"])
        client.run(_warm)
        # one short run of every world x mode on each worker (the kernels of both guidance modes)
        kinds = {(r["world"], r["mode"]): r for r in runs}.values()
        wait([client.submit(execute, dict(r, seconds=1.0), key=f"warm-{a}-{r['key']}", pure=False, workers=[a],
                            allow_other_workers=False) for a in addrs for r in kinds])
        feed = (runs[i % len(runs)] for i in range(10**9))
        one, two = [], []
        for b in range(2 * pairs + 1):
            if b % 2 == 0:
                blk = [next(feed) for _ in range(per_block)]
                one.append(_block(client, blk, [addrs[(b // 2) % 2]], f"b{b}"))
            else:
                blk = [next(feed) for _ in range(2 * per_block)]
                two.append(_block(client, blk, addrs, f"b{b}"))
    return one, two


def main() -> None:
    import tempfile

    from hil.sweep import expand, load_spec

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bench.yaml"
        p.write_text(SPEC)
        runs = expand(*load_spec(p))
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    one, two = measure(runs)
    ratios = [t["rate"] / (0.5 * (one[i]["rate"] + one[i + 1]["rate"])) for i, t in enumerate(two)]
    for kind, blocks in (("1 worker ", one), ("2 workers", two)):
        for b in blocks:
            print(f"  block {kind}: {b['n']:2d} runs in {b['wall']:5.2f} s = {b['rate']:6.1f} runs/min, worker CPU "
                  f"{b['cpu']:5.2f} s ({b['cpu'] / b['wall']:.2f} cores, {b['cpu'] / b['n']:.3f} s CPU/run), "
                  f"load {b['load']:.1f}")
    r1 = statistics.median(b["rate"] for b in one)
    r2 = statistics.median(b["rate"] for b in two)
    cpu1 = sum(b["cpu"] for b in one) / sum(b["n"] for b in one)
    cpu2 = sum(b["cpu"] for b in two) / sum(b["n"] for b in two)
    cores2 = statistics.median(b["cpu"] / b["wall"] for b in two)
    med = statistics.median(ratios)
    print(f"sweep_runs_per_minute_1_worker: {r1:.1f} runs/min (median of {len(one)} blocks of {one[0]['n']} runs; "
          f"{cpu1:.3f} s worker CPU per run; load average {load0:.1f} at start on {os.cpu_count()} cores)")
    print(f"sweep_runs_per_minute_2_workers: {r2:.1f} runs/min (median of {len(two)} blocks of {two[0]['n']} runs; "
          f"{cpu2:.3f} s worker CPU per run, ratio {cpu2 / cpu1:.2f}x vs 1 worker; {cores2:.2f} cores used)")
    print(f"sweep_scaling_2_vs_1_workers: {med:.2f}x (median of {len(ratios)} alternating block ratios, "
          f"{min(ratios):.2f}..{max(ratios):.2f}; ratio {med / 1.8:.2f}x vs reference 1.8x target; "
          f"load average {os.getloadavg()[0]:.1f} at the end; {time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
