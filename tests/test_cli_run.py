"""`cpsnav run` against the in-process emulator (emu://) with a sim: depth source."""

from __future__ import annotations

import threading

import pytest

import hil  # noqa: F401 - emu://
from hil.paths import worlds_dir
from cpsnav.cli import main


def test_run_cli_for_a_few_ticks(capsys, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("camera: {width: 160, height: 120}\n")
    assert main(["run", "--port", "emu://", "--depth", f"sim:{worlds_dir() / 'single_box.yaml'}",
                 "--seconds", "1.0", "--quiet"]) in (0,)
    err = capsys.readouterr().err
    assert "ticks" in err and "track" in err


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
