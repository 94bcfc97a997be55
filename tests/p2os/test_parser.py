"""Incremental frame parser: resync, rescan, bounded buffer, noise soak (docs/protocol.md §1, §9, §10)."""

import random
import time

import pytest
from hypothesis import given, settings, strategies as st

from p2os.codec import Sip, decode_sip, encode_command, encode_sip, frame
from p2os.parser import MAX_FRAME, FrameParser


def sip_frame(i: int) -> bytes:
    return encode_sip(Sip(type=0x32 | (i & 1), xpos=i & 0x7FFF, ypos=(3 * i) & 0x7FFF, thpos=i % 4096,
                          lvel=i % 700, rvel=-(i % 300), battery=120 + i % 10, flags=1,
                          sonars=tuple((k, 100 * k + i % 97) for k in range(i % 5)),
                          batteryx10=125, rotvel=i % 50, chargestate=0, faultflags=0))


def test_junk_and_sliding_window_header():
    p = FrameParser()
    f = encode_command("PULSE")
    out = p.feed(b"WMS2\r" + b"\xfa" + f + b"\xfa\xfa" + f)
    assert out == [b"\x00", b"\x00"]
    assert p.stats.frames == 2


def test_split_anywhere_is_equivalent_to_whole():
    data = b"".join(sip_frame(i) for i in range(20))
    whole = FrameParser().feed(data)
    for cut in range(1, len(data), 7):
        p = FrameParser()
        assert p.feed(data[:cut]) + p.feed(data[cut:]) == whole
    p = FrameParser()
    byte_by_byte = [b for i in range(len(data)) for b in p.feed(data[i:i + 1])]
    assert byte_by_byte == whole and len(whole) == 20


@pytest.mark.parametrize("n", range(256))
def test_length_byte_sweep_every_value(n):
    """Every N 0..255: a valid frame of that N is accepted (N >= 3); N < 3 is rejected. And a
    corrupted N in 1 of 100 frames costs exactly that frame (ARIA's skip parser loses more)."""
    if n >= 3:
        body = bytes([0x2A]) + bytes((i * 7 + n) & 0xFF for i in range(n - 3))
        f = frame(body)
        assert f[2] == n
        assert FrameParser().feed(b"\x00" + f + b"\xff") == [body]
    frames = [sip_frame(i) for i in range(100)]
    victim = bytearray(frames[42])
    if victim[2] == n:
        victim[3] ^= 0x01  # same N would still be valid: corrupt the payload instead
    else:
        victim[2] = n
    frames[42] = bytes(victim)
    p = FrameParser()
    out = []
    data = b"".join(frames)
    for i in range(0, len(data), 61):
        out += p.feed(data[i:i + 61])
    out += p.feed(b"\x00" * 260)  # let a long bogus candidate complete and be rejected
    assert len(out) == 99
    assert [decode_sip(b).xpos for b in out] == [i for i in range(100) if i != 42]


def test_bad_checksum_rescans_and_counts():
    good = sip_frame(5)
    bad = bytearray(sip_frame(6))
    bad[-1] ^= 0xFF
    p = FrameParser()
    assert p.feed(bytes(bad) + good) == [good[3:-2]]
    assert p.stats.bad_checksum == 1


def test_corrupt_checksum_low_byte_rejected():
    """ROS p2os accepts any frame with a non-zero low checksum byte (§9 #5); we do not."""
    f = bytearray(encode_command("VEL", 300))
    f[-2] ^= 0x10
    assert FrameParser().feed(bytes(f)) == []


def test_buffer_is_bounded():
    p = FrameParser()
    rng = random.Random(3)
    for _ in range(200):
        p.feed(bytes(rng.getrandbits(8) for _ in range(997)) + b"\xfa\xfb\xff")
        assert p.pending <= MAX_FRAME
    p.feed(b"\xfa\xfb\xc8" * 1000)
    assert p.pending <= MAX_FRAME


def test_interbyte_timeout_abandons_partial_frame():
    p = FrameParser(interbyte_timeout_s=0.1)
    f = sip_frame(1)
    assert p.feed(b"\xfa\xfb\xc8\x01", now=0.0) == []  # a header whose frame never completes
    # 150 ms later a real frame arrives: the stale partial header is abandoned, the frame parsed
    assert p.feed(f, now=0.15) == [f[3:-2]]
    assert p.stats.timeouts == 1


def test_noise_soak_one_million_bytes():
    """10^6 random bytes with 10^4 embedded SIPs: every SIP recovered, nothing else accepted,
    no exception, buffer bounded (docs/protocol.md §10)."""
    rng = random.Random(20261213)
    sips = [sip_frame(i) for i in range(10_000)]
    noise_total = 1_000_000 - sum(map(len, sips))
    cuts = sorted(rng.randrange(noise_total) for _ in range(len(sips)))
    noise = rng.randbytes(noise_total)
    parts, prev = [], 0
    for c, s in zip(cuts, sips):
        parts += [noise[prev:c], s]
        prev = c
    parts.append(noise[prev:])
    stream = b"".join(parts)
    assert len(stream) == 1_000_000
    p = FrameParser()
    t0 = time.process_time()
    out = []
    pos = 0
    while pos < len(stream):
        n = rng.randint(1, 4096)
        out += p.feed(stream[pos:pos + n])
        assert p.pending <= MAX_FRAME
        pos += n
    out += p.feed(b"\x00" * 300)
    elapsed = time.process_time() - t0
    wanted = [s[3:-2] for s in sips]
    got_sips = [b for b in out if b[:1] in (b"\x32", b"\x33")]
    assert got_sips == wanted
    assert len(out) - len(wanted) <= 1  # a random false accept has probability ~1e-4 here
    assert elapsed < 5.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=40), st.integers(0, 400)), min_size=1, max_size=30),
       st.integers(1, 64))
def test_frames_survive_arbitrary_junk_between_them(chunks, step):
    frames = [sip_frame(i) for _, i in chunks]
    junk = [j.replace(b"\xfa", b"\x00") for j, _ in chunks]  # junk without header bytes
    data = b"".join(j + f for j, f in zip(junk, frames))
    p = FrameParser()
    out = []
    for i in range(0, len(data), step):
        out += p.feed(data[i:i + step])
    assert out == [f[3:-2] for f in frames]


def test_stale_partial_frame_dropped_whole_despite_steady_retries():
    """A stray ``FA FB FF`` claims 255 more bytes; retries every 0.3 s keep the inter-byte gap
    short, yet the partial frame is dropped whole once it is older than ``frame_timeout_s``,
    so the retry that arrives then is parsed (not 43 retries = 13 s later)."""
    p = FrameParser(interbyte_timeout_s=0.5)
    assert p.frame_timeout_s == pytest.approx(0.5 + 258 * 10 / 9600)
    sync0 = b"\xfa\xfb\x03\x00\x00\x00"
    assert p.feed(b"\xfa\xfb\xff", now=0.0) == []
    got = []
    t = 0.0
    while not got:
        t = round(t + 0.3, 9)
        got = p.feed(sync0, now=t)
        assert t < 2.0
    assert got == [b"\x00"] and t == pytest.approx(0.9)
    assert p.stats.timeouts == 1 and p.pending == 0


def test_frame_deadline_counts_from_the_first_byte_of_the_frame():
    p = FrameParser(interbyte_timeout_s=0.1, frame_timeout_s=0.3)
    f = sip_frame(2)
    assert p.feed(f[:10], now=0.0) == []
    for i, t in enumerate((0.08, 0.16, 0.24)):      # a slow but live frame: kept
        assert p.feed(f[10 + i:11 + i], now=t) == []
    assert p.feed(f[13:], now=0.28) == [f[3:-2]]
    assert p.feed(f[:10], now=1.0) == []
    for i, t in enumerate((1.08, 1.16, 1.24)):      # gaps of 80 ms, under the inter-byte limit
        assert p.feed(f[10 + i:11 + i], now=t) == []
    assert p.feed(f[13:], now=1.32) == []            # 0.32 s after its first byte: dropped whole
    assert p.stats.timeouts == 1 and p.pending == 0
