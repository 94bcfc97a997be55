"""``bag:`` depth source: replay depth from ROS1 ``.bag``, ROS2 sqlite3 or MCAP bags (rosbags).

URL: ``bag:PATH[?topic=/camera/depth/image_raw&start=S&stop=S&rate=realtime|max&strict=0|1]``

- ``PATH``: a ``.bag`` file, a ROS2 bag directory, or its ``.db3`` / ``.mcap`` file.
- ``topic``: the depth topic. Without it, the bag's only ``sensor_msgs/Image`` /
  ``CompressedImage`` topic is used; among several, the only one whose name contains "depth".
- ``start`` / ``stop``: seconds from the start of the bag (start inclusive, stop exclusive).
- ``rate``: ``max`` (default, as fast as it decodes) or ``realtime`` (paced by bag time).

Encodings: ``16UC1`` (mm, 0 = no data), ``32FC1`` (m, NaN/Inf = no data) and image_transport's
``compressedDepth``. Intrinsics come from the ``camera_info`` topic next to the depth topic (or
the bag's only CameraInfo topic; its first message is used for the whole replay), else the
Kinect v1 defaults rescaled to the image size. ``DepthFrame.stamp_s`` is the
sensor time from ``header.stamp``; ``host_stamp_s`` is the bag (log) time used for pacing.

Damage (truncated file, killed writer, corrupt chunk): the frames before the damage are replayed
and one :class:`BagDamage` report is handed to ``on_damage`` (default: a one-line warning on the
``cpsnav.bag`` logger, which prints on stderr). When rosbags cannot open the bag at all (lost
index / footer / metadata), :mod:`cpsnav.sources.salvage` reads it sequentially instead. If not
one depth frame comes before the damage, :class:`BagError` is raised. ``?strict=1`` turns any
damage into :class:`BagError` and disables the salvage reader.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import BagError
from cpsnav.sources import rosmsg
from cpsnav.sources._common import BaseSource, parse_source_url, scaled_intrinsics

__all__ = ["BagReader", "BagSource", "BagDamage", "open_url", "log_damage"]

log = logging.getLogger("cpsnav.bag")


@dataclass(frozen=True)
class BagDamage:
    """What a damaged bag gave: ``frames`` depth frames (``messages`` messages in all) from before
    the damage, which starts at ``where``. ``salvaged``: read by the salvage reader."""

    path: Path
    frames: int
    messages: int
    where: str
    salvaged: bool

    def __str__(self) -> str:
        how = "salvaged" if self.salvaged else "recovered"
        return (f"warning: {self.path}: damaged bag ({self.where}); {how} {self.frames} depth "
                f"frame{'s' if self.frames != 1 else ''} ({self.messages} messages) from before the damage")


def log_damage(d: BagDamage) -> None:
    """The default ``on_damage``: one warning line (stderr unless logging is configured)."""
    log.warning("%s", d)

_DEPTH_TYPES = (rosmsg.IMAGE, rosmsg.COMPRESSED)


def _reader_errors() -> tuple[type[BaseException], ...]:
    # RuntimeError: lz4.frame's error for a corrupt chunk; ZstdError: a corrupt zstd chunk
    errs: list[type[BaseException]] = [OSError, EOFError, ValueError, KeyError, IndexError, AssertionError,
                                       RuntimeError]
    for mod in ("compression.zstd", "backports.zstd"):
        try:
            errs.append(__import__(mod, fromlist=["ZstdError"]).ZstdError)
            break
        except (ImportError, AttributeError):
            pass
    try:
        from rosbags.highlevel import AnyReaderError

        errs.append(AnyReaderError)
    except ImportError:  # pragma: no cover
        pass
    for mod, name in (("rosbags.rosbag1", "ReaderError"), ("rosbags.rosbag2", "ReaderError"),
                      ("rosbags.serde", "SerdeError")):
        try:
            errs.append(getattr(__import__(mod, fromlist=[name]), name))
        except (ImportError, AttributeError):  # pragma: no cover
            pass
    try:
        import apsw

        errs.append(apsw.Error)
    except ImportError:  # pragma: no cover
        pass
    try:
        import struct

        errs.append(struct.error)
    except ImportError:  # pragma: no cover
        pass
    return tuple(errs)


def _norm_topic(t: str) -> str:
    return "/" + t.strip("/")


class BagReader:
    """An open bag with its depth topic chosen, CameraInfo located and decode helpers.

    Shared by :class:`BagSource` and :func:`cpsnav.record.iter_recording`.
    """

    def __init__(self, path: str | Path, *, depth_topic: str | None = None, require_depth: bool = True,
                 strict: bool = False, reuse_buffers: bool = False) -> None:
        from rosbags.highlevel import AnyReader

        self.path = rosmsg.resolve_bag_path(path)
        self.strict = strict
        self.decoder = rosmsg.DepthDecoder(reuse=reuse_buffers)
        self.salvaged = False
        self.sequential = False  # read by the sequential reader (fast path or salvage)
        self.damage: BagDamage | None = None   # set by the salvage reader or by messages()
        self._errors = _reader_errors()
        p = self.path
        if p.is_file() and p.suffix.lower() not in (".bag", ".db3", ".mcap"):
            raise BagError(f"{p}: not a bag (expected a .bag file, a ROS2 bag directory, .db3 or .mcap)")
        if p.is_dir() and not (p / "metadata.yaml").exists() and not any(p.glob("*.db3")) and not any(p.glob("*.mcap")):
            raise BagError(f"{p}: directory is not a ROS2 bag (no metadata.yaml, .db3 or .mcap)")
        self._reader = None
        self.ros1 = self.path.suffix.lower() == ".bag" and self.path.is_file()
        try:
            self._reader = AnyReader([p], default_typestore=rosmsg.typestore_for(False))
            self._reader.open()
        except Exception as exc:  # whatever rosbags raises on a bad file: salvage or one line
            if self._reader is not None:
                try:
                    self._reader.close()
                except Exception:
                    pass
            self._reader = None
            if strict:
                raise BagError(f"{p}: cannot read bag: {_one_line(exc)}") from None
            self._reader = self._salvage(exc)
        if not self.salvaged and not strict:
            self._reader = self._sequential() or self._reader
        self.connections = list(self._reader.connections)
        try:
            self._choose(depth_topic, require_depth)
            if self.salvaged:
                r = self._reader
                if r.damage:
                    where = r.damage.describe()
                elif r.format == "sqlite3":
                    where = "no metadata.yaml: the writer did not finish; every committed message read"
                else:
                    where = f"index/summary missing; the file ends after a complete record at byte {r.size}"
                self.damage = BagDamage(r.storage, r.count(self.depth_connections), r.count(r.connections),
                                        where, True)
        except BaseException:
            self.close()
            raise

    def _sequential(self):
        """The fast path for uncompressed ROS1 / MCAP bags: the sequential reader of
        :mod:`cpsnav.sources.salvage` maps the file and hands out zero-copy views of each message,
        where rosbags copies every message out of the file. Used only when it reads the whole
        bag and finds exactly the connections and per-topic message counts rosbags' index lists;
        otherwise (compressed chunks, sqlite3, any disagreement) rosbags is kept."""
        from cpsnav.sources.salvage import SalvageError, SalvageReader

        p = self.path
        if p.is_dir():  # a ROS2 bag directory holding one .mcap
            files = list(p.glob("*.mcap")) + list(p.glob("*.db3"))
            p = files[0] if len(files) == 1 else p
        if not (p.is_file() and p.suffix.lower() in (".bag", ".mcap")):
            return None
        try:
            r = SalvageReader(p, uncompressed_only=True)
        except (SalvageError, OSError):
            return None
        ours = r.counts()
        theirs: dict[tuple[str, str], int] = {}
        for c in self._reader.connections:
            theirs[(c.topic, c.msgtype)] = theirs.get((c.topic, c.msgtype), 0) + int(c.msgcount)
        mine: dict[tuple[str, str], int] = {}
        for c in r.connections:
            mine[(c.topic, c.msgtype)] = mine.get((c.topic, c.msgtype), 0) + ours.get(c.id, 0)
        if r.damage is not None or mine != theirs:
            r.close()
            return None
        self._reader.close()
        self.sequential = True
        return r

    def _salvage(self, exc: BaseException):
        from cpsnav.sources.salvage import SalvageError, SalvageReader

        try:
            r = SalvageReader(self.path)
        except SalvageError as s:
            raise BagError(f"{self.path}: cannot read bag: {_one_line(exc)}; salvage: "
                           f"{str(s).split(': ', 1)[-1]}") from None
        except OSError as e:
            raise BagError(f"{self.path}: cannot read bag: {_one_line(exc)}; salvage: {e.strerror or e}") from None
        want = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}.get(r.storage.suffix.lower())
        if want is not None and want != r.format:
            r.close()
            raise BagError(f"{self.path}: cannot read bag: the file is {r.format}, not {want} as its name says "
                           f"(rename it to {r.storage.stem}{dict(ros1='.bag', mcap='.mcap', sqlite3='.db3')[r.format]})")
        self.salvaged = self.sequential = True
        self.ros1 = r.format == "ros1"
        return r

    # ---------------------------------------------------------------------------- topics
    def _choose(self, depth_topic: str | None, require_depth: bool) -> None:
        images = [c for c in self.connections if c.msgtype in _DEPTH_TYPES]
        topics = sorted({c.topic for c in images})
        if depth_topic is not None:
            want = _norm_topic(depth_topic)
            chosen = [t for t in topics if _norm_topic(t) == want]
            if not chosen:
                others = [c.topic for c in self.connections if _norm_topic(c.topic) == want]
                if others:
                    raise BagError(f"{self.path}: topic {depth_topic} is {self._type_of(others[0])}, not a depth image")
                raise BagError(f"{self.path}: no topic {depth_topic} (image topics: {', '.join(topics) or 'none'})")
        else:
            chosen = topics
            if len(chosen) > 1:
                depthish = [t for t in chosen if "depth" in t.lower()]
                chosen = depthish or chosen
            if len(chosen) > 1:
                raise BagError(f"{self.path}: {len(chosen)} candidate depth topics ({', '.join(chosen)}); "
                               f"choose one with ?topic=")
            if not chosen and require_depth:
                raise BagError(f"{self.path}: no depth topic (sensor_msgs/Image or CompressedImage) in bag")
        self.depth_topic = chosen[0] if chosen else None
        self.depth_connections = [c for c in images if c.topic == self.depth_topic]
        self.compressed = bool(self.depth_connections) and self.depth_connections[0].msgtype == rosmsg.COMPRESSED
        # CameraInfo: next to the depth topic (.../camera_info), else the bag's only one.
        infos = [c for c in self.connections if c.msgtype == rosmsg.CAMERA_INFO]
        info_topics = sorted({c.topic for c in infos})
        pick = None
        if self.depth_topic is not None:
            base = self.depth_topic.rstrip("/").rsplit("/", 1)[0]
            if self.compressed and base.endswith("/image_raw"):  # .../image_raw/compressedDepth
                base = base.rsplit("/", 1)[0]
            near = f"{base}/camera_info"
            pick = near if near in info_topics else None
        if pick is None and len(info_topics) == 1:
            pick = info_topics[0]
        self.info_connections = [c for c in infos if c.topic == pick]
        self.intrinsics: Intrinsics | None = None
        if self.info_connections:  # the first CameraInfo covers frames recorded before it
            try:
                for conn, _, raw in self._reader.messages(connections=self.info_connections):
                    self.intrinsics = rosmsg.intrinsics_from_camera_info(self.deserialize(raw, conn))
                    if self.intrinsics is not None:
                        break
            except self._errors:
                pass

    def _type_of(self, topic: str) -> str:
        return next(c.msgtype for c in self.connections if c.topic == topic)

    # ---------------------------------------------------------------------------- messages
    @property
    def start_ns(self) -> int:
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        return int(self._reader.end_time)

    def deserialize(self, raw, conn):
        try:
            return self._reader.deserialize(raw, conn.msgtype)
        except self._errors as exc:
            raise BagError(f"{self.path}: cannot decode {conn.topic} message: {_one_line(exc)}") from None

    def messages(self, connections, start_ns: int | None = None, stop_ns: int | None = None):
        """(conn, t_ns, raw) in time order, for ``connections`` only (none: nothing). Damage met on the way ends the iteration and sets
        :attr:`damage` (``strict``: raises BagError instead)."""
        conns = list(connections)
        if not conns:  # rosbags reads an empty selection as "every connection": select nothing
            return
        gen = self._reader.messages(connections=conns, start=start_ns, stop=stop_ns)
        count = frames = 0
        while True:
            try:
                item = next(gen)
            except StopIteration:
                return
            except Exception as exc:  # rosbags / lz4 / zstd / sqlite failing on damaged data
                if self.strict:
                    raise BagError(f"{self.path}: bag damaged after {count} messages: {_one_line(exc)}") from None
                self.damage = BagDamage(self.path, frames, count, f"unreadable after message {count}: "
                                        f"{_one_line(exc)}", False)
                return
            count += 1
            frames += item[0].topic == self.depth_topic
            yield item

    def frame_from(self, conn, raw, seq: int, t_ns: int) -> DepthFrame:
        msg = None
        if conn.msgtype == rosmsg.IMAGE:
            msg = rosmsg.parse_image(raw, self.ros1)
        if msg is None:
            msg = self.deserialize(raw, conn)
            stamp_ns = rosmsg.header_ns(msg.header)
        else:
            stamp_ns = msg.stamp_ns
        if conn.msgtype == rosmsg.COMPRESSED:
            depth = self.decoder.compressed(msg, conn.topic)
        else:
            depth = self.decoder.image(msg, conn.topic)
        h, w = depth.shape
        intr = self.intrinsics
        if intr is None or (intr.width, intr.height) != (w, h):
            intr = scaled_intrinsics(intr or Intrinsics.kinect_v1(), w, h)
        return DepthFrame(stamp_s=rosmsg.ns_to_s(stamp_ns), depth_m=depth,
                          intrinsics=intr, seq=seq, host_stamp_s=rosmsg.ns_to_s(t_ns))

    def close(self) -> None:
        r, self._reader = getattr(self, "_reader", None), None
        self.depth_connections = self.info_connections = []
        if r is not None:
            try:
                r.close()
            except Exception:  # closing a damaged bag must not mask the real error
                pass

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0].rstrip(".") if lines else type(exc).__name__


class BagSource(BaseSource):
    """Depth frames replayed from a bag (see module doc for the URL)."""

    name = "bag source"

    def __init__(self, path: str | Path, *, topic: str | None = None, start_s: float | None = None,
                 stop_s: float | None = None, rate: str = "max", strict: bool = False,
                 on_damage: Callable[[BagDamage], None] | None = log_damage, reuse_buffers: bool = False) -> None:
        super().__init__()
        if rate not in ("max", "realtime"):
            raise BagError(f"rate {rate!r}: use realtime or max")
        for name, v in (("start", start_s), ("stop", stop_s)):
            if v is not None and v < 0:
                raise BagError(f"{name}={v}: must be >= 0 seconds from the start of the bag")
        if start_s is not None and stop_s is not None and stop_s <= start_s:
            raise BagError(f"stop={stop_s} must be after start={start_s}")
        self._br = BagReader(path, depth_topic=topic, strict=strict, reuse_buffers=reuse_buffers)
        self.path = self._br.path
        self.topic = self._br.depth_topic
        self.on_damage = on_damage
        self.damage: BagDamage | None = None
        if self._br.damage is not None:  # salvaged: known before the first frame
            if self._br.damage.frames == 0:
                d = self._br.damage
                self._br.close()
                raise BagError(f"{d.path}: damaged bag ({d.where}); no complete {self.topic} frame before the damage")
            self._report(self._br.damage)
        t0 = self._br.start_ns
        self._gen = self._br.messages(
            self._br.depth_connections,
            None if start_s is None else t0 + int(round(start_s * 1e9)),
            None if stop_s is None else t0 + int(round(stop_s * 1e9)),
        )
        self.realtime = rate == "realtime"
        self._pace0: tuple[float, int] | None = None

    @property
    def intrinsics(self) -> Intrinsics | None:
        return self._br.intrinsics

    def _report(self, d: BagDamage) -> None:
        self.damage = d
        if self.on_damage is not None:
            self.on_damage(d)

    def _read(self) -> DepthFrame | None:
        try:
            conn, t_ns, raw = next(self._gen)
        except StopIteration:
            d = self._br.damage
            if d is not None and self.damage is None:  # met during the replay
                if self._seq == 0:
                    raise BagError(f"{d.path}: damaged bag ({d.where}); no complete {self.topic} frame "
                                   f"before the damage") from None
                self._report(d)
            return None
        if self.realtime:
            now = time.monotonic()
            if self._pace0 is None:
                self._pace0 = (now, t_ns)
            else:
                due = self._pace0[0] + (t_ns - self._pace0[1]) / 1e9
                if due > now:
                    time.sleep(due - now)
        return self._br.frame_from(conn, raw, self._next_seq(), t_ns)

    def _close(self) -> None:
        self._br.close()


def open_url(url: str) -> BagSource:
    u = parse_source_url(url, "bag")
    if not u.body:
        raise BagError(f"{url!r}: no bag path given (bag:PATH?topic=...)")
    topic = u.take("topic")
    start = u.take("start", float)
    stop = u.take("stop", float)
    rate = u.take("rate", str, "max", choices=("realtime", "max"))
    strict = u.take("strict", str, "0", choices=("0", "1")) == "1"
    u.finish()
    return BagSource(u.body, topic=topic, start_s=start, stop_s=stop, rate=rate, strict=strict)
