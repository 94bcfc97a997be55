"""A real ROS 1 master (``roscore`` on a free port, torn down at the end) and an emulated robot
for the ROS tests. They skip, saying why, only when Debian's ROS 1 is absent; CI installs it
(tools/bootstrap.sh)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _rosutil  # noqa: E402


@pytest.fixture(scope="session")
def roscore(tmp_path_factory):
    yield from _rosutil._roscore(tmp_path_factory)


@pytest.fixture
def emulator(tmp_path):
    yield from _rosutil._emulator(tmp_path)


@pytest.fixture(scope="session")
def ros_node(roscore):
    """rospy in the test process (one node per process: session scope)."""
    import rospy

    rospy.init_node("cpsnav_test_probe", anonymous=True, disable_signals=True)
    return rospy
