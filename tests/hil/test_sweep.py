"""cpsnav sweep: spec expansion, in-process vs real dask.distributed clusters, worker loss, resume."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from _poll import poll

from cpsnav.errors import ConfigError
from hil.sweep import expand, load_spec, read_journal, run_sweep

distributed = pytest.importorskip("distributed", reason="the cpsnav[sweep] extra (dask[distributed]) is not installed")

TINY = """\
worlds: [two_boxes]
modes: [robust]
losses: [none, 30%/b20]
seconds: {seconds}
camera: [160, 120]
params: {{guidance.kappa1_radps: [0.4, 0.8]}}
"""


def _spec(tmp_path: Path, seconds: float = 1.0, name: str = "tiny.yaml") -> Path:
    p = tmp_path / name
    p.write_text(TINY.format(seconds=seconds))
    return p


def _runs(path: Path) -> list[dict]:
    spec, base = load_spec(path)
    return expand(spec, base)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The reference: the tiny sweep in this process, no Dask."""
    d = tmp_path_factory.mktemp("serial")
    runs = _runs(_spec(d))
    res = run_sweep(runs, d / "out", workers=0, progress=False, plot=False)
    return runs, (d / "out" / "results.csv").read_bytes(), res


def test_expand_product_keys_and_hashes(tmp_path):
    runs = _runs(_spec(tmp_path))
    assert len(runs) == 2 * 2
    assert len({r["key"] for r in runs}) == len(runs)
    assert {r["params"]["guidance.kappa1_radps"] for r in runs} == {0.4, 0.8}
    # the key is a content hash: the same spec elsewhere gives the same keys; another value, another key
    again = _runs(_spec(tmp_path / "..", name="again.yaml"))
    assert [r["key"] for r in again] == [r["key"] for r in runs]
    other = tmp_path / "other.yaml"
    other.write_text(TINY.format(seconds=1.0).replace("0.8]", "0.9]"))
    assert len({r["key"] for r in _runs(other)} & {r["key"] for r in runs}) == 2


def test_expand_list_generated_and_globs(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("expand: list\nseconds: 1\nruns:\n"
                 "  - {world: two_boxes, mode: paper, loss: 10%/b5, seed: 3}\n"
                 "  - {world: {generate: {kind: maze, seeds: [7]}}, params: {control.k1_mps: 0.5}}\n")
    runs = _runs(p)
    assert [(r["world"], r["mode"], r["loss"], r["seed"]) for r in runs] == [
        ("two_boxes", "paper", "10%/b5", 3), ("gen_maze_7", "robust", "none", 0)]
    assert runs[1]["params"] == {"control.k1_mps": 0.5}
    g = tmp_path / "glob.yaml"
    g.write_text("worlds: ['wall*']\n")
    assert sorted(r["world"] for r in _runs(g)) == ["wall", "wall_oblique"]


@pytest.mark.parametrize("text, fragment", [
    ("worlds: [two_boxes]\nmodez: [paper]\n", "modez: unknown sweep spec key"),
    ("worlds: [two_boxes]\nparams: {guidance.kappa9_radps: [1]}\n", "'guidance.kappa9_radps'"),
    ("worlds: [two_boxes]\nparams: {guidance.kappa1_radps: [-5]}\n", "guidance.kappa1_radps"),
    ("worlds: [no_such_world]\n", "no_such_world"),
    ("worlds: [two_boxes]\nlosses: [lots]\n", "'lots'"),
    ("expand: list\nruns: [{world: two_boxes, colour: red}]\n", "runs[0].colour: unknown run key"),
    ("worlds: [two_boxes\n", "invalid YAML"),
    ("worlds: [two_boxes]\nworlds: [wall]\n", "worlds"),
])
def test_bad_spec_is_one_line_naming_the_key(tmp_path, capsys, text, fragment):
    from cpsnav.cli import main

    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError):
        expand(*load_spec(p))
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err and "Traceback" not in err


def test_serial_sweep_tables_summary_and_failed_row(serial, tmp_path):
    runs, csv_bytes, res = serial
    lines = csv_bytes.decode().splitlines()
    head = lines[0].split(",")
    assert head[:8] == ["key", "world", "mode", "law", "loss", "seed", "seconds", "camera"]
    assert {"params.guidance.kappa1_radps", "collided", "spl", "min_clearance_m", "error"} <= set(head)
    assert "wall_time_s" not in head
    keys = [l.split(",")[0] for l in lines[1:]]
    assert keys == sorted(r["key"] for r in runs)
    assert res.failed == 0 and not any(r["error"] for r in res.rows)
    assert sum(s["runs"] for s in res.summary) == len(runs)
    text = (Path(res.files[0]).parent / "summary.txt").read_text()
    assert text.split()[:2] == ["set", "world"] and "totals against the targets" in text
    # a run that raises is a row with its one-line error, and the sweep goes on
    bad = dict(runs[0], key="f" * 16, world_ref={"file": str(tmp_path / "gone.yaml")})
    out = run_sweep([bad, runs[1]], tmp_path / "o", workers=0, progress=False, plot=False)
    errs = [r["error"] for r in out.rows if r["error"]]
    assert len(errs) == 1 and "gone.yaml" in errs[0] and "\n" not in errs[0]


def test_local_cluster_gives_byte_identical_table(serial, tmp_path):
    runs, csv_bytes, _ = serial
    res = run_sweep(runs, tmp_path / "o", workers=2, progress=False, plot=True)
    assert (tmp_path / "o" / "results.csv").read_bytes() == csv_bytes
    assert res.ran == len(runs) and (tmp_path / "o" / "heatmap.png").stat().st_size > 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_and_workers_as_processes_survive_a_killed_worker(serial, tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1; one worker is SIGKILLed
    while it runs a sweep run: the scheduler retries its runs on the other, the table is the
    serial one byte for byte."""
    from dask.distributed import Client

    runs, csv_bytes, _ = serial
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port),
                                      "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        for i in range(2):
            procs.append(subprocess.Popen(dask + ["worker", addr, "--nthreads", "1", "--no-nanny", "--name", f"w{i}",
                                                  "--no-dashboard"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, env=env))
        def listening() -> bool:
            assert procs[0].poll() is None, "dask scheduler exited"
            with socket.socket() as s:
                return s.connect_ex(("127.0.0.1", port)) == 0

        poll(listening, 180, "the dask scheduler to listen")   # slow imports on a loaded machine
        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(2, timeout=180)
            pids = c.run(os.getpid)
        victim = procs[1]
        assert victim.pid in pids.values()
        killed = []

        def on_result(row):
            if not killed:  # the other runs are queued or running: kill w0 now
                victim.send_signal(signal.SIGKILL)
                victim.wait(timeout=10)
                killed.append(row["key"])

        res = run_sweep(runs, tmp_path / "o", scheduler=addr, progress=False, plot=False, on_result=on_result)
        assert killed and victim.returncode == -signal.SIGKILL
        assert res.failed == 0 and len(res.rows) == len(runs)
        assert (tmp_path / "o" / "results.csv").read_bytes() == csv_bytes
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_ctrl_c_then_resume_skips_done_runs(serial, tmp_path):
    runs, csv_bytes, _ = serial
    spec = _spec(tmp_path)
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "cpsnav", "sweep", str(spec), "--out", str(out), "--workers", "0"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        poll(lambda: len(read_journal(out / "journal.jsonl")) >= 1 or p.poll() is not None, 120, "a first run")
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    done = len(read_journal(out / "journal.jsonl"))
    assert p.returncode == 130, err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    assert 1 <= done < len(runs)
    assert not (out / "results.csv").exists()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(runs) - done} ran, {done} already done, 0 failed" in r.stdout
    assert (out / "results.csv").read_bytes() == csv_bytes
    lines = (out / "journal.jsonl").read_text().splitlines()
    assert len({json.loads(l)["key"] for l in lines}) == len(lines) == len(runs)   # nothing ran twice


def test_parquet_table_has_typed_columns(serial, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow not installed: the sweep writes CSV only")
    from hil.sweep import write_tables

    runs, csv_bytes, res = serial
    files = write_tables(res.rows, tmp_path)
    assert (tmp_path / "results.csv").read_bytes() == csv_bytes
    t = pq.read_table(files[1])
    assert t.num_rows == len(runs)
    assert str(t.schema.field("collided").type) == "bool" and str(t.schema.field("seed").type) == "int64"
    assert str(t.schema.field("min_clearance_m").type) == "double"
    assert t.column("key").to_pylist() == sorted(r["key"] for r in runs)


def _heap_probe() -> dict:
    """In the calling process: is a 16 MiB block malloc'd right after one was freed served by mmap
    (``mallinfo2().hblks`` grows), and the environment's malloc setting. A plain glibc process
    raises its mmap threshold when it frees the first one and serves the second from its heap;
    with a fixed threshold (``MALLOC_TRIM_THRESHOLD_`` set) both are mmapped (the heap has no
    free 16 MiB: a smaller block could be served by free space left between live ones)."""
    import ctypes
    import os

    class MallInfo2(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                    "fsmblks", "uordblks", "fordblks", "keepcost")]

    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = MallInfo2
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    libc.free(libc.malloc(16 << 20))
    before = libc.mallinfo2().hblks
    block = libc.malloc(16 << 20)
    mmapped = libc.mallinfo2().hblks > before
    libc.free(block)
    return {"mmapped": mmapped, "env": os.environ.get("MALLOC_TRIM_THRESHOLD_")}


@pytest.mark.skipif(not sys.platform.startswith("linux") or __import__("platform").libc_ver()[0] != "glibc",
                    reason="glibc's malloc settings")
def test_sweep_worker_set_up_heap_and_sampling(tmp_path):
    """A LocalCluster worker (Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its environment,
    which fixes glibc's mmap threshold at 128 KiB) mmaps every 16 MiB block before a sweep run and,
    after execute() ran one, serves it from its heap as a plain process does; its stack sampling
    and tick are stopped, its heartbeat and memory monitor still run."""
    import logging

    from dask.distributed import Client, LocalCluster

    from hil.sweep import execute

    def probe():           # nested: cloudpickle sends it by value (the workers need not import the tests)
        return _heap_probe()

    def running(dask_worker):
        return {n: pc.is_running() for n, pc in dask_worker.periodic_callbacks.items()}

    if not os.environ.get("MALLOC_TRIM_THRESHOLD_"):
        assert _heap_probe()["mmapped"] is False   # the probe tells a plain process (this one) apart
    run = _runs(_spec(tmp_path, seconds=0.2))[0]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        before = c.submit(probe, pure=False).result()
        if not before["env"]:
            pytest.skip("this Dask's nanny does not fix a malloc threshold (distributed.nanny.pre-spawn-environ)")
        assert before["mmapped"]                       # the nanny's setting is in force in the worker
        on_before = list(c.run(running).values())[0]
        row = c.submit(execute, run, pure=False).result()
        assert row["error"] == ""
        after = c.submit(probe, pure=False).result()
        on_after = list(c.run(running).values())[0]
    assert after == {"mmapped": False, "env": before["env"]}
    assert on_before["profile"] and on_before["tick"]
    assert not any(on_after[n] for n in ("profile", "profile-cycle", "tick", "ticks"))
    assert on_after["heartbeat"] and on_after["memory_monitor"]


def test_local_cluster_servers_tick_and_monitor_less_often():
    """The sweep's LocalCluster: its scheduler and nannies (in this process, beside the workers on
    the same cores) and its workers tick every 1 s, check memory every 1 s and the system every
    2 s (Dask's defaults: 20 ms, 100 ms, 500 ms)."""
    from hil.sweep import _local_cluster

    def intervals(dask_worker):
        return {n: pc.callback_time for n, pc in dask_worker.periodic_callbacks.items()}

    cluster, client = _local_cluster(1)
    with cluster, client:
        sched = {n: pc.callback_time for n, pc in cluster.scheduler.periodic_callbacks.items()}
        nanny = [{n: pc.callback_time for n, pc in w.periodic_callbacks.items()} for w in cluster.workers.values()]
        worker = list(client.run(intervals).values())
    assert sched["tick"] == 1000 and sched["monitor"] == 2000
    assert len(nanny) == 1 and nanny[0]["memory_monitor"] == 1000 and nanny[0]["tick"] == 1000
    assert len(worker) == 1 and worker[0]["memory_monitor"] == 1000 and worker[0]["monitor"] == 2000


def test_workers_with_several_threads_are_warned_of(serial, tmp_path, capsys):
    """--scheduler with a worker of 2 threads: one warning line on stderr naming --nthreads 1; the
    table is the serial one."""
    import logging

    from dask.distributed import LocalCluster

    from hil.sweep import threads_warning

    assert threads_warning({"tcp://a": 1, "tcp://b": 1}) == ""
    assert threads_warning({"tcp://a": 4, "tcp://b": 1}).startswith("1 of 2 workers have 4 threads")
    runs, csv_bytes, _ = serial
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        run_sweep(runs, tmp_path / "o", scheduler=cluster.scheduler_address, progress=False, plot=False)
    err = [l for l in capsys.readouterr().err.splitlines() if l.startswith("cpsnav sweep: warning:")]
    assert len(err) == 1 and "1 of 1 workers have 2 threads" in err[0] and "--nthreads 1" in err[0]
    assert (tmp_path / "o" / "results.csv").read_bytes() == csv_bytes
