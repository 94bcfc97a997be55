"""Bag replay: round trips in ROS1 / ROS2 sqlite3 / MCAP from the real frames, topic choice,
encodings, damage and bad input."""

from dataclasses import replace

import numpy as np
import pytest

from cpsnav.depth import Intrinsics, open_source
from cpsnav.errors import BagError, RecordError, SourceError
from cpsnav.record import Recorder, read_recording
from cpsnav.sources import rosmsg

FORMATS = [("bag", "ros1"), ("mcap", "mcap"), ("db3", "sqlite3")]


def _write(path, frames, **kw):
    with Recorder(path, **kw) as rec:
        for f in frames:
            rec.write_depth(f)
            rec.write_odometry(f.stamp_s, 0.5 * f.seq, -0.25, 0.1 * f.seq, 0.3, -0.05)
            rec.write_command(f.stamp_s, 0.2, 0.01 * f.seq)
            rec.write_command(f.stamp_s, 0.25, 0.0, topic="/cpsnav/cmd_desired")
            rec.write_diagnostics(f.stamp_s, {"mode": "open", "xc_n": np.float32(0.125), "seq": f.seq})
    return rec


@pytest.mark.parametrize("suffix, fmt", FORMATS)
@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
def test_round_trip_bit_exact(tmp_path, real_frames, suffix, fmt, encoding):
    intr = Intrinsics(575.8157, 575.8157, 314.5, 235.5, 640, 480)
    frames = [replace(f, intrinsics=intr) for f in real_frames]
    if encoding == "16UC1":  # whole millimetres: exact for the mm frames, 0.2 mm TUM steps are not
        frames = frames[:3]
    rec = _write(tmp_path / f"run.{suffix}", frames, depth_encoding=encoding)
    assert rec.fmt == fmt
    with open_source(f"bag:{tmp_path / f'run.{suffix}'}") as src:
        back = list(src)
        assert src.topic == ("/camera/depth/image" if encoding == "32FC1" else "/camera/depth/image_raw")
    assert len(back) == len(frames)
    for a, b in zip(frames, back):
        assert b.depth_m.dtype == np.float32 and b.depth_m.flags.writeable
        assert np.array_equal(a.depth_m, b.depth_m, equal_nan=True)
        assert a.stamp_s == b.stamp_s == b.host_stamp_s
        assert b.intrinsics == intr
    assert [f.seq for f in back] == list(range(len(frames)))
    r = read_recording(tmp_path / f"run.{suffix}")
    assert len(r.depth) == len(frames)
    assert [o.x_m for o in r.odometry] == [0.5 * f.seq for f in frames]
    assert all(o.theta_rad == pytest.approx(0.1 * f.seq, abs=1e-12) and o.v_mps == 0.3 and o.omega_radps == -0.05
               for o, f in zip(r.odometry, frames))
    assert [c.omega_radps for c in r.commands["/cmd_vel"]] == [0.01 * f.seq for f in frames]
    assert [c.stamp_s for c in r.commands["/cpsnav/cmd_desired"]] == [f.stamp_s for f in frames]
    assert r.diagnostics[1].values == {"mode": "open", "xc_n": 0.125, "seq": 1}
    assert r.diagnostics[1].stamp_s == frames[1].stamp_s


def test_16uc1_rounds_sub_millimetre_depth(tmp_path, real_frames):
    tum = real_frames[3]
    _write(tmp_path / "tum.bag", [tum], depth_encoding="16UC1")
    back = open_source(f"bag:{tmp_path / 'tum.bag'}").read().depth_m
    assert np.array_equal(np.isnan(back), np.isnan(tum.depth_m))
    assert np.nanmax(np.abs(back - tum.depth_m)) <= 0.0005 + 1e-6


def test_ros2_paths_resolve_both_ways(tmp_path, real_frames):
    # NAME.mcap is exactly that one file; a suffix-less name is a ROS2 bag directory
    rec = _write(tmp_path / "f.mcap", real_frames[:1])
    assert rec.path == rec.storage_file == tmp_path / "f.mcap" and rec.storage_file.is_file()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["f.mcap"]
    assert len(list(open_source(f"bag:{tmp_path / 'f.mcap'}"))) == 1
    rec = _write(tmp_path / "a", real_frames[:1], fmt="mcap")
    assert rec.path == tmp_path / "a" and rec.storage_file == tmp_path / "a" / "a.mcap"
    assert (tmp_path / "a" / "metadata.yaml").is_file()
    for url in (f"bag:{tmp_path / 'a'}", f"bag:{tmp_path / 'a' / 'a.mcap'}"):
        assert len(list(open_source(url))) == 1
    rec = Recorder(tmp_path / "plain", "sqlite3")
    rec.close()
    assert (tmp_path / "plain" / "plain.db3").is_file()


def test_start_stop_and_realtime_pacing(tmp_path, real_frames):
    import time

    frames = [replace(real_frames[0], seq=i, stamp_s=10 + i / 10) for i in range(6)]
    _write(tmp_path / "s.bag", frames, depth_encoding="16UC1")
    got = [f.stamp_s for f in open_source(f"bag:{tmp_path / 's.bag'}?start=0.1&stop=0.35")]
    assert got == [10.1, 10.2, 10.3]
    t0 = time.monotonic()
    n = len(list(open_source(f"bag:{tmp_path / 's.bag'}?rate=realtime&stop=0.25")))
    assert n == 3 and time.monotonic() - t0 >= 0.19


def test_recorder_never_overwrites_and_checks_format(tmp_path):
    (tmp_path / "x.bag").write_bytes(b"")
    with pytest.raises(RecordError, match="not overwriting"):
        Recorder(tmp_path / "x.bag")
    (tmp_path / "y.mcap").write_bytes(b"")
    with pytest.raises(RecordError, match="not overwriting"):
        Recorder(tmp_path / "y.mcap")
    (tmp_path / "w").mkdir()
    with pytest.raises(RecordError, match="not overwriting"):
        Recorder(tmp_path / "w.db3")
    with pytest.raises(RecordError, match="says ros1"):
        Recorder(tmp_path / "z.bag", "mcap")
    with pytest.raises(RecordError, match="does not exist"):
        Recorder(tmp_path / "no" / "dir.bag")
    assert not (tmp_path / "z.bag").exists()


def test_recorder_closes_on_exception(tmp_path, real_frames):
    with pytest.raises(ZeroDivisionError):
        with Recorder(tmp_path / "e.mcap") as rec:
            rec.write_depth(real_frames[0])
            rec.write_depth(real_frames[1])
            1 / 0
    assert rec.closed
    assert len(list(open_source(f"bag:{tmp_path / 'e.mcap'}"))) == 2
    with pytest.raises(RecordError, match="after close"):
        rec.write_depth(real_frames[0])


def _raw_image_bag(path, ts_ros1, items):
    """Write (topic, msgtype, msg) items with rosbags directly."""
    from rosbags.rosbag1 import Writer

    ts = rosmsg.typestore_for(True)
    with Writer(path) as w:
        conns = {}
        for i, (topic, msgtype, msg) in enumerate(items):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], 1000 + i, ts.serialize_ros1(msg, msgtype))
    return ts


def test_topic_choice_and_bad_topics(tmp_path, real_frames):
    ts = rosmsg.typestore_for(True)
    d = real_frames[0].depth_m
    img = lambda enc="32FC1": rosmsg.encode_depth(ts, d, 5, encoding=enc)  # noqa: E731
    rgb = ts.types[rosmsg.IMAGE](header=img().header, height=2, width=2, encoding="rgb8", is_bigendian=0,
                                 step=6, data=np.zeros(12, np.uint8))
    _raw_image_bag(tmp_path / "two.bag", ts, [("/a/depth", rosmsg.IMAGE, img()), ("/b/depth", rosmsg.IMAGE, img("16UC1"))])
    with pytest.raises(BagError, match="2 candidate depth topics"):
        open_source(f"bag:{tmp_path / 'two.bag'}")
    assert len(list(open_source(f"bag:{tmp_path / 'two.bag'}?topic=/b/depth"))) == 1
    assert len(list(open_source(f"bag:{tmp_path / 'two.bag'}?topic=a/depth"))) == 1
    with pytest.raises(BagError, match="no topic /c"):
        open_source(f"bag:{tmp_path / 'two.bag'}?topic=/c")
    # rgb + depth: the one with "depth" in its name wins
    _raw_image_bag(tmp_path / "rgbd.bag", ts, [("/cam/rgb", rosmsg.IMAGE, rgb), ("/cam/depth", rosmsg.IMAGE, img())])
    assert open_source(f"bag:{tmp_path / 'rgbd.bag'}").topic == "/cam/depth"
    # unknown encoding
    _raw_image_bag(tmp_path / "rgb.bag", ts, [("/cam/image", rosmsg.IMAGE, rgb)])
    with pytest.raises(BagError, match="unsupported depth encoding 'rgb8'"):
        open_source(f"bag:{tmp_path / 'rgb.bag'}").read()
    # no depth topic at all; a topic of the wrong type
    _raw_image_bag(tmp_path / "str.bag", ts, [("/chatter", rosmsg.STRING, ts.types[rosmsg.STRING](data="hi"))])
    with pytest.raises(BagError, match="no depth topic"):
        open_source(f"bag:{tmp_path / 'str.bag'}")
    with pytest.raises(BagError, match="not a depth image"):
        open_source(f"bag:{tmp_path / 'str.bag'}?topic=/chatter")


def test_compressed_depth_16uc1_and_inf_in_32fc1(tmp_path, real_frames):
    import cv2

    ts = rosmsg.typestore_for(True)
    raw = np.nan_to_num(real_frames[1].depth_m * 1000, nan=0).round().astype(np.uint16)
    ok, png = cv2.imencode(".png", raw)
    payload = np.concatenate([np.frombuffer(np.array([0, 0, 0], "<i4").tobytes(), np.uint8), png.reshape(-1)])
    img = rosmsg.encode_depth(ts, real_frames[1].depth_m, 7)
    cmsg = ts.types[rosmsg.COMPRESSED](header=img.header, format="16UC1; compressedDepth", data=payload)
    _raw_image_bag(tmp_path / "c.bag", ts, [("/camera/depth/image_raw/compressedDepth", rosmsg.COMPRESSED, cmsg)])
    f = open_source(f"bag:{tmp_path / 'c.bag'}").read()
    assert np.array_equal(f.depth_m, real_frames[1].depth_m, equal_nan=True)
    bad = ts.types[rosmsg.COMPRESSED](header=img.header, format="jpeg", data=payload)
    _raw_image_bag(tmp_path / "j.bag", ts, [("/camera/depth/compressed", rosmsg.COMPRESSED, bad)])
    with pytest.raises(BagError, match="not compressedDepth"):
        open_source(f"bag:{tmp_path / 'j.bag'}").read()
    d = np.array([[1.0, np.inf], [-np.inf, np.nan]], np.float32)
    _raw_image_bag(tmp_path / "inf.bag", ts, [("/d", rosmsg.IMAGE, rosmsg.encode_depth(ts, d, 1))])
    got = open_source(f"bag:{tmp_path / 'inf.bag'}").read().depth_m
    assert got[0, 0] == 1.0 and np.isnan(got[0, 1]) and np.isnan(got[1, 0]) and np.isnan(got[1, 1])
    assert got.shape == (2, 2)


def test_wrong_file_type_and_missing(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match="not a bag"):
        open_source(f"bag:{tmp_path / 'notes.txt'}")
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V2.0\n garbage")
    with pytest.raises(BagError, match="cannot read bag"):
        open_source(f"bag:{tmp_path / 'junk.bag'}")
    with pytest.raises(BagError, match="no such bag"):
        open_source(f"bag:{tmp_path / 'none.bag'}")
    with pytest.raises(BagError, match="not a ROS2 bag"):
        open_source(f"bag:{tmp_path}")
    with pytest.raises(SourceError, match="rate"):
        open_source(f"bag:{tmp_path / 'none.bag'}?rate=fast")
