"""`cpsnav sweep` throughput: runs per minute on 1 and on 2 Dask worker processes (issue 11 target:
2 workers >= 1.8x one worker on this 2-core machine), and what each run costs in CPU.

The runs are the spec's 12 (two_boxes and wall, both modes, three loss settings; 160x120, 8 s
simulated each), taken in turn. The LocalCluster of ``cpsnav sweep --workers 2`` is started (2
worker processes of 1 thread each, ``hil.sweep.LOCAL_CLUSTER_CONFIG``), and a *plain* process (no
Dask in it: it runs what it is sent through a pipe); each is warmed up first (imports, every numba
kernel, each world and mode of the spec for 1 s), so no compile or cache load is timed. Blocks
alternate, P1-2-P1-2...: a *plain block* runs ``RUNS_PER_BLOCK`` runs in the plain process (the
reference CPU time and page faults per run, taken beside each 1-worker block so that the load is
alike), a *1-worker block* as many on one worker (the other idles), a *2-worker block* twice as
many on both (the scheduler places them, as in a real sweep). Each 2-worker block's ratio is its
rate over the mean rate of the 1-worker blocks either side of it (a drift of the machine's load
shows in both), and the figure is the **median** of those ratios; the spread (min..max) is
printed.

The machine may be shared, so per block the benchmark also gives what is robust to load and what
the load was:

- ``CPU/run``: the block's workers' CPU seconds (``time.process_time`` of each worker process:
  the run's thread and Dask's own threads; not the idle worker's in a 1-worker block) per run, and ``faults/run`` (minor page faults, ``ru_minflt``);
  their ratio to the plain block beside it (median over the pairs) says what a worker adds, and
  the ratio between the two kinds of block whether a run costs more with both cores busy
  (memory bandwidth, a shared cache);
- ``cores``: worker CPU seconds per wall second, what the block got (~1 and ~2 when the machine is
  ours). Since rate = cores / CPU per run, the scaling is (cores ratio) x (CPU/run ratio)^-1: the
  summary splits it so;
- ``dask``: CPU of this process (scheduler, client, nannies) per wall second;
- ``others``: cores used by everything else on the machine during the block (``/proc/stat``'s busy
  time less this process and its children), and the load average.

Read a result on a loaded machine by ``others`` and ``cores``: the wall-clock scaling means
something only while ``others`` leaves the 2-worker blocks close to 2 cores (at a load of 8-10
here others took 1.6 of the 2 cores and each kind of block got ~0.35); CPU and faults per run
are measured inside the processes and still compare. About 1.5 minutes in all (blocks of 24
runs a worker: with 6, a 2-worker block lasted ~1 s and its workers idled at its end, 1.82 cores
of 2 on a quiet machine).
"""

from __future__ import annotations

import os
import resource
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
RUNS_PER_BLOCK = 24    # per worker (6 left 2-worker blocks of ~1 s idle at their ends: 1.82 cores)


def _warm(_: int = 0) -> int:
    import hil.lockstep  # noqa: F401
    import hil.sweep  # noqa: F401
    from cpsnav.config import load_config
    from hil.warm import warm_kernels

    warm_kernels(load_config())
    return os.getpid()


def _usage() -> tuple[float, int]:
    """This process's CPU seconds (every thread) and minor page faults."""
    return time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def _machine_busy() -> float | None:
    """CPU seconds the whole machine has been busy (``/proc/stat``), None where there is none."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (sum(v[:8]) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")   # all but idle and iowait


def _tree_cpu() -> float:
    """CPU seconds of this process and its live children (the workers)."""
    import psutil

    me = psutil.Process()
    total = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
        except psutil.Error:
            continue
        total += t.user + t.system
    return total


def _plain_process(conn, runs: list[dict]) -> None:
    """A process without Dask: warms up, then runs each list of runs it receives and answers with
    their CPU seconds and page faults (None ends it)."""
    from hil.sweep import execute

    _warm()
    for r in {(r["world"], r["mode"]): r for r in runs}.values():
        execute(dict(r, seconds=1.0))
    conn.send("ready")
    while (blk := conn.recv()) is not None:
        c0, f0 = _usage()
        bad = [row["error"] for row in map(execute, blk) if row["error"]]
        c1, f1 = _usage()
        conn.send((c1 - c0, f1 - f0, bad[:1]))


def _plain_block(conn, runs: list[dict]) -> dict:
    load0 = os.getloadavg()[0]
    conn.send(runs)
    cpu, flt, bad = conn.recv()
    if bad:
        raise RuntimeError(f"sweep runs failed: {bad[0]}")
    return {"n": len(runs), "cpu": cpu, "flt": flt, "load": 0.5 * (load0 + os.getloadavg()[0])}


def _block(client, runs: list[dict], workers: list[str], tag: str) -> dict:
    """Run ``runs`` (on ``workers`` only if one is given) and measure wall, worker CPU and faults,
    this process's CPU, the rest of the machine's and the load."""
    from dask.distributed import wait

    from hil.sweep import execute

    load0 = os.getloadavg()[0]
    u0 = client.run(_usage)
    m0, t0c, s0 = _machine_busy(), _tree_cpu(), time.process_time()
    t0 = time.perf_counter()
    kw = {"workers": workers, "allow_other_workers": False} if len(workers) == 1 else {}
    futs = [client.submit(execute, r, key=f"{tag}-{i}-{r['key']}", pure=False, **kw) for i, r in enumerate(runs)]
    wait(futs)
    wall = time.perf_counter() - t0
    m1, t1c, s1 = _machine_busy(), _tree_cpu(), time.process_time()
    u1 = client.run(_usage)
    rows = client.gather(futs)
    bad = [r["error"] for r in rows if r["error"]]
    if bad:
        raise RuntimeError(f"sweep runs failed: {bad[0]}")
    cpu = sum(u1[w][0] - u0[w][0] for w in workers)     # the workers of the block (not an idle one)
    flt = sum(u1[w][1] - u0[w][1] for w in workers)
    others = None if m0 is None or m1 is None else max(0.0, (m1 - m0) - (t1c - t0c)) / wall
    return {"n": len(runs), "wall": wall, "cpu": cpu, "flt": flt, "rate": 60.0 * len(runs) / wall,
            "cores": cpu / wall, "dask": (s1 - s0) / wall, "others": others,
            "load": 0.5 * (load0 + os.getloadavg()[0])}


def measure(runs: list[dict], pairs: int = PAIRS,
            per_block: int = RUNS_PER_BLOCK) -> tuple[list[dict], list[dict], list[dict], dict]:
    """The alternating blocks: (plain blocks, 1-worker blocks, 2-worker blocks, the workers' set-up)."""
    import multiprocessing

    ours, theirs = multiprocessing.get_context("spawn").Pipe()
    proc = multiprocessing.get_context("spawn").Process(target=_plain_process, args=(theirs, runs), daemon=True)
    proc.start()
    if ours.recv() != "ready":
        raise RuntimeError("the plain process did not start")
    try:
        return _measure(runs, pairs, per_block, ours)
    finally:
        ours.send(None)
        proc.join(60)


def _measure(runs, pairs, per_block, plain_conn):
    from dask.distributed import wait

    from hil.sweep import _local_cluster, execute, worker_setup

    cluster, client = _local_cluster(2)      # the cluster of `cpsnav sweep --workers 2`
    with cluster, client:
        client.wait_for_workers(2)
        addrs = sorted(client.scheduler_info()["workers"])
        client.run(_warm)
        # one short run of every world x mode on each worker (the kernels of both guidance modes)
        kinds = {(r["world"], r["mode"]): r for r in runs}.values()
        wait([client.submit(execute, dict(r, seconds=1.0), key=f"warm-{a}-{r['key']}", pure=False, workers=[a],
                            allow_other_workers=False) for a in addrs for r in kinds])
        setup = client.run(worker_setup)
        feed = (runs[i % len(runs)] for i in range(10**9))
        ref, one, two = [], [], []
        for b in range(2 * pairs + 1):
            if b % 2 == 0:
                blk = [next(feed) for _ in range(per_block)]
                ref.append(_plain_block(plain_conn, blk))
                one.append(_block(client, blk, [addrs[(b // 2) % 2]], f"b{b}"))
            else:
                blk = [next(feed) for _ in range(2 * per_block)]
                two.append(_block(client, blk, addrs, f"b{b}"))
    return ref, one, two, setup


def main() -> None:
    import tempfile

    from hil.sweep import expand, load_spec

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bench.yaml"
        p.write_text(SPEC)
        runs = expand(*load_spec(p))
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    ref, one, two, setup = measure(runs)
    ratios = [t["rate"] / (0.5 * (one[i]["rate"] + one[i + 1]["rate"])) for i, t in enumerate(two)]
    for b in ref:
        print(f"  block plain    : {b['n']:2d} runs, CPU {b['cpu']:5.2f} s ({b['cpu'] / b['n']:.3f} s CPU/run, "
              f"{b['flt'] / b['n']:.0f} faults/run), load {b['load']:.1f}")
    for kind, blocks in (("1 worker ", one), ("2 workers", two)):
        for b in blocks:
            others = "-" if b["others"] is None else f"{b['others']:.2f}"
            print(f"  block {kind}: {b['n']:2d} runs in {b['wall']:5.2f} s = {b['rate']:6.1f} runs/min, worker CPU "
                  f"{b['cpu']:5.2f} s ({b['cores']:.2f} cores, {b['cpu'] / b['n']:.3f} s CPU/run, "
                  f"{b['flt'] / b['n']:.0f} faults/run), dask {b['dask']:.2f} cores, others {others} cores, "
                  f"load {b['load']:.1f}")
    print(f"  worker set-up: {sorted(set(str(v) for v in setup.values()))}")
    r1 = statistics.median(b["rate"] for b in one)
    r2 = statistics.median(b["rate"] for b in two)
    cpu0 = sum(b["cpu"] for b in ref) / sum(b["n"] for b in ref)
    flt0 = sum(b["flt"] for b in ref) / sum(b["n"] for b in ref)
    vs_plain = [o["cpu"] / p["cpu"] for o, p in zip(one, ref)]
    cpu1 = sum(b["cpu"] for b in one) / sum(b["n"] for b in one)
    cpu2 = sum(b["cpu"] for b in two) / sum(b["n"] for b in two)
    flt1 = sum(b["flt"] for b in one) / sum(b["n"] for b in one)
    flt2 = sum(b["flt"] for b in two) / sum(b["n"] for b in two)
    cores1 = statistics.median(b["cores"] for b in one)
    cores2 = statistics.median(b["cores"] for b in two)
    med = statistics.median(ratios)
    others = [b["others"] for b in one + two if b["others"] is not None]
    print(f"sweep_cpu_per_run_plain: {cpu0:.3f} s CPU/run ({len(ref)} blocks of {ref[0]['n']} runs in a process "
          f"without Dask; {flt0:.0f} page faults/run)")
    print(f"sweep_cpu_per_run_1_worker: {cpu1:.3f} s CPU/run (ratio {statistics.median(vs_plain):.2f}x vs the plain "
          f"block beside it, median, {min(vs_plain):.2f}..{max(vs_plain):.2f}; {flt1:.0f} page faults/run; "
          f"{cores1:.2f} cores used)")
    print(f"sweep_cpu_per_run_2_workers: {cpu2:.3f} s CPU/run (ratio {cpu2 / cpu1:.2f}x vs 1 worker, "
          f"{cpu2 / cpu0:.2f}x vs plain; {flt2:.0f} page faults/run; {cores2:.2f} cores used)")
    print(f"sweep_runs_per_minute_1_worker: {r1:.1f} runs/min (median of {len(one)} blocks of {one[0]['n']} runs)")
    print(f"sweep_runs_per_minute_2_workers: {r2:.1f} runs/min (median of {len(two)} blocks of {two[0]['n']} runs)")
    if others:
        print(f"sweep_machine_others: {statistics.median(others):.2f} cores (used by other processes during the "
              f"blocks, median, {min(others):.2f}..{max(others):.2f}; load average {load0:.1f} at start, "
              f"{os.getloadavg()[0]:.1f} at the end, {os.cpu_count()} cores)")
    print(f"sweep_scaling_2_vs_1_workers: {med:.2f}x (median of {len(ratios)} alternating block ratios, "
          f"{min(ratios):.2f}..{max(ratios):.2f}; ratio {med / 1.8:.2f}x vs reference 1.8x target; = cores "
          f"{cores2 / cores1:.2f}x x CPU/run {cpu1 / cpu2:.2f}x; {time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
