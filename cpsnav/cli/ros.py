"""``cpsnav ros [--role robot|sensor|controller] [NAME:=VALUE ...]``: cpsnav as ROS 1 nodes.

``--role robot`` (the default) is a RosAria-compatible driver node on our P2OS driver, named
``RosAria`` (``__name:=`` renames it): ``cmd_vel`` in; ``pose``, battery, ``motors_state``, sonar,
bumpers, TF out; ``enable_motors`` / ``disable_motors``. Parameters ``_port:=URL`` (any driver
URL: /dev/ttyUSB0, socket://HOST:8101, emu://), ``_cmd_vel_timeout:=0.6``, ``_odom_frame:=``,
``_base_link_frame:=``, ``_model:=SUBTYPE``, ``_depth:=URL`` (publish /camera/depth/image_raw).
The motors are never enabled by the node itself: call ``enable_motors``.

``--role sensor`` reads depth (``_depth:=URL``, or ``_truth:=FILE`` for the synthetic camera at
the true pose of a ``cpsnav emulate --truth FILE`` robot in ``_world:=``) and publishes it with
guidance's (v_d, w_d); ``--role controller`` runs the SMC loop of ``cpsnav run`` on them and the
robot's ``pose`` and publishes ``cmd_vel``: the paper's CPS split (docs/ros.md,
``ros/cpsnav_ros/launch/split.launch``). Both take ``_config:=FILE``, ``_seed:=N``; the
controller ``_loss_sensor:=P,R``, ``_loss_cmd:=P,R`` (Gilbert-Elliott, as ``cpsnav sim``),
``_seconds:=S``, ``_world:=`` (its goal).

Needs ROS 1 (Debian's ros-core / python3-rospy) and a running master (``roscore``).
"""

from __future__ import annotations

import sys

__all__ = ["register", "run"]

ROLES = ("robot", "sensor", "controller")


def register(sub) -> None:
    p = sub.add_parser("ros", help="ROS 1 nodes: RosAria-compatible driver, or the sensor/controller of the CPS split",
                       description=__doc__.splitlines()[0])
    p.add_argument("--role", choices=ROLES, default="robot",
                   help="robot: RosAria-compatible driver node (default); sensor: depth + guidance; "
                        "controller: SMC -> cmd_vel")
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
    default_name = {"robot": "RosAria", "sensor": "cpsnav_sensor", "controller": "cpsnav_controller"}[args.role]
    rospy.init_node(default_name, argv=[sys.argv[0], *args.ros_args], disable_signals=True)
    # SIGINT/SIGTERM (Ctrl-C, roslaunch, rosnode kill's fallback) -> an orderly ROS shutdown: the
    # node's loop ends and closes the robot, exit 0. rospy's own handler would also raise
    # KeyboardInterrupt wherever the main thread happens to be.
    import signal

    def _on_signal(signum, _frame):
        rospy.signal_shutdown(signal.Signals(signum).name)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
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
    if args.role == "sensor":
        return _sensor(rospy)
    if args.role == "controller":
        return _controller(rospy)
    raise CliError(f"unknown role {args.role!r}")  # pragma: no cover - argparse checks it


def _common(rospy):
    """(config, world, seed) from ``~config``, ``~world``, ``~seed`` and the loss parameters."""
    from cpsnav.cli.sim import parse_loss
    from cpsnav.config import load_config
    from hil.lockstep import resolve_world

    cfg = load_config(rospy.get_param("~config", None) or None)
    cmd = parse_loss(rospy.get_param("~loss_cmd", None) or None, "~loss_cmd")
    sen = parse_loss(rospy.get_param("~loss_sensor", None) or None, "~loss_sensor")
    if cmd is not None or sen is not None:
        cfg = cfg.with_channels(command=cmd, sensor=sen, on_command_loss=rospy.get_param("~on_loss", None) or None)
    world = resolve_world(rospy.get_param("~world", None) or None, cfg)
    seed = int(rospy.get_param("~seed", cfg.sim.seed))
    return cfg, world, seed


def _sensor(rospy) -> int:
    from cpsnav.cli import CliError
    from cpsnav.guidance import Guidance
    from cpsnav.ros.split import SensorNode
    from hil.lockstep import make_camera, make_ground
    from hil.realtime import TruthCameraSource, TruthMonitor, TruthTail, _world_file

    cfg, world, seed = _common(rospy)
    truth = rospy.get_param("~truth", None) or None
    depth = rospy.get_param("~depth", None) or None
    if (truth is None) == (depth is None):
        raise CliError("the sensor needs exactly one of _depth:=URL or _truth:=FILE (emulator truth + _world:=)")
    if truth is not None:
        camera = make_camera(cfg, world, seed)
        start = world.robot
        start_pose = (start.x_m, start.y_m, start.theta_rad) if start is not None else (0.0, 0.0, 0.0)
        from pathlib import Path

        Path(truth).touch()      # the emulator may not have created it yet
        tail = TruthTail(truth, origin=(0.0, 0.0, 0.0) if _world_file(world) else start_pose)
        tail.poll()              # lines of an earlier run in the same file are not this robot's pose
        tail.latest = None
        monitor = TruthMonitor(world, cfg)
        source = TruthCameraSource(camera, tail, monitor, cfg.loop.rate_hz)
        guidance = Guidance(cfg.guidance, intrinsics=camera.intrinsics, ground=make_ground(camera))
    else:
        from cpsnav.depth import open_source

        source = open_source(depth)
        guidance = Guidance(cfg.guidance)
    rospy.loginfo("sensor: %s, guidance %s", truth and f"truth camera ({world.name})" or depth, cfg.guidance.mode)
    return SensorNode(rospy, source, guidance).spin()


def _controller(rospy) -> int:
    import math

    from cpsnav.cli.run import RealtimeLoop
    from cpsnav.guidance import Guidance
    from cpsnav.ros.split import GuidedFrameSource, RemoteGuidance, RosRobot, TracingLoop
    from hil.lockstep import build_loop, make_camera, make_ground

    cfg, world, seed = _common(rospy)
    camera = make_camera(cfg, world, seed)   # only for the config's ground model and intrinsics
    local = Guidance(cfg.guidance, intrinsics=camera.intrinsics, ground=make_ground(camera))
    loop = build_loop(cfg, seed=seed, guidance=RemoteGuidance(local))
    from p2os.models import load_model

    layout = load_model(cfg.robot_model).sonar_layout if cfg.safety.sonar_range_m > 0 else ()
    robot = RosRobot(rospy, rospy.get_param("~pose_topic", "/RosAria/pose"),
                     rospy.get_param("~cmd_topic", "/RosAria/cmd_vel"),
                     sonar_topic=rospy.get_param("~sonar_topic", "/RosAria/sonar") or None, sonar_layout=layout)
    source = GuidedFrameSource(rospy)
    goal = None
    g = world.goal
    if g is not None:    # the odometry frame starts at the world's start pose
        s = world.robot
        sx, sy, sth = (s.x_m, s.y_m, s.theta_rad) if s is not None else (0.0, 0.0, 0.0)
        dx, dy = g.x_m - sx, g.y_m - sy
        goal = (math.cos(sth) * dx + math.sin(sth) * dy, -math.sin(sth) * dx + math.cos(sth) * dy)
    kw = {"goal": goal, "goal_radius_m": g.radius_m} if goal is not None and cfg.sim.stop_at_goal else {}
    from cpsnav.runtime import RunInfo
    from cpsnav.ros.split import RosRecorder

    s = world.robot
    info = RunInfo(0.0, cfg, seed, world.name, (s.x_m, s.y_m, s.theta_rad) if s is not None else (0.0, 0.0, 0.0),
                   extra={"ros": "split controller", "odometry_frame": "odom (origin at the start pose)"})
    # the loop's records, as `cpsnav run --record` writes them, on /cpsnav/diagnostics & co.
    rt = RealtimeLoop(cfg, robot, source, TracingLoop(loop, robot), RosRecorder(rospy), None, clock=rospy.get_time,
                      info=info, **kw)
    if goal is not None and not kw:
        loop.set_goal(goal)
    rospy.on_shutdown(rt.stop_requested.set)
    # the sensor first (a fresh process may spend many seconds importing / compiling its camera
    # kernels), then the motors: the run's clock starts with both ready, as in sim --realtime
    rospy.loginfo("controller: waiting for the sensor's first frame")
    while source.pairs == 0 and not rospy.is_shutdown():
        source.wait_pair(0.1)
    first = source.peek()
    if first is not None:
        _warm_up(build_loop(cfg, seed=seed, guidance=RemoteGuidance(local)), first)
    _await_motors(rospy, rospy.get_param("~motors_topic", "/RosAria/motors_state"),
                  rospy.get_param("~enable_service", "/RosAria/enable_motors") if rospy.get_param("~enable", False) else None)
    if rospy.is_shutdown():
        return 0
    limit = rospy.get_param("~seconds", None)
    seconds = float(limit) if limit not in (None, "") else (world.time_limit_s or cfg.sim.seconds)
    rospy.loginfo("controller: %s / %s, goal %s", cfg.guidance.mode, cfg.control.law, goal)
    try:
        why = rt.run(seconds)
    finally:
        source.close()
    st = loop.stats
    rospy.loginfo(f"controller: {why} after {rt.ticks} ticks; {source.pairs} frames, commands lost "
                  f"{st.commands_lost}, frames lost {st.frames_lost}; sonar clouds {robot.sonar_clouds} "
                  f"({robot.sonar_unmatched} unmatched), readings held back {robot.sonar_gate.held}")
    print(f"controller: end: {why}", flush=True)
    return 0


def _warm_up(loop, frame) -> None:
    """One tick of a throwaway loop on the sensor's first frame, before the motors and the run:
    the guard's and navigator's numba kernels load from their disk cache (or, on a cold cache,
    compile: seconds of CPU holding the GIL) here, not inside the run's first control tick."""
    import math
    import time
    from types import SimpleNamespace

    import rospy

    t0 = time.process_time()
    od = SimpleNamespace(stamp_s=frame.stamp_s, x_m=0.0, y_m=0.0, theta_rad=0.0, v_mps=0.0, omega_radps=0.0,
                         battery_v=math.nan)
    loop.tick(frame.stamp_s, frame, od)
    rospy.loginfo(f"controller: loop warmed up ({time.process_time() - t0:.2f} s CPU)")


def _await_motors(rospy, topic: str, service: str | None) -> None:
    """Block until the robot reports its motors on. With ``~enable:=true`` the controller asks
    for it itself (an explicit opt-in, as ``cpsnav run`` enabling at start); by default someone
    calls ``enable_motors``, and the loop starts only then."""
    import threading

    from std_msgs.msg import Bool

    on = threading.Event()
    sub = rospy.Subscriber(topic, Bool, lambda m: on.set() if m.data else on.clear())
    try:
        if service is not None:
            from std_srvs.srv import Empty

            rospy.wait_for_service(service, timeout=30.0)
            rospy.ServiceProxy(service, Empty)()
        else:
            rospy.loginfo("controller: waiting for the motors (rosservice call %s)", "enable_motors")
        while not on.wait(0.1) and not rospy.is_shutdown():
            pass
    finally:
        sub.unregister()
