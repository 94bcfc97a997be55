"""`cpsnav sweep` throughput: runs per minute on a Dask LocalCluster of 1 and of 2 worker processes
(issue 11 target: 2 workers >= 1.8x one worker on this 2-core machine).

The same 12 runs (two_boxes and wall, both modes, three loss settings; 160x120, 4 s simulated
each) on each cluster; the clusters are started and warmed up (imports, numba kernel cache, one
run per worker) before the clock starts, so the figure is the steady sweep rate. The load average
is printed: on a shared machine the scaling is bounded by the cores the other processes leave.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

SPEC = """\
worlds: [two_boxes, wall]
modes: [paper, robust]
losses: [none, 10%/b5, 30%/b20]
seconds: 4
camera: [160, 120]
"""


def _warm(_: int = 0) -> int:
    import hil.lockstep  # noqa: F401
    import hil.sweep  # noqa: F401

    return os.getpid()


def runs_per_minute(runs: list[dict], n_workers: int) -> tuple[float, float]:
    from dask.distributed import Client, LocalCluster, wait

    from hil.sweep import execute

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(_warm)
        warm = [dict(runs[0], key=f"warm{i}", seconds=0.5) for i in range(n_workers)]
        wait([client.submit(execute, r, key=f"warm-{r['key']}", pure=False) for r in warm])
        c0 = sum(client.run(time.process_time).values())
        t0 = time.perf_counter()
        futs = [client.submit(execute, r, key=f"bench-{n_workers}-{r['key']}", pure=False) for r in runs]
        rows = client.gather(futs)
        wall = time.perf_counter() - t0
        cpu = sum(client.run(time.process_time).values()) - c0
    bad = [r["error"] for r in rows if r["error"]]
    if bad:
        raise RuntimeError(f"sweep runs failed: {bad[0]}")
    return 60.0 * len(runs) / wall, cpu


def main() -> None:
    import tempfile

    from hil.sweep import expand, load_spec

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bench.yaml"
        p.write_text(SPEC)
        runs = expand(*load_spec(p))
    load0 = os.getloadavg()[0]
    r1, cpu1 = runs_per_minute(runs, 1)
    load1 = os.getloadavg()[0]
    r2, cpu2 = runs_per_minute(runs, 2)
    load2 = os.getloadavg()[0]
    print(f"sweep_runs_per_minute_1_worker: {r1:.1f} runs/min ({len(runs)} runs, worker CPU {cpu1:.1f} s; "
          f"load average {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores)")
    print(f"sweep_runs_per_minute_2_workers: {r2:.1f} runs/min (ratio {r2 / r1:.2f}x vs reference 1 worker "
          f"{r1:.1f} runs/min; target >= 1.8x; worker CPU {cpu2:.1f} s; load average {load2:.1f})")


if __name__ == "__main__":
    main()
