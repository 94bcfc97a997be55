"""`cpsnav emulate` as a subprocess: contract lines, truth file, signals, errors, watchdog."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from _poll import wait_until

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "PYTHONUNBUFFERED": "1"}

# A driving client: handshake, ENABLE 1, VEL 500 every 100 ms forever. With --hold, a child
# process inherits the socket first, so killing the client leaves the TCP link open (a hung
# host): only the emulator's watchdog can stop the wheels then.
CLIENT = textwrap.dedent("""
    import socket, subprocess, sys, time
    from p2os.codec import encode_command as E
    from p2os.parser import FrameParser
    host, port = sys.argv[1], int(sys.argv[2])
    s = socket.create_connection((host, port))
    if "--hold" in sys.argv:
        holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                  pass_fds=[s.fileno()])
        print("holder", holder.pid, flush=True)
    p = FrameParser(None)
    for step in (0, 1, 2):
        s.sendall(E(step))
        while not p.feed(s.recv(4096)):
            pass
    s.sendall(E(1, 1) + E(5, 2000) + E(4, 1))
    s.setblocking(False)
    print("driving", flush=True)
    while True:
        s.sendall(E(11, 500))
        try:
            s.recv(65536)
        except BlockingIOError:
            pass
        time.sleep(0.1)
""")


def _start(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "cpsnav", "emulate", *args], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    return proc, line


def _stop(proc: subprocess.Popen, sig=signal.SIGINT) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover - a hang is a failure
        proc.kill()
        proc.wait()
        raise


def _truth_lines(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        if line.endswith("}"):
            out.append(json.loads(line))
    return out


def _wait_truth(path: Path, pred, timeout: float):
    """The first truth record matching ``pred`` within ``timeout`` s, else None."""
    return wait_until(lambda: next((r for r in _truth_lines(path) if pred(r)), None), timeout, every_s=0.02) or None


def test_listening_line_truth_file_and_sigint_exit_0(tmp_path):
    truth = tmp_path / "truth.jsonl"
    proc, line = _start(tmp_path, "--tcp", "127.0.0.1:0", "--truth", str(truth), "--model", "p3dx")
    try:
        assert line.startswith("listening tcp://127.0.0.1:")
        port = int(line.rsplit(":", 1)[1])
        socket.create_connection(("127.0.0.1", port)).close()
        rec = _wait_truth(truth, lambda r: True, 5.0)
        assert rec is not None
        assert set(rec) == {"t", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "motors", "estop", "client"}
        assert rec["client"] == "noconn" and rec["motors"] is False
        wait_until(lambda: len(_truth_lines(truth)) >= 3, 5.0, every_s=0.02)   # asserted below
    finally:
        rc = _stop(proc, signal.SIGINT)
    assert rc == 0
    recs = _truth_lines(truth)
    ts = [r["t"] for r in recs]
    assert len(ts) >= 3 and all(abs((b - a) - 0.1) < 1e-3 for a, b in zip(ts, ts[1:]))


def test_pty_mode_and_sigterm_exit_0(tmp_path):
    proc, line = _start(tmp_path, "--pty", "--sip-ms", "50")
    try:
        assert line.startswith("listening pty /dev/")
        assert os.path.exists(line.split(" ", 2)[2])
    finally:
        rc = _stop(proc, signal.SIGTERM)
    assert rc == 0


def test_port_in_use_and_bad_args_one_line_errors(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "cpsnav", "emulate", "--tcp", f"127.0.0.1:{port}"],
                           cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=20)
    assert r.returncode != 0 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "in use" in r.stderr
    for args in (["--model", "amigobot"], ["--tcp", "h:99999"], ["--sip-ms", "0"], ["--sip-ms", "x"],
                 ["--tcp", ":1", "--pty"]):
        r = subprocess.run([sys.executable, "-m", "cpsnav", "emulate", *args], cwd=tmp_path, env=ENV,
                           capture_output=True, text=True, timeout=20)
        assert r.returncode != 0, args
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, (args, r.stderr)


def _drive_and_kill(tmp_path: Path, hold: bool, sip_ms: str) -> tuple[float, float, list[dict]]:
    truth = tmp_path / "truth.jsonl"
    emu, line = _start(tmp_path, "--tcp", "127.0.0.1:0", "--truth", str(truth), "--sip-ms", sip_ms)
    client = holder = None
    try:
        port = line.rsplit(":", 1)[1]
        script = tmp_path / "client.py"
        script.write_text(CLIENT)
        client = subprocess.Popen([sys.executable, str(script), "127.0.0.1", port] + (["--hold"] if hold else []),
                                  cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, text=True)
        if hold:
            holder = int(client.stdout.readline().split()[1])
        moving = _wait_truth(truth, lambda r: r["v_mps"] >= 0.499 and r["motors"], 10.0)
        assert moving is not None, "client never got the robot to 0.5 m/s"
        t_kill = time.monotonic()
        client.send_signal(signal.SIGKILL)
        client.wait(timeout=5)
        stopped = _wait_truth(truth, lambda r: r["t"] > t_kill and r["v_mps"] == 0.0, 5.0)
        assert stopped is not None, "wheels never stopped"
        return t_kill, stopped["t"], _truth_lines(truth)
    finally:
        if client is not None and client.poll() is None:
            client.kill()
            client.wait()
        if holder is not None:
            try:
                os.kill(holder, signal.SIGKILL)
            except ProcessLookupError:
                pass
        assert _stop(emu) == 0


def test_watchdog_stops_wheels_after_client_sigkill_with_link_held_open(tmp_path):
    # The link stays open (no EOF): only the 2000 ms watchdog can stop the robot.
    t_kill, t_stop, recs = _drive_and_kill(tmp_path, hold=True, sip_ms="50")
    # the watchdog trips 2.0 s after the last command and decelerates to 0 (docs/protocol.md §4.1) at the
    # decel the client set (SETA -300 from CONFIG): 0.5 m/s -> 0 in ~1.67 s
    t_ramp = [r for r in recs if r["t"] > t_kill and r["v_mps"] < 0.499][0]["t"]
    assert 1.8 <= t_ramp - t_kill <= 2.15
    assert 0.5 / 0.3 - 0.15 <= t_stop - t_ramp <= 0.5 / 0.3 + 0.15
    moving_before = [r for r in recs if t_kill < r["t"] < t_kill + 1.8]
    assert moving_before and all(r["v_mps"] >= 0.499 for r in moving_before)
    assert [r for r in recs if r["t"] >= t_stop][0]["client"] == "open"


def test_client_sigkill_closing_the_socket_stops_at_once(tmp_path):
    # Peer EOF counts as CLOSE: the wheels stop on the next cycle, well within 2.1 s.
    t_kill, t_stop, recs = _drive_and_kill(tmp_path, hold=False, sip_ms="100")
    assert t_stop - t_kill <= 2.1
    assert t_stop - t_kill < 0.5
    after = [r for r in recs if r["t"] >= t_stop]
    assert after[0]["client"] == "noconn" and after[0]["motors"] is False


@pytest.mark.parametrize("name", ["€uro", "a" * 300, "", "nul\x00name"])
def test_bad_name_refused_at_start(name, capsys):
    from cpsnav.cli import main

    assert main(["emulate", "--tcp", "127.0.0.1:0", "--name", name]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1 and "--name" in cap.err


def test_unwritable_truth_file_is_named(capsys):
    from cpsnav.cli import main

    assert main(["emulate", "--tcp", "127.0.0.1:0", "--truth", "/dev/full"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "/dev/full" in err and "No space" in err
