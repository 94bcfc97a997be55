"""``cpsnav ros`` (RosAria interface) against a real roscore, real TCPROS and the emulated robot
(``cpsnav emulate --tcp`` with its ground-truth log, a separate process, in CLOCK_MONOTONIC)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _rosutil import ROOT, call_empty, poll, start_node, stop_process  # noqa: E402

TIMEOUT_S = 0.6      # ~cmd_vel_timeout (RosAria's default)
SIP_S = 0.1          # one emulator SIP cycle: the truth log's time resolution
#: how long before the test's SIGSTOP the frozen node may have sent its last packet: it ticks at
#: 20 Hz, but on a loaded host it can miss ticks (the watchdog then braked 1.78 s after the SIGSTOP,
#: i.e. 2 s after a last packet sent >= 0.22 s before it, at a load average of 7 on 2 cores)
NODE_LAG_S = 0.5
TWIST = "{linear: {x: 0.3}, angular: {z: 0.2}}"


class Probe:
    """One rospy node in the test process, keeping the last message of each topic."""

    def __init__(self) -> None:
        import rospy

        self.rospy = rospy
        self.last: dict[str, object] = {}
        self.count: dict[str, int] = {}
        self._subs = []
        self._lock = threading.Lock()

    def watch(self, topic: str, cls) -> None:
        def cb(msg, topic=topic):
            with self._lock:
                self.last[topic] = msg
                self.count[topic] = self.count.get(topic, 0) + 1
        self._subs.append(self.rospy.Subscriber(topic, cls, cb))

    def get(self, topic: str):
        with self._lock:
            return self.last.get(topic)

    def close(self) -> None:
        for s in self._subs:
            s.unregister()


@pytest.fixture
def probe(ros_node):
    p = Probe()
    yield p
    p.close()


def _node(roscore, emulator, name="RosAria", *extra):
    node = start_node(roscore, f"_port:={emulator.url}", *(() if name == "RosAria" else (f"__name:={name}",)), *extra)
    return node


def _wait_ready(probe, node, name="RosAria"):
    from std_msgs.msg import Bool

    probe.watch(f"/{name}/motors_state", Bool)

    def ready():
        if node.poll() is not None:
            raise AssertionError(f"node exited {node.returncode}: {node.stderr.read()[-800:]}")
        m = probe.get(f"/{name}/motors_state")
        return m is not None
    poll(ready, 30, "the node's latched motors_state")


def _moving(truth):
    return [t for t in truth if abs(t["v_mps"]) > 1e-4]


def test_rostopic_pub_moves_the_robot_pose_matches_truth_and_silence_stops_it(roscore, emulator, probe):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import PointCloud, PointCloud2
    from std_msgs.msg import Float64, UInt8MultiArray
    from tf2_msgs.msg import TFMessage

    node = _node(roscore, emulator)
    pub = None
    try:
        for topic, cls in (("/RosAria/pose", Odometry), ("/RosAria/battery_voltage", Float64),
                           ("/RosAria/sonar", PointCloud), ("/RosAria/sonar_pointcloud2", PointCloud2),
                           ("/RosAria/bumper_state", UInt8MultiArray), ("/tf", TFMessage)):
            probe.watch(topic, cls)
        _wait_ready(probe, node)
        assert probe.get("/RosAria/motors_state").data is False
        # nothing moves before enable_motors, whatever cmd_vel says
        pub = subprocess.Popen(["rostopic", "pub", "-r", "10", "/RosAria/cmd_vel", "geometry_msgs/Twist", TWIST],
                               env=roscore, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        from geometry_msgs.msg import Twist

        probe.watch("/RosAria/cmd_vel", Twist)
        poll(lambda: probe.count.get("/RosAria/cmd_vel", 0) >= 5, 20, "rostopic pub publishing")
        n0 = probe.count.get("/RosAria/pose", 0)
        poll(lambda: probe.count.get("/RosAria/pose", 0) >= n0 + 5, 20, "0.5 s of pose messages with cmd_vel on")
        assert not _moving(emulator.truth()) and not any(t["motors"] for t in emulator.truth())

        call_empty("/RosAria/enable_motors")
        poll(lambda: probe.get("/RosAria/motors_state").data is True, 5, "motors_state True")
        poll(lambda: any(t["x_m"] > 0.25 for t in emulator.truth()), 20, "the robot to drive 25 cm")
        t_silent = time.monotonic()
        stop_process(pub)       # the publisher goes silent (its last message is <= 0.1 s older)
        poll(lambda: (tr := emulator.truth()) and tr[-1]["t"] > t_silent + 2.0, 10, "2 s of truth after silence")
        truth = emulator.truth()
        after = [t for t in truth if t["t"] >= t_silent - 0.15]
        v_plateau = max(t["v_mps"] for t in after[:3])
        first_decel = next(t["t"] for t in after if t["v_mps"] < v_plateau - 1e-3)
        # commanded to zero within cmd_vel_timeout: the emulator starts braking by then
        assert first_decel <= t_silent + TIMEOUT_S + 2 * SIP_S, (first_decel - t_silent)
        assert first_decel >= t_silent + TIMEOUT_S - 0.1 - 2 * SIP_S, (first_decel - t_silent)  # not earlier
        assert abs(truth[-1]["v_mps"]) < 1e-6 and truth[-1]["motors"]

        # /RosAria/pose (odometry through our driver) and the emulator's truth agree within mm
        poll(lambda: probe.get("/RosAria/pose").twist.twist.linear.x == 0.0, 5, "pose at rest")
        pose, last = probe.get("/RosAria/pose").pose.pose, emulator.truth()[-1]
        theta = 2 * math.atan2(pose.orientation.z, pose.orientation.w)
        assert abs(pose.position.x - last["x_m"]) < 0.003 and abs(pose.position.y - last["y_m"]) < 0.003, (pose, last)
        assert abs(math.remainder(theta - last["theta_rad"], 2 * math.pi)) < 0.005
        assert last["x_m"] > 0.3 and last["theta_rad"] > 0.1
        tf = probe.get("/tf").transforms[0]
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
        assert 10.0 < probe.get("/RosAria/battery_voltage").data < 15.0
        bump = probe.get("/RosAria/bumper_state")
        assert [d.label for d in bump.layout.dim] == ["front", "rear"] and list(bump.data) == [0] * 10
        sonar = probe.get("/RosAria/sonar")
        assert sonar.header.frame_id == "base_link" and len(sonar.points) == 16
        assert probe.get("/RosAria/sonar_pointcloud2").width == 16

        call_empty("/RosAria/disable_motors")
        poll(lambda: probe.get("/RosAria/motors_state").data is False, 5, "motors_state False")
        poll(lambda: not emulator.truth()[-1]["motors"], 5, "the emulator's motors off")
    finally:
        if pub is not None:
            stop_process(pub)
        rc = stop_process(node)
    assert rc == 0, node.stderr.read()[-800:]
    assert emulator.truth()[-1]["client"] != "open"  # CLOSE sent on shutdown


def test_hung_or_killed_node_leaves_the_robot_to_the_arcos_watchdog(roscore, emulator, probe):
    """A frozen node (SIGSTOP: socket open, nothing sent, every thread stopped) proves that nothing
    but the node's own tick fed the watchdog: the emulator brakes 2 s (its watchdog) later. A
    SIGKILLed node closes the TCP socket, which the emulator takes for a disconnect (like
    MobileSim) and stops at once; on a serial line that case is the frozen one."""
    node = _node(roscore, emulator, "p3dx", "_cmd_vel_timeout:=5.0")   # a long lease: only the watchdog stops it
    pub = None
    try:
        _wait_ready(probe, node, "p3dx")
        call_empty("/p3dx/enable_motors")
        pub = subprocess.Popen(["rostopic", "pub", "-r", "10", "/p3dx/cmd_vel", "geometry_msgs/Twist", TWIST],
                               env=roscore, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        poll(lambda: any(t["x_m"] > 0.2 for t in emulator.truth()), 20, "the robot to drive 20 cm")
        t_hang = time.monotonic()
        os.killpg(node.pid, signal.SIGSTOP)
        poll(lambda: (tr := emulator.truth()) and tr[-1]["t"] > t_hang + 3.0, 10, "3 s of truth after the hang")
        os.killpg(node.pid, signal.SIGKILL)
        node.wait(10)
    finally:
        if pub is not None:
            stop_process(pub)
        stop_process(node)
    after = [t for t in emulator.truth() if t["t"] >= t_hang - 0.15]
    v_plateau = max(t["v_mps"] for t in after[:3])
    first_decel = next(t["t"] for t in after if t["v_mps"] < v_plateau - 1e-3)
    # watchdog 2 s after the node's last packet: never later (nothing else fed it), and not
    # earlier than the node's last packet can have been
    assert 2.0 - 2 * SIP_S - NODE_LAG_S <= first_decel - t_hang <= 2.0 + 2 * SIP_S, first_decel - t_hang
    assert abs(after[-1]["v_mps"]) < 1e-6


def test_bad_parameter_and_missing_master_are_one_line(roscore, tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = s.getsockname()[1]
    # the two cases run side by side (each is a fresh interpreter: ~1.5 s of imports)
    cases = [(dict(roscore), ["_port:=emu://", "_cmd_vel_timeout:=-1"]),
             (dict(roscore, ROS_MASTER_URI=f"http://127.0.0.1:{dead}"), ["_port:=emu://"])]
    procs = [subprocess.Popen([sys.executable, "-m", "cpsnav", "ros", *argv], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for env, argv in cases]
    (_, bad), (_, nomaster) = (p.communicate(timeout=60) for p in procs)
    assert procs[0].returncode == 2 and bad.strip().count("\n") == 0, bad
    assert "cmd_vel_timeout" in bad
    assert procs[1].returncode == 1 and nomaster.strip().count("\n") == 0 and "no ROS master" in nomaster, nomaster


def test_missing_ros_is_one_clear_line():
    """Runs with or without ROS installed: hide Debian's dist-packages from the interpreter."""
    code = ("import sys; sys.path[:] = [p for p in sys.path if 'dist-packages' not in p]; "
            "from cpsnav.cli import main; sys.exit(main(['ros', '_port:=emu://']))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("cpsnav ros: error: ROS 1 not found"), r.stderr
    assert "Traceback" not in r.stderr
