"""Live view cost: frame-to-command latency of the loop at 30 Hz without a viewer and with the
Foxglove sink streaming every tick to a WebSocket client that reads everything (target: within
10 %), and the cost of the sink's ``on_tick`` on the loop thread. Needs ``cpsnav[live]`` and
``websockets``."""

from __future__ import annotations

import json
import statistics
import time

from cpsnav.config import load_config

PHASE_TICKS = 150


_CLIENT = r"""
import json, sys
from websockets.sync.client import connect
n = nbytes = 0
with connect(sys.argv[1], subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"], max_size=None) as ws:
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
    except Exception:
        pass
print(n, nbytes, flush=True)
"""


def _client(port: int):
    """A Foxglove WebSocket client in its own process (as a viewer is): subscribes to every
    channel, reads everything; prints the message and byte counts when the server closes."""
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-c", _CLIENT, f"ws://127.0.0.1:{port}"], stdout=subprocess.PIPE,
                            text=True)


def latencies(n: int = PHASE_TICKS) -> dict:
    """Phases A (no viewer), B (sink + reading client), A again; each tick paced at the loop
    period like ``cpsnav run``; latency = frame in -> command bytes out (as bench_loop)."""
    from cpsnav.live import LIVE_IMAGE_HZ, FoxgloveSink
    from benchmarks.bench_loop import timed_tick
    from cpsnav.runtime import RunInfo, TickRecord
    from hil.lockstep import Lockstep

    cfg = load_config()
    ls = Lockstep(cfg, "two_boxes", seconds=60.0)
    ls.connect()
    frames = [ls.camera.render((0.05 * i, 0.0, 0.0), stamp_s=0.0, seq=i) for i in range(20)]
    period = cfg.loop.period_s
    t = ls.t
    out: dict = {"A": [], "B": [], "on_tick": []}
    sink = None
    counts: dict = {}
    k = 0
    for phase in ("A", "B", "A"):
        if phase == "B":
            sink = FoxgloveSink(live=("127.0.0.1", 0), image_hz=LIVE_IMAGE_HZ)
            sink.bind_stack(ls.loop)
            sink.on_start(RunInfo(t, cfg, 0, "two_boxes", (0.0, 0.0, 0.0)))
            cl = _client(sink.port)
            import select

            t_wait = time.monotonic() + 30.0
            while time.monotonic() < t_wait:   # warm-up (not measured) until the client receives
                sink.on_tick(TickRecord(t, 0.0, 0, None, ls.conn.odometry, None, (0.0, 0.0)))
                if select.select([cl.stdout], [], [], 0.05)[0]:
                    break
            first = cl.stdout.readline()
            assert first.strip() == "first", f"the client received nothing: {first!r}"
        next_wall = time.perf_counter()
        for _ in range(n):
            k += 1
            t += period
            f = frames[k % len(frames)]
            d, ms = timed_tick(ls, t, f)
            out[phase].append(ms)
            if phase == "B":
                rec = TickRecord(t, t - ls._t0, k, f, ls.conn.odometry, d, (d.v_mps, d.omega_radps))
                t2 = time.perf_counter()
                sink.on_tick(rec)
                out["on_tick"].append((time.perf_counter() - t2) * 1e3)
            next_wall += period
            rest = next_wall - time.perf_counter()
            if rest > 0:
                time.sleep(rest)   # the loop period, as WallClock paces cpsnav run
        if phase == "B":
            sink.close()
            n_msg, n_bytes = (int(x) for x in cl.communicate(timeout=60)[0].split())
            counts.update(messages=n_msg, bytes=n_bytes)
            out["published"], out["dropped"] = sink.published, sink.dropped
    ls.safe_stop()
    out["client_messages"] = counts.get("messages", 0)
    out["client_mb"] = counts.get("bytes", 0) / 1e6
    return out


def _p99(a: list) -> float:
    return sorted(a)[max(0, int(0.99 * len(a)) - 1)]


def main() -> None:
    r = latencies()
    a, b = r["A"], r["B"]
    ma, mb = statistics.median(a), statistics.median(b)
    print(f"frame_to_command_latency_no_viewer: median {ma:.3f} ms, p99 {_p99(a):.3f} ms ({len(a)} ticks)")
    print(f"frame_to_command_latency_viewer: median {mb:.3f} ms, p99 {_p99(b):.3f} ms ({len(b)} ticks; "
          f"{r['published']} published, {r['dropped']} dropped, client got {r['client_messages']} messages, "
          f"{r['client_mb']:.0f} MB)")
    print(f"viewer_latency_ratio: {mb / ma:.3f} (median with / without viewer; target <= 1.10)")
    print(f"viewer_on_tick_cost: median {statistics.median(r['on_tick']) * 1e3:.0f} us, p99 "
          f"{_p99(r['on_tick']) * 1e3:.0f} us on the loop thread")


if __name__ == "__main__":
    main()
