"""ROS 1 message builders (genpy classes from Debian's message packages) for cpsnav's nodes."""

from __future__ import annotations

import math
import struct

import numpy as np

__all__ = ["odometry", "tf", "bumpers", "sonar_points", "sonar_ranges", "point_cloud", "point_cloud2", "depth_image",
           "twist", "quaternion_z"]


def quaternion_z(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``theta`` about +z."""
    return 0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0)


def _header(stamp, frame_id: str):
    from std_msgs.msg import Header

    return Header(stamp=stamp, frame_id=frame_id)


def _cov(diag) -> list[float]:
    c = [0.0] * 36
    for i, d in enumerate(diag):
        c[7 * i] = float(d)
    return c


def odometry(od, stamp, odom_frame: str, base_frame: str, cov_diag):
    """nav_msgs/Odometry from a :class:`p2os.Odometry` (pose in ``odom_frame``, twist in base)."""
    from nav_msgs.msg import Odometry

    m = Odometry(header=_header(stamp, odom_frame), child_frame_id=base_frame)
    m.pose.pose.position.x = float(od.x_m)
    m.pose.pose.position.y = float(od.y_m)
    q = quaternion_z(float(od.theta_rad))
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    m.pose.covariance = _cov(cov_diag)
    m.twist.twist.linear.x = float(od.v_mps)
    m.twist.twist.angular.z = float(od.omega_radps)
    m.twist.covariance = _cov(cov_diag)
    return m


def tf(od, stamp, odom_frame: str, base_frame: str):
    """tf2_msgs/TFMessage with the one transform ``odom_frame`` -> ``base_frame``."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    t = TransformStamped(header=_header(stamp, odom_frame), child_frame_id=base_frame)
    t.transform.translation.x = float(od.x_m)
    t.transform.translation.y = float(od.y_m)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = quaternion_z(float(od.theta_rad))
    return TFMessage(transforms=[t])


def bumpers(front: list[int], rear: list[int]):
    """std_msgs/UInt8MultiArray: layout dims ``front`` then ``rear``, 1 = pressed."""
    from std_msgs.msg import MultiArrayDimension, MultiArrayLayout, UInt8MultiArray

    dims = [MultiArrayDimension(label="front", size=len(front), stride=len(front) + len(rear)),
            MultiArrayDimension(label="rear", size=len(rear), stride=len(rear))]
    return UInt8MultiArray(layout=MultiArrayLayout(dim=dims, data_offset=0), data=bytes(front + rear))


def sonar_points(ranges: dict[int, float], layout) -> list[tuple[float, float, float]]:
    """Echo points (base frame, metres) of the newest range of every transducer, by index."""
    pts = []
    for idx in sorted(ranges):
        if not 0 <= idx < len(layout):
            continue
        sx, sy, sh = layout[idx]
        a = math.radians(sh)
        r = float(ranges[idx])
        pts.append((sx / 1000.0 + r * math.cos(a), sy / 1000.0 + r * math.sin(a), 0.0))
    return pts


def sonar_ranges(points, layout, tol_m: float = 0.005) -> list[tuple[int, float]]:
    """The inverse of :func:`sonar_points`: ``(index, range_m)`` of echo points ``(x, y, ...)`` in
    the base frame (RosAria's ``sonar`` cloud, which carries no transducer numbers). A point
    belongs to the transducer on whose axis it lies (within ``tol_m``, ahead of the transducer);
    the range is its distance along that axis. Points on no axis, or on two, are left out."""
    geo = [(sx / 1000.0, sy / 1000.0, math.cos(math.radians(sh)), math.sin(math.radians(sh))) for sx, sy, sh in layout]
    out = []
    for p in points:
        px, py = float(p[0]), float(p[1])
        hits = []
        for idx, (sx, sy, c, s) in enumerate(geo):
            dx, dy = px - sx, py - sy
            along, across = dx * c + dy * s, -dx * s + dy * c
            if along >= -tol_m and abs(across) <= tol_m:
                hits.append((idx, max(0.0, along)))
        if len(hits) == 1:
            out.append(hits[0])
    return out


def point_cloud(pts, stamp, frame: str):
    from geometry_msgs.msg import Point32
    from sensor_msgs.msg import PointCloud

    return PointCloud(header=_header(stamp, frame), points=[Point32(x=x, y=y, z=z) for x, y, z in pts])


def point_cloud2(pts, stamp, frame: str):
    from sensor_msgs.msg import PointCloud2, PointField

    fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyz")]
    data = b"".join(struct.pack("<fff", *p) for p in pts)
    return PointCloud2(header=_header(stamp, frame), height=1, width=len(pts), fields=fields,
                       is_bigendian=False, point_step=12, row_step=12 * len(pts), data=data, is_dense=True)


def depth_image(frame, stamp, encoding: str = "16UC1", frame_id: str = "camera_depth_optical_frame"):
    """(sensor_msgs/Image, sensor_msgs/CameraInfo) for a :class:`cpsnav.depth.DepthFrame`
    (REP 118: 16UC1 millimetres with 0 = no data, or 32FC1 metres with NaN = no data)."""
    from sensor_msgs.msg import CameraInfo, Image

    d = frame.depth_m
    h, w = d.shape
    if encoding == "16UC1":
        mm = np.where(np.isfinite(d), np.clip(np.round(d * 1000.0), 0, 65535), 0).astype("<u2")
        data, step = mm.tobytes(), 2 * w
    else:
        data, step = np.ascontiguousarray(d, dtype="<f4").tobytes(), 4 * w
    img = Image(header=_header(stamp, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0,
                step=step, data=data)
    k = frame.intrinsics
    info = CameraInfo(header=_header(stamp, frame_id), height=h, width=w, distortion_model="plumb_bob",
                      D=[0.0] * 5, K=[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                      R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                      P=[k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    img.header.seq = info.header.seq = int(frame.seq)
    return img, info


def twist(v: float, w: float):
    from geometry_msgs.msg import Twist

    m = Twist()
    m.linear.x = float(v)
    m.angular.z = float(w)
    return m
