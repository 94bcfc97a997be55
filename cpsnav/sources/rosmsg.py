"""Depth, camera-info, odometry, twist and string messages <-> cpsnav values, for rosbags.

Shared by the bag replay source (:mod:`cpsnav.sources.bag`) and the recorder
(:mod:`cpsnav.record`). Conventions follow REP 118: ``16UC1`` is millimetres with 0 = no data,
``32FC1`` is metres with NaN (or +-Inf, REP 117) = no data. ``compressedDepth`` is
image_transport's format: a 12-byte ConfigHeader followed by a PNG.
"""

from __future__ import annotations

import math
import struct
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cpsnav.depth import Intrinsics
from cpsnav.errors import BagError

__all__ = [
    "IMAGE", "COMPRESSED", "CAMERA_INFO", "ODOMETRY", "TWIST", "STRING",
    "typestore_for", "stamp_to_ns", "ns_to_s", "header_ns", "RawImage", "parse_image", "DepthDecoder", "decode_image", "decode_compressed_depth",
    "encode_depth", "encode_camera_info", "intrinsics_from_camera_info", "encode_odometry",
    "decode_odometry", "encode_twist", "encode_string", "resolve_bag_path",
]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
STRING = "std_msgs/msg/String"

_COMPRESSED_DEPTH_HEADER = 12  # int32 format + float32 depthParam[2]


def typestore_for(ros1: bool):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def stamp_to_ns(stamp_s: float) -> int:
    if not math.isfinite(stamp_s) or stamp_s < 0:
        raise ValueError(f"stamp {stamp_s!r} s: bag stamps must be finite and >= 0")
    return int(round(stamp_s * 1e9))


def ns_to_s(ns: int) -> float:
    return ns / 1e9


def _time(ts, ns: int):
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ts, ns: int, frame_id: str, seq: int = 0):
    H = ts.types["std_msgs/msg/Header"]
    if "seq" in H.__dataclass_fields__:
        return H(seq=seq & 0xFFFFFFFF, stamp=_time(ts, ns), frame_id=frame_id)
    return H(stamp=_time(ts, ns), frame_id=frame_id)


def header_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


# ---------------------------------------------------------------------------------------- depth

_U32 = struct.Struct("<I")
_II = struct.Struct("<II")


class RawImage(NamedTuple):
    """The fields of a serialised sensor_msgs/Image, located without a full deserialisation."""

    stamp_ns: int
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def parse_image(raw, ros1: bool) -> RawImage | None:
    """Locate the fields of a serialised sensor_msgs/Image (ROS1 or little-endian CDR) without
    copying the pixel data. Returns None when the bytes do not look like one (the caller then
    falls back to rosbags' deserialiser, which gives the precise error)."""
    mv = memoryview(raw).cast("B")
    n = len(mv)
    try:
        if ros1:
            o = 4  # seq
            sec, nsec = _II.unpack_from(mv, o)
            o += 8
            (ln,) = _U32.unpack_from(mv, o)
            o += 4 + ln
            h, w = _II.unpack_from(mv, o)
            o += 8
            (ln,) = _U32.unpack_from(mv, o)
            enc = bytes(mv[o + 4:o + 4 + ln]).decode("ascii")
            o += 4 + ln
            big = mv[o]
            o += 1
            (step,) = _U32.unpack_from(mv, o)
            o += 4
        else:
            if n < 4 or mv[1] != 1:  # encapsulation: CDR little-endian only
                return None
            b = 4  # CDR alignment is relative to the end of the encapsulation header
            o = b
            sec, nsec = _II.unpack_from(mv, o)
            o += 8
            (ln,) = _U32.unpack_from(mv, o)
            o += 4 + ln
            o += (-(o - b)) % 4
            h, w = _II.unpack_from(mv, o)
            o += 8
            (ln,) = _U32.unpack_from(mv, o)
            enc = bytes(mv[o + 4:o + 4 + ln]).rstrip(b"\0").decode("ascii")
            o += 4 + ln
            big = mv[o]
            o += 1
            o += (-(o - b)) % 4
            (step,) = _U32.unpack_from(mv, o)
            o += 4
        (ln,) = _U32.unpack_from(mv, o)
        o += 4
        if o + ln > n:
            return None
    except (struct.error, IndexError, UnicodeDecodeError):
        return None
    return RawImage(sec * 1_000_000_000 + nsec, h, w, enc, big, step, mv[o:o + ln])


_MM = np.float32(0.001)  # 16UC1 millimetres -> metres, exactly as cpsnav.depthconv.mm_to_m
_NAN = (float("nan"),) * 4  # a cv2 scalar


class DepthDecoder:
    """Decodes depth messages into float32 metres (NaN = no data), bit-identical to
    :func:`cpsnav.depthconv.mm_to_m` for 16UC1, with scratch buffers kept between frames.

    Output arrays are never shared with anyone: each frame gets an array that nobody else holds.
    Arrays of earlier frames are recycled only once the caller has dropped every reference to
    them (CPython reference count), which saves the page faults of a fresh 1.2 MB allocation per
    frame without any frame's data changing under its owner. ``reuse=True`` opts in to one
    output array overwritten by every frame (fastest; copy what you keep)."""

    POOL = 3

    def __init__(self, reuse: bool = False) -> None:
        self.reuse = reuse
        self._pool: list[np.ndarray] = []
        self._mask: np.ndarray | None = None

    # ------------------------------------------------------------------------------ buffers
    def _out(self, h: int, w: int) -> np.ndarray:
        pool = self._pool
        if self.reuse and pool and pool[0].shape == (h, w):
            return pool[0]
        for a in pool:
            # refs: the pool list, the loop variable and getrefcount's argument -> 3 = nobody else
            if a.shape == (h, w) and sys.getrefcount(a) <= 3:
                return a
        out = np.empty((h, w), np.float32)
        if self.reuse:
            self._pool = [out]
        else:
            pool.append(out)
            if len(pool) > self.POOL:
                del pool[0]
        return out

    def _scratch(self, h: int, w: int) -> np.ndarray:
        if self._mask is None or self._mask.shape != (h, w):
            self._mask = np.empty((h, w), np.uint8)
        return self._mask

    def mm_to_m(self, raw: np.ndarray) -> np.ndarray:
        """uint16 mm [H, W] (native order) -> float32 m, NaN where raw == 0: one fused
        cast-and-scale pass (float32(raw) * float32(0.001), as mm_to_m), then NaN added where
        raw == 0 (x + NaN = NaN; cv2's masked add touches only those pixels)."""
        import cv2

        h, w = raw.shape
        out = self._out(h, w)
        np.multiply(raw, _MM, out=out)
        if raw.flags.c_contiguous and raw.flags.aligned:
            mask = self._scratch(h, w)
            cv2.compare(raw, 0, cv2.CMP_EQ, dst=mask)
            cv2.add(out, _NAN, dst=out, mask=mask)
        else:
            out[raw == 0] = np.nan
        return out

    # ------------------------------------------------------------------------------ images
    def image(self, msg, topic: str = "") -> np.ndarray:
        """sensor_msgs/Image (16UC1 mm / 32FC1 m) -> float32 metres [H, W], NaN = no data.
        ``msg`` is a deserialised message or a :class:`RawImage`; the result never aliases it."""
        enc = msg.encoding.lower()
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        if enc in ("16uc1", "mono16"):
            dtype, size = np.dtype("<u2"), 2
        elif enc == "32fc1":
            dtype, size = np.dtype("<f4"), 4
        else:
            raise BagError(f"{topic or 'image'}: unsupported depth encoding {msg.encoding!r} "
                           f"(need 16UC1, 32FC1 or compressedDepth)")
        data = msg.data
        if h <= 0 or w <= 0 or step < w * size or step % size or len(data) < step * h:
            raise BagError(f"{topic or 'image'}: image {w}x{h} step {step} does not fit its {len(data)} data bytes")
        if msg.is_bigendian:
            dtype = dtype.newbyteorder(">")
        src = np.frombuffer(data, dtype, count=step // size * h).reshape(h, step // size)
        if step != w * size:
            src = src[:, :w]
        if msg.is_bigendian:
            src = src.astype(dtype.newbyteorder("<"))
        if size == 2:
            return self.mm_to_m(src)
        out = self._out(h, w)
        np.copyto(out, src)
        if np.isinf(out).any():
            out[np.isinf(out)] = np.nan
        return out

    def compressed(self, msg, topic: str = "") -> np.ndarray:
        """sensor_msgs/CompressedImage in image_transport's ``compressedDepth`` format -> metres.

        16UC1 payloads are a 12-byte ConfigHeader followed by a 16-bit PNG of millimetres (bit-exact).
        32FC1 payloads hold quantised inverse depth: depth = depthQuantA / (v - depthQuantB), 0 = none.
        """
        import cv2

        fmt = str(msg.format)
        if "compresseddepth" not in fmt.lower().replace(" ", ""):
            raise BagError(f"{topic or 'image'}: compressed format {fmt!r} is not compressedDepth")
        data = msg.data
        if len(data) <= _COMPRESSED_DEPTH_HEADER:
            raise BagError(f"{topic or 'image'}: compressedDepth payload too short ({len(data)} bytes)")
        png = np.frombuffer(data, np.uint8)[_COMPRESSED_DEPTH_HEADER:]
        img = cv2.imdecode(png, cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 2 or img.dtype != np.uint16:
            raise BagError(f"{topic or 'image'}: compressedDepth payload is not a 16-bit PNG")
        if fmt.lower().startswith("32fc1"):
            qa, qb = np.frombuffer(bytes(data[4:12]), "<f4")
            v = img.astype(np.float32)
            with np.errstate(divide="ignore", invalid="ignore"):
                out = np.float32(qa) / (v - np.float32(qb))
            out[img == 0] = np.nan
            return out.astype(np.float32, copy=False)
        return self.mm_to_m(img)


def decode_image(msg, topic: str = "") -> np.ndarray:
    """sensor_msgs/Image (16UC1 mm / 32FC1 m) -> float32 metres [H, W], NaN = no data.
    ``msg`` is a deserialised message or a :class:`RawImage`. The result never aliases the bag."""
    return DepthDecoder().image(msg, topic)


def decode_compressed_depth(msg, topic: str = "") -> np.ndarray:
    """sensor_msgs/CompressedImage (``compressedDepth``) -> float32 metres; see
    :meth:`DepthDecoder.compressed`."""
    return DepthDecoder().compressed(msg, topic)


def encode_depth(ts, depth_m: np.ndarray, ns: int, *, encoding: str = "32FC1",
                 frame_id: str = "camera_depth_optical_frame", seq: int = 0):
    """float32 metres -> sensor_msgs/Image. 16UC1 rounds to whole millimetres (NaN -> 0)."""
    h, w = depth_m.shape
    if encoding == "32FC1":
        arr = np.ascontiguousarray(depth_m, dtype="<f4")
        step = 4 * w
    elif encoding == "16UC1":
        with np.errstate(invalid="ignore"):
            mm = np.rint(np.nan_to_num(depth_m, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0)
        arr = np.clip(mm, 0, 65535).astype("<u2")
        step = 2 * w
    else:
        raise ValueError(f"depth encoding {encoding!r}: use 32FC1 or 16UC1")
    return ts.types[IMAGE](
        header=_header(ts, ns, frame_id, seq), height=h, width=w, encoding=encoding,
        is_bigendian=0, step=step, data=arr.reshape(-1).view(np.uint8),
    )


def encode_camera_info(ts, intr: Intrinsics, ns: int, *, frame_id: str = "camera_depth_optical_frame",
                       seq: int = 0):
    CI = ts.types[CAMERA_INFO]
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    k = np.array([intr.fx, 0, intr.cx, 0, intr.fy, intr.cy, 0, 0, 1], np.float64)
    r = np.array([1, 0, 0, 0, 1, 0, 0, 0, 1], np.float64)
    p = np.array([intr.fx, 0, intr.cx, 0, 0, intr.fy, intr.cy, 0, 0, 0, 1, 0], np.float64)
    d = np.zeros(5, np.float64)
    upper = "K" in CI.__dataclass_fields__
    names = ("D", "K", "R", "P") if upper else ("d", "k", "r", "p")
    kw = dict(zip(names, (d, k, r, p)))
    return CI(header=_header(ts, ns, frame_id, seq), height=intr.height, width=intr.width,
              distortion_model="plumb_bob", binning_x=0, binning_y=0, roi=roi, **kw)


def intrinsics_from_camera_info(msg) -> Intrinsics | None:
    k = getattr(msg, "K", None)
    if k is None:
        k = getattr(msg, "k", None)
    if k is None or len(k) != 9 or not (k[0] > 0 and k[4] > 0) or msg.width <= 0 or msg.height <= 0:
        return None
    return Intrinsics(float(k[0]), float(k[4]), float(k[2]), float(k[5]), int(msg.width), int(msg.height))


# ------------------------------------------------------------------------------ odometry, twist

def _vec3(ts, x=0.0, y=0.0, z=0.0):
    return ts.types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


def _twist(ts, v: float, omega: float):
    return ts.types[TWIST](linear=_vec3(ts, v), angular=_vec3(ts, 0.0, 0.0, omega))


def encode_odometry(ts, ns: int, x_m: float, y_m: float, theta_rad: float, v_mps: float,
                    omega_radps: float, *, frame_id: str = "odom", child_frame_id: str = "base_link",
                    seq: int = 0):
    t = ts.types
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=float(x_m), y=float(y_m), z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta_rad / 2),
                                                     w=math.cos(theta_rad / 2)),
    )
    cov = np.zeros(36, np.float64)
    return t[ODOMETRY](
        header=_header(ts, ns, frame_id, seq), child_frame_id=child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=_twist(ts, v_mps, omega_radps), covariance=cov.copy()),
    )


def decode_odometry(msg) -> tuple[float, float, float, float, float]:
    """-> (x_m, y_m, theta_rad, v_mps, omega_radps); theta from the yaw of the quaternion."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    tw = msg.twist.twist
    return float(p.x), float(p.y), yaw, float(tw.linear.x), float(tw.angular.z)


def encode_twist(ts, v_mps: float, omega_radps: float):
    return _twist(ts, v_mps, omega_radps)


def encode_string(ts, text: str):
    return ts.types[STRING](data=text)


# ---------------------------------------------------------------------------------------- paths

def resolve_bag_path(path: str | Path) -> Path:
    """The path to hand to rosbags' AnyReader. ``run.mcap`` / ``run.db3`` that the recorder
    wrote as the ROS2 bag directory ``run/`` resolve to that directory."""
    p = Path(path).expanduser()
    if p.exists():
        return p
    if p.suffix in (".mcap", ".db3"):
        d = p.with_suffix("")
        if (d / p.name).exists():
            return d
    raise BagError(f"{p}: no such bag file or directory")
