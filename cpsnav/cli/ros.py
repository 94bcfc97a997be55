"""``cpsnav ros [--role robot|sensor|controller] [NAME:=VALUE ...]``: cpsnav as ROS 1 nodes.

``--role robot`` (the default) is a RosAria-compatible driver node on our P2OS driver, named
``RosAria`` (``__name:=`` renames it): ``cmd_vel`` in; ``pose``, battery, ``motors_state``, sonar,
bumpers, TF out; ``enable_motors`` / ``disable_motors``. Parameters ``_port:=URL`` (any driver
URL: /dev/ttyUSB0, socket://HOST:8101, emu://), ``_cmd_vel_timeout:=0.6``, ``_odom_frame:=``,
``_base_link_frame:=``, ``_model:=SUBTYPE``, ``_depth:=URL`` (publish /camera/depth/image_raw).
The motors are never enabled by the node itself: call ``enable_motors``.

Needs ROS 1 (Debian's ros-core / python3-rospy) and a running master (``roscore``).
"""

from __future__ import annotations

import sys

__all__ = ["register", "run"]

ROLES = ("robot",)


def register(sub) -> None:
    p = sub.add_parser("ros", help="ROS 1 nodes: RosAria-compatible driver, or the sensor/controller of the CPS split",
                       description=__doc__.splitlines()[0])
    p.add_argument("--role", choices=ROLES, default="robot",
                   help="robot: RosAria-compatible driver node (default)")
    p.add_argument("ros_args", nargs="*", metavar="NAME:=VALUE",
                   help="ROS remappings and private parameters, e.g. __name:=p3dx _port:=emu:// cmd_vel:=/cmd")
    p.set_defaults(func=run)


def _check_ros_args(args) -> None:
    from cpsnav.cli import CliError

    bad = [a for a in args.ros_args if ":=" not in a]
    if bad:
        raise CliError(f"unexpected argument {bad[0]!r} (ROS arguments look like NAME:=VALUE)")


def run(args) -> int:
    from cpsnav.cli import CliError
    from cpsnav.ros import RosUnavailable, require_ros

    _check_ros_args(args)
    rospy = require_ros()
    import rosgraph

    if not rosgraph.is_master_online():
        raise RosUnavailable(f"no ROS master at {rosgraph.get_master_uri()} (start roscore, or set ROS_MASTER_URI)")
    default_name = {"robot": "RosAria"}[args.role]
    rospy.init_node(default_name, argv=[sys.argv[0], *args.ros_args])
    if args.role == "robot":
        from cpsnav.cli._robotport import prepare_url
        from cpsnav.ros.rosaria import RosAriaNode, params_from_ros

        params = params_from_ros(rospy)
        prepare_url(params.port)   # emu:// needs hil registered; cpsnav.ros never imports hil
        node = RosAriaNode(params)
        try:
            node.open()
        except BaseException:
            node.close()
            raise
        return node.spin()
    raise CliError(f"unknown role {args.role!r}")  # pragma: no cover - argparse checks it
