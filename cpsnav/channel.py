"""Communication channels for the closed loop (docs/paper.md §6.3), sans-I/O.

Every channel has the same tiny API, driven by the caller's clock ``now`` (seconds, or integer
ticks - any monotonic unit, as long as the delay is given in the same unit):

    ch.send(item, now)        # offer a packet to the link
    ch.receive(now) -> list   # packets that have arrived by ``now``, oldest first
    ch.transmit(item) -> item | None   # zero-delay shortcut: send + receive in one call
    ch.sent, ch.delivered, ch.dropped  # counters;  ch.reset() clears them and the queue

- :class:`Ideal`: every packet arrives immediately.
- :class:`FixedDelay`: every packet arrives ``delay`` after it was sent (``FixedDelay.ticks(n,
  tick_s)`` builds it from a number of loop ticks).
- :class:`GilbertElliott`: two-state Markov burst loss, one chain step per packet; p = P(G→B),
  r = P(B→G), loss probability ``loss_good`` in Good and ``loss_bad`` in Bad; the chain starts in
  its stationary state; randomness from a seeded ``numpy.random.Generator`` (or any generator
  with a ``random()`` method, e.g. ``random.Random``). ``deliver()`` decides one packet
  (advancing the chain); an optional ``delay`` is added to delivered packets. With loss 0/1:
  mean loss p/(p+r), mean burst 1/r packets. ``GilbertElliott.for_target(loss, mean_burst)``
  solves for p and r. This is the one Gilbert–Elliott model of the project: the emulator's
  per-frame link faults (:mod:`hil.faults`) use it too.

What the receiver does on a missing packet (hold the last command, or zero it) is the loop's
choice, not the channel's.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Protocol

import numpy as np

__all__ = ["Channel", "Ideal", "FixedDelay", "GilbertElliott"]

_EPS = 1e-9


class _Uniform(Protocol):
    def random(self) -> float: ...  # uniform in [0, 1)


class Channel:
    """Base: a FIFO of (due time, item). Subclasses decide loss and delay."""

    delay: float = 0.0

    def __init__(self) -> None:
        self._queue: deque[tuple[float, Any]] = deque()
        self.sent = 0
        self.delivered = 0
        self.dropped = 0

    def reset(self) -> None:
        self._queue.clear()
        self.sent = self.delivered = self.dropped = 0

    def deliver(self) -> bool:  # per-packet loss decision; lossless by default
        return True

    def send(self, item: Any, now: float) -> bool:
        """Offer ``item`` at ``now``; returns False if the link dropped it."""
        self.sent += 1
        if not self.deliver():
            self.dropped += 1
            return False
        self._queue.append((now + self.delay, item))
        return True

    def receive(self, now: float) -> list:
        """Items whose arrival time is <= ``now``, in sending order."""
        out = []
        q = self._queue
        while q and q[0][0] <= now + _EPS:
            out.append(q.popleft()[1])
        self.delivered += len(out)
        return out

    def transmit(self, item: Any) -> Any | None:
        """One packet through a zero-delay link: the item, or None if lost."""
        if self.delay:
            raise ValueError("transmit() is for zero-delay channels; use send()/receive()")
        if not self.send(item, 0.0):
            return None
        self._queue.pop()
        self.delivered += 1
        return item

    @property
    def in_flight(self) -> int:
        return len(self._queue)


class Ideal(Channel):
    """Lossless, no delay."""


class FixedDelay(Channel):
    """Lossless, every packet arrives ``delay`` (>= 0, caller's time unit) after sending."""

    def __init__(self, delay: float) -> None:
        if not delay >= 0:
            raise ValueError(f"FixedDelay: delay must be >= 0, got {delay!r}")
        super().__init__()
        self.delay = float(delay)

    @classmethod
    def ticks(cls, n: int, tick_s: float | None = None) -> "FixedDelay":
        """``n`` loop ticks: in seconds if ``tick_s`` is given, else in tick units (now = tick index)."""
        if int(n) != n or n < 0:
            raise ValueError(f"FixedDelay.ticks: n must be a non-negative integer, got {n!r}")
        return cls(n * tick_s if tick_s is not None else float(n))


class GilbertElliott(Channel):
    """Gilbert–Elliott burst loss with per-state loss probabilities and an optional fixed delay."""

    def __init__(self, p: float, r: float, loss_good: float = 0.0, loss_bad: float = 1.0,
                 seed: int | np.random.Generator | _Uniform | None = 0, delay: float = 0.0) -> None:
        for name, v in (("p", p), ("r", r), ("loss_good", loss_good), ("loss_bad", loss_bad)):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"GilbertElliott: {name} must be in [0, 1], got {v!r}")
        if p + r <= 0:
            raise ValueError("GilbertElliott: p + r must be > 0")
        if not delay >= 0:
            raise ValueError(f"GilbertElliott: delay must be >= 0, got {delay!r}")
        super().__init__()
        self.p, self.r = float(p), float(r)
        self.loss_good, self.loss_bad = float(loss_good), float(loss_bad)
        self.delay = float(delay)
        self._seed = seed
        # a generator is used as given (numpy's, or random.Random); anything else seeds numpy's
        self.rng: _Uniform = seed if hasattr(seed, "random") else np.random.default_rng(seed)
        self.bad = bool(self.rng.random() < self.stationary_bad)  # stationary start
        self.bursts = 0        # number of loss runs seen
        self._in_burst = False

    @classmethod
    def for_target(cls, loss: float, mean_burst: float, **kw) -> "GilbertElliott":
        """0/1 losses with stationary loss ``loss`` and mean burst ``mean_burst`` packets."""
        if not 0 < loss < 1 or not mean_burst >= 1:
            raise ValueError("GilbertElliott.for_target: need 0 < loss < 1 and mean_burst >= 1")
        r = 1.0 / mean_burst
        return cls(p=loss * r / (1.0 - loss), r=r, **kw)

    @property
    def stationary_bad(self) -> float:
        """π_B = p / (p + r)."""
        return self.p / (self.p + self.r)

    @property
    def mean_loss(self) -> float:
        """Stationary loss probability."""
        pb = self.stationary_bad
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good

    @property
    def mean_burst(self) -> float:
        """Mean sojourn in Bad, in packets (= mean loss run for loss 0/1)."""
        return 1.0 / self.r if self.r > 0 else float("inf")

    def deliver(self) -> bool:
        """Advance the chain one packet and decide whether that packet gets through."""
        u_state = self.rng.random()  # two draws, the same stream as numpy's ``random(2)``
        u_loss = self.rng.random()
        if self.bad:
            if u_state < self.r:
                self.bad = False
        elif u_state < self.p:
            self.bad = True
        lost = u_loss < (self.loss_bad if self.bad else self.loss_good)
        if lost and not self._in_burst:
            self.bursts += 1
        self._in_burst = lost
        return not lost

    def reset(self) -> None:
        super().reset()
        self.bursts = 0
        self._in_burst = False
