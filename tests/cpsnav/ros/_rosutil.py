"""Helpers of the ROS tests: roscore on a free port, the emulator process, polling."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from _poll import poll  # noqa: F401 - the suite's poll-with-a-deadline helper, used by the ROS tests

ROOT = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_process(p: subprocess.Popen, sig=signal.SIGINT, timeout_s: float = 10.0) -> int | None:
    """Signal the process group we started, escalate to SIGKILL; always reaped."""
    if p.poll() is None:
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            pass
        try:
            p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    return p.returncode


def _roscore(tmp_path_factory):
    pytest.importorskip("rospy", reason="Debian's ROS 1 (python3-rospy) not importable: "
                                        "run tools/bootstrap.sh as root on Debian")
    import shutil

    if shutil.which("roscore") is None:
        pytest.skip("roscore not on PATH (Debian ros-core not installed)")
    import rosgraph

    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    home = tmp_path_factory.mktemp("ros_home")
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_HOME=str(home), ROS_LOG_DIR=str(home / "log"),
               ROS_IP="127.0.0.1")
    env.pop("ROS_HOSTNAME", None)
    proc = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    old = {k: os.environ.get(k) for k in ("ROS_MASTER_URI", "ROS_HOME", "ROS_LOG_DIR", "ROS_IP")}
    os.environ.update({k: env[k] for k in old})
    try:
        poll(lambda: rosgraph.is_master_online(uri) or proc.poll() is not None, 30, "roscore to come up")
        if proc.poll() is not None:
            raise AssertionError(f"roscore exited: {proc.stderr.read().decode(errors='replace')[-500:]}")
        yield env
    finally:
        stop_process(proc)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class Emulator:
    """``cpsnav emulate --tcp 127.0.0.1:0 --truth FILE`` in its own process group."""

    def __init__(self, tmp: Path, *extra: str) -> None:
        self.truth_path = tmp / "truth.jsonl"
        self.proc = subprocess.Popen([sys.executable, "-m", "cpsnav", "emulate", "--tcp", "127.0.0.1:0",
                                      "--truth", str(self.truth_path), *extra], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        line = self.proc.stdout.readline().strip()
        assert line.startswith("listening tcp://"), (line, self.proc.stderr.read() if self.proc.poll() else "")
        self.url = "socket://" + line.removeprefix("listening tcp://")

    def truth(self) -> list[dict]:
        if not self.truth_path.exists():
            return []
        out = []
        for line in self.truth_path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:   # the line being written right now
                pass
        return out

    def close(self) -> None:
        stop_process(self.proc)


def _emulator(tmp_path):
    e = Emulator(tmp_path)
    try:
        yield e
    finally:
        e.close()


def start_node(env, *ros_args: str, role: str = "robot") -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cpsnav", "ros", "--role", role, *ros_args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def ros_cli(env, *argv: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), env=env, capture_output=True, text=True, timeout=timeout)


def call_empty(name: str, timeout_s: float = 30.0) -> None:
    """Call a std_srvs/Empty service from the test's own rospy node (as ``rosservice call``
    does, without starting a process for it)."""
    import rospy
    from std_srvs.srv import Empty

    rospy.wait_for_service(name, timeout=timeout_s)
    rospy.ServiceProxy(name, Empty)()


def node_api(node: str):
    """The XML-RPC API of a running node (``rosnode``'s view), or None if it is not registered."""
    import xmlrpc.client

    import rosgraph

    try:
        return xmlrpc.client.ServerProxy(rosgraph.Master("/cpsnav_test").lookupNode(node))
    except Exception:   # not (yet, or any more) registered
        return None


def kill_node(node: str, timeout_s: float = 10.0) -> None:
    """What ``rosnode kill`` does: ask the node to shut down through its own API; returns once
    its API no longer answers. (rospy may close its server before the reply is out: xmlrpc's
    retry then meets a refused connection, which is the node being gone.)"""
    api = node_api(node)
    assert api is not None, f"{node} is not running"
    try:
        api.shutdown("/cpsnav_test", "killed by the test")
    except OSError:
        pass

    def gone():
        try:
            node_api(node).getPid("/cpsnav_test")
        except Exception:   # refused, reset, or unregistered
            return True
        return False
    poll(gone, timeout_s, f"{node} to shut down")


#: nodes the master keeps across tests: its own logger and the test process's probe (``ros_node``)
_KEEP = ("/rosout", "/cpsnav_test_probe")


def forget_dead_nodes() -> list[str]:
    """Unregister from the master every node but :data:`_KEEP` (what ``rosnode cleanup`` does,
    without its prompt); called between tests, when every process a test started is stopped.

    A node killed before it unregistered stays on the master with its XML-RPC address. Once a
    later node binds that (ephemeral) port and another one registers the dead node's name, the
    master sends its "new node registered with same name" shutdown to that address: to the wrong
    node. Seen in a cold-cache run: the loss test's RosAria node was shut down at start-up by the
    new /cpsnav_sensor, the split fixture's sensor having held the same port before it was killed.
    Returns the node names it unregistered."""
    import rosgraph

    master = rosgraph.Master("/cpsnav_test")
    pubs, subs, srvs = master.getSystemState()
    names = {n for _, nodes in (*pubs, *subs, *srvs) for n in nodes}
    stale = sorted(n for n in names if not n.startswith(_KEEP))
    for n in stale:
        try:
            api = master.lookupNode(n)
        except rosgraph.MasterError:   # unregistered meanwhile
            continue
        as_node = rosgraph.Master(n)
        for topic, nodes in pubs:
            if n in nodes:
                as_node.unregisterPublisher(topic, api)
        for topic, nodes in subs:
            if n in nodes:
                as_node.unregisterSubscriber(topic, api)
        for service, nodes in srvs:
            if n in nodes:
                try:
                    as_node.unregisterService(service, master.lookupService(service))
                except rosgraph.MasterError:
                    pass
    return stale
