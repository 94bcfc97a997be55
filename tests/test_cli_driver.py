"""The driver CLI contract: `cpsnav status`, `cpsnav drive`, `cpsnav dump`, and their errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpsnav.cli import main

pytest.importorskip("hil")
try:
    from hil.emulator import ArcosEmulator
    from hil.link import TcpEmulatorServer
except Exception as exc:  # pragma: no cover - emulator written concurrently
    pytest.skip(f"hil emulator not importable: {exc}", allow_module_level=True)

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def tcp_robot():
    srv = TcpEmulatorServer(port=0, emulator=ArcosEmulator("p3dx"))
    host, port = srv.address
    srv.url_socket = f"socket://{host}:{port}"
    yield srv
    srv.close()


def _run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_status_contract_in_process(capsys):
    rc, out, err = _run(["status", "--port", "emu://?model=p3dx-sh", "--seconds", "0.6"], capsys)
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    d = json.loads(lines[0])
    assert set(d) == {"name", "type", "subtype", "battery_v", "motors_enabled", "estop", "pose", "sip_hz"}
    assert (d["type"], d["subtype"]) == ("Pioneer", "p3dx-sh")
    assert set(d["pose"]) == {"x_m", "y_m", "theta_rad"}
    assert d["pose"] == {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}
    assert d["motors_enabled"] is False and d["estop"] is False
    assert 8.0 <= d["sip_hz"] <= 12.0
    assert 10.0 <= d["battery_v"] <= 14.0


def test_status_over_tcp_mobilesim_profile(tcp_robot, capsys):
    rc, out, err = _run(["status", "--port", tcp_robot.url_socket, "--seconds", "0.5"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert d["subtype"] == "p3dx"


def test_drive_enables_drives_stops_disables_closes(tcp_robot, capsys):
    rc, out, err = _run(["drive", "--port", tcp_robot.url_socket, "--v", "0.3", "--w", "0.0",
                         "--seconds", "1.0"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert set(d) == {"x_m", "y_m", "theta_rad"}
    tr = tcp_robot.truth
    assert not tr.motors and tr.v_mps == 0.0
    assert tr.client_state.lower() != "open"
    assert d["x_m"] > 0.1
    assert d["x_m"] == pytest.approx(tr.odo_x_m, abs=0.01)
    assert abs(d["y_m"]) < 0.01


def test_dump_prints_every_packet_both_ways(capsys):
    rc, out, err = _run(["dump", "--port", "emu://?model=p3dx", "--seconds", "0.35"], capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0].split()[1:] == ["->", "SYNC0|PULSE"]
    assert any("<- SYNC2" in ln and "subtype='p3dx'" in ln for ln in lines)
    assert any("-> SETA -300" in ln for ln in lines)
    assert any("<- CONFIG" in ln for ln in lines)
    assert sum("<- SIP 0x32" in ln for ln in lines) >= 3
    assert lines[-1].split()[1:] == ["->", "CLOSE", "1"]
    for ln in lines:
        float(ln.split()[0])                     # every line starts with a timestamp


def _cli(*args, timeout=30):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "cpsnav", *args], capture_output=True, text=True,
                       timeout=timeout, env=env, cwd=REPO)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def _one_line_error(rc, err):
    assert rc != 0
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_error_no_such_port():
    rc, out, err, _ = _cli("status", "--port", "/dev/ttyDOES_NOT_EXIST")
    _one_line_error(rc, err)
    assert "/dev/ttyDOES_NOT_EXIST" in err and out == ""


def test_error_connection_refused(capsys):
    rc, out, err = _run(["status", "--port", "socket://127.0.0.1:1"], capsys)
    _one_line_error(rc, err)


def test_error_no_answer_within_timeout(capsys):
    from _lines import SilentLine

    with SilentLine() as line:          # a serial line nobody answers on
        rc, out, err = _run(["status", "--port", line.device, "--timeout", "1.0"], capsys)
        t_done = time.monotonic()
    _one_line_error(rc, err)
    assert "1 s" in err or "within" in err
    # from the first handshake byte on the line: gave up after the 1 s asked for, not the 5 s default
    # (a lower bound would be load-dependent: the line's reader may note that byte late)
    assert line.first_byte_s is not None
    assert t_done - line.first_byte_s < 1.0 + 1.0


def test_error_unknown_subtype(capsys):
    from p2os.models import RobotModel
    srv = TcpEmulatorServer(port=0, emulator=ArcosEmulator(RobotModel(subtype="foo-bar")))
    try:
        host, port = srv.address
        rc, out, err = _run(["status", "--port", f"socket://{host}:{port}"], capsys)
    finally:
        srv.close()
    _one_line_error(rc, err)
    assert "foo-bar" in err


@pytest.mark.parametrize("argv", [
    ["drive", "--port", "emu://", "--v", "fast", "--w", "0", "--seconds", "1"],
    ["drive", "--port", "emu://", "--v", "0.1", "--w", "nan", "--seconds", "1"],
    ["drive", "--port", "emu://", "--v", "0.1", "--w", "0", "--seconds", "-2"],
    ["status", "--port", "emu://", "--timeout", "0"],
    ["status"],
])
def test_error_bad_arguments(argv):
    rc, out, err, _ = _cli(*argv)
    assert rc == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_error_unknown_robot_override(capsys):
    rc, out, err = _run(["status", "--port", "emu://", "--robot", "no-such-robot"], capsys)
    _one_line_error(rc, err)


def test_huge_timeout_is_clamped_not_an_overflow(capsys):
    rc, out, err = _run(["status", "--port", "emu://", "--timeout", "1e10", "--seconds", "0.3"], capsys)
    assert rc == 0, err
    assert json.loads(out)["subtype"] == "p3dx-sh"


@pytest.mark.parametrize("url,word", [
    ("emu://?name=%00%ff", "name"), ("emu://?delay_ms=nan", "delay_ms"), ("emu://?jitter_ms=inf", "jitter_ms"),
    ("emu://?baud=-9600", "baud"), ("emu://?unplug_at=nan", "unplug_at"), ("emu://?estop_at=-1", "estop_at"),
    ("emu://?name=" + "x" * 300, "name"),
])
def test_bad_emu_url_refused_at_open(url, word, capsys):
    t0 = time.monotonic()
    rc, out, err = _run(["status", "--port", url], capsys)
    _one_line_error(rc, err)
    assert word in err and out == ""
    assert time.monotonic() - t0 < 2.0          # refused at open, not after a handshake timeout


def test_dump_into_a_closed_pipe_exits_promptly_and_quietly():
    env = dict(os.environ, PYTHONPATH=str(REPO))
    t0 = time.monotonic()
    dump = subprocess.Popen([sys.executable, "-m", "cpsnav", "dump", "--port", "emu://", "--seconds", "20"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=REPO)
    head = [dump.stdout.readline() for _ in range(2)]      # `| head -2`
    dump.stdout.close()
    rc = dump.wait(timeout=15)
    err = dump.stderr.read().decode()
    assert b"SYNC0" in head[0]
    assert rc == 0 and err == "", err                      # exit 0 (as for --seconds), no traceback
    assert time.monotonic() - t0 < 10.0                     # not the 20 s asked for


class _Absurd(ArcosEmulator):
    """A robot reporting nonsense: battery 6553.5 V, wheels never at rest."""

    def _sip_packet(self, t_us):
        from p2os.codec import decode_sip, encode_sip
        from dataclasses import replace

        sip = decode_sip(super()._sip_packet(t_us)[3:-2])
        return encode_sip(replace(sip, lvel=40, rvel=40, batteryx10=65535))


def test_absurd_robot_data_warned_and_refused(capsys):
    srv = TcpEmulatorServer(port=0, emulator=_Absurd(config_overrides={"transvelmax": 65535}))
    try:
        url = f"socket://{srv.address[0]}:{srv.address[1]}"
        rc, out, err = _run(["status", "--port", url, "--seconds", "0.3"], capsys)
        assert rc == 0, err
        assert json.loads(out)["battery_v"] is None            # not 6553.5
        assert "warning" in err and "6553.5" in err and "transvelmax 65535" in err
        # CONFIG TransVelMax 65535 mm/s is not believed: the model's 1.2 m/s limits --v 40
        rc, out, err = _run(["drive", "--port", url, "--v", "40", "--w", "0", "--seconds", "1"], capsys)
        assert rc == 2 and "limit of 1.2 m/s" in err and "Traceback" not in err
        # the wheels never report rest: an error, not exit 0 with a pose that is not final
        rc, out, err = _run(["drive", "--port", url, "--v", "0.1", "--w", "0", "--seconds", "0.3"], capsys)
        assert rc == 1 and "did not report rest" in err and out == ""
    finally:
        srv.close()
