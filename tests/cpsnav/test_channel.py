"""Channels: docs/paper.md §6.3 / §7.6 Gilbert–Elliott statistics, fixed delay, ideal."""

from __future__ import annotations

import numpy as np
import pytest

from cpsnav.channel import FixedDelay, GilbertElliott, Ideal


@pytest.mark.parametrize("p,r,loss,tol", [(0.0222, 0.2, 0.10, 0.01), (0.0857, 0.2, 0.30, 0.01),
                                          (0.00556, 0.05, 0.10, 0.03), (0.0214, 0.05, 0.30, 0.03)])
def test_gilbert_elliott_statistics(p, r, loss, tol):
    ch = GilbertElliott(p, r, seed=7)
    assert ch.mean_loss == pytest.approx(loss, abs=0.002)
    assert ch.mean_burst == pytest.approx(1 / r)
    n = 100_000
    got = np.fromiter((ch.deliver() for _ in range(n)), bool, n)
    lost = ~got
    assert lost.mean() == pytest.approx(loss, abs=tol)
    # mean length of loss runs
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert runs.mean() == pytest.approx(1 / r, rel=0.10)
    assert ch.bursts == runs.size


def test_for_target_and_seeding():
    ch = GilbertElliott.for_target(0.1, 5)
    assert (ch.p, ch.r) == pytest.approx((0.0222, 0.2), abs=1e-4)
    s1 = GilbertElliott(0.1, 0.2, seed=3)
    s2 = GilbertElliott(0.1, 0.2, seed=3)
    assert [s1.transmit(i) for i in range(200)] == [s2.transmit(i) for i in range(200)]


def test_counters_and_partial_loss():
    ch = GilbertElliott(0.0, 1.0, loss_good=0.5, loss_bad=1.0, seed=1)  # always Good, 50 % loss
    out = [ch.transmit(i) for i in range(2000)]
    assert ch.sent == 2000 and ch.dropped + ch.delivered == 2000
    assert sum(o is None for o in out) == ch.dropped
    assert ch.dropped / 2000 == pytest.approx(0.5, abs=0.05)


def test_fixed_delay_seconds_and_ticks():
    ch = FixedDelay(0.1)
    ch.send("a", 0.0)
    ch.send("b", 0.05)
    assert ch.receive(0.05) == []
    assert ch.receive(0.1) == ["a"]
    assert ch.receive(0.2) == ["b"]
    t = FixedDelay.ticks(2)
    for k in range(5):
        t.send(k, k)
        got = t.receive(k)
        assert got == ([k - 2] if k >= 2 else [])
    assert FixedDelay.ticks(3, 0.05).delay == pytest.approx(0.15)
    with pytest.raises(ValueError):
        FixedDelay(-1)
    with pytest.raises(ValueError):
        FixedDelay(0.1).transmit(1)


def test_ideal_and_lossy_delay():
    ch = Ideal()
    assert ch.transmit(5) == 5 and ch.delivered == 1
    ch.send(1, 0.0)
    ch.send(2, 0.0)
    assert ch.receive(0.0) == [1, 2]
    ge = GilbertElliott(0.0, 1.0, seed=0, delay=0.1)  # never Bad: lossless, delayed
    ge.send("x", 1.0)
    assert ge.receive(1.05) == [] and ge.receive(1.1) == ["x"]
    with pytest.raises(ValueError):
        GilbertElliott(1.5, 0.2)


def test_gilbert_elliott_stream_is_pinned():
    """The per-packet outcomes for a seed are part of the contract (runs stay reproducible across
    releases): these are the outcomes of the original implementation."""
    cases = [((0.1, 0.2), {"seed": 3},
              "000111111111111000000001111111111111111111110000111111111000000000110001111111111110000000111111"),
             ((0.05, 0.3), {"loss_good": 0.1, "loss_bad": 0.8, "seed": 12345},
              "111111111011101111111110111111111111111110110111011111010111101111111011100011111111111001111111")]
    for args, kw, want in cases:
        ch = GilbertElliott(*args, **kw)
        assert "".join("1" if ch.deliver() else "0" for _ in range(len(want))) == want


def test_gilbert_elliott_takes_any_uniform_generator():
    import random

    a = GilbertElliott(0.1, 0.3, loss_good=0.05, seed=random.Random("x"))
    b = GilbertElliott(0.1, 0.3, loss_good=0.05, seed=random.Random("x"))
    c = GilbertElliott(0.1, 0.3, loss_good=0.05, seed=random.Random("y"))
    sa, sb, sc = ([ch.deliver() for _ in range(2000)] for ch in (a, b, c))
    assert sa == sb and sa != sc
    assert 1 - sum(sa) / len(sa) == pytest.approx(a.mean_loss, abs=0.05)
