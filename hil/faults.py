"""Seeded, deterministic link faults for byte streams (docs/protocol.md §10).

A :class:`FaultModel` applies, to one direction of a link:

- per-*frame* burst loss, Gilbert–Elliott (p = P(G->B), r = P(B->G), a frame is lost with
  probability 1 - k in Good and 1 - h in Bad; ``netem loss gemodel p r 1-h 1-k``), drawn by
  :class:`cpsnav.channel.GilbertElliott` (stationary start, one chain step per frame);
- per-*byte* faults: drop (``p_drop``), duplicate (``p_dup``), garbage bursts of 1-40 random
  bytes inserted before a byte (``p_garbage``), i.i.d. bit flips (``ber``);
- fragmentation: :meth:`FaultModel.chunk` gives read sizes 1..``max_chunk``;
- latency: :meth:`FaultModel.delay_s` gives per-write delays ``delay_ms`` + U(0, ``jitter_ms``).

Everything is drawn from ``random.Random`` streams derived from the seed and a stream name, so
the same seed and the same input give the same bytes. Byte-level faults are sampled by
geometric gaps carried across calls, so they do not depend on how the input stream is split
into calls, and cost O(events) rather than O(bytes).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields
from typing import Iterable, Mapping

from cpsnav.channel import GilbertElliott

__all__ = ["FaultConfig", "FaultModel", "parse_fault_params"]


@dataclass(frozen=True)
class FaultConfig:
    ber: float = 0.0            # bit error rate (i.i.d. flips)
    p_drop: float = 0.0         # per-byte drop probability
    p_dup: float = 0.0          # per-byte duplication probability
    p_garbage: float = 0.0      # per-byte probability that a garbage burst precedes the byte
    garbage_max: int = 40       # burst length is uniform 1..garbage_max
    ge_p: float = 0.0           # Gilbert–Elliott P(Good -> Bad) per frame (0 disables)
    ge_r: float = 1.0           # P(Bad -> Good)
    ge_h: float = 0.0           # P(frame survives | Bad)
    ge_k: float = 1.0           # P(frame survives | Good)
    max_chunk: int = 0          # reads return 1..max_chunk bytes (0 = whatever is there)
    delay_ms: float = 0.0       # per-write latency
    jitter_ms: float = 0.0      # + uniform 0..jitter_ms

    def __post_init__(self) -> None:
        for name in ("ber", "p_drop", "p_dup", "p_garbage", "ge_p", "ge_r", "ge_h", "ge_k"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"fault parameter {name} = {v} is not a probability in [0, 1]")
        if self.garbage_max < 1:
            raise ValueError("garbage_max must be >= 1")
        if self.max_chunk < 0 or not all(math.isfinite(v) and v >= 0 for v in (self.delay_ms, self.jitter_ms)):
            raise ValueError("max_chunk, delay_ms and jitter_ms must be finite and >= 0")

    @property
    def corrupts(self) -> bool:
        return bool(self.ber or self.p_drop or self.p_dup or self.p_garbage or self.ge_p or self.ge_k < 1.0)


_FIELD_TYPES = {f.name: f.type for f in fields(FaultConfig)}


def parse_fault_params(params: Mapping[str, str]) -> tuple[FaultConfig, dict[str, str]]:
    """Split URL query parameters into a FaultConfig and the rest. Aliases ``p``, ``r``, ``h``,
    ``k`` name the Gilbert–Elliott parameters, as in §10."""
    kw: dict[str, float | int] = {}
    rest: dict[str, str] = {}
    alias = {"p": "ge_p", "r": "ge_r", "h": "ge_h", "k": "ge_k"}
    for key, raw in params.items():
        name = alias.get(key, key)
        if name not in _FIELD_TYPES:
            rest[key] = raw
            continue
        typ = _FIELD_TYPES[name]
        try:
            kw[name] = int(raw) if typ in ("int", int) else float(raw)
        except ValueError:
            raise ValueError(f"fault parameter {key}={raw!r} is not a number") from None
    return FaultConfig(**kw), rest


class _Gaps:
    """Bernoulli(p) events over a unit stream, sampled by geometric gaps."""

    def __init__(self, p: float, rng: random.Random) -> None:
        self.p = p
        self.rng = rng
        self._log_q = math.log1p(-p) if 0.0 < p < 1.0 else None
        self._next = self._gap() if p > 0.0 else None  # offset of the next event from window start

    def _gap(self) -> int:
        if self.p >= 1.0:
            return 0
        u = self.rng.random()
        return int(math.log1p(-u) / self._log_q)

    def hits(self, n: int) -> list[int]:
        """Event positions in the next ``n`` units."""
        if self._next is None:
            return []
        out = []
        pos = self._next
        while pos < n:
            out.append(pos)
            pos += 1 + self._gap()
        self._next = pos - n
        return out


class FaultModel:
    """Faults for one direction of a link. ``stream`` names the direction so two directions with
    the same seed draw independent faults."""

    def __init__(self, config: FaultConfig | None = None, seed: int = 0, stream: str = "rx") -> None:
        self.config = config or FaultConfig()
        c = self.config

        def rng(tag: str) -> random.Random:
            return random.Random(f"cpsnav-faults:{seed}:{stream}:{tag}")

        self._ge: GilbertElliott | None = None
        if c.ge_p > 0 or c.ge_k < 1:
            # with p = 0 the chain never leaves Good, whatever r is (r = 0 would leave π_B undefined)
            self._ge = GilbertElliott(c.ge_p, c.ge_r if c.ge_p > 0 else 1.0, loss_good=1.0 - c.ge_k,
                                      loss_bad=1.0 - c.ge_h, seed=rng("ge"))
        self._drop = _Gaps(c.p_drop, rng("drop"))
        self._dup = _Gaps(c.p_dup, rng("dup"))
        self._garbage = _Gaps(c.p_garbage, rng("garbage"))
        self._garbage_rng = rng("garbage-bytes")
        self._bits = _Gaps(c.ber, rng("ber"))
        self._chunk_rng = rng("chunk")
        self._delay_rng = rng("delay")
        self.stats = {"frames_lost": 0, "dropped": 0, "duplicated": 0, "garbage_bytes": 0, "bit_flips": 0}

    def frames(self, frames: Iterable[bytes]) -> bytes:
        """Apply burst loss per frame, then the byte faults to what survives."""
        kept = []
        for f in frames:
            if self._ge is not None and not self._ge.deliver():
                self.stats["frames_lost"] += 1
                continue
            kept.append(f)
        return self.bytes(b"".join(kept))

    def bytes(self, data: bytes) -> bytes:
        """Apply the byte-level faults (drop, dup, garbage, bit errors) to a byte stream."""
        n = len(data)
        if not n:
            return b""
        drop = set(self._drop.hits(n))
        dup = set(self._dup.hits(n))
        garbage = self._garbage.hits(n)
        flips = self._bits.hits(8 * n)
        if not (drop or dup or garbage or flips):
            return bytes(data)
        buf = bytearray(data)
        for bit in flips:
            buf[bit >> 3] ^= 1 << (bit & 7)
        self.stats["bit_flips"] += len(flips)
        gset = {}
        for pos in garbage:
            length = self._garbage_rng.randint(1, self.config.garbage_max)
            gset[pos] = bytes(self._garbage_rng.getrandbits(8) for _ in range(length))
            self.stats["garbage_bytes"] += length
        out = bytearray()
        for i in range(n):
            g = gset.get(i)
            if g is not None:
                out += g
            if i in drop:
                self.stats["dropped"] += 1
                continue
            out.append(buf[i])
            if i in dup:
                self.stats["duplicated"] += 1
                out.append(buf[i])
        return bytes(out)

    def chunk(self, available: int) -> int:
        """How many of ``available`` bytes one read returns."""
        if available <= 0:
            return 0
        m = self.config.max_chunk
        if m <= 0:
            return available
        return min(available, self._chunk_rng.randint(1, m))

    def delay_s(self) -> float:
        c = self.config
        d = c.delay_ms
        if c.jitter_ms > 0:
            d += self._delay_rng.uniform(0.0, c.jitter_ms)
        return d / 1000.0
