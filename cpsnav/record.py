"""Record depth, camera info, odometry, commands and guidance diagnostics to a ROS bag, and
read such a recording back.

Formats (chosen by ``fmt`` or by the file name):

====================  ============  =================================================
``fmt``               file name     on disk
====================  ============  =================================================
``"ros1"``            ``*.bag``     one ROS1 bag file (Noetic message definitions)
``"mcap"``            ``*.mcap``    one MCAP file, exactly the path given (ROS2 profile)
``"sqlite3"``         ``*.db3``     ROS2 bag directory ``NAME/`` holding ``NAME.db3``
====================  ============  =================================================

A path without one of these suffixes is a ROS2 bag directory (``metadata.yaml`` + storage file)
in ``fmt`` (default MCAP): ask for a directory to get one. :attr:`Recorder.storage_file` is the
file holding the messages, :attr:`Recorder.path` what was created. ROS2 bags use the Humble
message definitions, so ``ros2 bag``, rosbags, Foxglove and the ``mcap`` CLI open them (a single
MCAP file carries rosbag2's metadata in its own metadata record, as rosbag2 itself writes it).

Compressed ROS1 bags use LZ4 chunks in the form the reference reader (ROS 1 ``roslz4``) accepts;
see :func:`_roslz4_compress`. Compressed MCAP uses zstd chunks, sqlite3 zstd per message.

Stamps are whatever the caller gives: recordings of ``cpsnav sim`` use the simulated clock, which
starts at 0, so their bag times start at 1970-01-01T00:00:00 UTC (ROS tools show them as such).

Topics (REP 118 depth conventions; override with ``topics=``):

- ``/camera/depth/image`` ``sensor_msgs/Image`` 32FC1 metres, NaN = no data (default), or
  ``/camera/depth/image_raw`` 16UC1 millimetres, 0 = no data (``depth_encoding="16UC1"``)
- ``/camera/depth/camera_info`` ``sensor_msgs/CameraInfo`` with every depth frame
- ``/odom`` ``nav_msgs/Odometry`` (frame ``odom``, child ``base_link``)
- ``/cmd_vel`` ``geometry_msgs/Twist`` (any other topic via ``write_command(topic=...)``;
  the loop uses ``/cpsnav/cmd_desired`` for guidance's (v_d, w_d))
- ``/cpsnav/diagnostics`` ``std_msgs/String`` holding one JSON object per message
- ``/cpsnav/ground`` ``sensor_msgs/Image`` 32FC1: the ground model a run used
  (:meth:`Recorder.write_ground`, :func:`read_ground`); never taken for the depth stream

Every message's bag (log) time is the stamp handed to ``write_*``; depth and odometry also carry
it in ``header.stamp``. The recorder never overwrites, and :meth:`Recorder.close` (also run by the
context manager on exceptions) always finishes the bag so that every message handed to it is
readable. A terminating signal (SIGINT, and after :func:`cpsnav.signals.install` also TERM, HUP,
QUIT) that arrives inside a write or close is held until the record is complete
(:func:`cpsnav.signals.deferred`); better still, stop your loop cooperatively
(:func:`cpsnav.signals.cooperative`, as ``cpsnav record`` does).

sqlite3 (``.db3``) bags commit as they go (WAL journal, a commit per depth frame and at least every
:data:`SQLITE_COMMIT_S`): a killed writer leaves a bag without ``metadata.yaml`` whose committed
messages :mod:`cpsnav.sources.salvage` reads back. ``close`` checkpoints and returns the file to
the rollback journal, so a finished bag is one self-contained ``.db3`` as rosbag2 writes it.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import RecordError
from cpsnav.signals import deferred
from cpsnav.sources import rosmsg

__all__ = [
    "Recorder", "DEFAULT_TOPICS", "FORMATS", "format_for_path",
    "OdometrySample", "CommandSample", "DiagnosticsSample", "Recording",
    "read_recording", "iter_recording", "read_ground", "diagnostics_json",
]

FORMATS = ("ros1", "mcap", "sqlite3")
#: a sqlite3 bag commits after every depth frame and at least this often [s]
SQLITE_COMMIT_S = 0.25
_DEFAULT = object()
_SUFFIX_FORMAT = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}

DEFAULT_TOPICS = {
    "depth": "/camera/depth/image",
    "depth_raw": "/camera/depth/image_raw",
    "camera_info": "/camera/depth/camera_info",
    "odometry": "/odom",
    "command": "/cmd_vel",
    "diagnostics": "/cpsnav/diagnostics",
    "ground": "/cpsnav/ground",   # no "depth" in the name: bag readers must not pick it as depth
}


def format_for_path(path: str | Path, fmt: str | None = None) -> str:
    """The recorder format for ``path``; ``fmt`` wins, but must not contradict the suffix."""
    p = Path(path)
    by_suffix = _SUFFIX_FORMAT.get(p.suffix.lower())
    if fmt is not None:
        if fmt not in FORMATS:
            raise RecordError(f"unknown bag format {fmt!r} (use {', '.join(FORMATS)})")
        if by_suffix and by_suffix != fmt:
            raise RecordError(f"{p}: file name says {by_suffix} but format {fmt!r} was asked for")
        return fmt
    return by_suffix or "mcap"


class Recorder:
    """Write one recording. Use as a context manager::

        with Recorder("run.mcap") as rec:
            rec.write_depth(frame)
            rec.write_odometry(t, x, y, th, v, w)
            rec.write_command(t, v, w)
            rec.write_diagnostics(t, {"mode": "open", "xc_n": 0.1})
    """

    def __init__(self, path: str | Path, fmt: str | None = None, *, depth_encoding: str = "32FC1",
                 compress: bool = False, topics: dict[str, str] | None = None) -> None:
        if depth_encoding not in ("32FC1", "16UC1"):
            raise RecordError(f"depth encoding {depth_encoding!r}: use 32FC1 or 16UC1")
        self.fmt = format_for_path(path, fmt)
        p = Path(path).expanduser()
        self.ros1 = self.fmt == "ros1"
        # a single file for .bag and .mcap; a ROS2 bag directory for .db3 and suffix-less paths
        self.single_file = self.ros1 or (self.fmt == "mcap" and p.suffix.lower() == ".mcap")
        if self.single_file:
            self.path = p
            self.storage_file = p
        else:
            self.path = p.with_suffix("") if p.suffix.lower() in (".mcap", ".db3") else p
            self.storage_file = self.path / f"{self.path.name}.{'mcap' if self.fmt == 'mcap' else 'db3'}"
        for q in {p, self.path}:
            if q.exists() or q.is_symlink():
                raise RecordError(f"{q} exists already; not overwriting")
        if not self.path.parent.is_dir():
            raise RecordError(f"{self.path.parent}: output directory does not exist")
        self.depth_encoding = depth_encoding
        self.topics = dict(DEFAULT_TOPICS, **(topics or {}))
        self.ts = rosmsg.typestore_for(self.ros1)
        self._serialize = self.ts.serialize_ros1 if self.ros1 else self.ts.serialize_cdr
        self._conns: dict[str, object] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._closed = False
        self._db = None
        try:
            if self.ros1:
                from rosbags.rosbag1 import Writer

                self._writer = Writer(self.path)
                if compress:
                    self._writer.set_compression(Writer.CompressionFormat.LZ4)
                    # rosbags' own LZ4 frames are unreadable by ROS 1's roslz4: see _roslz4_compress
                    self._writer.compressor = _roslz4_compress
            else:
                from rosbags.rosbag2 import StoragePlugin, Writer

                if self.single_file:
                    self._writer = _McapFileWriter(self.path)
                else:
                    plugin = StoragePlugin.MCAP if self.fmt == "mcap" else StoragePlugin.SQLITE3
                    self._writer = Writer(self.path, version=9, storage_plugin=plugin)
                if compress:
                    from rosbags.rosbag2 import CompressionFormat, CompressionMode

                    mode = CompressionMode.STORAGE if self.fmt == "mcap" else CompressionMode.MESSAGE
                    self._writer.set_compression(mode, CompressionFormat.ZSTD)
            self._writer.open()
            self._db = self._sqlite_journal() if self.fmt == "sqlite3" else None
        except Exception as exc:  # rosbags' WriterError, OSError: one line naming the path
            self._closed = True
            raise RecordError(f"{self.path}: cannot create bag: {exc}") from exc

    def _sqlite_journal(self):
        """Switch rosbags' sqlite3 connection to a write-ahead log and take over its commits:
        rosbags commits once, at close, so a killed writer lost the whole bag."""
        db = self._writer.storage.conn
        db.commit()
        mode = db.execute("PRAGMA journal_mode=WAL").fetchone()
        if not mode or str(mode[0]).lower() != "wal":
            raise RecordError(f"{self.storage_file}: sqlite refused the WAL journal ({mode})")
        db.execute("PRAGMA synchronous=NORMAL")  # durable against a killed process; fsync at checkpoints
        self._committed_at = time.monotonic()
        return db

    def _commit(self, force: bool = False) -> None:
        if self._db is None:
            return
        now = time.monotonic()
        if force or now - self._committed_at >= SQLITE_COMMIT_S:
            self._db.commit()
            self._committed_at = now

    # ------------------------------------------------------------------------------- writing
    def _conn(self, topic: str, msgtype: str):
        c = self._conns.get(topic)
        if c is None:
            c = self._writer.add_connection(topic, msgtype, typestore=self.ts)
            self._conns[topic] = c
            self._seq[topic] = 0
            self.counts[topic] = 0
        elif c.msgtype != msgtype:
            raise RecordError(f"topic {topic} already carries {c.msgtype}, not {msgtype}")
        return c

    def _write(self, topic: str, msgtype: str, ns: int, msg) -> None:
        if self._closed:
            raise RecordError(f"{self.path}: write after close")
        conn = self._conn(topic, msgtype)
        data = self._serialize(msg, msgtype)
        with deferred():  # a Ctrl-C must not land inside a half-written record
            self._writer.write(conn, ns, data)
            self._seq[topic] += 1
            self.counts[topic] += 1
            self._commit()

    def _next_seq(self, topic: str) -> int:
        return self._seq.get(topic, 0)

    def write_depth(self, frame: DepthFrame, *, camera_info: bool = True) -> None:
        """Write one depth frame (and its CameraInfo) at ``frame.stamp_s``."""
        ns = rosmsg.stamp_to_ns(frame.stamp_s)
        topic = self.topics["depth" if self.depth_encoding == "32FC1" else "depth_raw"]
        msg = rosmsg.encode_depth(self.ts, frame.depth_m, ns, encoding=self.depth_encoding,
                                  seq=frame.seq)
        self._write(topic, rosmsg.IMAGE, ns, msg)
        if camera_info:
            self.write_camera_info(frame.stamp_s, frame.intrinsics, seq=frame.seq)
        with deferred():
            self._commit(force=True)

    def write_ground(self, stamp_s: float, depth_m: np.ndarray) -> None:
        """The ground model (float32 metres, NaN = no data) a run used, as a 32FC1 Image (exact)."""
        ns = rosmsg.stamp_to_ns(stamp_s)
        d = np.asarray(depth_m, dtype=np.float32)
        if d.ndim != 2 or d.size == 0:
            raise RecordError(f"ground model: expected a 2-D depth map, got shape {d.shape}")
        self._write(self.topics["ground"], rosmsg.IMAGE, ns,
                    rosmsg.encode_depth(self.ts, d, ns, encoding="32FC1", frame_id="cpsnav_ground"))

    def write_camera_info(self, stamp_s: float, intrinsics: Intrinsics, *, seq: int | None = None) -> None:
        ns = rosmsg.stamp_to_ns(stamp_s)
        topic = self.topics["camera_info"]
        msg = rosmsg.encode_camera_info(self.ts, intrinsics, ns,
                                        seq=self._next_seq(topic) if seq is None else seq)
        self._write(topic, rosmsg.CAMERA_INFO, ns, msg)

    def write_odometry(self, stamp_s: float, x_m: float, y_m: float, theta_rad: float,
                       v_mps: float, omega_radps: float, *, topic: str | None = None) -> None:
        ns = rosmsg.stamp_to_ns(stamp_s)
        topic = topic or self.topics["odometry"]
        msg = rosmsg.encode_odometry(self.ts, ns, x_m, y_m, theta_rad, v_mps, omega_radps,
                                     seq=self._next_seq(topic))
        self._write(topic, rosmsg.ODOMETRY, ns, msg)

    def write_command(self, stamp_s: float, v_mps: float, omega_radps: float, *,
                      topic: str | None = None) -> None:
        """A (v, omega) command as geometry_msgs/Twist (no header: the bag time is its stamp)."""
        ns = rosmsg.stamp_to_ns(stamp_s)
        self._write(topic or self.topics["command"], rosmsg.TWIST, ns,
                    rosmsg.encode_twist(self.ts, v_mps, omega_radps))

    def write_diagnostics(self, stamp_s: float, values: dict, *, topic: str | None = None) -> None:
        """A flat diagnostics record as JSON in std_msgs/String; ``stamp_s`` is added to it."""
        ns = rosmsg.stamp_to_ns(stamp_s)
        text = diagnostics_json(stamp_s, values)
        self._write(topic or self.topics["diagnostics"], rosmsg.STRING, ns,
                    rosmsg.encode_string(self.ts, text))

    # ------------------------------------------------------------------------------- closing
    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Finish the bag (index / metadata). Idempotent."""
        if self._closed:
            return
        self._closed = True
        with deferred():  # the index/summary is written here: finish it whatever happens
            if self._db is not None:  # checkpoint, drop the -wal/-shm files: one plain .db3 again
                self._db.commit()
                self._db.execute("PRAGMA journal_mode=DELETE")
                self._db = None
            self._writer.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _roslz4_compress(data: bytes) -> bytes:
    """One ROS1 chunk as an LZ4 frame that ROS 1's reference reader accepts.

    rosbags writes ``lz4.frame.compress(data)``: linked blocks and the content size in the frame
    header. ROS 1's ``roslz4`` (what ``rosbag`` / ``rqt_bag`` use) implements only the subset of
    the LZ4 frame format it writes itself, and rejects both (``OSError: malformed data to
    decompress``; measured against Debian's python3-roslz4 1.15.15: any frame with the content
    size or linked blocks fails, independent blocks + content checksum + no size pass). So we
    write exactly roslz4's own form: independent 1 MiB blocks, no block checksums, a content
    checksum, no content size (header bytes ``64 60``). Every LZ4 frame reader (rosbags, our
    salvage reader, lz4.frame) reads it too."""
    import lz4.frame

    return lz4.frame.compress(data, compression_level=0, block_size=lz4.frame.BLOCKSIZE_MAX1MB,
                              block_linked=False, content_checksum=True, block_checksum=False,
                              store_size=False)


class _McapTarget:
    """Stands in for the bag directory rosbags' MCAP storage expects (it opens
    ``dir / f"{dir.name}.mcap"``) so that it opens exactly the file we were asked for."""

    def __init__(self, file: Path) -> None:
        self.file = file
        self.name = file.stem

    def __truediv__(self, _name: str) -> Path:
        return self.file


def _McapFileWriter(path: Path):
    """rosbags' rosbag2 writer with MCAP storage writing the single file ``path``: no bag
    directory and no ``metadata.yaml`` beside it (the MCAP holds the same metadata in its
    ``rosbag2`` metadata record). rosbags (pinned < 0.12) has no option for this; the two
    overrides below are the whole difference."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import McapWriter

    class FileWriter(Writer):
        def open(self) -> None:
            self.storage = McapWriter(_McapTarget(self.path), self.compression_mode)

        def close(self) -> None:
            # rosbags writes metadata.yaml last, via a temporary; put both in a hidden sibling
            # and remove them: the MCAP file is already complete at that point
            try:
                super().close()
            finally:
                for q in (self.metapath, self.metapath.with_suffix(".yaml.tmp")):
                    with contextlib.suppress(FileNotFoundError):
                        q.unlink()

    w = FileWriter(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.metapath = path.with_name(f".{path.name}.metadata.yaml")
    return w


def diagnostics_json(stamp_s: float, values: dict) -> str:
    """The JSON text of one diagnostics record (``stamp_s`` added), as every writer of
    ``/cpsnav/diagnostics`` puts it in its std_msgs/String (the recorder, the ROS nodes)."""
    try:
        return json.dumps({"stamp_s": stamp_s, **values}, default=_json_default, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise RecordError(f"diagnostics not JSON-serialisable: {exc}") from None


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if hasattr(obj, "__dataclass_fields__"):
        return {k: getattr(obj, k) for k in obj.__dataclass_fields__}
    if hasattr(obj, "name") and hasattr(obj, "value"):  # enums
        return obj.name
    raise TypeError(f"cannot serialise {type(obj).__name__}")


# ------------------------------------------------------------------------------------ reading

@dataclass(frozen=True)
class OdometrySample:
    stamp_s: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float


@dataclass(frozen=True)
class CommandSample:
    stamp_s: float
    v_mps: float
    omega_radps: float
    topic: str


@dataclass(frozen=True)
class DiagnosticsSample:
    stamp_s: float
    values: dict


@dataclass
class Recording:
    """Everything in a recording, each list in bag-time order."""

    depth: list[DepthFrame] = field(default_factory=list)
    odometry: list[OdometrySample] = field(default_factory=list)
    commands: dict[str, list[CommandSample]] = field(default_factory=dict)
    diagnostics: list[DiagnosticsSample] = field(default_factory=list)


def iter_recording(path: str | Path, *, depth_topic: str | None = None, strict: bool = False,
                   on_damage=_DEFAULT
                   ) -> Iterator[tuple[float, DepthFrame | OdometrySample | CommandSample | DiagnosticsSample]]:
    """Yield ``(bag_time_s, item)`` in bag-time order for every depth frame, odometry sample,
    command (any Twist topic) and diagnostics record (any String topic holding a JSON object).
    Depth frames carry the intrinsics of the first CameraInfo in the bag.

    A damaged recording yields what comes before the damage, and ``on_damage`` (default: a
    one-line warning, see :func:`cpsnav.sources.bag.log_damage`; None: silent) gets one
    :class:`~cpsnav.sources.bag.BagDamage`; ``strict=True`` raises BagError instead."""
    from cpsnav.sources.bag import BagReader, log_damage

    report = log_damage if on_damage is _DEFAULT else on_damage
    with BagReader(path, depth_topic=depth_topic, require_depth=False, strict=strict) as br:
        salvaged = br.damage
        if salvaged is not None and report is not None:
            report(salvaged)
        yield from _iter_items(br)
        if br.damage is not None and br.damage is not salvaged and report is not None:
            report(br.damage)


def _iter_items(br):
    depth = [c for c in br.depth_connections if c.topic != DEFAULT_TOPICS["ground"]]
    want = depth + [c for c in br.connections
                                        if c.msgtype in (rosmsg.ODOMETRY, rosmsg.TWIST, rosmsg.STRING)]
    seq = 0
    for conn, t_ns, raw in br.messages(want):
        t_s = rosmsg.ns_to_s(t_ns)
        if conn in depth:
            yield t_s, br.frame_from(conn, raw, seq, t_ns)
            seq += 1
            continue
        msg = br.deserialize(raw, conn)
        if conn.msgtype == rosmsg.ODOMETRY:
            x, y, th, v, w = rosmsg.decode_odometry(msg)
            yield t_s, OdometrySample(rosmsg.ns_to_s(rosmsg.header_ns(msg.header)), x, y, th, v, w)
        elif conn.msgtype == rosmsg.TWIST:
            yield t_s, CommandSample(t_s, float(msg.linear.x), float(msg.angular.z), conn.topic)
        else:
            try:
                values = json.loads(msg.data)
            except ValueError:
                continue
            if isinstance(values, dict):
                stamp = values.pop("stamp_s", t_s)
                yield t_s, DiagnosticsSample(float(stamp) if isinstance(stamp, (int, float)) else t_s, values)


def read_recording(path: str | Path, *, depth_topic: str | None = None, strict: bool = False,
                   on_damage=_DEFAULT) -> Recording:
    """Read a whole recording into memory (see :func:`iter_recording`)."""
    rec = Recording()
    for _, item in iter_recording(path, depth_topic=depth_topic, strict=strict, on_damage=on_damage):
        if isinstance(item, DepthFrame):
            rec.depth.append(item)
        elif isinstance(item, OdometrySample):
            rec.odometry.append(item)
        elif isinstance(item, CommandSample):
            rec.commands.setdefault(item.topic, []).append(item)
        else:
            rec.diagnostics.append(item)
    return rec



def read_ground(path: str | Path, *, topic: str | None = None) -> np.ndarray | None:
    """The ground model recorded by :meth:`Recorder.write_ground` (the first one), float32
    metres with NaN = no data, or None if the recording has none."""
    from cpsnav.sources.bag import BagReader

    topic = topic or DEFAULT_TOPICS["ground"]
    with BagReader(path, require_depth=False) as br:
        conns = [c for c in br.connections if c.topic == topic and c.msgtype == rosmsg.IMAGE]
        if not conns:  # an empty selection means "every message" to rosbags' sqlite3 reader
            return None
        for conn, _, raw in br.messages(conns):
            if conn not in conns:  # pragma: no cover - a reader that ignored the selection
                continue
            msg = rosmsg.parse_image(raw, br.ros1) or br.deserialize(raw, conn)
            return np.array(rosmsg.decode_image(msg, topic), dtype=np.float32)
    return None
