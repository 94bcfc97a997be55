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
