"""Connect time of p2os.connect (handshake through the first SIP) to the emulated ARCOS:
in-process (emu://), over TCP (socket://) and over a pty; median of several runs, compared
with ARIA's measured ~0.4 s (docs/protocol.md §7: 375-409 ms over TCP, median 381 ms)."""

from __future__ import annotations

import statistics
import time

ARIA_CONNECT_S = 0.381   # median of 6 measured ARIA connects over TCP (§7)
RUNS = 7


def _time_connect(url: str) -> float:
    import p2os

    t0 = time.perf_counter()
    robot = p2os.connect(url, timeout_s=5.0)
    dt = time.perf_counter() - t0
    robot.close()
    return dt


def _median(urls) -> float:
    return statistics.median(_time_connect(u) for u in urls)


def main() -> None:
    import hil  # noqa: F401  - registers emu://
    from hil.emulator import ArcosEmulator
    from hil.link import PtyEmulator, TcpEmulatorServer

    results = {}
    results["in-process emu://"] = _median([f"emu://?seed={i}" for i in range(RUNS)])
    srv = TcpEmulatorServer(port=0, emulator=ArcosEmulator("p3dx-sh"))
    try:
        host, port = srv.address
        results["TCP socket://"] = _median([f"socket://{host}:{port}"] * RUNS)
    finally:
        srv.close()
    pty = PtyEmulator(emulator=ArcosEmulator("p3dx-sh"))
    try:
        results["pty"] = _median([pty.device_path] * RUNS)
    finally:
        pty.close()
    for name, s in results.items():
        print(f"connect {name} (median of {RUNS}): {s * 1000:.0f} ms "
              f"({ARIA_CONNECT_S / s:.1f}x faster vs ARIA's {ARIA_CONNECT_S * 1000:.0f} ms)")


if __name__ == "__main__":
    main()
