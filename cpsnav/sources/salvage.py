"""Salvage the readable part of a damaged bag (truncated file, killed writer, lost index/footer).

Used by :class:`cpsnav.sources.bag.BagReader` when rosbags refuses to open a bag, and (with
``uncompressed_only=True``) as the zero-copy fast path for intact uncompressed ROS1 / MCAP files
once its topics and message counts match rosbags' index. The file is memory-mapped and read
sequentially from its start, record by record; every *complete* message before the first damaged
byte is kept. Written from the public format descriptions, not from any reader's code:

- ROS1 bag 2.0 (http://wiki.ros.org/Bags/Format/2.0): ``#ROSBAG V2.0\\n``, then records
  ``header_len u32 | header | data_len u32 | data``. A header is a list of
  ``field_len u32 | name=value`` fields, one of them ``op`` (1 byte). Ops used here: 0x02 message
  data (``conn`` u32, ``time`` sec u32 + nsec u32), 0x03 bag header, 0x04 index data, 0x05 chunk
  (``compression`` none/bz2/lz4, ``size`` u32; data = more records), 0x06 chunk info, 0x07
  connection (``conn``, ``topic``; data = header-style fields ``type``, ``md5sum``,
  ``message_definition``, ...).
- MCAP (https://mcap.dev/spec): magic ``\\x89MCAP0\\r\\n``, then records ``opcode u8 | length u64 |
  content``. Schema 0x03 (id u16, name, encoding, data), Channel 0x04 (id u16, schema_id u16,
  topic, message_encoding, metadata map), Message 0x05 (channel_id u16, sequence u32, log_time u64,
  publish_time u64, data), Chunk 0x06 (start u64, end u64, uncompressed_size u64, crc32 u32,
  compression ""/zstd/lz4, records_length u64, records), Data End 0x0F / Footer 0x02 end the data.
  Strings are ``u32 length | UTF-8``; unknown opcodes are skipped as the spec requires.
- ROS2 sqlite3 (``.db3``): tables ``topics``, ``messages`` (and ``message_definitions`` in v9)
  read with the stdlib ``sqlite3`` module, opened read-only and immutable (with
  ``writable_schema`` on: otherwise sqlite rejects a file shorter than its header's page count),
  or read-only with its write-ahead log when a killed writer left one (``NAME.db3-wal``: our
  recorder commits as it goes, into the log); rows are read in id order until the first one
  sqlite reports as unreadable. No ``metadata.yaml`` is needed.

Compressed chunks are decompressed incrementally, so a chunk cut short still yields the messages
in its intact part. Messages come out in bag-time order (stable for equal times), deserialised
with a rosbags typestore built from the definitions embedded in the bag (falling back to the
Noetic / Humble store for types without one), exactly as on the normal path.
"""

from __future__ import annotations

import bz2
import mmap
import os
import sqlite3
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

__all__ = ["SalvageError", "CompressedChunks", "SalvageConnection", "Damage", "SalvageReader", "detect_format"]

ROS1_MAGIC = b"#ROSBAG V2.0\n"
ROS1_OLD_MAGIC = b"#ROSBAG V"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

# ROS1 bag 2.0 op codes
ROS1_OP_MSG_DATA = 0x02
ROS1_OP_BAG_HEADER = 0x03
ROS1_OP_INDEX_DATA = 0x04
ROS1_OP_CHUNK = 0x05
ROS1_OP_CHUNK_INFO = 0x06
ROS1_OP_CONNECTION = 0x07
ROS1_OPS = frozenset({ROS1_OP_MSG_DATA, ROS1_OP_BAG_HEADER, ROS1_OP_INDEX_DATA, ROS1_OP_CHUNK,
                      ROS1_OP_CHUNK_INFO, ROS1_OP_CONNECTION})
# MCAP opcodes
MCAP_HEADER = 0x01
MCAP_FOOTER = 0x02
MCAP_SCHEMA = 0x03
MCAP_CHANNEL = 0x04
MCAP_MESSAGE = 0x05
MCAP_CHUNK = 0x06
MCAP_DATA_END = 0x0F

_MAX_HEADER = 1 << 20         # a ROS1 record header larger than this is corruption
_MAX_CHUNK = 1 << 32          # declared uncompressed chunk sizes beyond this are corruption
_FEED = 1 << 16               # incremental decompression step

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MCAP_REC = struct.Struct("<BQ")
_MCAP_MSG = struct.Struct("<HIQQ")
_MCAP_CHUNK = struct.Struct("<QQQI")


class SalvageError(Exception):
    """Nothing can be salvaged (not a bag, empty, damaged before the first message)."""


class CompressedChunks(SalvageError):
    """Raised with ``uncompressed_only=True`` at the first compressed chunk."""


@dataclass(frozen=True)
class SalvageConnection:
    """A topic found in a damaged bag (duck-types the rosbags Connection fields BagReader uses)."""

    id: int
    topic: str
    msgtype: str
    msgdef: str = ""
    defformat: str = "msg"     # "msg" or "idl"
    encoding: str = "ros1"     # serialisation: "ros1" or "cdr"


@dataclass(frozen=True)
class Damage:
    """Where the readable part of a bag ends."""

    offset: int   # byte offset of the first damaged record (or chunk) in the storage file
    size: int     # size of the storage file in bytes
    reason: str

    def describe(self) -> str:
        if self.offset < 0:  # sqlite: sqlite itself knows where, not us
            return f"{self.reason} in a {self.size}-byte file"
        return f"{self.reason} at byte {self.offset} of {self.size}"


def _n(k: int) -> str:
    return f"{k} message{'' if k == 1 else 's'}"


def detect_format(path: Path) -> tuple[str, Path]:
    """-> ("ros1" | "mcap" | "sqlite3", storage file) from the file signature."""
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap")) + sorted(p.glob("*.db3"))
        if len(files) != 1:
            raise SalvageError(f"{p}: expected one .mcap or .db3 file in the bag directory, found {len(files)}")
        p = files[0]
    try:
        with open(p, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise SalvageError(f"{p}: {exc.strerror or exc}") from None
    if not head:
        raise SalvageError(f"{p}: empty file (0 bytes)")
    if head.startswith(ROS1_MAGIC):
        return "ros1", p
    if head.startswith(ROS1_OLD_MAGIC):
        raise SalvageError(f"{p}: unsupported ROS1 bag version {head[9:12].decode('ascii', 'replace')!r} (need 2.0)")
    if head.startswith(MCAP_MAGIC):
        return "mcap", p
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3", p
    raise SalvageError(f"{p}: not a ROS1 bag, MCAP or sqlite3 file (unknown signature {head[:8]!r})")


# ------------------------------------------------------------------------------ decompression

def _zstd_decompressor():
    try:
        from compression import zstd  # Python >= 3.14
    except ImportError:
        from backports import zstd  # rosbags' own dependency before 3.14
    return zstd.ZstdDecompressor()


def _decompress(kind: str, data: memoryview) -> tuple[memoryview | bytes, str | None]:
    """Decompress as much of ``data`` as possible -> (output, error or None). Fed in pieces so
    that a truncated or corrupt tail still leaves everything decoded before it."""
    if kind in ("none", ""):
        return data, None
    if kind == "bz2":
        dec = bz2.BZ2Decompressor()
    elif kind == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
    elif kind == "zstd":
        dec = _zstd_decompressor()
    else:
        return b"", f"unknown chunk compression {kind!r}"
    out = bytearray()
    try:
        for i in range(0, len(data), _FEED):
            out += dec.decompress(data[i:i + _FEED])
            if getattr(dec, "eof", False):
                break
    except Exception as exc:  # each library has its own error type; the output so far is good
        return bytes(out), f"corrupt {kind} data ({type(exc).__name__})"
    return bytes(out), None


# ------------------------------------------------------------------------------------ ROS1

def _ros1_fields(buf, start: int, end: int) -> dict[bytes, memoryview]:
    fields: dict[bytes, memoryview] = {}
    o = start
    while o < end:
        if o + 4 > end:
            raise ValueError("field length cut")
        (ln,) = _U32.unpack_from(buf, o)
        o += 4
        if ln > end - o:
            raise ValueError("field overruns header")
        f = buf[o:o + ln]
        eq = bytes(f[:64]).find(b"=")
        if eq < 0:
            eq = bytes(f).find(b"=")
            if eq < 0:
                raise ValueError("field without '='")
        fields[bytes(f[:eq])] = f[eq + 1:]
        o += ln
    return fields


def _ros1_record(buf, o: int, end: int):
    """-> (op, fields, data_start, data_len, next) for the record at ``o``; data may overrun
    ``end`` (the caller decides). Raises ValueError on corruption, EOFError when cut short."""
    if o + 4 > end:
        raise EOFError("record header length cut short")
    (hl,) = _U32.unpack_from(buf, o)
    if hl > _MAX_HEADER or hl < 5:
        raise ValueError(f"implausible record header length {hl}")
    if o + 4 + hl + 4 > end:
        raise EOFError("record header cut short")
    fields = _ros1_fields(buf, o + 4, o + 4 + hl)
    op = fields.get(b"op")
    if op is None or len(op) != 1 or op[0] not in ROS1_OPS:
        raise ValueError("record without a valid op code")
    (dl,) = _U32.unpack_from(buf, o + 4 + hl)
    ds = o + 8 + hl
    return op[0], fields, ds, dl, ds + dl


def _u32(fields, name: bytes) -> int:
    v = fields.get(name)
    if v is None or len(v) != 4:
        raise ValueError(f"field {name.decode()} missing or not 4 bytes")
    return _U32.unpack(v)[0]


def _ros1_time(fields) -> int:
    v = fields.get(b"time")
    if v is None or len(v) != 8:
        raise ValueError("message without an 8-byte time")
    sec, nsec = struct.unpack("<II", v)
    return sec * 1_000_000_000 + nsec


def _ros1_msgtype(t: str) -> str:
    pkg, _, name = t.partition("/")
    return f"{pkg}/msg/{name}" if name and "/msg/" not in t else t


# ------------------------------------------------------------------------------------ MCAP

def _mcap_str(buf, o: int, end: int) -> tuple[str, int]:
    if o + 4 > end:
        raise ValueError("string length cut")
    (ln,) = _U32.unpack_from(buf, o)
    o += 4
    if ln > end - o:
        raise ValueError("string overruns record")
    return bytes(buf[o:o + ln]).decode("utf-8"), o + ln


# ------------------------------------------------------------------------------- the reader

class SalvageReader:
    """The readable messages of a damaged bag, behind the part of rosbags' AnyReader interface
    that :class:`~cpsnav.sources.bag.BagReader` uses (``connections``, ``start_time``,
    ``end_time``, ``messages()``, ``deserialize()``, ``close()``). ``damage`` says where the
    readable part ends (None if the whole file was readable)."""

    def __init__(self, path: str | Path, *, uncompressed_only: bool = False) -> None:
        self.uncompressed_only = uncompressed_only
        self.format, self.storage = detect_format(Path(path))
        self.size = self.storage.stat().st_size
        self.connections: list[SalvageConnection] = []
        self.damage: Damage | None = None
        self._conn_by_id: dict[int, SalvageConnection] = {}
        # index entries: (t_ns, order, conn_id, source, start, end); source -1 = the file itself,
        # >= 0 = a chunk in self._chunks (kind, data_start, data_end) to decompress again
        self._index: list[tuple[int, int, int, int, int, int]] = []
        self._chunks: list[tuple[str, int, int]] = []
        self._cache: tuple[int, object] | None = None
        self._mm: mmap.mmap | None = None
        self._mv: memoryview | None = None
        self._fh = None
        self._db: sqlite3.Connection | None = None
        self._stores: dict[str, object] = {}
        try:
            if self.format == "sqlite3":
                self._scan_sqlite()
            else:
                self._fh = open(self.storage, "rb")
                self._mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
                self._mv = memoryview(self._mm)
                if self.format == "ros1":
                    self._scan_ros1()
                else:
                    self._scan_mcap()
        except BaseException:
            self.close()
            raise
        self._index.sort()
        if not self._index:
            self.close()
            if self.damage is None:
                raise SalvageError(f"{self.storage}: no messages in it")
            raise SalvageError(f"{self.storage}: damaged bag ({self.damage.describe()}); "
                               f"no complete message before the damage")

    # ----------------------------------------------------------------------------- scanning
    def _add_conn(self, c: SalvageConnection) -> None:
        if c.id not in self._conn_by_id:
            self._conn_by_id[c.id] = c
            self.connections.append(c)

    def _add_msg(self, t_ns: int, conn_id: int, source: int, start: int, end: int) -> None:
        if conn_id in self._conn_by_id:  # a message before its connection cannot be decoded
            self._index.append((t_ns, len(self._index), conn_id, source, start, end))

    def _scan_ros1(self) -> None:
        mm, size = self._mv, self.size
        o = len(ROS1_MAGIC)
        while o < size:
            try:
                op, fields, ds, dl, nxt = _ros1_record(mm, o, size)
            except EOFError:
                self.damage = Damage(o, size, "truncated record")
                return
            except ValueError as exc:
                self.damage = Damage(o, size, f"corrupt record ({exc})")
                return
            if op == ROS1_OP_CHUNK:
                try:
                    kind = bytes(fields[b"compression"]).decode("ascii")
                    usize = _u32(fields, b"size")
                except (KeyError, ValueError, UnicodeDecodeError):
                    self.damage = Damage(o, size, "corrupt chunk header")
                    return
                cut = nxt > size
                avail = min(nxt, size)
                n0 = len(self._index)
                if kind == "none":  # records straight from the map, file offsets
                    err, got = None, avail - ds
                    inner_err = self._scan_ros1_records(mm, ds, min(ds + usize, avail), -1)
                else:
                    if self.uncompressed_only:
                        raise CompressedChunks(f"{self.storage}: {kind} chunks")
                    data, err = _decompress(kind, mm[ds:avail])
                    got = len(data)
                    src = len(self._chunks)
                    self._chunks.append((kind, ds, avail))
                    inner_err = self._scan_ros1_records(memoryview(data), 0, min(got, usize), src)
                if cut or err or inner_err or got != usize:
                    what = "truncated chunk" if cut else "corrupt chunk"
                    detail = err or inner_err or ("" if got == usize else f"{got} of {usize} bytes decoded")
                    self.damage = Damage(o, size, f"{what} ({_n(len(self._index) - n0)} read from it"
                                         f"{'; ' + detail if detail and not cut else ''})")
                    return
            elif nxt > size:
                self.damage = Damage(o, size, "truncated record")
                return
            else:
                try:
                    self._ros1_plain(op, fields, mm, ds, nxt, -1)
                except ValueError as exc:
                    self.damage = Damage(o, size, f"corrupt record ({exc})")
                    return
            o = nxt

    def _scan_ros1_records(self, buf, o: int, end: int, src: int) -> str | None:
        while o < end:
            try:
                op, fields, ds, dl, nxt = _ros1_record(buf, o, end)
                if nxt > end:
                    raise EOFError
                if op == ROS1_OP_CHUNK:
                    raise ValueError("chunk inside a chunk")
                self._ros1_plain(op, fields, buf, ds, nxt, src)
            except EOFError:
                return None  # cut short: the caller reports the chunk
            except ValueError as exc:
                return str(exc)
            o = nxt
        return None

    def _ros1_plain(self, op: int, fields, buf, ds: int, de: int, src: int) -> None:
        if op == ROS1_OP_MSG_DATA:
            self._add_msg(_ros1_time(fields), _u32(fields, b"conn"), src, ds, de)
        elif op == ROS1_OP_CONNECTION:
            cid = _u32(fields, b"conn")
            info = _ros1_fields(buf, ds, de)
            try:
                topic = bytes(fields[b"topic"]).decode()
                msgtype = _ros1_msgtype(bytes(info[b"type"]).decode())
            except (KeyError, UnicodeDecodeError):
                raise ValueError("connection without topic/type") from None
            msgdef = bytes(info.get(b"message_definition", b"")).decode("utf-8", "replace")
            self._add_conn(SalvageConnection(cid, topic, msgtype, msgdef, "msg", "ros1"))
        # bag header, index data and chunk info carry nothing a sequential read needs

    def _scan_mcap(self) -> None:
        mm, size = self._mv, self.size
        schemas: dict[int, tuple[str, str, str]] = {}
        o = len(MCAP_MAGIC)
        while o < size:
            if o + 9 > size:
                self.damage = Damage(o, size, "truncated record")
                return
            op, ln = _MCAP_REC.unpack_from(mm, o)
            cs, ce = o + 9, o + 9 + ln
            if op == 0:
                self.damage = Damage(o, size, "corrupt record (opcode 0)")
                return
            if op in (MCAP_DATA_END, MCAP_FOOTER):
                return
            if op == MCAP_CHUNK:
                err = self._mcap_chunk(mm, cs, ce, schemas)
                if err:
                    self.damage = Damage(o, size, err)
                    return
            elif ce > size:
                self.damage = Damage(o, size, "truncated record")
                return
            else:
                try:
                    self._mcap_plain(op, mm, cs, ce, schemas, -1)
                except (ValueError, struct.error, UnicodeDecodeError) as exc:
                    self.damage = Damage(o, size, f"corrupt record ({exc})")
                    return
            o = ce

    def _mcap_chunk(self, mm, cs: int, ce: int, schemas) -> str | None:
        size = self.size
        avail = min(ce, size)
        try:
            _, _, usize, crc = _MCAP_CHUNK.unpack_from(mm, cs)
            kind, o = _mcap_str(mm, cs + _MCAP_CHUNK.size, avail)
            (rl,) = _U64.unpack_from(mm, o)
        except (ValueError, struct.error, UnicodeDecodeError):
            return "truncated chunk header" if ce > size else "corrupt chunk header"
        rs = o + 8
        if usize > _MAX_CHUNK or rs + rl != ce:
            return "corrupt chunk header"
        cut = ce > size
        avail = min(rs + rl, size)
        n0 = len(self._index)
        if kind == "":  # records straight from the map, file offsets
            err = None
            if not cut and (rl != usize or (crc and zlib.crc32(mm[rs:avail]) != crc)):
                return "corrupt chunk (size or CRC mismatch)"
            inner = self._mcap_records(mm, rs, avail, schemas, -1)
        else:
            if self.uncompressed_only:
                raise CompressedChunks(f"{self.storage}: {kind} chunks")
            data, err = _decompress(kind, mm[rs:avail])
            if not cut and not err and (len(data) != usize or (crc and zlib.crc32(data) != crc)):
                return "corrupt chunk (size or CRC mismatch)"
            src = len(self._chunks)
            self._chunks.append((kind, rs, avail))
            inner = self._mcap_records(memoryview(data), 0, len(data), schemas, src)
        if cut or err or inner:
            what = "truncated chunk" if cut else "corrupt chunk"
            detail = "" if cut else f"; {err or inner}"
            return f"{what} ({_n(len(self._index) - n0)} read from it{detail})"
        return None

    def _mcap_records(self, buf, o: int, end: int, schemas, src: int) -> str | None:
        while o < end:
            if o + 9 > end:
                return None
            op, ln = _MCAP_REC.unpack_from(buf, o)
            if o + 9 + ln > end:
                return None
            try:
                self._mcap_plain(op, buf, o + 9, o + 9 + ln, schemas, src)
            except (ValueError, struct.error, UnicodeDecodeError) as exc:
                return str(exc)
            o += 9 + ln
        return None

    def _mcap_plain(self, op: int, buf, cs: int, ce: int, schemas, src: int) -> None:
        if op == MCAP_MESSAGE:
            cid, _, log_time, _ = _MCAP_MSG.unpack_from(buf, cs)
            if cs + _MCAP_MSG.size > ce:
                raise ValueError("message record too short")
            self._add_msg(log_time, cid, src, cs + _MCAP_MSG.size, ce)
        elif op == MCAP_SCHEMA:
            (sid,) = _U16.unpack_from(buf, cs)
            name, o = _mcap_str(buf, cs + 2, ce)
            enc, o = _mcap_str(buf, o, ce)
            (ln,) = _U32.unpack_from(buf, o)  # data: length-prefixed bytes, text for ROS 2
            if ln > ce - o - 4:
                raise ValueError("schema data overruns record")
            text = bytes(buf[o + 4:o + 4 + ln]).decode("utf-8", "replace")
            schemas[sid] = (name, enc, text)
        elif op == MCAP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", buf, cs)
            topic, o = _mcap_str(buf, cs + 4, ce)
            menc, o = _mcap_str(buf, o, ce)
            if sid not in schemas:
                raise ValueError(f"channel {topic} refers to unknown schema {sid}")
            name, senc, text = schemas[sid]
            self._add_conn(SalvageConnection(cid, topic, name, text, "idl" if senc == "ros2idl" else "msg",
                                             "ros1" if menc == "ros1" else "cdr"))
        elif op == MCAP_CHUNK:
            raise ValueError("chunk inside a chunk")
        # header, message index, attachments, metadata, statistics: nothing needed

    def _open_sqlite(self) -> sqlite3.Connection:
        """Read-only. A writer killed mid-recording leaves its committed transactions in the
        write-ahead log next to the file (``NAME.db3-wal``): then open it as a WAL database
        (sqlite rebuilds its ``-shm`` index; the database and the log are never written), else
        immutable (nothing but the file itself is looked at)."""
        path = str(self.storage.resolve())
        wal = Path(path + "-wal")
        if wal.is_file() and wal.stat().st_size > 0:
            try:
                db = sqlite3.connect("file:" + path + "?mode=ro", uri=True)
                db.execute("SELECT count(*) FROM sqlite_master").fetchone()
                return db
            except sqlite3.Error:  # e.g. a read-only directory: the log cannot be indexed
                pass
        try:
            return sqlite3.connect("file:" + path + "?mode=ro&immutable=1", uri=True)
        except sqlite3.Error as exc:
            raise SalvageError(f"{self.storage}: sqlite cannot open it: {exc}") from None

    def _scan_sqlite(self) -> None:
        db = self._db = self._open_sqlite()
        try:
            # sqlite calls a file shorter than its header's page count corrupt unless the schema
            # is "writable"; read-only + immutable, nothing is ever written.
            db.execute("PRAGMA writable_schema=ON")
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if not {"topics", "messages"} <= tables:
                raise SalvageError(f"{self.storage}: not a rosbag2 database (no topics/messages tables)")
            defs: dict[str, tuple[str, str]] = {}
            if "message_definitions" in tables:
                try:
                    for t, enc, text in db.execute(
                            "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"):
                        defs[t] = (enc, text)
                except sqlite3.Error:
                    pass
            for tid, name, msgtype, ser in db.execute("SELECT id, name, type, serialization_format FROM topics"):
                enc, text = defs.get(msgtype, ("", ""))
                self._add_conn(SalvageConnection(int(tid), name, msgtype, text or "",
                                                 "idl" if enc == "ros2idl" else "msg",
                                                 "ros1" if ser == "ros1" else "cdr"))
        except sqlite3.Error as exc:
            raise SalvageError(f"{self.storage}: sqlite cannot read its tables: {exc}") from None
        last = None
        try:
            for mid, tid, t_ns, n in db.execute("SELECT id, topic_id, timestamp, length(data) FROM messages ORDER BY id"):
                # read the blob itself: its overflow pages may be what is missing
                row = db.execute("SELECT data FROM messages WHERE id=?", (mid,)).fetchone()
                if row is None or row[0] is None or len(row[0]) != n:
                    raise sqlite3.DatabaseError(f"message {mid} unreadable")
                self._add_msg(int(t_ns), int(tid), -2, int(mid), int(n))
                last = mid
        except sqlite3.Error as exc:
            after = "before the first message" if last is None else f"after message id {last}"
            self.damage = Damage(-1, self.size, f"sqlite: {exc} ({after})")

    # ------------------------------------------------------------------------------ reading
    @property
    def start_time(self) -> int:
        return self._index[0][0] if self._index else 0

    @property
    def end_time(self) -> int:
        return max(e[0] for e in self._index) + 1 if self._index else 0

    def counts(self) -> dict[int, int]:
        """Messages per connection id."""
        out: dict[int, int] = {}
        for e in self._index:
            out[e[2]] = out.get(e[2], 0) + 1
        return out

    def count(self, connections) -> int:
        ids = {c.id for c in connections}
        return sum(1 for e in self._index if e[2] in ids)

    def _chunk(self, src: int):
        if self._cache is not None and self._cache[0] == src:
            return self._cache[1]
        kind, s, e = self._chunks[src]
        data, _ = _decompress(kind, self._mv[s:e])
        self._cache = (src, data)
        return data

    def messages(self, connections=None, start: int | None = None, stop: int | None = None
                 ) -> Iterator[tuple[SalvageConnection, int, memoryview | bytes]]:
        ids = None if connections is None else {c.id for c in connections}
        for t_ns, _, cid, src, s, e in self._index:
            if (ids is not None and cid not in ids) or (start is not None and t_ns < start) \
                    or (stop is not None and t_ns >= stop):
                continue
            if src == -2:
                (raw,) = self._db.execute("SELECT data FROM messages WHERE id=?", (s,)).fetchone()
            elif src == -1:
                raw = self._mv[s:e]
            else:
                raw = memoryview(self._chunk(src))[s:e]
            yield self._conn_by_id[cid], t_ns, raw

    def deserialize(self, raw, msgtype: str):
        conn = next((c for c in self.connections if c.msgtype == msgtype), None)
        ts = self._store(conn, msgtype)
        if (conn.encoding if conn else ("ros1" if self.format == "ros1" else "cdr")) == "ros1":
            return ts.deserialize_ros1(raw, msgtype)
        return ts.deserialize_cdr(raw, msgtype)

    def _store(self, conn: SalvageConnection | None, msgtype: str):
        ts = self._stores.get(msgtype)
        if ts is not None:
            return ts
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        if conn is not None and conn.msgdef.strip():
            try:
                types = (get_types_from_idl(conn.msgdef) if conn.defformat == "idl"
                         else get_types_from_msg(conn.msgdef, msgtype))
                ts = get_typestore(Stores.EMPTY)
                ts.register(types)
                if msgtype not in ts.types:
                    ts = None
            except Exception:  # an unparsable embedded definition: use the default store
                ts = None
        if ts is None:
            ts = get_typestore(Stores.ROS1_NOETIC if self.format == "ros1" else Stores.ROS2_HUMBLE)
        self._stores[msgtype] = ts
        return ts

    def close(self) -> None:
        self._cache = None
        mv, self._mv = getattr(self, "_mv", None), None
        if mv is not None:
            try:
                mv.release()
            except BufferError:
                pass
        for name in ("_mm", "_fh", "_db"):
            obj = getattr(self, name, None)
            setattr(self, name, None)
            if obj is not None:
                try:
                    obj.close()
                except (BufferError, OSError, sqlite3.Error):
                    pass  # memoryviews handed out still reference the map; it closes with them
