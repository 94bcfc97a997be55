"""ROS 1 interfaces of cpsnav: the RosAria-compatible driver node and the paper's CPS split.

Needs ROS 1's Python packages (``rospy`` and the message packages). On Debian they are system
packages (``ros-core python3-rospy python3-rosbag`` and ``python3-*-msgs``); ``tools/bootstrap.sh``
run as root installs them and makes the venv see them. Nothing else in cpsnav imports this
package, so the rest of the project works without ROS. This package never imports ``hil``: the
command line (``cpsnav/cli/ros.py``) registers ``emu://`` before a node opens its port.
"""

from __future__ import annotations

from cpsnav.errors import CpsnavError

__all__ = ["RosUnavailable", "require_ros"]

_INSTALL = ("install Debian's ROS 1 (apt-get install ros-core python3-rospy python3-std-srvs "
            "python3-geometry-msgs python3-nav-msgs python3-sensor-msgs python3-tf2-msgs, or run "
            "tools/bootstrap.sh as root) and use a venv that sees it (bootstrap writes "
            "cpsnav-debian-ros.pth)")


class RosUnavailable(CpsnavError):
    """ROS 1's Python packages are not importable here."""


def require_ros():
    """Import and return ``rospy``; raise :class:`RosUnavailable` (one line) if ROS 1 is absent."""
    try:
        import rospy  # noqa: F401
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import std_srvs.srv  # noqa: F401
        import tf2_msgs.msg  # noqa: F401
    except ImportError as exc:
        raise RosUnavailable(f"ROS 1 not found (no module {exc.name!r}): {_INSTALL}") from None
    return rospy
