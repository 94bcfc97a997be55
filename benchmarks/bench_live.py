"""Live view cost: frame-to-command latency of the loop at 30 Hz without a viewer and with the
Foxglove sink streaming to a WebSocket client (target: within 10 %), with a client that reads
everything and with one that subscribes to everything and then stops reading; the cost of the
sink's ``on_tick`` on the loop thread; the load average. Needs ``cpsnav[live]`` and
``websockets``.

The machine this runs on is shared, so the conditions are measured in the same run, in
alternating blocks of ticks (A P T A P T ...), each after a few unmeasured ticks that let the
previous block's backlog drain: a change of load hits all alike. A: no viewer
(the sinks are not called; their serialisers and clients are idle). P: every tick goes through
the sink (``cpsnav.live.FoxgloveSink``: serialisation and the SDK server in a process of their
own). T: for comparison, the previous design: the same publisher and SDK server on a thread of
the loop's process behind a bounded queue (serialisation competes with the loop for the
interpreter lock). Each of P and T has its own client, of the same kind."""

from __future__ import annotations

import os
import queue
import statistics
import subprocess
import sys
import threading
import time

from cpsnav.config import load_config

BLOCKS = 12           # A/P/T block triples per client kind
BLOCK_TICKS = 30      # measured ticks per block (1 s at 30 Hz)
SETTLE_TICKS = 8      # unmeasured ticks before each block: the previous block's serialiser backlog
                      # (up to 8 queued ticks) is worked off before the next condition is measured
WARMUP_TIMEOUT_S = 60.0
#: the clients run nicer than the loop, as the serialising process does (a viewer usually runs on
#: another computer; here it shares the two cores)
CLIENT_NICE = 10

_CLIENT = r"""
import json, sys
from websockets.sync.client import connect
stall = sys.argv[2] == "stall"
n = nbytes = 0
# the SDK 0.30 server accepts only foxglove.sdk.v1 (the renamed foxglove.websocket.v1; docs/live.md)
with connect(sys.argv[1], subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"], max_size=None,
             max_queue=1 if stall else 16, ping_interval=None if stall else 20) as ws:
    subscribed = set()
    try:
        for m in ws:
            if isinstance(m, str):
                j = json.loads(m)
                if j.get("op") == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in j["channels"] if c["id"] not in subscribed]
                    subscribed.update(s["id"] for s in subs)
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            else:
                n += 1
                nbytes += len(m)
                if n == 1:
                    print("first", flush=True)
                    if stall:
                        sys.stdin.read()   # never read again: until the benchmark closes our stdin
                        break
    except Exception:
        pass
print(n, nbytes, flush=True)
"""


def _client(port: int, mode: str):
    """A Foxglove WebSocket client in its own process (as a viewer is): subscribes to every
    channel; ``read`` reads everything, ``stall`` stops reading after the first message.
    Prints ``first`` at its first message, and the message and byte counts at the end."""
    return subprocess.Popen([sys.executable, "-c", _CLIENT, f"ws://127.0.0.1:{port}", mode],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            preexec_fn=lambda: os.nice(CLIENT_NICE))


def _pct(a: list, q: float) -> float:
    s = sorted(a)
    return s[min(len(s) - 1, max(0, int(round(q * len(s))) - 1))]


class _InProcess:
    """The previous design, for comparison: cpsnav.live's publisher (the SDK server and the
    serialisation) on a worker thread of this process, fed by a bounded queue (drop when full)."""

    def __init__(self, like, info):
        from cpsnav.live import _Publisher

        self.pub = _Publisher(("127.0.0.1", 0), None, False)
        self.port = self.pub.port
        # the snapshot state of the real sink (image rate, guidance output), its own counters
        self.image_hz, self._last_img_t, self.images_skipped = like.image_hz, None, 0
        self.guidance_output, self.dropped = like.guidance_output, 0
        self.q: queue.Queue = queue.Queue(maxsize=8)
        self.q.put(("start", like.start_record(info)))
        self.th = threading.Thread(target=self._work, daemon=True)
        self.th.start()

    def _work(self) -> None:
        while True:
            kind, item = self.q.get()
            if kind == "stop":
                return
            self.pub.handle(kind, item)

    def on_tick(self, rec) -> None:
        from cpsnav.live import FoxgloveSink

        try:
            self.q.put_nowait(("tick", FoxgloveSink.snapshot(self, rec)))
        except queue.Full:
            self.dropped += 1

    def close(self) -> None:
        self.q.put(("stop", None))
        self.th.join(30)
        self.pub.close_writer()
        closer = threading.Thread(target=self.pub.close, daemon=True)   # the server waits for its clients
        closer.start()
        self.published = self.pub.published


def _client_counts(cl) -> tuple[int, int]:
    try:
        cl.stdin.close()
        cl.wait(timeout=60)
        n_msg, n_bytes = (int(x) for x in cl.stdout.read().split())
        return n_msg, n_bytes
    except (ValueError, subprocess.TimeoutExpired):
        cl.kill()
        cl.wait()
        return -1, -1


def latencies(mode: str, blocks: int = BLOCKS, block_ticks: int = BLOCK_TICKS) -> dict:
    """Alternating blocks A (no viewer), P (the sink + a client in ``mode``) and T (the in-process
    thread design + a client in ``mode``), each tick paced at the loop period like ``cpsnav
    run``; latency = frame in -> command bytes out (bench_loop's ``timed_tick``), and the CPU
    time of the loop thread over the tick (and ``on_tick``)."""
    import select

    from benchmarks.bench_loop import timed_tick
    from cpsnav.live import LIVE_IMAGE_HZ, FoxgloveSink
    from cpsnav.runtime import RunInfo, TickRecord
    from hil.lockstep import Lockstep

    cfg = load_config()
    ls = Lockstep(cfg, "two_boxes", seconds=3600.0)
    ls.connect()
    frames = [ls.camera.render((0.05 * i, 0.0, 0.0), stamp_s=0.0, seq=i) for i in range(20)]
    period = cfg.loop.period_s
    t = ls.t
    out: dict = {p: [] for p in ("A", "P", "T", "cpu_A", "cpu_P", "cpu_T", "on_tick_P", "on_tick_T")}
    info = RunInfo(t, cfg, 0, "two_boxes", (0.0, 0.0, 0.0))
    sink = FoxgloveSink(live=("127.0.0.1", 0), image_hz=LIVE_IMAGE_HZ)
    sink.bind_stack(ls.loop)
    sink.on_start(info)
    old = _InProcess(sink, info)
    sinks = {"P": sink, "T": old}
    clients = {p: _client(s.port, mode) for p, s in sinks.items()}
    k = 0
    try:
        for p, s in sinks.items():   # warm-up (not measured) until each client receives
            cl = clients[p]
            t_wait = time.monotonic() + WARMUP_TIMEOUT_S
            while time.monotonic() < t_wait:
                k += 1
                t += period
                s.on_tick(TickRecord(t, 0.0, k, frames[k % len(frames)], ls.conn.odometry, None, (0.0, 0.0)))
                if select.select([cl.stdout], [], [], period)[0]:
                    break
            first = cl.stdout.readline()
            assert first.strip() == "first", f"the {p} client received nothing: {first!r}"
        d0 = {p: s.dropped for p, s in sinks.items()}
        next_wall = time.perf_counter()
        for _ in range(blocks):
            for phase in ("A", "P", "T"):
                s = sinks.get(phase)
                for i in range(SETTLE_TICKS + block_ticks):
                    k += 1
                    t += period
                    f = frames[k % len(frames)]
                    c0 = time.thread_time()
                    d, ms = timed_tick(ls, t, f)
                    if s is not None:   # the settle ticks bring this condition to its steady state
                        rec = TickRecord(t, t - ls._t0, k, f, ls.conn.odometry, d, (d.v_mps, d.omega_radps))
                        t2 = time.thread_time()
                        s.on_tick(rec)
                        if i >= SETTLE_TICKS:
                            out["on_tick_" + phase].append((time.thread_time() - t2) * 1e3)
                    if i >= SETTLE_TICKS:
                        out["cpu_" + phase].append((time.thread_time() - c0) * 1e3)
                        out[phase].append(ms)
                    next_wall += period
                    rest = next_wall - time.perf_counter()
                    if rest > 0:
                        time.sleep(rest)   # the loop period, as WallClock paces cpsnav run
                    else:
                        next_wall = time.perf_counter()   # late: start the next period now
        out["dropped"] = {p: s.dropped - d0[p] for p, s in sinks.items()}
    finally:
        for s in sinks.values():
            s.close()
        counts = {p: _client_counts(cl) for p, cl in clients.items()}
        ls.safe_stop()
    out["client_messages"] = {p: c[0] for p, c in counts.items()}
    out["client_mb"] = {p: c[1] / 1e6 for p, c in counts.items()}
    out["error"] = sink.error
    return out


def main() -> None:
    load0 = os.getloadavg()
    print(f"viewer_load_average_start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} (1/5/15 min, "
          f"{os.cpu_count()} CPUs; loop at nice {os.nice(0)})")
    for mode in ("read", "stall"):
        r = latencies(mode)
        a = r["A"]
        ma, pa = statistics.median(a), _pct(a, 0.95)
        ca = statistics.median(r["cpu_A"])
        print(f"viewer_{mode}_latency_without: median {ma:.3f} ms, p95 {pa:.3f} ms ({len(a)} ticks; loop thread "
              f"CPU {ca:.3f} ms per tick)")
        for p, name in (("P", "process"), ("T", "thread")):
            b = r[p]
            mb, pb = statistics.median(b), _pct(b, 0.95)
            cb = statistics.median(r["cpu_" + p])
            print(f"viewer_{mode}_latency_{name}: median {mb:.3f} ms, p95 {pb:.3f} ms ({len(b)} ticks; "
                  f"{r['dropped'][p]} dropped, client got {r['client_messages'][p]} messages, "
                  f"{r['client_mb'][p]:.0f} MB; loop thread CPU {cb:.3f} ms per tick, on_tick "
                  f"{statistics.median(r['on_tick_' + p]) * 1e3:.0f} us CPU)")
            # each block against the A block just before it (the load of the same seconds)
            n = BLOCK_TICKS
            pairs = [statistics.median(b[i:i + n]) / statistics.median(a[i:i + n]) for i in range(0, len(b), n)]
            print(f"viewer_{mode}_latency_ratio_{name}: median {mb / ma:.3f}, p95 {pb / pa:.3f}, block pairs "
                  f"{statistics.median(pairs):.3f} (min {min(pairs):.2f}, max {max(pairs):.2f}) (with / without; "
                  f"target <= 1.10)")
        if r["error"]:
            print(f"viewer_{mode}_error: {r['error']}")
    load1 = os.getloadavg()
    print(f"viewer_load_average_end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")


if __name__ == "__main__":
    main()
