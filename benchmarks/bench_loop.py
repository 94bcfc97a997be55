"""Closed-loop figures: lockstep speed at 640x480/30 Hz (target >= 100x real time), frame-to-
command-bytes latency (target <= 2 ms), and CPU share of the real-time loop against an emulated
robot at 30 Hz (target < 25 % of one core)."""

from __future__ import annotations

import statistics
import threading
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


def latency_ms(n: int = 200) -> tuple[float, float]:
    """Frame in -> VEL/RVEL bytes out: guidance + controller + channels + Connection.command +
    Connection.tick, on an already connected lockstep pair (the frame is pre-rendered)."""
    from hil.lockstep import Lockstep
    from cpsnav.loop import apply_decision

    ls = Lockstep(load_config(), "two_boxes", seconds=5.0)
    ls.connect()
    frames = [ls.camera.render((0.05 * i, 0.0, 0.0), stamp_s=0.0, seq=i) for i in range(20)]
    lat = []
    t = ls.t
    for i in range(n):
        t += ls.config.loop.period_s
        ls.pump.advance(t)
        f = frames[i % len(frames)]
        t0 = time.perf_counter()
        d = ls.loop.tick(t, f, ls.conn.odometry)
        apply_decision(ls.conn, d, t, 0.5)
        out = ls.conn.tick(t)
        lat.append((time.perf_counter() - t0) * 1e3)
        ls.emu.feed(out, t)
    ls.safe_stop()
    return statistics.median(lat), sorted(lat)[int(0.99 * len(lat)) - 1]


def run_cpu(seconds: float = 4.0) -> float:
    """CPU share (process time / wall time) of RealtimeLoop at 30 Hz against an emulated robot on
    a TCP socket (hil.link TCP server in a thread of this process, so its cost is included)."""
    import hil  # noqa: F401
    import p2os.robot as pr
    from cpsnav.cli.run import RealtimeLoop, _ground_for
    from cpsnav.depth import open_source
    from hil.lockstep import build_loop
    from hil.paths import worlds_dir

    cfg = load_config()
    src = open_source(f"sim:{worlds_dir() / 'two_boxes.yaml'}?realtime=1")
    url = "emu://"
    try:
        from hil import link

        server = link.TcpServer(port=0) if hasattr(link, "TcpServer") else None
    except Exception:
        server = None
    if server is not None:  # pragma: no cover - depends on hil.link's API
        threading.Thread(target=server.serve_forever, daemon=True).start()
        url = f"socket://127.0.0.1:{server.port}"
    robot = pr.connect(url, lease_s=cfg.loop.lease_s)
    try:
        robot.enable()
        rt = RealtimeLoop(cfg, robot, src, build_loop(cfg, ground=_ground_for(src, None)))
        c0, w0 = time.process_time(), time.perf_counter()
        rt.run(seconds=seconds)
        return (time.process_time() - c0) / (time.perf_counter() - w0), url
    finally:
        robot.close()
        src.close()


def main() -> None:
    x, wall = lockstep_speed()
    print(f"lockstep_speed_640x480: {x:.1f} x realtime (ratio {x / 100:.2f}x vs reference 100x target)")
    x2, _ = lockstep_speed(width=160, height=120)
    print(f"lockstep_speed_160x120: {x2:.1f} x realtime (ratio {x2 / 100:.2f}x vs reference 100x target)")
    med, p99 = latency_ms()
    print(f"frame_to_command_latency_median: {med:.3f} ms (ratio {2.0 / med:.2f}x vs reference 2 ms target)")
    print(f"frame_to_command_latency_p99: {p99:.3f} ms (ratio {2.0 / p99:.2f}x vs reference 2 ms target)")
    cpu, url = run_cpu()
    print(f"run_cpu_30hz: {100 * cpu:.1f} % of one core over {url.split(':')[0]} incl. sim depth rendering "
          f"(ratio {0.25 / cpu:.2f}x vs reference 25 % target)")


if __name__ == "__main__":
    main()
