"""Replay hot path: the 16UC1 / 32FC1 decoders against cpsnav.depthconv, output-buffer
recycling never changing a frame its owner still holds, and the sequential zero-copy reader
giving exactly what rosbags gives."""

import gc
from dataclasses import replace

import numpy as np
import pytest

from cpsnav.depthconv import mm_to_m
from cpsnav.record import Recorder
from cpsnav.sources import rosmsg
from cpsnav.sources.bag import BagSource
from cpsnav.sources.rosmsg import DepthDecoder, RawImage


def _raw_image(arr: np.ndarray, enc: str, big: bool = False, pad: int = 0) -> RawImage:
    h, w = arr.shape
    a = arr.astype(arr.dtype.newbyteorder(">" if big else "<"))
    rows = np.zeros((h, w * a.itemsize + pad), np.uint8)
    rows[:, :w * a.itemsize] = a.view(np.uint8).reshape(h, -1)
    return RawImage(0, h, w, enc, int(big), w * a.itemsize + pad, memoryview(rows.tobytes()))


def test_16uc1_decode_is_mm_to_m_for_every_value():
    every = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    ref = mm_to_m(every)
    dec = DepthDecoder()
    for big, pad in ((False, 0), (True, 0), (False, 6), (True, 2)):
        got = dec.image(_raw_image(every, "16UC1", big, pad))
        assert got.dtype == np.float32 and got.shape == (256, 256)
        assert np.array_equal(got, ref, equal_nan=True), (big, pad)
    # odd offset in the message bytes: unaligned source
    b = b"\0" + every.astype("<u2").tobytes()
    got = dec.image(RawImage(0, 256, 256, "16UC1", 0, 512, memoryview(b)[1:]))
    assert np.array_equal(got, ref, equal_nan=True)


def test_32fc1_decode_maps_inf_to_nan_and_keeps_everything_else():
    a = np.array([[0.5, np.inf, -np.inf], [np.nan, 7.25, -0.0]], np.float32)
    for big, pad in ((False, 0), (True, 4)):
        got = DepthDecoder().image(_raw_image(a, "32FC1", big, pad))
        want = a.copy()
        want[np.isinf(want)] = np.nan
        assert np.array_equal(got, want, equal_nan=True) and got.flags.writeable


def test_recycled_buffers_never_change_a_frame_still_held():
    rng = np.random.default_rng(3)
    imgs = [rng.integers(0, 6000, (48, 64), dtype=np.uint16) for _ in range(12)]
    dec = DepthDecoder()
    kept = {}
    for i, im in enumerate(imgs):
        out = dec.image(_raw_image(im, "16UC1"))
        if i % 3 == 0:
            kept[i] = out           # held by the caller
        elif i % 3 == 1:
            view = out[5:10]        # only a view survives: the buffer is still owned
            kept[i] = view
        del out
    gc.collect()
    for i, a in kept.items():
        want = mm_to_m(imgs[i])
        assert np.array_equal(a, want[5:10] if i % 3 == 1 else want, equal_nan=True), i
    # dropped arrays are recycled: a steady stream allocates at most POOL buffers
    addrs = set()
    for im in imgs:
        addrs.add(dec.image(_raw_image(im, "16UC1")).ctypes.data)
    assert len(addrs) <= DepthDecoder.POOL
    # opt-in reuse: one buffer, overwritten by each frame
    dec = DepthDecoder(reuse=True)
    a = dec.image(_raw_image(imgs[0], "16UC1"))
    b = dec.image(_raw_image(imgs[1], "16UC1"))
    assert a is b and np.array_equal(a, mm_to_m(imgs[1]), equal_nan=True)


@pytest.fixture(scope="module")
def frames(real_dir):
    from cpsnav.depth import open_source

    base = list(open_source(f"file:{real_dir}/slambook2_ch5_rgbd_depth_*.pgm"))
    # written out of time order; ns-exact stamps
    return [replace(base[i % 3], seq=i, stamp_s=round(((i * 7 % 10) / 30 + 1) * 1e9) / 1e9) for i in range(10)]


@pytest.mark.parametrize("suffix, compress, fast", [
    ("bag", False, True), ("mcap", False, True), ("bag", True, False), ("mcap", True, False), ("db3", False, False),
])
@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_sequential_reader_gives_what_rosbags_gives(tmp_path, frames, suffix, compress, fast, encoding):
    with Recorder(tmp_path / f"b.{suffix}", depth_encoding=encoding, compress=compress) as rec:
        for f in frames:
            rec.write_depth(f)
            rec.write_odometry(f.stamp_s, f.seq, 0, 0, 0, 0)
    with BagSource(tmp_path / f"b.{suffix}", strict=True) as ref:  # strict: rosbags only
        assert not ref._br.sequential
        want = list(ref)
    with BagSource(tmp_path / f"b.{suffix}") as src:
        assert src._br.sequential is fast and src.damage is None
        got = list(src)
    assert len(got) == len(want) == len(frames)
    assert [f.stamp_s for f in got] == sorted(f.stamp_s for f in frames)  # bag-time order
    for a, b in zip(got, want):
        assert (a.stamp_s, a.host_stamp_s, a.seq, a.intrinsics) == (b.stamp_s, b.host_stamp_s, b.seq, b.intrinsics)
        assert np.array_equal(a.depth_m, b.depth_m, equal_nan=True)
    window = [[f.stamp_s for f in BagSource(tmp_path / f"b.{suffix}", start_s=0.1, stop_s=0.2, strict=strict)]
              for strict in (True, False)]
    assert window[0] == window[1] and len(window[0]) == 3
    if fast:
        assert not BagSource(tmp_path / f"b.{suffix}", strict=True)._br.sequential
