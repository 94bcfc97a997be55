"""The CPS split (sensor -> controller -> robot) started by the roslaunch file against the
emulator, with a real ``rosbag record`` of it: compared with ``cpsnav sim --realtime``, its
end-to-end latency (depth frame -> command written to the robot's port) over real TCPROS on
loopback, and the bag replayed by ``cpsnav replay``.

One launch serves the three tests (module fixture): it is the costly part (four processes and a
run in real time).

World, tolerance: see :data:`WORLD` and :func:`test_split_reaches_the_goal_like_sim_realtime`."""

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
from _rosutil import ROOT, _free_port, call_empty, kill_node, node_api, poll, stop_process  # noqa: E402

WORLD = "two_boxes"     # the default world (issue 12)
#: a 320x240 camera (the default config otherwise) for the test: a quarter of the rendering and
#: of the bag (9 MB/s of 32FC1 depth instead of 37), same path to the goal in lockstep (20.37 s vs
#: 20.33 s at 640x480)
CONFIG = "camera:\n  width: 320\n  height: 240\n"
SECONDS = 40.0          # sim --realtime reaches this goal at ~20 s
TIME_SLACK_S = 6.0
END = "controller: end: "    # the controller's last stdout line
#: the robot driver's lost-link limit on both sides (default 0.5 s: a shared, loaded host went
#: longer than that without processing a SIP, in sim --realtime as in the split's robot node)
LOST_LINK_S = 2.0
BAG_NODE = "cpsnav_bag"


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


def _outbound(node: str, topic: str, peer: str) -> bool:
    """Is ``node`` connected to ``peer`` on ``topic`` (its own bus info: a real TCPROS link, not
    just the master's registration)?"""
    api = node_api(node)
    try:
        _, _, info = api.getBusInfo("/cpsnav_test")
    except Exception:   # not up yet
        return False
    return any(c[4] == topic and c[2] == "o" and str(c[1]).startswith(peer) for c in info)


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.fixture(scope="module")
def split_run(roscore, tmp_path_factory, ros_node, camera_kernels):
    from geometry_msgs.msg import TwistStamped

    from cpsnav.ros.split import CONFIG_TOPIC, DEPTH_TOPIC, DIAG_TOPIC, GROUND_TOPIC, INFO_TOPIC, REPLAY_TOPICS, RUN_TOPIC

    tmp = tmp_path_factory.mktemp("split")
    traces, wires = [], []
    lock = threading.Lock()

    def on_trace(m):
        with lock:
            traces.append((m.header.stamp.to_sec(), m.twist.linear.x, m.twist.angular.z))

    def on_wire(m):
        with lock:
            wires.append((m.header.stamp.to_sec(), m.twist.linear.x, m.twist.angular.z))

    from std_msgs.msg import String

    sonar = {"ticks": 0, "with_echoes": 0, "near": 0}

    def on_diag(m):   # the controller's tick records: the odometry the loop took, with its echoes
        d = json.loads(m.data)
        if d.get("kind") != "tick" or not d.get("odometry"):
            return
        with lock:
            sonar["ticks"] += 1
            echoes = d["odometry"].get("sonars") or []
            sonar["with_echoes"] += bool(echoes)
            sonar["near"] += any(r < 1.0 for _, r in echoes)

    subs = [ros_node.Subscriber("/cpsnav/cmd_trace", TwistStamped, on_trace),
            ros_node.Subscriber("/RosAria/cmd_wire", TwistStamped, on_wire),
            ros_node.Subscriber(DIAG_TOPIC, String, on_diag, queue_size=200)]
    truth = tmp / "split-truth.jsonl"
    bag = tmp / "run.bag"
    config = tmp / "camera.yaml"
    config.write_text(CONFIG)
    env = dict(roscore, ROS_PACKAGE_PATH=str(ROOT / "ros"), CPSNAV_PYTHON=sys.executable, PYTHONUNBUFFERED="1")
    # Debian's rosbag, recording the topics docs/ros.md lists, started before the nodes
    rec = subprocess.Popen(["rosbag", "record", "-O", str(bag), f"__name:={BAG_NODE}", *REPLAY_TOPICS,
                            "/RosAria/pose", "/RosAria/cmd_vel"], env=env, cwd=tmp,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    launch = subprocess.Popen(["roslaunch", "--wait", "cpsnav_ros", "split.launch", f"seconds:={SECONDS}",
                               f"world:={WORLD}", f"config:={config}", f"lost_link_timeout:={LOST_LINK_S}",
                               f"world_file:={ROOT / 'hil' / 'worlds' / (WORLD + '.yaml')}",
                               f"emulator_port:={_free_port()}", f"truth:={truth}"], env=env, cwd=tmp,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.extend(launch.stdout), daemon=True)
    reader.start()

    def alive():
        if launch.poll() is not None:
            raise AssertionError("".join(out)[-2000:])
        return True

    t0 = time.monotonic()
    try:
        # the run starts only with the motors on: first the bag must hear every replay topic
        links = [("/cpsnav_sensor", t) for t in (DEPTH_TOPIC, INFO_TOPIC)] + \
                [("/cpsnav_controller", t) for t in (DIAG_TOPIC, CONFIG_TOPIC, RUN_TOPIC, GROUND_TOPIC)]
        poll(lambda: alive() and all(_outbound(n, t, "/" + BAG_NODE) for n, t in links), 120,
             "rosbag record connected to the sensor and the controller")
        # the reference, cpsnav sim --realtime with the same world and config, runs alongside
        # (the same load for both, and half the test's time). Started once the nodes are up: started
        # with them, the start-ups together starved the robot node's link (no SIP for 2 s, 2 of 6 runs)
        ref = subprocess.Popen([sys.executable, "-m", "cpsnav", "sim", "--realtime", "--json", WORLD,
                                "--config", str(config), "--seconds", str(SECONDS),
                                "--lost-link-timeout", str(LOST_LINK_S)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            call_empty("/RosAria/enable_motors", 60)
        except Exception as exc:
            raise AssertionError(f"enable_motors: {exc}; launch alive: {launch.poll() is None}; "
                                 f"{''.join(out)[-3000:]}") from None
        t_on = time.monotonic()
        poll(lambda: any(line.startswith(END) for line in out) or launch.poll() is not None,
             SECONDS + 60, "the controller to finish (goal or time limit)")
        t_end = time.monotonic()
        ref_out, ref_err = ref.communicate(timeout=SECONDS + 60)
        print(f"\nsplit fixture: nodes up and recorded {t_on - t0:.1f} s, run {t_end - t_on:.1f} s, "
              f"reference done {time.monotonic() - t_end:.1f} s later")
    finally:
        for sub in subs:
            sub.unregister()
        rc_launch = stop_process(launch, signal.SIGINT, 20)
        # rosbag's C++ recorder finishes the bag (index, .active -> .bag) on SIGINT. Its Python
        # wrapper (`rosbag record`) may exit non-zero on it: Debian's 1.15 chains to the previous
        # handler, which is not callable when SIGINT was ignored at its start (a background job)
        stop_process(rec, signal.SIGINT, 20)
        poll(lambda: _group_gone(rec.pid), 20, "rosbag's recorder to finish the bag")
        if "ref" in locals():
            stop_process(ref)
    with lock:
        yield {"out": out, "truth": truth, "bag": bag, "traces": list(traces), "wires": list(wires),
               "rc_launch": rc_launch, "bag_stderr": rec.stderr.read(),
               "ref": (ref.returncode, ref_out, ref_err), "config": config, "sonar": dict(sonar)}


def test_split_reaches_the_goal_like_sim_realtime(split_run):
    """Tolerance: both reach the goal without collision, goal times within TIME_SLACK_S."""
    from hil.lockstep import resolve_world

    from cpsnav.config import load_config

    cfg = load_config(split_run["config"])
    world = resolve_world(WORLD, cfg)
    text = "".join(split_run["out"])
    ends = [line.strip() for line in split_run["out"] if line.startswith(END)]
    assert ends, text[-2000:]
    sp = _judge([json.loads(x) for x in split_run["truth"].read_text().splitlines()], world, cfg)
    rc, ref_out, ref_err = split_run["ref"]
    assert rc == 0, ref_err[-1000:]
    s = json.loads(ref_out.strip().splitlines()[-1])
    rt = (s["collided"], s["reached_goal"], s["goal_time_s"], None)
    print(f"\n{WORLD}: sim --realtime (collided, reached, goal_t, closest) = {rt}; split = {sp}, {ends[0]}")
    why = {k: s.get(k) for k in ("end_reason", "sim_time_s", "wall_time_s", "ticks", "stale_ticks", "gap_stops",
                                 "distance_m", "final_pose", "max_stall_s", "min_clearance_m")}
    assert rt[1] and not rt[0], ("the reference run itself failed", rt, why, ref_err[-1500:])
    assert sp[1] and not sp[0], ("the split did not reach the goal", sp, rt)
    assert abs(sp[2] - rt[2]) <= TIME_SLACK_S, (sp, rt)
    assert ends[0] == END + "goal reached"


def test_split_controller_takes_the_robots_sonar(split_run):
    """The RosAria node's sonar cloud reaches the controller's loop (its collision guard) as the
    echoes of odometry samples, as the driver's SIPs give them to `cpsnav run`: the tick records
    carry them, and the controller matched (nearly) every cloud to the pose it came with."""
    s = split_run["sonar"]
    log = [line for line in split_run["out"] if "controller: " in line and " ticks; " in line]
    print(f"\nsplit sonar: {s}; {log[-1].strip() if log else None}")
    assert s["ticks"] > 100, s
    # echoes with a new range come with most poses while the robot drives; two_boxes passes its
    # boxes at about 0.35 m, so some are nearer than the guard's 1 m
    assert s["with_echoes"] > 0.2 * s["ticks"] and s["near"] > 0, s
    assert log, split_run["out"][-20:]
    clouds = int(log[-1].split("sonar clouds ")[1].split()[0])
    unmatched = int(log[-1].split("sonar clouds ")[1].split("(")[1].split()[0])
    assert clouds > 100 and unmatched <= 0.1 * clouds, log[-1]


def test_split_end_to_end_latency(split_run):
    """Each traced command (stamped with its depth frame) -> the same (v, w) written to the port."""
    lat = []
    for t_frame, v, w in split_run["traces"]:
        hit = next((tw for tw, v2, w2 in split_run["wires"] if v2 == v and w2 == w and tw >= t_frame), None)
        if hit is not None and (v, w) != (0.0, 0.0):
            lat.append(hit - t_frame)
    assert len(lat) >= 100, (len(split_run["traces"]), len(split_run["wires"]))
    lat.sort()
    p50, p95 = statistics.median(lat), lat[int(0.95 * (len(lat) - 1))]
    print(f"\nend-to-end latency depth frame -> robot port over TCPROS: n={len(lat)} median {1e3 * p50:.1f} ms, "
          f"p95 {1e3 * p95:.1f} ms, max {1e3 * lat[-1]:.1f} ms")
    assert 0 < p50 < 0.5, p50   # measured 0.05-0.12 s under a load average of 14 on 2 cores


def test_rosbag_record_of_the_split_replays(split_run, tmp_path):
    """``rosbag record`` of the split's topics -> ``cpsnav replay run.bag --json``: every tick the
    controller ran is in the bag with the very depth frame it used; the replay re-runs them with
    the recorded config and ground model. Its commands equal the recorded ones for as long as
    the controller saw every frame the sensor rendered: guidance keeps state (its turn latch),
    which the sensor advanced on frames the controller then skipped (it takes the newest)."""
    from cpsnav.runtime import read_ticks

    bag = split_run["bag"]
    assert bag.exists() and not bag.with_name(bag.name + ".active").exists(), split_run["bag_stderr"][-1000:]
    r = subprocess.run([sys.executable, "-m", "cpsnav", "replay", str(bag), "--json"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-1000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    ticks = [line for line in split_run["out"] if "controller: " in line and " ticks; " in line]
    n_ticks = int(ticks[-1].split(" after ")[1].split()[0]) if ticks else None
    print(f"\nreplay of the rosbag: {res}; controller ticks {n_ticks}")
    assert res["ticks"] == n_ticks, (res, n_ticks)
    # rosbag record is a TCPROS subscriber: it may drop a 300 KB depth message when it falls
    # behind (seen once in a fresh-clone CI run on a cold kernel cache: 1 of 622 ticks' frames)
    assert res["missing_frames"] <= 0.01 * n_ticks, res
    assert res["frames"] >= 0.5 * n_ticks and res["ground"] == "recorded", res
    assert res["goal"] is not None
    if res["identical"]:
        return
    rec = read_ticks(bag)   # (reads the whole bag again: only when the commands differ)
    used = [tk for tk in rec.ticks if tk.frame is not None]
    assert len(used) > 0.5 * len(rec.ticks)
    # identical commands up to the first sensor frame the controller did not get
    seqs = [tk.raw["frame_seq"] for tk in used]
    skip = next((i for i in range(1, len(seqs)) if seqs[i] != seqs[i - 1] + 1), None)
    from cpsnav.runtime import replay_recording

    _, rows = replay_recording(bag)
    upto = len(rows) if skip is None else rec.ticks.index(used[skip])
    assert upto > 0
    diff = [(t, old, new) for t, _f, _o, old, new in rows[:upto] if old != new]
    assert not diff, diff[:3]
    assert skip is not None, ("the controller saw every frame, yet the replay differs", res)


LOSS_CMD, LOSS_SENSOR = "30%/5", "10%/3"


def test_loss_at_the_node_boundary_is_the_seeded_gilbert_elliott_and_the_robot_stops(roscore, tmp_path, ros_node,
                                                                                    camera_kernels):
    """The launch file's ``loss_cmd`` / ``loss_sensor`` (the controller's Gilbert-Elliott links):
    every tick's loss is the seeded channel's decision for that packet, a lost command is no
    ``cmd_vel`` on the wire, and when the sensor node dies (total loss) the robot is stopped.
    Open loop for speed: the in-process emulator (``emu://``) and a fixed synthetic camera."""
    import numpy as np
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    from cpsnav.channel import GilbertElliott
    from cpsnav.cli.sim import parse_loss
    from cpsnav.config import CpsnavConfig
    from cpsnav.loop import Channels
    from cpsnav.ros.split import CONFIG_TOPIC, DIAG_TOPIC

    # the stated rate and burst: what the parameters give, on a long run of the same channel
    for text, loss, burst in ((LOSS_CMD, 0.30, 5.0), (LOSS_SENSOR, 0.10, 3.0)):
        spec = parse_loss(text, "loss")
        ge = GilbertElliott(spec.p, spec.r, spec.loss_good, spec.loss_bad, seed=7)
        lost = np.array([not ge.deliver() for _ in range(100_000)])
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
        assert abs(lost.mean() - loss) < 0.01 and abs(runs.mean() - burst) < 0.15 * burst, (text, lost.mean(), runs.mean())

    lock = threading.Lock()
    ticks, cfg_rec, wire, pose = [], [], [0], [None]

    def on_diag(m):
        d = json.loads(m.data)
        with lock:
            if d.get("kind") == "tick":
                ticks.append(d)

    def on_cfg(m):
        with lock:
            cfg_rec.append(json.loads(m.data))

    def on_cmd(_m):
        with lock:
            wire[0] += 1

    def on_pose(m):
        with lock:
            pose[0] = m

    subs = [ros_node.Subscriber(DIAG_TOPIC, String, on_diag), ros_node.Subscriber(CONFIG_TOPIC, String, on_cfg),
            ros_node.Subscriber("/RosAria/cmd_vel", Twist, on_cmd, tcp_nodelay=True),
            ros_node.Subscriber("/RosAria/pose", Odometry, on_pose)]
    config = tmp_path / "camera.yaml"
    config.write_text(CONFIG)
    env = dict(roscore, ROS_PACKAGE_PATH=str(ROOT / "ros"), CPSNAV_PYTHON=sys.executable, PYTHONUNBUFFERED="1")
    launch = subprocess.Popen(["roslaunch", "--wait", "cpsnav_ros", "split.launch", "emulator:=false", "port:=emu://",
                               "depth:=sim:builtin:two_boxes?realtime=1&fps=10", f"world:={WORLD}", f"config:={config}",
                               f"loss_cmd:={LOSS_CMD}", f"loss_sensor:={LOSS_SENSOR}", "seconds:=6",
                               f"lost_link_timeout:={LOST_LINK_S}"], env=env, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out: list[str] = []
    threading.Thread(target=lambda: out.extend(launch.stdout), daemon=True).start()
    me = ros_node.get_name()

    def alive():
        if launch.poll() is not None:
            raise AssertionError("".join(out)[-2000:])
        return True

    try:
        poll(lambda: alive() and _outbound("/cpsnav_controller", DIAG_TOPIC, me)
             and _outbound("/cpsnav_controller", "/RosAria/cmd_vel", me), 120, "the probe connected to the controller")
        call_empty("/RosAria/enable_motors", 60)
        def driving():
            with lock:
                n, od = len(ticks), pose[0]
            # in motion (driving or turning: the navigator may turn on the spot first)
            return alive() and n >= 45 and od is not None and (abs(od.twist.twist.linear.x) > 0.05
                                                               or abs(od.twist.twist.angular.z) > 0.1)

        try:
            poll(driving, 30, "1.5 s of lossy driving")
        except AssertionError as exc:
            with lock:
                why = {r: sum(t["reason"] == r for t in ticks) for r in {t["reason"] for t in ticks}}
                v = [round(t["v"], 3) for t in ticks[-10:]]
            raise AssertionError(f"{exc}: {len(ticks)} ticks {why}, last commands v {v}, "
                                 f"pose {pose[0] and pose[0].twist.twist}; {''.join(out)[-1500:]}") from None
        t_kill = time.monotonic()
        with lock:
            n_kill = len(ticks)
        try:
            kill_node("/cpsnav_sensor")
        except Exception as exc:
            raise AssertionError(f"rosnode kill /cpsnav_sensor: {exc!r}; {''.join(out)[-3000:]}") from None
        # total loss of the sensor link: the controller ramps to zero, then stops (depth_gap_s)
        p = CpsnavConfig().loop
        poll(lambda: abs(pose[0].twist.twist.linear.x) < 1e-3 and abs(pose[0].twist.twist.angular.z) < 1e-3,
             p.stale_s + p.ramp_s + p.depth_gap_s + 2.0, "the robot at rest after the sensor died")
        t_rest = time.monotonic()
        poll(lambda: any(line.startswith(END) for line in out), 30, "the controller to end")
        ends = [line for line in out if "controller: " in line and " ticks; " in line]
        poll(lambda: ends and len(ticks) >= int(ends[-1].split(" after ")[1].split()[0]), 5, "every tick record")
        try:
            poll(lambda: wire[0] >= sum(t["deliver"] or t["stop"] for t in ticks) + 2, 5, "the last cmd_vel")
        except AssertionError as exc:
            raise AssertionError(f"{exc}: {wire[0]} cmd_vel, expected {sum(t['deliver'] or t['stop'] for t in ticks) + 2}"
                                 f" ({len(ticks)} ticks)") from None
    finally:
        for sub in subs:
            sub.unregister()
        stop_process(launch, signal.SIGINT, 20)
    with lock:
        tk, n_wire, rec = list(ticks), wire[0], cfg_rec[-1]
    assert tk[-1]["reason"] == "depth_gap" and tk[-1]["stop"]
    ch = Channels.from_config(CpsnavConfig.from_mapping(rec["config"]), int(rec["seed"]))
    f_lost = [t["frame_lost"] for t in tk if t.get("frame_seq") is not None]
    c_lost = [t["command_lost"] for t in tk if not t["stop"]]
    assert f_lost == [not ch.sensor.transmit(i, 0.0) for i in range(len(f_lost))]
    assert c_lost == [not ch.command.transmit(i, 0.0) for i in range(len(c_lost))]
    # a lost command is no message on the wire (hold: the robot's lease runs on); stops and the
    # final zero command (2) are local safety actions and always go out
    expected = sum(t["deliver"] or t["stop"] for t in tk) + 2
    print(f"\nloss at the node boundary: sensor killed at tick {n_kill}, robot at rest {t_rest - t_kill:.2f} s later; "
          f"{sum(c_lost)}/{len(c_lost)} commands lost "
          f"({sum(f_lost)}/{len(f_lost)} sensor packets), {n_wire} cmd_vel on the wire of {len(tk)} ticks")
    assert sum(c_lost) > 0.1 * len(c_lost) and sum(f_lost) > 0
    assert n_wire == expected, (n_wire, expected)
