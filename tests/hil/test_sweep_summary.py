"""The sweep summary: issue 10's metrics per world and the totals per set (tuning / held out /
generated) against the targets; sets from the spec's ``tuning:`` list. No runs (rows by hand)."""

from __future__ import annotations

import pytest

from cpsnav.errors import ConfigError
from hil.sweep import expand, format_summary, load_spec, summary_rows, summary_totals, world_set


def _row(world, key, *, set_="", loss="none", reachable=True, reached=True, collided=False, clr=0.2, stall=1.0,
         rev=3.0, spl=0.9, error=""):
    return {"key": key, "world": world, "mode": "robust", "loss": loss, "camera": "320x240", "set": set_,
            "goal_reachable": reachable, "reached_goal": reached, "collided": collided, "min_clearance_m": clr,
            "max_stall_s": stall if reachable else None, "stalled_s": max(0.0, stall - 2.0) if reachable else None,
            "omega_reversals_per_min": rev, "spl": spl if reachable else None, "error": error}


def test_world_set_from_the_tuning_list():
    assert world_set("u_trap", False, ["u_trap", "gen_*_1[0-9][0-9]"]) == "tuning"
    assert world_set("gen_maze_150", True, ["u_trap", "gen_*_1[0-9][0-9]"]) == "tuning"
    assert world_set("gen_maze_2001", True, ["u_trap", "gen_*_1[0-9][0-9]"]) == "generated"
    assert world_set("maze_small", False, ["u_trap"]) == "held out"
    assert world_set("maze_small", False, None) == "shipped"


def test_expand_labels_runs_with_their_set_and_rejects_a_bad_tuning_list(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("worlds: [u_trap, maze_small, {generate: {kind: maze, seeds: [150, 2001]}}]\n"
                 "tuning: [u_trap, 'gen_*_1??']\n")
    runs = expand(*load_spec(p))
    assert {r["world"]: r["set"] for r in runs} == {"u_trap": "tuning", "maze_small": "held out",
                                                    "gen_maze_150": "tuning", "gen_maze_2001": "generated"}
    # the set does not decide a result: it is not in the run's key
    p2 = tmp_path / "s2.yaml"
    p2.write_text("worlds: [u_trap, maze_small, {generate: {kind: maze, seeds: [150, 2001]}}]\n")
    assert sorted(r["key"] for r in expand(*load_spec(p2))) == sorted(r["key"] for r in runs)
    p.write_text("worlds: [u_trap]\ntuning: u_trap\n")
    with pytest.raises(ConfigError, match="tuning: a list"):
        expand(*load_spec(p))


def test_summary_counts_reachable_goals_stalls_reversals_and_clearance_per_set():
    rows = [
        _row("u_trap", "a1", set_="tuning"),
        _row("maze_small", "b1", set_="held out", reached=False, stall=30.0, rev=12.0, spl=0.0),
        _row("corridor", "b2", set_="held out", stall=5.5, clr=0.04, spl=0.7),
        _row("wall", "b3", set_="held out", reachable=None, reached=False, rev=7.0),          # no goal: apart
        _row("unreachable_goal", "b4", set_="held out", reachable=False, reached=False),
        _row("gen_maze_2001", "c1", set_="generated", collided=True, reached=True, spl=0.0, clr=-0.01),
        _row("gen_maze_2002", "c2", set_="generated", error="RuntimeError: boom"),
    ]
    srows = {r["world"]: r for r in summary_rows(rows)}
    assert srows["maze_small"]["reached"] == 0 and srows["maze_small"]["reachable"] == 1
    assert srows["maze_small"]["stall_runs"] == 1 and srows["corridor"]["stall_runs"] == 1
    assert srows["gen_maze_2002"]["failed"] == 1 and srows["gen_maze_2002"]["reachable"] == 0
    tot = {t["set"]: t for t in summary_totals(rows)}
    assert set(tot) == {"tuning", "held out", "generated", "all"}
    h = tot["held out"]
    assert (h["runs"], h["reachable"], h["reached"], h["unreachable"], h["no_goal"]) == (4, 2, 1, 1, 1)
    assert (h["stall_runs"], h["reversal_runs"], h["low_clearance_runs"]) == (2, 2, 1)
    assert h["max_stall_s"] == 30.0 and h["mean_spl"] == pytest.approx(0.35)
    assert h["min_clearance_m"] == pytest.approx(0.04)
    g = tot["generated"]           # the failed run is left out of the totals
    assert (g["runs"], g["collisions"], g["reached"], g["low_clearance_runs"]) == (1, 1, 1, 1)
    assert tot["all"]["runs"] == 6 and tot["all"]["reachable"] == 4 and tot["all"]["reached"] == 3
    text = format_summary(summary_rows(rows), summary_totals(rows))
    assert "held out none robust 320x240: 4 runs; goals 1/2 reachable (50 %" in text
    assert "stall > 5 s in 2/2 runs (max 30.0 s)" in text
    assert "reversals > 6/min in 2/4 runs" in text
