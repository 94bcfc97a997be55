"""The paper's cyber-physical split as ROS 1 nodes: sensor (depth -> guidance), controller (SMC ->
``cmd_vel``), robot (the RosAria node, :mod:`cpsnav.ros.rosaria`).

Topics (all real TCPROS):

- sensor -> controller: ``/camera/depth/image`` (sensor_msgs/Image 32FC1 metres, exact) with
  ``/camera/depth/camera_info``, and ``/cpsnav/guidance`` (std_msgs/String: one JSON object,
  ``{"seq", "stamp_ns", "output": GuidanceOutput fields}``) for every frame; the controller pairs
  them by stamp (rospy renumbers ``header.seq``; the image also feeds the robust mode's
  collision guard), plus
  ``/cpsnav/cmd_desired`` (geometry_msgs/TwistStamped, (v_d, w_d), for tools and bags);
- robot -> controller: ``/RosAria/pose`` (nav_msgs/Odometry) and ``/RosAria/sonar``
  (sensor_msgs/PointCloud: the newest echo of every transducer, stamped like the pose it was
  published with; for the robust mode's collision guard, through :class:`SonarGate`);
- controller -> robot: ``/RosAria/cmd_vel`` (geometry_msgs/Twist), and
  ``/cpsnav/cmd_trace`` (TwistStamped: the command with the stamp and seq of the depth frame
  that produced it, for the end-to-end latency);
- robot: ``/RosAria/cmd_wire`` (TwistStamped: every command as written to the robot's port,
  stamped at the write);
- controller: the loop's own records, exactly as ``cpsnav run --record`` writes them
  (:class:`cpsnav.runtime.RecordingSink` through :class:`RosRecorder`): ``/cpsnav/diagnostics``
  (std_msgs/String, one JSON tick record per tick), ``/cpsnav/config`` and ``/cpsnav/run``
  (latched String: the config and run records) and ``/cpsnav/ground`` (latched Image 32FC1: the
  ground model). With the sensor's ``/camera/depth/image`` + ``camera_info`` these make a
  ``rosbag record`` of the split replayable by ``cpsnav replay`` (:data:`REPLAY_TOPICS`).

The controller runs the very :class:`cpsnav.loop.Loop` of ``cpsnav run`` / ``sim --realtime``,
with its guidance replaced by the packets that arrived from the sensor node; so the loop's
Gilbert-Elliott channels (``--loss-sensor``, ``--loss-cmd``, config ``channels``) act exactly at
the node boundaries: a lost sensor packet never reaches the controller's loop, a lost command
packet never becomes a ``cmd_vel`` (hold: the robot's lease runs on; zero: a zero ``cmd_vel``).
All stamps are ROS time (wall clock), so ages are comparable across the three processes.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics

__all__ = ["GUIDANCE_TOPIC", "DEPTH_TOPIC", "SensorNode", "RemoteGuidance", "GuidedFrame", "RosRobot",
           "GuidedFrameSource", "TracingLoop", "RosRecorder", "REPLAY_TOPICS", "SonarGate"]

GUIDANCE_TOPIC = "/cpsnav/guidance"
DEPTH_TOPIC = "/camera/depth/image"
INFO_TOPIC = "/camera/depth/camera_info"
DESIRED_TOPIC = "/cpsnav/cmd_desired"
TRACE_TOPIC = "/cpsnav/cmd_trace"
DIAG_TOPIC = "/cpsnav/diagnostics"
CONFIG_TOPIC = "/cpsnav/config"
RUN_TOPIC = "/cpsnav/run"
GROUND_TOPIC = "/cpsnav/ground"
#: what ``rosbag record`` needs for ``cpsnav replay`` of a split run (docs/ros.md)
REPLAY_TOPICS = (DEPTH_TOPIC, INFO_TOPIC, DIAG_TOPIC, CONFIG_TOPIC, RUN_TOPIC, GROUND_TOPIC)


# ------------------------------------------------------------------------------- sensor node
class SensorNode:
    """Reads ``source`` (any depth source), runs ``guidance`` on every frame and publishes the
    frame and guidance's output. Frames are stamped with ROS time at publication."""

    def __init__(self, rospy, source, guidance) -> None:
        from geometry_msgs.msg import TwistStamped
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String

        self.rospy = rospy
        self.source = source
        self.guidance = guidance
        self.pub_img = rospy.Publisher(DEPTH_TOPIC, Image, queue_size=2, tcp_nodelay=True)
        self.pub_info = rospy.Publisher(INFO_TOPIC, CameraInfo, queue_size=2, tcp_nodelay=True)
        self.pub_g = rospy.Publisher(GUIDANCE_TOPIC, String, queue_size=5, tcp_nodelay=True)
        self.pub_d = rospy.Publisher(DESIRED_TOPIC, TwistStamped, queue_size=5, tcp_nodelay=True)
        self.frames = 0

    def _reader(self) -> None:
        """Source thread: render/read the next frame while the main thread runs guidance on the
        previous one (numpy releases the GIL: the two overlap on two cores, as in ``cpsnav run``).
        Keeps only the newest frame."""
        try:
            while not self._done.is_set():
                f = self.source.read()
                with self._cond:
                    self._frame = f
                    self._cond.notify_all()
                if f is None:
                    return
        except BaseException as exc:  # reported by the main thread
            with self._cond:
                self._error = exc
                self._cond.notify_all()

    def spin(self) -> int:
        import time

        from geometry_msgs.msg import TwistStamped
        from std_msgs.msg import String

        from cpsnav.ros import msgs

        rospy = self.rospy
        self._cond = threading.Condition()
        self._frame = None
        self._error = None
        self._done = threading.Event()
        reader = threading.Thread(target=self._reader, name="cpsnav-sensor-source", daemon=True)
        t_work = 0.0
        t0 = time.perf_counter()
        reader.start()
        try:
            while not rospy.is_shutdown():
                with self._cond:
                    while self._frame is None and self._error is None and reader.is_alive():
                        self._cond.wait(0.1)
                        if rospy.is_shutdown():
                            return 0
                    if self._error is not None:
                        raise self._error
                    frame, self._frame = self._frame, None
                if frame is None:
                    return 0
                tb = time.perf_counter()
                stamp = rospy.Time.now()
                g = self.guidance.step(frame)
                img, info = msgs.depth_image(frame, stamp, "32FC1")
                self.pub_img.publish(img)
                self.pub_info.publish(info)
                out = g.to_dict() if hasattr(g, "to_dict") else dict(vars(g))
                self.pub_g.publish(String(data=json.dumps({"seq": int(frame.seq), "stamp_ns": stamp.to_nsec(),
                                                           "output": out})))
                d = TwistStamped()
                d.header.stamp, d.header.seq = stamp, int(frame.seq)
                d.twist.linear.x, d.twist.angular.z = float(g.v_d_mps), float(g.omega_d_radps)
                self.pub_d.publish(d)
                self.frames += 1
                t_work += time.perf_counter() - tb
        finally:
            self._done.set()
            self.source.close()
            el = time.perf_counter() - t0
            if self.frames:
                rospy.loginfo(f"sensor: {self.frames} frames in {el:.1f} s ({self.frames / el:.1f} Hz); "
                              f"guidance + publishing {1e3 * t_work / self.frames:.1f} ms per frame")
        return 0


# ------------------------------------------------------------------------------- controller
@dataclass(frozen=True)
class GuidedFrame:
    """A depth frame that arrived at the controller with the sensor's guidance output for it."""

    stamp_s: float
    depth_m: np.ndarray
    intrinsics: Intrinsics
    seq: int
    output: Any
    host_stamp_s: float | None = None


class RemoteGuidance:
    """Stands in for :class:`cpsnav.guidance.Guidance` in the controller's loop: ``step`` returns
    the output the sensor node computed; ``params`` / ``react_range_m`` / ``ground`` are those of
    the same configuration (``local``, never stepped)."""

    def __init__(self, local) -> None:
        self.local = local
        self.params = local.params

    @property
    def react_range_m(self) -> float:
        return self.local.react_range_m

    @property
    def ground(self):
        return getattr(self.local, "ground", None)

    def step(self, frame: GuidedFrame):
        return frame.output


def _output(d: dict):
    try:
        from cpsnav.guidance import GuidanceOutput

        return GuidanceOutput(**d)
    except TypeError:     # a sensor of another version: keep what the loop reads
        return SimpleNamespace(**d)


def _image_depth(img) -> np.ndarray:
    h, w = int(img.height), int(img.width)
    if img.encoding == "32FC1":
        d = np.frombuffer(img.data, dtype="<f4" if not img.is_bigendian else ">f4").reshape(h, w)
        return np.array(d, dtype=np.float32)
    if img.encoding in ("16UC1", "mono16"):
        mm = np.frombuffer(img.data, dtype="<u2" if not img.is_bigendian else ">u2").reshape(h, w)
        out = mm.astype(np.float32) / 1000.0
        out[mm == 0] = np.nan
        return out
    raise ValueError(f"depth encoding {img.encoding!r} not supported (16UC1, 32FC1)")


class GuidedFrameSource:
    """A depth source for the controller's loop: pairs ``/camera/depth/image`` and
    ``/cpsnav/guidance`` by stamp and hands out the newest complete pair (``read`` blocks)."""

    def __init__(self, rospy, intrinsics: Intrinsics | None = None) -> None:
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String

        self.rospy = rospy
        self._cond = threading.Condition()
        self._imgs: dict[int, Any] = {}
        self._outs: dict[int, Any] = {}
        self._ready: GuidedFrame | None = None
        self._closed = False
        self.intrinsics = intrinsics
        self.pairs = 0
        self._subs = [rospy.Subscriber(DEPTH_TOPIC, Image, self._on_img, queue_size=2, tcp_nodelay=True,
                                       buff_size=2 ** 24),
                      rospy.Subscriber(INFO_TOPIC, CameraInfo, self._on_info, queue_size=2),
                      rospy.Subscriber(GUIDANCE_TOPIC, String, self._on_g, queue_size=5, tcp_nodelay=True)]

    def _on_info(self, ci) -> None:
        if self.intrinsics is None:
            self.intrinsics = Intrinsics(fx=ci.K[0], fy=ci.K[4], cx=ci.K[2], cy=ci.K[5], width=ci.width, height=ci.height)

    def _on_img(self, img) -> None:
        with self._cond:
            key = img.header.stamp.to_nsec()
            self._imgs[key] = img
            self._pair(key)

    def _on_g(self, msg) -> None:
        d = json.loads(msg.data)
        with self._cond:
            key = int(d["stamp_ns"])
            self._outs[key] = d
            self._pair(key)

    def _pair(self, key: int) -> None:
        img, d = self._imgs.get(key), self._outs.get(key)
        if img is None or d is None or self.intrinsics is None:
            return
        for k in [k for k in self._imgs if k <= key]:    # older unpaired halves: lost, drop them
            del self._imgs[k]
        for k in [k for k in self._outs if k <= key]:
            del self._outs[k]
        self._ready = GuidedFrame(stamp_s=key * 1e-9, depth_m=_image_depth(img),
                                  intrinsics=self.intrinsics, seq=int(d["seq"]), output=_output(d["output"]),
                                  host_stamp_s=self.rospy.get_time())
        self.pairs += 1
        self._cond.notify_all()

    def wait_pair(self, timeout_s: float) -> bool:
        """Wait until at least one frame has been paired (without taking it)."""
        with self._cond:
            return self._cond.wait_for(lambda: self.pairs > 0 or self._closed, timeout_s)

    def peek(self) -> GuidedFrame | None:
        """The newest complete pair, without taking it (None if there is none now)."""
        with self._cond:
            return self._ready

    def read(self) -> GuidedFrame | None:
        with self._cond:
            while self._ready is None and not self._closed and not self.rospy.is_shutdown():
                self._cond.wait(0.1)
            f, self._ready = self._ready, None
            return f

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for s in self._subs:
            s.unregister()


class TracingLoop:
    """The loop, telling ``robot`` which depth frame (if any) each tick consumed, so that every
    command can be traced back to its frame (``/cpsnav/cmd_trace``)."""

    def __init__(self, loop, robot: "RosRobot") -> None:
        self._loop = loop
        self._robot = robot

    def __getattr__(self, name):
        return getattr(self._loop, name)

    def tick(self, now, frame=None, odometry=None):
        self._robot.source_frame = None if frame is None else (float(frame.stamp_s), int(frame.seq))
        return self._loop.tick(now, frame, odometry)


class SonarGate:
    """Which readings of a sonar snapshot are new. RosAria's ``sonar`` cloud repeats every
    transducer's newest range on every cycle, with one stamp and no time per reading, while the
    guard must place each echo at the pose it was heard from (a repeated old reading taken again
    at the current pose would be misplaced by the distance driven since). A reading is passed on
    when its range changed (a real echo changes by millimetres as the robot moves), or when an
    unchanged range is what a new echo would say: the robot has turned no more than
    ``turned_rad`` and moved no more than ``moved_m`` along the transducer's axis (``layout``,
    the robot model's ``sonar_layout``; without it, in any direction) since that range was first
    heard (so slow driving cannot carry a stale range along in steps under ``moved_m``). So an obstacle beside a standing robot, or a wall beside one driving along
    it, stays in the guard. A repeated range otherwise is held back, and the guard lets its
    point lapse after ``safety.sonar_max_age_s``. Pure: readings and poses in, readings out."""

    def __init__(self, layout=(), moved_m: float = 0.01, turned_rad: float = math.radians(1.0),
                 same_m: float = 0.0005):
        self.moved_m, self.turned_rad, self.same_m = float(moved_m), float(turned_rad), float(same_m)
        self._heading = tuple(math.radians(h) for _, _, h in layout)          # transducer axis, robot frame
        self._last: dict[int, tuple[float, float, float, float]] = {}     # idx -> (range, x, y, theta) passed on
        self.held = 0                                                     # readings held back, in all

    def _moved(self, idx: int, last, x: float, y: float) -> float:
        dx, dy = x - last[1], y - last[2]
        if not 0 <= idx < len(self._heading):
            return math.hypot(dx, dy)
        a = last[3] + self._heading[idx]
        return abs(dx * math.cos(a) + dy * math.sin(a))

    def take(self, readings, pose: tuple[float, float, float]) -> list[tuple[int, float]]:
        x, y, th = (float(v) for v in pose)
        out = []
        for idx, rng in readings:
            idx, rng = int(idx), float(rng)
            last = self._last.get(idx)
            if last is not None and abs(rng - last[0]) <= self.same_m:
                if (self._moved(idx, last, x, y) > self.moved_m
                        or abs((th - last[3] + math.pi) % (2.0 * math.pi) - math.pi) > self.turned_rad):
                    self.held += 1
                    continue
            else:   # a new range: measured from here (a repeat is judged against the pose it was first heard at)
                self._last[idx] = (rng, x, y, th)
            out.append((idx, rng))
        return out


class RosRobot:
    """What the real-time loop needs of a robot (``odometry``, ``command``, ``stop``), over ROS:
    odometry from ``pose_topic``, commands as ``cmd_vel`` Twists. The trace of every command
    (stamped with the depth frame it came from) goes to ``/cpsnav/cmd_trace``.

    With ``sonar_layout`` (the robot model's table) and a ``sonar_topic``, each sonar cloud whose
    stamp is that of a pose received (RosAria publishes both with one stamp) gives the readings
    :class:`SonarGate` passes on, as the ``sonars`` of a new odometry sample at that pose (its own
    ``seq``: the loop's guard takes them once, as from a SIP). A cloud whose pose is unknown or
    no longer the newest is counted (``sonar_unmatched``) and not used."""

    def __init__(self, rospy, pose_topic: str = "/RosAria/pose", cmd_topic: str = "/RosAria/cmd_vel", *,
                 sonar_topic: str | None = "/RosAria/sonar", sonar_layout=()) -> None:
        from geometry_msgs.msg import Twist, TwistStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import PointCloud

        self.rospy = rospy
        self._lock = threading.Lock()
        self._od = None
        # synchronous (queue_size None): publish() has written the command to every subscriber's
        # socket when it returns. A queued publisher's writer thread can drop commands behind a
        # starved moment (its queue is full) and loses the final zero if the node exits first
        # (seen: 1 of 12 loss-test runs was short of cmd_vel messages at the end)
        import warnings

        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="The publisher should be created with an explicit")
            self.pub = rospy.Publisher(cmd_topic, Twist, queue_size=None, tcp_nodelay=True)
        self.pub_trace = rospy.Publisher(TRACE_TOPIC, TwistStamped, queue_size=20)
        self._seq = 0
        self._poses: list = []                     # the last few odometry samples, for the sonar's stamp
        self._pending = None                       # (stamp, readings) of a cloud that came before its pose
        self._layout = tuple(sonar_layout)
        self.sonar_gate = SonarGate(self._layout)
        self.sonar_clouds = self.sonar_unmatched = 0
        self.sub = rospy.Subscriber(pose_topic, Odometry, self._on_pose, queue_size=5, tcp_nodelay=True)
        self.sub_sonar = (rospy.Subscriber(sonar_topic, PointCloud, self._on_sonar, queue_size=5, tcp_nodelay=True)
                          if sonar_topic and self._layout else None)
        self.source_frame: tuple[float, int] | None = None   # (stamp, seq) of the frame of this tick
        self.commands = 0

    def _on_pose(self, m) -> None:
        q = m.pose.pose.orientation
        with self._lock:
            self._seq += 1
            od = SimpleNamespace(stamp_s=m.header.stamp.to_sec(), x_m=m.pose.pose.position.x,
                                 y_m=m.pose.pose.position.y, theta_rad=2.0 * math.atan2(q.z, q.w),
                                 v_mps=m.twist.twist.linear.x, omega_radps=m.twist.twist.angular.z,
                                 battery_v=float("nan"), seq=self._seq, sonars=())
            pend, self._pending = self._pending, None
            if pend is not None:      # a cloud that came before its pose (two topics, two threads)
                if abs(pend[0] - od.stamp_s) <= 1e-6:
                    od.sonars = tuple(self.sonar_gate.take(pend[1], (od.x_m, od.y_m, od.theta_rad)))
                elif pend[0] > od.stamp_s:
                    self._pending = pend
                else:
                    self.sonar_unmatched += 1
            self._od = od
            self._poses = self._poses[-7:] + [od]

    def _on_sonar(self, m) -> None:
        from cpsnav.ros import msgs

        stamp = m.header.stamp.to_sec()
        readings = msgs.sonar_ranges([(p.x, p.y) for p in m.points], self._layout)
        with self._lock:
            self.sonar_clouds += 1
            od = next((o for o in reversed(self._poses) if abs(o.stamp_s - stamp) <= 1e-6), None)
            if od is None and (self._od is None or stamp > self._od.stamp_s):
                if self._pending is not None:
                    self.sonar_unmatched += 1
                self._pending = (stamp, readings)     # its pose is still on the way
                return
            if od is None or od is not self._od:
                # no pose with this stamp, or a newer pose has come already (echoes at a pose that
                # is no longer the newest would take the loop's odometry back in time)
                self.sonar_unmatched += 1
                return
            new = self.sonar_gate.take(readings, (od.x_m, od.y_m, od.theta_rad))
            if not new:
                return
            self._seq += 1
            self._od = SimpleNamespace(**{**vars(od), "seq": self._seq, "sonars": tuple(new)})
            self._poses[-1] = self._od

    @property
    def odometry(self):
        with self._lock:
            return self._od

    def _send(self, v: float, w: float) -> None:
        from geometry_msgs.msg import TwistStamped

        from cpsnav.ros import msgs

        self.pub.publish(msgs.twist(v, w))
        self.commands += 1
        if self.source_frame is not None:
            t = TwistStamped()
            t.header.stamp = self.rospy.Time.from_sec(self.source_frame[0])
            t.header.seq = self.source_frame[1]
            t.twist.linear.x, t.twist.angular.z = float(v), float(w)
            self.pub_trace.publish(t)

    def command(self, v: float, w: float, lease_s: float | None = None) -> None:
        self._send(v, w)

    def stop(self) -> None:
        self._send(0.0, 0.0)

    def close(self) -> None:
        self.sub.unregister()
        if self.sub_sonar is not None:
            self.sub_sonar.unregister()


# ------------------------------------------------------------------------------- tick records
class RosRecorder:
    """The part of :class:`cpsnav.record.Recorder` that :class:`cpsnav.runtime.RecordingSink`
    writes to, as ROS topics, so the controller's records are those of ``cpsnav run --record``
    and a ``rosbag record`` of :data:`REPLAY_TOPICS` replays with ``cpsnav replay``:

    - tick records (``kind: tick``) -> ``/cpsnav/diagnostics``, in the JSON form of
      :meth:`Recorder.write_diagnostics` (the bag time of a rosbag is the receive time; the
      exact tick time is the record's ``t_exact``);
    - the config and run records -> ``/cpsnav/config`` / ``/cpsnav/run``, and the ground model
      -> ``/cpsnav/ground``: latched, so a recorder started late still gets them;
    - depth frames: not republished. The sensor already published each one on
      ``/camera/depth/image`` with the very stamp the tick record names (``frame_stamp_ns``),
      which is how the replay finds it in a rosbag that holds every sensor frame;
    - odometry and commands: not republished either (the tick record carries the odometry sample
      and the command; ``/RosAria/pose`` and ``/RosAria/cmd_vel`` are on the wire anyway). A
      plain Twist has no stamp, so ``/cmd_vel`` by tick time (replay's ``commands_in_bag``) has
      no ROS counterpart."""

    def __init__(self, rospy) -> None:
        from sensor_msgs.msg import Image
        from std_msgs.msg import String

        self.rospy = rospy
        self._String = String
        # a tick record is ~2 kB at the loop rate: a deep queue so a slow recorder loses none
        self.pub_diag = rospy.Publisher(DIAG_TOPIC, String, queue_size=1000)
        self.pub_cfg = rospy.Publisher(CONFIG_TOPIC, String, queue_size=1, latch=True)
        self.pub_run = rospy.Publisher(RUN_TOPIC, String, queue_size=1, latch=True)
        self.pub_ground = rospy.Publisher(GROUND_TOPIC, Image, queue_size=1, latch=True)
        self.counts = {"tick": 0, "config": 0, "run": 0, "ground": 0}

    def write_diagnostics(self, stamp_s: float, values: dict, *, topic: str | None = None) -> None:
        from cpsnav.record import diagnostics_json

        kind = values.get("kind")
        pub = {"config": self.pub_cfg, "run": self.pub_run}.get(kind, self.pub_diag)
        pub.publish(self._String(data=diagnostics_json(stamp_s, values)))
        self.counts[kind if kind in self.counts else "tick"] += 1

    def write_ground(self, stamp_s: float, depth_m: np.ndarray) -> None:
        from sensor_msgs.msg import Image

        d = np.ascontiguousarray(depth_m, dtype="<f4")
        h, w = d.shape
        img = Image(height=h, width=w, encoding="32FC1", is_bigendian=0, step=4 * w, data=d.tobytes())
        img.header.stamp = self.rospy.Time.from_sec(stamp_s)
        img.header.frame_id = "cpsnav_ground"
        self.pub_ground.publish(img)
        self.counts["ground"] += 1

    def write_depth(self, frame, *, camera_info: bool = True) -> None:
        pass    # published by the sensor node with this stamp (see the class docstring)

    def write_odometry(self, *args, **kw) -> None:
        pass    # in the tick record; /RosAria/pose on the wire

    def write_command(self, *args, **kw) -> None:
        pass    # in the tick record; /RosAria/cmd_vel on the wire
