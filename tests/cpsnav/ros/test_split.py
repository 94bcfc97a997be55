"""The CPS split (sensor -> controller -> robot) started by the roslaunch file against the
emulator, compared with ``cpsnav sim --realtime``, and its end-to-end latency (depth frame ->
command written to the robot's port) over real TCPROS on loopback.

World: ``single_box``, not the default ``two_boxes``. On this shared 2-core machine (load ~14)
``sim --realtime`` itself does not reproduce its own result on ``two_boxes``: 1 of 4 runs reached
the goal (27.7 s; the others ended 0.8-2.0 m away), because the frame rate (17-20 instead of
30 Hz) and timing vary from run to run and the robust mode's path depends on them. On
``single_box`` it reached the goal in 2 of 2 runs (21.5 s, 20.5 s), so a comparison means something.

Tolerance: both runs reach the goal without collision, goal times within 6 s of each other."""

from __future__ import annotations

import json
import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _rosutil import ROOT, _free_port, poll, stop_process  # noqa: E402

WORLD = "single_box"
SECONDS = 40.0          # sim --realtime reaches this goal at ~21 s
TIME_SLACK_S = 6.0
END = "controller: end: "    # the controller's last stdout line


def _judge(truth: list[dict], world, cfg):
    """(collided, reached, goal time, closest approach to the goal) on the truth lines, times in
    seconds after the motors came on."""
    from hil.realtime import TruthMonitor

    on = [t for t in truth if t["motors"]]
    assert on, "the motors never came on"
    m = TruthMonitor(world, cfg)
    m.t_start = on[0]["t"]
    m.feed(on)
    g = world.goal
    d = min(math.hypot(x["x_m"] - g.x_m, x["y_m"] - g.y_m) for x in on)
    return m.collided, m.reached, m.goal_t, d


def test_three_node_split_reaches_the_goal_like_sim_realtime_and_latency(roscore, tmp_path, ros_node):
    from geometry_msgs.msg import TwistStamped

    from cpsnav.config import CpsnavConfig
    from hil.lockstep import resolve_world

    cfg = CpsnavConfig()
    world = resolve_world(WORLD, cfg)
    # 1. the reference: cpsnav sim --realtime, same world and config
    r = subprocess.run([sys.executable, "-m", "cpsnav", "sim", "--realtime", "--json", WORLD, "--seconds", str(SECONDS)],
                       cwd=ROOT, capture_output=True, text=True, timeout=SECONDS + 60)
    assert r.returncode == 0, r.stderr[-1000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    rt = (s["collided"], s["reached_goal"], s["goal_time_s"], None)

    # 2. the split, by the launch file
    traces, wires = [], []
    lock = threading.Lock()

    def on_trace(m):
        with lock:
            traces.append((m.header.stamp.to_sec(), m.twist.linear.x, m.twist.angular.z))

    def on_wire(m):
        with lock:
            wires.append((m.header.stamp.to_sec(), m.twist.linear.x, m.twist.angular.z))

    subs = [ros_node.Subscriber("/cpsnav/cmd_trace", TwistStamped, on_trace),
            ros_node.Subscriber("/RosAria/cmd_wire", TwistStamped, on_wire)]
    truth = tmp_path / "split-truth.jsonl"
    env = dict(roscore, ROS_PACKAGE_PATH=str(ROOT / "ros"), CPSNAV_PYTHON=sys.executable, PYTHONUNBUFFERED="1")
    launch = subprocess.Popen(["roslaunch", "--wait", "cpsnav_ros", "split.launch", "enable:=true", f"seconds:={SECONDS}", f"world:={WORLD}",
                               "lost_link_timeout:=2.0",   # CI hosts are shared: no SIP for 0.5 s happens
                               f"world_file:={ROOT / 'hil' / 'worlds' / (WORLD + '.yaml')}",
                               f"emulator_port:={_free_port()}", f"truth:={truth}"], env=env, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.extend(launch.stdout), daemon=True)
    reader.start()
    try:
        poll(lambda: any(line.startswith(END) for line in out) or launch.poll() is not None,
             120, "the controller to finish (goal or time limit)")
    finally:
        for sub in subs:
            sub.unregister()
        rc = stop_process(launch, signal.SIGINT, 20)
    text = "".join(out)
    ends = [line.strip() for line in out if line.startswith(END)]
    assert ends, text[-2000:]
    sp = _judge([json.loads(x) for x in truth.read_text().splitlines()], world, cfg)
    print(f"\n{WORLD}: sim --realtime (collided, reached, goal_t, closest) = {rt}; split = {sp}, {ends[0]}")
    assert rt[1] and not rt[0], ("the reference run itself failed", rt)
    assert sp[1] and not sp[0], ("the split did not reach the goal", sp, rt)
    assert abs(sp[2] - rt[2]) <= TIME_SLACK_S, (sp, rt)
    assert ends[0] == END + "goal reached"

    # 3. latency: each traced command (stamped with its depth frame) -> the same (v, w) written
    lat = []
    with lock:
        wire = list(wires)
        for t_frame, v, w in traces:
            hit = next((tw for tw, v2, w2 in wire if v2 == v and w2 == w and tw >= t_frame), None)
            if hit is not None and (v, w) != (0.0, 0.0):
                lat.append(hit - t_frame)
    assert len(lat) >= 100, (len(traces), len(wire))
    lat.sort()
    p50, p95 = statistics.median(lat), lat[int(0.95 * (len(lat) - 1))]
    print(f"end-to-end latency depth frame -> robot port over TCPROS: n={len(lat)} median {1e3 * p50:.1f} ms, "
          f"p95 {1e3 * p95:.1f} ms, max {1e3 * lat[-1]:.1f} ms")
    assert 0 < p50 < 0.5, p50   # measured 0.05-0.12 s under a load average of 14 on 2 cores
