"""Frame parser throughput on random and adversarial input, as a multiple of the 115200-baud
byte rate (11 520 B/s at 10 bits per byte); SIP decodes per second. Target >= 100x."""

from __future__ import annotations

import random
import time

from p2os.codec import Sip, decode_sip, encode_sip
from p2os.parser import FrameParser

BAUD_BYTES_PER_S = 115200 / 10


def _throughput(data: bytes, chunk: int = 4096, repeat: int = 3) -> float:
    best = 0.0
    for _ in range(repeat):
        p = FrameParser()
        t0 = time.perf_counter()
        for i in range(0, len(data), chunk):
            p.feed(data[i:i + chunk])
        best = max(best, len(data) / (time.perf_counter() - t0))
    return best


def _naive_parse(data: bytes) -> int:
    """Reference: the straightforward parser (per-candidate Python checksum loop)."""
    n_ok = 0
    i = 0
    while i + 3 <= len(data):
        if data[i] == 0xFA and data[i + 1] == 0xFB:
            n = data[i + 2]
            end = i + 3 + n
            if n >= 3 and end <= len(data):
                body = data[i + 3:end - 2]
                c = 0
                for k in range(0, len(body) - 1, 2):
                    c = (c + (body[k] << 8 | body[k + 1])) & 0xFFFF
                if len(body) & 1:
                    c ^= body[-1]
                if c == (data[end - 2] << 8 | data[end - 1]):
                    n_ok += 1
                    i = end
                    continue
        i += 1
    return n_ok


def main() -> None:
    rng = random.Random(1)
    random_data = rng.randbytes(1_000_000)
    adversarial = b"\xfa\xfb\xc8" * 333_334
    sip = encode_sip(Sip(xpos=100, ypos=200, thpos=300, lvel=250, rvel=260, battery=125, flags=1,
                         sonars=((0, 500), (1, 600), (2, 700)), batteryx10=125, rotvel=10,
                         chargestate=0, faultflags=0))
    clean = sip * (1_000_000 // len(sip))
    for label, data in (("random", random_data), ("adversarial FA FB C8", adversarial), ("clean SIP stream", clean)):
        bps = _throughput(data)
        print(f"parser {label}: {bps / 1e6:.2f} MB/s ({bps / BAUD_BYTES_PER_S:.0f}x the 115200-baud byte rate; target >= 100x)")
    sample = adversarial[:30_000]
    t0 = time.perf_counter()
    _naive_parse(sample)
    naive_bps = len(sample) / (time.perf_counter() - t0)
    ours = _throughput(sample, repeat=5)
    print(f"parser adversarial vs naive reference parser: {ours / naive_bps:.1f}x faster ({naive_bps / 1e3:.0f} KB/s naive)")
    body = sip[3:-2]
    n = 100_000
    t0 = time.perf_counter()
    for _ in range(n):
        decode_sip(body)
    rate = n / (time.perf_counter() - t0)
    print(f"SIP decodes: {rate:,.0f}/s ({rate / 10:,.0f}x the 10 Hz SIP rate)")


if __name__ == "__main__":
    main()
