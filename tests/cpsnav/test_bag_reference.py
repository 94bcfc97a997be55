"""Bags against the reference implementations, both ways.

- every format ``cpsnav record`` / :class:`cpsnav.record.Recorder` writes is read back by the
  reference readers: Debian's ROS 1 ``rosbag`` (python3-rosbag, roslz4) for ROS1 plain and LZ4,
  Foxglove's ``mcap`` + ``mcap-ros2-support`` for MCAP plain and zstd, and for sqlite3 the stdlib
  ``sqlite3`` with mcap-ros2-support's CDR decoder built from the bag's own message definitions;
- ``cpsnav frames`` reads bags those tools wrote themselves (``rosbag.Bag(..., 'w',
  compression=...)``, ``mcap_ros2.writer``).

The ROS 1 cases need Debian's ROS packages seen from the venv (``tools/bootstrap.sh`` as root
installs them; CI does): without them they skip, saying so.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cpsnav.depth import DepthFrame, Intrinsics, open_source
from cpsnav.record import Recorder, read_recording

ROOT = Path(__file__).resolve().parents[2]
NO_ROS = "Debian's ROS 1 (python3-rosbag) not importable: run tools/bootstrap.sh as root on Debian"
INTR = Intrinsics(fx=57.5, fy=57.5, cx=39.5, cy=29.5, width=80, height=60)


def _frames(n=4):
    rng = np.random.default_rng(12)
    out = []
    for i in range(n):
        d = rng.uniform(0.5, 4.0, (60, 80)).astype(np.float32)
        d[rng.random((60, 80)) < 0.1] = np.nan
        out.append(DepthFrame(stamp_s=1.5 + i / 30, depth_m=d, intrinsics=INTR, seq=i))
    return out


def _record(path, frames, **kw):
    with Recorder(path, **kw) as rec:
        for f in frames:
            rec.write_depth(f)
            rec.write_odometry(f.stamp_s, 0.25 * f.seq, -0.5, 0.1 * f.seq, 0.3, -0.05)
            rec.write_command(f.stamp_s, 0.2, 0.01 * f.seq)
            rec.write_diagnostics(f.stamp_s, {"seq": f.seq})
    return rec


def _mm(d):
    """What a 16UC1 recording holds for float metres d (0 = no data)."""
    return np.where(np.isfinite(d), np.round(d * 1000), 0).astype(np.uint16)


def _check_image(enc, h, w, data, frame):
    assert (h, w) == frame.depth_m.shape
    if enc == "16UC1":
        assert np.array_equal(np.frombuffer(data, "<u2").reshape(h, w), _mm(frame.depth_m))
    else:
        assert enc == "32FC1"
        got = np.frombuffer(data, "<f4").reshape(h, w)
        assert np.array_equal(got, frame.depth_m, equal_nan=True)


# ------------------------------------------------------------------ ours -> reference readers

@pytest.mark.parametrize("compress", [False, True], ids=["plain", "lz4"])
@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
def test_ros1_recordings_read_by_reference_rosbag(tmp_path, compress, encoding):
    rosbag = pytest.importorskip("rosbag", reason=NO_ROS)
    frames = _frames()
    path = tmp_path / "run.bag"
    _record(path, frames, compress=compress, depth_encoding=encoding)
    with rosbag.Bag(str(path)) as bag:
        info = bag.get_compression_info()
        assert info.compression == ("lz4" if compress else "none")
        assert bag.get_message_count() == 5 * len(frames)
        images, odom, cmds, diags, infos = [], [], [], [], []
        for topic, msg, t in bag.read_messages():   # every chunk through roslz4
            {"/camera/depth/image": images, "/camera/depth/image_raw": images, "/odom": odom,
             "/cmd_vel": cmds, "/cpsnav/diagnostics": diags, "/camera/depth/camera_info": infos}[topic].append((msg, t))
    assert len(images) == len(odom) == len(cmds) == len(diags) == len(infos) == len(frames)
    for (img, t), f in zip(images, frames):
        assert abs(t.to_sec() - f.stamp_s) < 1e-9 and abs(img.header.stamp.to_sec() - f.stamp_s) < 1e-9
        _check_image(img.encoding, img.height, img.width, img.data, f)
    for (ci, _), f in zip(infos, frames):
        assert (ci.K[0], ci.K[2], ci.K[4], ci.K[5], ci.width, ci.height) == (57.5, 39.5, 57.5, 29.5, 80, 60)
    for (o, _), f in zip(odom, frames):
        assert o.header.frame_id == "odom" and o.child_frame_id == "base_link"
        assert o.pose.pose.position.x == pytest.approx(0.25 * f.seq) and o.twist.twist.linear.x == pytest.approx(0.3)
    assert [round(c.angular.z, 9) for c, _ in cmds] == [round(0.01 * f.seq, 9) for f in frames]
    assert [json.loads(d.data)["seq"] for d, _ in diags] == [f.seq for f in frames]


def _mcap_messages(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        chunks = {c.compression for c in summary.chunk_indexes}
        msgs = [(ch.topic, m.log_time, dec) for _, ch, m, dec in reader.iter_decoded_messages()]
    return chunks, msgs


@pytest.mark.parametrize("name,compress", [("run.mcap", False), ("run.mcap", True), ("rundir", False)],
                         ids=["plain", "zstd", "bag-directory"])
def test_mcap_recordings_read_by_reference_mcap(tmp_path, name, compress):
    pytest.importorskip("mcap_ros2", reason="mcap-ros2-support not installed (test extra)")
    frames = _frames()
    rec = _record(tmp_path / name, frames, compress=compress, fmt="mcap")
    if name.endswith(".mcap"):   # exactly the file asked for, nothing beside it
        assert rec.storage_file == tmp_path / name
        assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    else:                        # a ROS2 bag directory only when asked for one
        assert sorted(p.name for p in (tmp_path / name).iterdir()) == ["metadata.yaml", f"{name}.mcap"]
    chunks, msgs = _mcap_messages(rec.storage_file)
    assert chunks == {"zstd" if compress else ""}
    images = [(t, m) for topic, t, m in msgs if topic == "/camera/depth/image"]
    odom = [m for topic, _, m in msgs if topic == "/odom"]
    assert len(msgs) == 5 * len(frames) and len(images) == len(odom) == len(frames)
    for (t, img), f in zip(images, frames):
        assert t == round(f.stamp_s * 1e9)
        assert img.header.stamp.sec + img.header.stamp.nanosec * 1e-9 == pytest.approx(f.stamp_s, abs=1e-9)
        _check_image(img.encoding, img.height, img.width, bytes(img.data), f)
    assert [o.pose.pose.position.x for o in odom] == pytest.approx([0.25 * f.seq for f in frames])


def test_sqlite3_recording_read_without_rosbags(tmp_path):
    """No reference ROS 2 reader is packaged here: read the .db3 with the stdlib and decode the CDR
    with mcap-ros2-support's decoder generated from the bag's own message_definitions table."""
    pytest.importorskip("mcap_ros2", reason="mcap-ros2-support not installed (test extra)")
    from mcap_ros2._dynamic import generate_dynamic

    frames = _frames()
    rec = _record(tmp_path / "run.db3", frames, depth_encoding="16UC1")
    db = sqlite3.connect(f"file:{rec.storage_file}?mode=ro", uri=True)
    defs = dict(db.execute("SELECT topic_type, encoded_message_definition FROM message_definitions"))
    topics = {i: (name, typ) for i, name, typ in db.execute("SELECT id, name, type FROM topics")}
    rows = db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id").fetchall()
    db.close()
    decoders = {}
    images = []
    for tid, t, data in rows:
        name, typ = topics[tid]
        if typ not in decoders:
            decoders[typ] = generate_dynamic(typ, defs[typ])[typ]
        msg = decoders[typ](data)
        if name == "/camera/depth/image_raw":
            images.append((t, msg))
    assert len(rows) == 5 * len(frames) and len(images) == len(frames)
    for (t, img), f in zip(images, frames):
        assert t == round(f.stamp_s * 1e9)
        _check_image(img.encoding, img.height, img.width, bytes(img.data), f)


# ------------------------------------------------------------------ reference writers -> ours

def _frames_cli(url, n):
    r = subprocess.run([sys.executable, "-m", "cpsnav", "frames", url, "--count", str(n)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


@pytest.mark.parametrize("compression", ["none", "bz2", "lz4"])
def test_cpsnav_reads_bags_written_by_reference_rosbag(tmp_path, compression):
    rosbag = pytest.importorskip("rosbag", reason=NO_ROS)
    import rospy
    from sensor_msgs.msg import CameraInfo, Image

    frames = _frames(3)
    path = tmp_path / f"ref-{compression}.bag"
    with rosbag.Bag(str(path), "w", compression=compression) as bag:
        for f in frames:
            stamp = rospy.Time.from_sec(f.stamp_s)
            img = Image(height=60, width=80, encoding="16UC1", is_bigendian=0, step=160,
                        data=_mm(f.depth_m).tobytes())
            img.header.stamp, img.header.frame_id, img.header.seq = stamp, "camera_depth_optical_frame", f.seq
            ci = CameraInfo(height=60, width=80, distortion_model="plumb_bob", D=[0.0] * 5,
                            K=[57.5, 0, 39.5, 0, 57.5, 29.5, 0, 0, 1])
            ci.header = img.header
            bag.write("/camera/depth/image_raw", img, stamp)
            bag.write("/camera/depth/camera_info", ci, stamp)
    with rosbag.Bag(str(path)) as bag:
        assert bag.get_compression_info().compression == compression
    got = list(open_source(f"bag:{path}"))
    assert len(got) == 3
    for g, f in zip(got, frames):
        assert g.stamp_s == pytest.approx(f.stamp_s, abs=1e-9) and g.intrinsics == INTR
        assert np.array_equal(np.isnan(g.depth_m), _mm(f.depth_m) == 0)   # 0 mm = no data
        assert np.array_equal(np.round(np.nan_to_num(g.depth_m) * 1000).astype(np.uint16), _mm(f.depth_m))
    rows = _frames_cli(f"bag:{path}", 5)
    assert [r["seq"] for r in rows] == [0, 1, 2] and rows[0]["width"] == 80


@pytest.mark.parametrize("compressed", [False, True], ids=["plain", "zstd"])
def test_cpsnav_reads_mcap_written_by_mcap_ros2_writer(tmp_path, compressed):
    pytest.importorskip("mcap_ros2", reason="mcap-ros2-support not installed (test extra)")
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    from cpsnav.sources import rosmsg

    ts = rosmsg.typestore_for(False)   # only the schema text; mcap_ros2 encodes the messages
    frames = _frames(3)
    path = tmp_path / "ref.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD if compressed else CompressionType.NONE)
        s_img = w.register_msgdef("sensor_msgs/msg/Image", ts.generate_msgdef("sensor_msgs/msg/Image", ros_version=2)[0])
        s_ci = w.register_msgdef("sensor_msgs/msg/CameraInfo",
                                 ts.generate_msgdef("sensor_msgs/msg/CameraInfo", ros_version=2)[0])
        for f in frames:
            ns = round(f.stamp_s * 1e9)
            header = {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "camera_depth_optical_frame"}
            w.write_message("/camera/depth/image", s_img,
                            {"header": header, "height": 60, "width": 80, "encoding": "32FC1",
                             "is_bigendian": 0, "step": 320, "data": f.depth_m.tobytes()}, log_time=ns, publish_time=ns)
            w.write_message("/camera/depth/camera_info", s_ci,
                            {"header": header, "height": 60, "width": 80, "distortion_model": "plumb_bob",
                             "d": [0.0] * 5, "k": [57.5, 0, 39.5, 0, 57.5, 29.5, 0, 0, 1],
                             "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "p": [57.5, 0, 39.5, 0, 0, 57.5, 29.5, 0, 0, 0, 1, 0],
                             "binning_x": 0, "binning_y": 0,
                             "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}},
                            log_time=ns, publish_time=ns)
        w.finish()
    got = read_recording(path).depth
    assert len(got) == 3
    for g, f in zip(got, frames):
        assert g.stamp_s == pytest.approx(f.stamp_s, abs=1e-9) and g.intrinsics == INTR
        assert np.array_equal(g.depth_m, f.depth_m, equal_nan=True)
    rows = _frames_cli(f"bag:{path}", 5)
    assert [r["width"] for r in rows] == [80, 80, 80]
