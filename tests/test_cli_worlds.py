"""`cpsnav worlds generate|check` and the suite's generated worlds on the command line."""

from __future__ import annotations

import pytest

from cpsnav.cli import main
from hil.world import World


def test_generate_is_deterministic_and_loadable(tmp_path, capsys):
    out = tmp_path / "a.yaml"
    assert main(["worlds", "generate", "--kind", "maze", "--seed", "7", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    assert main(["worlds", "generate", "--kind", "maze", "--seed", "7"]) == 0
    assert capsys.readouterr().out == out.read_text()
    w = World.load(out)
    assert w.name == "gen_maze_7" and w.goal is not None and w.walls
    assert main(["worlds", "generate", "--kind", "clutter", "--seed", "7", "--density", "0.5", "--width", "6"]) == 0
    text = capsys.readouterr().out
    assert "--kind clutter --seed 7 --width 6 --density 0.5" in text.replace("\n  ", " ")
    assert main(["worlds", "check", str(out), "unreachable_goal", "empty"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("gen_maze_7: goal reachable, shortest collision-free path")
    assert lines[1].startswith("unreachable_goal: goal UNREACHABLE")
    assert lines[2] == "empty: no goal"


@pytest.mark.parametrize("argv, msg", [
    (["worlds", "generate", "--kind", "forest", "--seed", "1"], "invalid choice"),
    (["worlds", "generate", "--kind", "maze"], "required: --seed"),
    (["worlds", "generate", "--kind", "maze", "--seed", "-3"], "--seed: must be >= 0"),
    (["worlds", "generate", "--kind", "maze", "--seed", "x"], "invalid int value"),
    (["worlds", "generate", "--kind", "maze", "--seed", "1", "--density", "9"], "--density: must be between 0 and 4"),
    (["worlds", "generate", "--kind", "maze", "--seed", "1", "--width", "1"], "--width: must be between 3 and 40"),
    (["worlds", "generate", "--kind", "maze", "--seed", "1", "--out", "/nonexistent/d/w.yaml"], "does not exist"),
    (["worlds", "generate", "--kind", "maze", "--seed", "1", "--out", "w.txt"], "ending in .yaml"),
    (["worlds", "check", "/nonexistent/w.yaml"], "not found"),
    (["worlds", "check", "u_trap", "--radius", "0"], "--radius: must be between"),
    (["worlds"], "ACTION"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, msg):
    try:
        rc = main(argv)
    except SystemExit as exc:   # argparse's own usage errors
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert msg in err
    if argv != ["worlds"]:
        assert err.count("\n") == 1


@pytest.mark.parametrize("extra, msg", [
    (["--losses", "none,5%/b1"], "--losses: unknown loss setting 5%/b1"),
    (["--workers", "0"], "--workers: must be between 1 and 64"),
    (["--generated", "-1"], "--generated: must be between 0 and 1000"),
    (["--seeds", "0"], "--seeds: must be between 1 and 100"),
])
def test_suite_options_bad_input(tmp_path, capsys, extra, msg):
    (tmp_path / "w.yaml").write_text("robot: {x_m: 0, y_m: 0}\ntime_limit_s: 1\n")
    assert main(["sim", "--suite", str(tmp_path), *extra]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_suite_with_generated_world_and_metrics_table(tmp_path, capsys):
    import json

    d = tmp_path / "worlds"
    d.mkdir()
    (d / "w.yaml").write_text("description: x\nrobot: {x_m: 0, y_m: 0}\ngoal: {x_m: 1.5, y_m: 0}\n"
                                     "bounds: {x_min_m: -1, x_max_m: 3, y_min_m: -1.5, y_max_m: 1.5, walled: true}\n"
                                     "time_limit_s: 30\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("camera: {width: 160, height: 120}\n")
    argv = ["sim", "--suite", str(d), "--mode", "robust", "--losses", "none", "--seconds", "2",
            "--generated", "1", "--gen-seed", "5", "--workers", "1", "--config", str(cfg)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "gen_clutter_5" in out and "max stall" in out and "SPL" in out
    assert "robust   shipped: 1 runs, goals 0/1 reachable" in out
    assert "robust generated: 1 runs, goals 0/1 reachable" in out
    assert main(argv + ["--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["world"], r["generated"], r["goal_reachable"]) for r in rows] == \
        [("w", False, True), ("gen_clutter_5", True, True)]
    assert all(r["max_stall_s"] is not None and r["spl"] == 0.0 for r in rows)
