"""Seeded fault model: determinism, rates, Gilbert–Elliott statistics, parser recovery."""

from __future__ import annotations

import random

import pytest

from hil.faults import FaultConfig, FaultModel, parse_fault_params
from p2os.codec import Sip, encode_sip
from p2os.parser import FrameParser


def _stream(n: int, seed: int = 9) -> bytes:
    r = random.Random(seed)
    return bytes(r.getrandbits(8) for _ in range(n))


def test_no_faults_is_identity():
    data = _stream(5000)
    fm = FaultModel(FaultConfig(), seed=1)
    assert fm.bytes(data) == data
    assert fm.frames([data[:10], data[10:]]) == data
    assert fm.chunk(100) == 100 and fm.delay_s() == 0.0


def test_same_seed_same_bytes_different_seed_differs():
    cfg = FaultConfig(ber=1e-3, p_drop=0.01, p_dup=0.01, p_garbage=0.005, ge_p=0.05, ge_r=0.3)
    frames = [_stream(40, seed=i) for i in range(300)]
    a = FaultModel(cfg, seed=7).frames(frames)
    b = FaultModel(cfg, seed=7).frames(frames)
    c = FaultModel(cfg, seed=8).frames(frames)
    d = FaultModel(cfg, seed=7, stream="other").frames(frames)
    assert a == b
    assert a != c and a != d


def test_byte_faults_do_not_depend_on_call_split():
    cfg = FaultConfig(ber=2e-3, p_drop=0.01, p_dup=0.01, p_garbage=0.002)
    data = _stream(20000)
    whole = FaultModel(cfg, seed=3).bytes(data)
    fm = FaultModel(cfg, seed=3)
    r = random.Random(1)
    pieces, pos = [], 0
    while pos < len(data):
        n = r.randint(1, 300)
        pieces.append(fm.bytes(data[pos:pos + n]))
        pos += n
    assert b"".join(pieces) == whole


def test_rates_match_parameters():
    n = 200_000
    data = bytes(n)
    fm = FaultModel(FaultConfig(ber=1e-3), seed=5)
    out = fm.bytes(data)
    flips = sum(bin(b).count("1") for b in out)
    assert flips == fm.stats["bit_flips"]
    assert abs(flips - 8 * n * 1e-3) < 5 * (8 * n * 1e-3) ** 0.5
    fm = FaultModel(FaultConfig(p_drop=0.02), seed=5)
    assert abs(len(fm.bytes(data)) - n * 0.98) < 5 * (n * 0.02) ** 0.5
    fm = FaultModel(FaultConfig(p_dup=0.02), seed=5)
    assert abs(len(fm.bytes(data)) - n * 1.02) < 5 * (n * 0.02) ** 0.5
    fm = FaultModel(FaultConfig(p_garbage=0.001), seed=5)
    out = fm.bytes(data)
    bursts = len(out) - n
    assert bursts == fm.stats["garbage_bytes"]
    expect = n * 0.001 * 20.5                      # mean burst length (1 + 40) / 2
    assert abs(bursts - expect) < 0.15 * expect


def test_gilbert_elliott_loss_and_burst_length():
    p, r, h, k = 0.01, 0.25, 0.0, 1.0              # §10: mean burst 4 frames, ~3.8 % loss
    fm = FaultModel(FaultConfig(ge_p=p, ge_r=r, ge_h=h, ge_k=k), seed=11)
    frames = [bytes((i & 0xFF,)) for i in range(200_000)]
    lost_flags = []
    for f in frames:
        lost_flags.append(not fm.frames([f]))
    loss = sum(lost_flags) / len(lost_flags)
    expect = p / (p + r) * (1 - h) + r / (p + r) * (1 - k)
    assert loss == pytest.approx(expect, rel=0.1)
    bursts, run = [], 0
    for lf in lost_flags:
        if lf:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    assert sum(bursts) / len(bursts) == pytest.approx(1 / r, rel=0.1)


def test_chunks_and_delay_ranges():
    fm = FaultModel(FaultConfig(max_chunk=5, delay_ms=20, jitter_ms=10), seed=2)
    sizes = [fm.chunk(100) for _ in range(1000)]
    assert min(sizes) == 1 and max(sizes) == 5
    assert fm.chunk(3) <= 3 and fm.chunk(0) == 0
    delays = [fm.delay_s() for _ in range(1000)]
    assert 0.020 <= min(delays) and max(delays) <= 0.030 and max(delays) - min(delays) > 0.008


def test_parse_fault_params_and_validation():
    cfg, rest = parse_fault_params({"ber": "1e-4", "p": "0.01", "r": "0.25", "max_chunk": "7", "model": "p3dx"})
    assert cfg.ber == 1e-4 and cfg.ge_p == 0.01 and cfg.ge_r == 0.25 and cfg.max_chunk == 7
    assert rest == {"model": "p3dx"}
    with pytest.raises(ValueError, match="not a number"):
        parse_fault_params({"ber": "lots"})
    with pytest.raises(ValueError, match="probability"):
        FaultConfig(p_drop=1.5)
    with pytest.raises(ValueError):
        FaultConfig(max_chunk=-1)


def test_rescan_parser_recovers_every_intact_sip_under_garbage():
    sips = [encode_sip(Sip(xpos=i, ypos=2 * i, sonars=((i % 16, 1000 + i),), batteryx10=125)) for i in range(2000)]
    fm = FaultModel(FaultConfig(p_garbage=0.003), seed=4)
    garbled = b"".join(fm.bytes(s) for s in sips)
    assert fm.stats["garbage_bytes"] > 1000
    intact = {s[3:-2] for s in sips if s in garbled}
    assert len(intact) > 1500
    got = set(FrameParser(None).feed(garbled))
    assert intact <= got                           # garbage never hides an intact frame


def test_frame_loss_is_the_shared_gilbert_elliott_model():
    """hil's per-frame loss is cpsnav.channel.GilbertElliott (loss = 1 - survival), drawn from
    the model's own seeded stream."""
    from cpsnav.channel import GilbertElliott

    p, r, h, k = 0.05, 0.3, 0.2, 0.95
    fm = FaultModel(FaultConfig(ge_p=p, ge_r=r, ge_h=h, ge_k=k), seed=4, stream="tx")
    ge = GilbertElliott(p, r, loss_good=1 - k, loss_bad=1 - h, seed=random.Random("cpsnav-faults:4:tx:ge"))
    got = [bool(fm.frames([b"x"])) for _ in range(3000)]
    assert got == [ge.deliver() for _ in range(3000)]
    assert fm.stats["frames_lost"] == got.count(False)


def test_iid_frame_loss_without_bursts():
    """p = 0 (never Bad) with k < 1: i.i.d. loss; r does not matter, even r = 0."""
    fm = FaultModel(FaultConfig(ge_p=0.0, ge_r=0.0, ge_k=0.9), seed=2)
    lost = sum(not fm.frames([b"x"]) for _ in range(20_000))
    assert lost / 20_000 == pytest.approx(0.1, abs=0.01)
