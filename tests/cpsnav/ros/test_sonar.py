"""The ROS split's sonar path without ROS: RosAria's sonar cloud back to (transducer, range)
(:func:`cpsnav.ros.msgs.sonar_ranges`) and the refresh rule for its repeated readings
(:class:`cpsnav.ros.split.SonarGate`)."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from cpsnav.ros.msgs import sonar_points, sonar_ranges
from cpsnav.ros.split import SonarGate
from p2os.models import load_model

LAYOUT = load_model("p3dx").sonar_layout


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.integers(0, 15), st.floats(0.0, 5.0, allow_nan=False), min_size=0, max_size=16))
def test_sonar_ranges_invert_sonar_points(ranges):
    # float32 points, as a PointCloud carries them
    import numpy as np

    pts = [tuple(np.float32(v) for v in p) for p in sonar_points(ranges, LAYOUT)]
    got = dict(sonar_ranges(pts, LAYOUT))
    assert sorted(got) == sorted(ranges)
    for i, r in ranges.items():
        assert math.isclose(got[i], r, abs_tol=1e-5)


def test_sonar_ranges_leave_out_points_on_no_axis():
    (x, y, _), = sonar_points({3: 1.0}, LAYOUT)
    assert sonar_ranges([(x, y + 0.05)], LAYOUT) == []          # 5 cm off sonar 3's axis
    assert sonar_ranges([(0.0, 0.0)], LAYOUT) == []             # the robot's centre: behind every transducer
    assert sonar_ranges([(x, y), (x, y + 0.05)], LAYOUT) == [(3, sonar_ranges([(x, y)], LAYOUT)[0][1])]


def test_sonar_gate_passes_new_readings_and_holds_repeated_ones_while_moving():
    g = SonarGate()            # no layout: any move of more than 1 cm holds a repeated range
    assert g.take([(2, 0.8), (3, 0.5)], (0.0, 0.0, 0.0)) == [(2, 0.8), (3, 0.5)]
    # standing still: the same ranges again are the same places (a leg beside a standing robot stays)
    assert g.take([(2, 0.8), (3, 0.5)], (0.002, 0.0, 0.001)) == [(2, 0.8), (3, 0.5)]
    # 5 cm on: sonar 3 heard a new range, sonar 2 repeats its old one (not heard again here)
    assert g.take([(2, 0.8), (3, 0.46)], (0.05, 0.0, 0.0)) == [(3, 0.46)]
    assert g.held == 1
    # creeping on in 4 mm steps: still the range heard 5 cm back, so still held
    assert g.take([(2, 0.8)], (0.054, 0.0, 0.0)) == [] and g.take([(2, 0.8)], (0.058, 0.0, 0.0)) == []
    assert g.held == 3
    # turned 5 degrees on the spot: a repeated range is held too
    assert g.take([(3, 0.46)], (0.05, 0.0, math.radians(5.0))) == []
    # a changed range passes at once, and a transducer never seen passes
    assert g.take([(2, 0.79), (9, 2.0)], (0.05, 0.0, math.radians(5.0))) == [(2, 0.79), (9, 2.0)]
    assert g.held == 4
    # headings wrap: -179.8 deg vs +179.8 deg is 0.4 deg apart
    g2 = SonarGate()
    g2.take([(0, 1.0)], (0.0, 0.0, math.radians(179.8)))
    assert g2.take([(0, 1.0)], (0.0, 0.0, math.radians(-179.8))) == [(0, 1.0)]


class _FakeRospy:
    """Just what RosRobot's constructor takes of rospy: publishers that keep their messages and
    subscribers whose callbacks the test calls (the messages are ROS's own classes)."""

    def __init__(self):
        self.subs = {}

    def Publisher(self, topic, cls, **kw):
        return type("Pub", (), {"publish": lambda _s, m: None})()

    def Subscriber(self, topic, cls, cb, **kw):
        self.subs[topic] = cb
        return type("Sub", (), {"unregister": lambda _s: None})()


def _robot():
    import pytest

    pytest.importorskip("nav_msgs.msg", reason="Debian's ROS 1 messages are not installed")
    from cpsnav.ros.split import RosRobot

    fake = _FakeRospy()
    return RosRobot(fake, sonar_layout=LAYOUT), fake


def _pose(t, x):
    import rospy
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.stamp = rospy.Time.from_sec(t)
    m.pose.pose.position.x = x
    m.pose.pose.orientation.w = 1.0
    return m


def _cloud(t, ranges):
    import rospy
    from geometry_msgs.msg import Point32
    from sensor_msgs.msg import PointCloud

    m = PointCloud()
    m.header.stamp = rospy.Time.from_sec(t)
    m.points = [Point32(x=x, y=y, z=z) for x, y, z in sonar_points(ranges, LAYOUT)]
    return m


def test_ros_robot_gives_each_cloud_once_at_the_pose_with_its_stamp():
    rb, fake = _robot()
    pose, sonar = fake.subs["/RosAria/pose"], fake.subs["/RosAria/sonar"]
    pose(_pose(10.0, 0.0))
    od0 = rb.odometry
    assert od0.sonars == () and od0.seq == 1
    sonar(_cloud(10.0, {3: 0.5, 4: 2.0}))                    # the cloud after its pose
    od1 = rb.odometry
    assert od1.seq == 2 and (od1.x_m, od1.stamp_s) == (0.0, 10.0)
    assert sorted((i, round(r, 4)) for i, r in od1.sonars) == [(3, 0.5), (4, 2.0)]
    sonar(_cloud(11.0, {3: 0.45}))                           # the cloud before its pose: kept for it
    assert rb.odometry is od1
    pose(_pose(11.0, 0.05))
    od2 = rb.odometry
    assert od2.x_m == 0.05 and [(i, round(r, 4)) for i, r in od2.sonars] == [(3, 0.45)]
    # a repeated reading after the robot moved 5 cm is not new: nothing for the guard
    pose(_pose(12.0, 0.10))
    sonar(_cloud(12.0, {3: 0.45}))
    assert rb.odometry.sonars == () and rb.sonar_gate.held == 1
    # a cloud whose pose has been overtaken by a newer one is not used
    pose(_pose(13.0, 0.15))
    pose(_pose(14.0, 0.20))
    sonar(_cloud(13.0, {3: 0.3}))
    assert rb.odometry.sonars == () and rb.sonar_unmatched == 1 and rb.sonar_clouds == 4


def test_sonar_gate_keeps_a_wall_beside_a_robot_driving_along_it():
    """Sonar 0 looks left (+90 deg), sonar 3 ahead (+10 deg): driving 0.2 m straight on, an
    unchanged range is what sonar 0 hears from a wall alongside, but not what sonar 3 hears."""
    g = SonarGate(LAYOUT)
    assert g.take([(0, 0.6), (3, 1.5)], (0.0, 0.0, 0.0)) == [(0, 0.6), (3, 1.5)]
    for k in range(1, 21):
        got = g.take([(0, 0.6), (3, 1.5)], (0.01 * k, 0.0, 0.0))
        assert (0, 0.6) in got
    assert g.held >= 19                                     # sonar 3's repeats, after the first cm
    g2 = SonarGate(LAYOUT)
    g2.take([(0, 0.6)], (0.0, 0.0, 0.0))
    assert g2.take([(0, 0.6)], (0.0, 0.05, 0.0)) == []     # 5 cm towards that wall: a stale range
