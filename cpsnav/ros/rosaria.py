"""A RosAria-compatible ROS 1 node on cpsnav's own P2OS driver (no ARIA).

Interface (node ``RosAria`` by default, so the names are ``/RosAria/...``):

==============================  ===========================  =====================================
name                            type                         notes
==============================  ===========================  =====================================
``cmd_vel`` (sub)               geometry_msgs/Twist          linear.x m/s, angular.z rad/s
``pose``                        nav_msgs/Odometry            ``odom_frame`` -> ``base_link_frame``,
                                                             with covariance (see ``POSE_COV``)
``battery_voltage``             std_msgs/Float64             volts, from the SIP
``battery_state_of_charge``     std_msgs/Float32             NaN: a P3-DX SIP does not report it
                                                             (ROS's BatteryState convention)
``battery_recharge_state``      std_msgs/Int8 (latched)      -1 = unknown (no charger reported)
``motors_state``                std_msgs/Bool (latched)      FLAGS bit 0 as the robot reports it
``sonar``                       sensor_msgs/PointCloud       16 echo points in ``base_link_frame``
``sonar_pointcloud2``           sensor_msgs/PointCloud2      the same points, x/y/z float32
``bumper_state``                std_msgs/UInt8MultiArray     1 = pressed; layout dims ``front``
                                                             (5) then ``rear`` (5), see below
``cmd_wire``                    geometry_msgs/TwistStamped   each cmd_vel as written to the port,
                                                             stamped after the write (latency)
``enable_motors`` (srv)         std_srvs/Empty               ENABLE 1, returns once confirmed
``disable_motors`` (srv)        std_srvs/Empty               zero command + ENABLE 0
``/tf``                         tf2_msgs/TFMessage           ``odom_frame`` -> ``base_link_frame``
==============================  ===========================  =====================================

Bumpers: RosAria publishes its own ``rosaria/BumperState`` (two bool arrays). Without that
package the closest standard message is one ``std_msgs/UInt8MultiArray`` whose layout names the
two arrays: ``layout.dim[0]`` = ``front`` (size 5), ``layout.dim[1]`` = ``rear`` (size 5),
``data`` = front segments then rear segments, from SIP STALLBUMP bits 9-13 and 1-5.

Safety (differs from RosAria on purpose):

- nothing moves before ``enable_motors``; the node never enables the motors by itself, not at
  start and not after the robot dropped them (RosAria re-enables them; we do not);
- every ``cmd_vel`` is valid for ``cmd_vel_timeout`` seconds (default 0.6 s, as RosAria): it
  becomes a command *lease* of the driver that ends exactly then, so a silent publisher leaves
  the robot commanded to zero within the timeout;
- the only keep-alive is this node's own control tick (:meth:`RosAriaNode.tick`, run by
  :meth:`RosAriaNode.spin` in the main thread), which renews the lease only while the last
  ``cmd_vel`` is younger than the timeout. No other thread renews motion: a killed or hung node
  leaves the robot to the driver's lease and then the ARCOS watchdog;
- leaving :meth:`spin` by any path (shutdown, SIGINT/SIGTERM through rospy, lost link, an
  exception) closes the driver: zero command, ENABLE 0, CLOSE.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from cpsnav.ros import require_ros
from p2os.models import RobotModel

__all__ = ["RosAriaParams", "RosAriaNode", "SONAR_LAYOUT_P3DX", "POSE_COV", "bumpers_from_stallbump"]

#: P3-DX sonar transducers (x mm forward, y mm left, heading deg), index = SIP sonar number: the
#: robot model's table (p2os/robots/*.yaml ``sonar_layout``, docs/protocol.md §6.3).
SONAR_LAYOUT_P3DX: tuple[tuple[int, int, int], ...] = RobotModel("p3dx").sonar_layout
#: Diagonal of the pose covariance (x, y, z, roll, pitch, yaw): planar wheel odometry, so z and
#: the tilts are unknown (1e6); x/y/yaw as RosAria's 1e-3 order of magnitude. Twist likewise.
POSE_COV = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3)
N_BUMPERS = 5


def bumpers_from_stallbump(stallbump: int, n: int = N_BUMPERS) -> tuple[list[int], list[int]]:
    """(front, rear) bumper segments, 1 = pressed, from SIP STALLBUMP (bits 9.. front, 1.. rear)."""
    front = [(stallbump >> (9 + i)) & 1 for i in range(n)]
    rear = [(stallbump >> (1 + i)) & 1 for i in range(n)]
    return front, rear


@dataclass(frozen=True)
class RosAriaParams:
    port: str = "/dev/ttyUSB0"
    cmd_vel_timeout_s: float = 0.6
    odom_frame: str = "odom"
    base_link_frame: str = "base_link"
    model: str | None = None          # robot subtype override (config/robots/<model>.yaml)
    baud: int = 9600
    connect_timeout_s: float = 5.0
    tick_hz: float = 20.0
    lost_link_s: float = 0.5          # no SIP for this long = link lost (the driver's default)
    depth: str | None = None          # optional depth URL -> /camera/depth/image_raw + camera_info
    depth_encoding: str = "16UC1"

    def check(self) -> "RosAriaParams":
        from cpsnav.errors import ConfigError

        if not (isinstance(self.cmd_vel_timeout_s, (int, float)) and math.isfinite(self.cmd_vel_timeout_s)
                and self.cmd_vel_timeout_s > 0):
            raise ConfigError(f"~cmd_vel_timeout must be a positive number of seconds, got {self.cmd_vel_timeout_s!r}")
        if not (isinstance(self.lost_link_s, (int, float)) and 0.2 <= self.lost_link_s <= 10.0):
            raise ConfigError(f"~lost_link_timeout must be 0.2..10 s, got {self.lost_link_s!r}")
        if not 1.0 <= self.tick_hz <= 100.0:
            raise ConfigError(f"~tick_hz must be 1..100, got {self.tick_hz!r}")
        if self.depth_encoding not in ("16UC1", "32FC1"):
            raise ConfigError(f"~depth_encoding must be 16UC1 or 32FC1, got {self.depth_encoding!r}")
        for name in ("odom_frame", "base_link_frame"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ConfigError(f"~{name} must be a non-empty string")
        return self


def params_from_ros(rospy, defaults: RosAriaParams | None = None) -> RosAriaParams:
    """Read the private parameters (``~port``, ``~cmd_vel_timeout``, ...) of the running node."""
    d = defaults or RosAriaParams()

    def get(name, default):
        return rospy.get_param("~" + name, default)

    model = get("model", d.model)
    depth = get("depth", d.depth)
    return RosAriaParams(
        port=str(get("port", d.port)), cmd_vel_timeout_s=float(get("cmd_vel_timeout", d.cmd_vel_timeout_s)),
        odom_frame=str(get("odom_frame", d.odom_frame)), base_link_frame=str(get("base_link_frame", d.base_link_frame)),
        model=None if model in (None, "") else str(model), baud=int(get("baud", d.baud)),
        connect_timeout_s=float(get("connect_timeout", d.connect_timeout_s)), tick_hz=float(get("tick_hz", d.tick_hz)),
        lost_link_s=float(get("lost_link_timeout", d.lost_link_s)),
        depth=None if depth in (None, "") else str(depth), depth_encoding=str(get("depth_encoding", d.depth_encoding)),
    ).check()


class RosAriaNode:
    """The node's state. :meth:`open` connects the driver and advertises everything; :meth:`spin`
    runs the control tick until shutdown and always closes the driver."""

    def __init__(self, params: RosAriaParams, *, clock=time.monotonic) -> None:
        self.rospy = require_ros()
        self.p = params
        self.clock = clock
        self.robot = None
        self._lock = threading.Lock()
        self._cmd: tuple[float, float, float] | None = None     # (v, w, received at clock())
        self._sonar: dict[int, float] = {}
        self._sonar_new = False
        self._last_seq = -1
        self._last_motors: bool | None = None
        self._depth_thread = None
        self._depth_src = None
        self._stop = threading.Event()
        self.commands_sent = 0

    # ------------------------------------------------------------------ setup
    def open(self) -> None:
        import p2os
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import PointCloud, PointCloud2
        from std_msgs.msg import Bool, Float32, Float64, Int8, UInt8MultiArray
        from std_srvs.srv import Empty
        from tf2_msgs.msg import TFMessage

        rospy = self.rospy
        model = None
        if self.p.model:
            from p2os.models import load_model

            model = load_model(self.p.model)
        # a port that is not there yet (a launch file starting the robot and us together, a USB
        # adapter being plugged in) is retried until connect_timeout
        deadline = self.clock() + self.p.connect_timeout_s
        while True:
            try:
                self.robot = p2os.connect(self.p.port, baud=self.p.baud,
                                          timeout_s=max(0.5, deadline - self.clock()),
                                          model=model, on_event=self._on_event, lost_link_s=self.p.lost_link_s)
                break
            except p2os.PortError:
                if self.clock() >= deadline or rospy.is_shutdown():
                    raise
                self._stop.wait(0.25)
        info = self.robot.sync_info
        rospy.loginfo("connected to %s: %s %s %s", self.p.port, getattr(info, "name", "?"),
                      getattr(info, "robot_class", "?"), getattr(info, "subclass", "?"))
        self.pub_pose = rospy.Publisher("~pose", Odometry, queue_size=10)
        self.pub_volt = rospy.Publisher("~battery_voltage", Float64, queue_size=2)
        self.pub_soc = rospy.Publisher("~battery_state_of_charge", Float32, queue_size=2)
        self.pub_recharge = rospy.Publisher("~battery_recharge_state", Int8, queue_size=1, latch=True)
        self.pub_motors = rospy.Publisher("~motors_state", Bool, queue_size=1, latch=True)
        self.pub_sonar = rospy.Publisher("~sonar", PointCloud, queue_size=5)
        self.pub_sonar2 = rospy.Publisher("~sonar_pointcloud2", PointCloud2, queue_size=5)
        self.pub_bumper = rospy.Publisher("~bumper_state", UInt8MultiArray, queue_size=5)
        self.pub_tf = rospy.Publisher("/tf", TFMessage, queue_size=10)
        from geometry_msgs.msg import TwistStamped

        self.pub_wire = rospy.Publisher("~cmd_wire", TwistStamped, queue_size=20)
        self.pub_recharge.publish(Int8(data=-1))
        self._publish_motors(self.robot.motors_enabled)
        rospy.Service("~enable_motors", Empty, self._srv_enable)
        rospy.Service("~disable_motors", Empty, self._srv_disable)
        rospy.Subscriber("~cmd_vel", Twist, self._on_cmd_vel, queue_size=1, tcp_nodelay=True)
        if self.p.depth:
            self._open_depth()

    def _open_depth(self) -> None:
        from sensor_msgs.msg import CameraInfo, Image

        from cpsnav.depth import open_source

        self._depth_src = open_source(self.p.depth)
        self.pub_depth = self.rospy.Publisher("/camera/depth/image_raw", Image, queue_size=2)
        self.pub_info = self.rospy.Publisher("/camera/depth/camera_info", CameraInfo, queue_size=2)
        self._depth_thread = threading.Thread(target=self._depth_loop, name="depth-publisher", daemon=True)
        self._depth_thread.start()

    # ------------------------------------------------------------------ callbacks (other threads)
    def _on_event(self, ev) -> None:
        """Driver reader thread: only collect sonar echoes (every SIP's, not just the last)."""
        od = getattr(ev, "odom", None)
        if od is not None and od.sonars:
            with self._lock:
                for idx, rng in od.sonars:
                    self._sonar[idx] = rng
                self._sonar_new = True

    def _on_cmd_vel(self, msg) -> None:
        """A new cmd_vel: command it at once (its own lease, ``cmd_vel_timeout`` long)."""
        v, w = float(msg.linear.x), float(msg.angular.z)
        now = self.clock()
        if not (math.isfinite(v) and math.isfinite(w)):
            self.rospy.logwarn_throttle(5.0, "ignoring non-finite cmd_vel (%r, %r)" % (v, w))
            return
        with self._lock:
            self._cmd = (v, w, now)
        if self._command(v, w, self.p.cmd_vel_timeout_s):
            from geometry_msgs.msg import TwistStamped

            t = TwistStamped()
            t.header.stamp = self.rospy.Time.now()      # after the write to the port
            t.twist.linear.x, t.twist.angular.z = v, w
            self.pub_wire.publish(t)

    def _command(self, v: float, w: float, lease_s: float) -> bool:
        import p2os

        robot = self.robot
        if robot is None or not robot.motors_enabled:
            return False
        try:
            robot.command(v, w, lease_s=lease_s)   # writes VEL/RVEL to the port before returning
            self.commands_sent += 1
            return True
        except (p2os.MotorsNotEnabled, p2os.EStopActive) as exc:
            self.rospy.logwarn_throttle(5.0, f"cmd_vel ignored: {exc}")
        except p2os.P2OSError as exc:
            self.rospy.logwarn_throttle(5.0, f"cmd_vel failed: {exc}")
        return False

    def _srv_enable(self, _req):
        from std_srvs.srv import EmptyResponse

        try:
            self.robot.enable()
        except Exception as exc:  # service callers get the reason
            raise self.rospy.ServiceException(f"enable_motors failed: {exc}") from None
        self.rospy.loginfo("motors enabled")
        return EmptyResponse()

    def _srv_disable(self, _req):
        from std_srvs.srv import EmptyResponse

        with self._lock:
            self._cmd = None
        try:
            self.robot.disable()
        except Exception as exc:
            raise self.rospy.ServiceException(f"disable_motors failed: {exc}") from None
        self.rospy.loginfo("motors disabled")
        return EmptyResponse()

    def _depth_loop(self) -> None:
        from cpsnav.ros import msgs

        src = self._depth_src
        try:
            while not self._stop.is_set() and not self.rospy.is_shutdown():
                frame = src.read()
                if frame is None:
                    break
                stamp = self.rospy.Time.now()
                img, info = msgs.depth_image(frame, stamp, self.p.depth_encoding)
                self.pub_depth.publish(img)
                self.pub_info.publish(info)
        except Exception as exc:  # a depth failure must not take the driver with it
            self.rospy.logerr(f"depth source {self.p.depth}: {exc}; depth publishing stopped")

    # ------------------------------------------------------------------ the control tick
    def tick(self) -> None:
        """Renew the lease of a still-valid cmd_vel, then publish what the robot reported."""
        now = self.clock()
        with self._lock:
            cmd = self._cmd
        if cmd is not None:
            remaining = cmd[2] + self.p.cmd_vel_timeout_s - now
            if remaining > 0:
                self._command(cmd[0], cmd[1], remaining)   # ends at cmd time + timeout, not later
            else:
                with self._lock:
                    if self._cmd is cmd:
                        self._cmd = None
        self._publish_state(now)

    def _ros_stamp(self, stamp_s: float, now: float):
        return self.rospy.Time.from_sec(max(0.0, self.rospy.Time.now().to_sec() - (now - stamp_s)))

    def _publish_motors(self, on: bool) -> None:
        from std_msgs.msg import Bool

        if on != self._last_motors:
            self._last_motors = on
            self.pub_motors.publish(Bool(data=bool(on)))

    def _publish_state(self, now: float) -> None:
        from cpsnav.ros import msgs

        robot = self.robot
        self._publish_motors(robot.motors_enabled)
        od = robot.odometry
        if od is None or od.seq == self._last_seq:
            return
        self._last_seq = od.seq
        stamp = self._ros_stamp(od.stamp_s, now)
        self.pub_pose.publish(msgs.odometry(od, stamp, self.p.odom_frame, self.p.base_link_frame, POSE_COV))
        self.pub_tf.publish(msgs.tf(od, stamp, self.p.odom_frame, self.p.base_link_frame))
        from std_msgs.msg import Float32, Float64

        self.pub_volt.publish(Float64(data=float(od.battery_v)))
        self.pub_soc.publish(Float32(data=float("nan")))
        self.pub_bumper.publish(msgs.bumpers(*bumpers_from_stallbump(od.raw_stallbump)))
        with self._lock:
            new, self._sonar_new = self._sonar_new, False
            ranges = dict(self._sonar)
        if new:
            pts = msgs.sonar_points(ranges, SONAR_LAYOUT_P3DX)
            self.pub_sonar.publish(msgs.point_cloud(pts, stamp, self.p.base_link_frame))
            self.pub_sonar2.publish(msgs.point_cloud2(pts, stamp, self.p.base_link_frame))

    def spin(self) -> int:
        """Tick at ``tick_hz`` until ROS shuts down or the link is lost; always close the driver.
        Returns 0 on shutdown, 1 if the link to the robot was lost."""
        rospy = self.rospy
        period = 1.0 / self.p.tick_hz
        nxt = self.clock()
        lost = False
        try:
            while not rospy.is_shutdown():
                if not self.robot.connected:
                    lost = True
                    rospy.logerr("link to the robot lost: robot commanded to zero, node exits")
                    break
                self.tick()
                nxt += period
                delay = nxt - self.clock()
                if delay < -period:          # fell behind (suspended?): do not burst-catch-up
                    nxt = self.clock()
                elif delay > 0:              # wakes early on a lost link
                    self.robot.wait_for(lambda r: not r.connected, delay)
        finally:
            self.close()
        return 1 if lost else 0

    def close(self) -> None:
        self._stop.set()
        robot, self.robot = self.robot, None
        if robot is not None:
            robot.close()     # VEL 0, RVEL 0, ENABLE 0, CLOSE 1 whatever the state
        if self._depth_src is not None:
            try:
                self._depth_src.close()
            except Exception:
                pass
