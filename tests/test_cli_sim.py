"""`cpsnav sim`: JSON summary, determinism, plot, bad input; a reduced suite."""

from __future__ import annotations

import json

import pytest

from cpsnav.cli import main

SMALL = "camera: {width: 160, height: 120}\n"


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(SMALL)
    return p


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_sim_json_has_the_summary_keys_and_is_deterministic(capsys, cfg):
    argv = ["sim", "--config", str(cfg), "--seconds", "3", "--seed", "3", "--json", "--loss-cmd", "0.0857,0.2"]
    a = _json(capsys, argv)
    for k in ("collided", "min_clearance_m", "distance_m", "sim_time_s", "wall_time_s", "mean_abs_omega",
              "commands_lost", "frames_lost"):
        assert k in a
    assert a["sim_time_s"] == pytest.approx(3.0) and a["world"] == "two_boxes"
    assert a["commands_lost"] > 0 and a["loss_cmd"] == [0.0857, 0.2]
    b = _json(capsys, argv)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_sim_plot_writes_png(tmp_path, capsys, cfg):
    png = tmp_path / "run.png"
    assert main(["sim", "single_box", "--config", str(cfg), "--seconds", "2", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "single_box" in capsys.readouterr().out


@pytest.mark.parametrize("argv, msg", [
    (["sim", "--loss-cmd", "nonsense"], "--loss-cmd"),
    (["sim", "--loss-sensor", "2,0.5"], "--loss-sensor"),
    (["sim", "--seconds", "-1"], "--seconds"),
    (["sim", "no_such_world"], "no_such_world"),
    (["sim", "/nonexistent/w.yaml"], "not found"),
])
def test_sim_bad_input_is_one_line_exit_2(capsys, argv, msg):
    try:
        rc = main(argv)
    except SystemExit as exc:  # rejected by an argparse type (--seconds): same exit code, one line
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_reduced_suite_table(tmp_path, capsys):
    d = tmp_path / "worlds"
    d.mkdir()
    for name in ("wall", "empty"):
        (d / f"{name}.yaml").write_text((__import__("hil.paths", fromlist=["x"]).worlds_dir() / f"{name}.yaml").read_text())
    cfgp = tmp_path / "c.yaml"
    cfgp.write_text(SMALL)
    assert main(["sim", "--suite", str(d), "--quick", "--mode", "robust", "--seconds", "4",
                 "--config", str(cfgp)]) == 0
    out = capsys.readouterr().out
    assert "robust none" in out and "robust 30%/b20" in out
    assert "wall" in out and "empty" in out and "0/2 collisions" in out
