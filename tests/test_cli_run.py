"""`cpsnav run` against the in-process emulator (emu://) with a sim: depth source."""

from __future__ import annotations

import threading

import pytest

import hil  # noqa: F401 - emu://
from hil.paths import worlds_dir
from cpsnav.cli import main


def test_run_cli_for_a_few_ticks(capsys):
    assert main(["run", "--port", "emu://", "--depth", f"sim:{worlds_dir() / 'single_box.yaml'}",
                 "--seconds", "1.0", "--quiet"]) in (0,)
    err = capsys.readouterr().err
    assert "ticks" in err and "track" in err


@pytest.mark.parametrize("flag, want", [([], 0.5), (["--lost-link-timeout", "3"], 3.0)])
def test_run_lost_link_timeout_reaches_the_driver(capsys, monkeypatch, flag, want):
    import p2os.robot as pr

    robots = []
    real_connect = pr.connect

    def connect(*a, **kw):
        robots.append(real_connect(*a, **kw))
        return robots[-1]

    monkeypatch.setattr(pr, "connect", connect)
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:empty", "--seconds", "0.2", "--quiet",
                 *flag]) == 0, capsys.readouterr().err
    assert [r.connection.cfg.lost_link_s for r in robots] == [want]


def test_run_bad_depth_url_is_one_line_error(capsys):
    assert main(["run", "--port", "emu://", "--depth", "nosuch://x", "--seconds", "1"]) == 1
    err = capsys.readouterr().err
    assert "nosuch" in err and err.count("\n") == 1


def _world_source():
    from cpsnav.depth import open_source

    return open_source(f"sim:{worlds_dir() / 'empty.yaml'}?realtime=1")


def test_stop_request_mid_run_leaves_the_emulated_robot_stopped():
    import p2os.robot as pr
    from cpsnav.cli.run import RealtimeLoop, _ground_for
    from cpsnav.config import load_config
    from hil.lockstep import build_loop

    cfg = load_config()
    src = _world_source()
    robot = pr.connect("emu://", lease_s=cfg.loop.lease_s)
    try:
        emu = robot.transport.emulator
        robot.enable()
        rt = RealtimeLoop(cfg, robot, src, build_loop(cfg, ground=_ground_for(src, None)))
        moving = threading.Event()

        def watch():  # request the stop (as Ctrl-C does) once the robot really moves
            if robot.wait_for(lambda r: abs(emu.truth.v_mps) > 0.1, timeout_s=10.0):
                moving.set()
            rt.stop_requested.set()

        th = threading.Thread(target=watch)
        th.start()
        why = rt.run(seconds=15.0)
        th.join(5.0)
        assert moving.is_set() and why == "interrupted"
        assert robot.wait_for(lambda r: emu.truth.v_mps == 0.0 and emu.truth.omega_radps == 0.0, timeout_s=3.0)
    finally:
        robot.close()
        src.close()


def test_fault_in_loop_stops_the_robot():
    import p2os.robot as pr
    from cpsnav.cli.run import RealtimeLoop, _ground_for
    from cpsnav.config import load_config
    from hil.lockstep import build_loop

    cfg = load_config()
    src = _world_source()
    robot = pr.connect("emu://", lease_s=cfg.loop.lease_s)
    try:
        emu = robot.transport.emulator
        robot.enable()
        loop = build_loop(cfg, ground=_ground_for(src, None))
        real_step = loop.guidance.step

        def step(frame):
            if abs(emu.truth.v_mps) > 0.1:
                raise RuntimeError("guidance failed")
            return real_step(frame)

        loop.guidance.step = step
        with pytest.raises(RuntimeError):
            RealtimeLoop(cfg, robot, src, loop).run(seconds=15.0)
        assert robot.wait_for(lambda r: emu.truth.v_mps == 0.0, timeout_s=3.0)
    finally:
        robot.close()
        src.close()


@pytest.mark.parametrize("bad", ["1", "a,b", "nan,1", "1,inf", "1,2,3", "", "1,"])
def test_bad_goal_is_one_line_error(capsys, bad):
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:empty", "--goal", bad]) == 2
    err = capsys.readouterr().err
    assert "--goal" in err and err.count("\n") == 1


def test_bad_goal_radius_is_one_line_error(capsys):
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:empty", "--goal", "1,0",
                 "--goal-radius", "0"]) == 2
    err = capsys.readouterr().err
    assert "--goal-radius" in err and err.count("\n") == 1


def test_parse_goal():
    from cpsnav.cli.run import parse_goal

    assert parse_goal("1.5, -2") == (1.5, -2.0)


def test_goal_straight_ahead_is_reached_and_the_robot_stopped():
    """Empty world: the robot drives ahead; the run ends at the goal with the emulated robot at rest."""
    import p2os.robot as pr
    from cpsnav.cli.run import RealtimeLoop, _ground_for
    from cpsnav.config import load_config
    from cpsnav.depth import open_source
    from hil.lockstep import build_loop

    cfg = load_config()
    src = open_source("sim:builtin:empty?realtime=1")
    robot = pr.connect("emu://", lease_s=cfg.loop.lease_s)
    lines = []

    def status(line):
        lines.append(line)
    status.interval_s = 0.0
    try:
        emu = robot.transport.emulator
        robot.enable()
        loop = build_loop(cfg, ground=_ground_for(src, None))
        rt = RealtimeLoop(cfg, robot, src, loop, status=status, goal=(0.5, 0.0), goal_radius_m=0.3)
        assert loop._goal == (0.5, 0.0)  # the robust goal bias gets it
        why = rt.run(seconds=15.0)
        assert why == "goal reached"
        od = robot.odometry
        assert rt.goal_distance(od) <= 0.3 + 0.05  # the driver's odometry may have moved on by a SIP
        assert robot.wait_for(lambda r: emu.truth.v_mps == 0.0 and emu.truth.omega_radps == 0.0, timeout_s=3.0)
        shown = [ln for ln in lines if ln is not None]
        assert lines[-1] is None and shown
        last = shown[-1]
        for part in ("Hz", "v +", "m/s", "ω", "rad/s", "mode track/open", "nearest", "battery", "V", "goal"):
            assert part in last, (part, last)
    finally:
        robot.close()
        src.close()


def test_run_cli_goal_reached_exits_0_and_says_so(capsys, tmp_path):
    bag = tmp_path / "g.bag"
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:empty?realtime=1", "--goal", "0.4,0.1",
                 "--seconds", "15", "--record", str(bag), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "goal reached" in err and "robot stopped" in err
    assert "m (odometry)" in err and "ω reversals" in err
    assert main(["replay", str(bag), "--json"]) == 0
    import json

    r = json.loads(capsys.readouterr().out)
    assert r["goal"] == [0.4, 0.1] and r["identical"]
    from cpsnav.record import read_recording

    ticks = [d.values for d in read_recording(bag).diagnostics if d.values.get("kind") == "tick"]
    # robust mode with a goal: the navigator (map + planner) was in charge of the steering
    assert ticks and all(t.get("nav_state") for t in ticks if t.get("frame_seq") is not None and "v_d" in t)
    assert any(t.get("nav_state") for t in ticks)


def test_goal_not_reached_in_time_ends_on_time(capsys):
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:empty?realtime=1", "--goal", "20,0",
                 "--seconds", "0.5", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "cpsnav run: time:" in err and "not reached" in err


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def _decision(regime=None, min_obstacle_depth_m=None):
    """A tracking decision; with ``regime``, guidance ran this tick and saw ``min_obstacle_depth_m``."""
    from cpsnav.loop import Decision, Diagnostics, GuidanceDiag

    g = None if regime is None else GuidanceDiag(1, 0.25, -0.1, regime, 0.0, 2.0, 0.1, min_obstacle_depth_m, False)
    return Decision(0.25, -0.1, "track", Diagnostics(0.0, guidance=g))


def test_status_line_fields_and_last_guidance_view():
    from types import SimpleNamespace

    from cpsnav.cli.run import _status_line

    od = SimpleNamespace(battery_v=12.34, x_m=0.0, y_m=0.0)
    s = _status_line(29.9, _decision(regime="open", min_obstacle_depth_m=1.234), od)
    assert s.split() == ["29.9", "Hz", "v", "+0.25", "m/s", "ω", "-0.10", "rad/s", "mode", "track/open",
                         "nearest", "1.23", "m", "battery", "12.3", "V"]
    # a tick without a new frame shows the newest guidance view, not "none"
    s2 = _status_line(30.0, _decision(), od, {"regime": "facing", "near": 0.8}, 1.5)
    assert "track/facing" in s2 and "nearest 0.80 m" in s2 and s2.endswith("goal 1.50 m")
    assert "battery -" in _status_line(0.0, _decision(), None)


def test_status_printer_in_place_on_tty_plain_lines_otherwise():
    from cpsnav.cli.run import _status_printer

    tty = _Stream(True)
    show = _status_printer(tty)
    show("a long first line")
    show("short")
    assert "\n" not in tty.text and tty.text.count("\r") == 2
    assert tty.text.endswith("\rshort" + " " * (len("a long first line") - 5))  # old text blanked
    show(None)
    assert tty.text.endswith("\n")

    plain = _Stream(False)
    show = _status_printer(plain)
    show("one")
    show("two")
    show(None)
    assert plain.text == "one\ntwo\n" and show.interval_s >= 1.0
