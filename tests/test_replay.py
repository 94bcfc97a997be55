"""`cpsnav replay` reproduces the commands of a recorded sim run exactly."""

from __future__ import annotations

import json

from cpsnav.cli import main


def test_replay_of_recorded_sim_is_exact_and_writes_both_streams(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("camera: {width: 80, height: 60}\n")
    bag = tmp_path / "run.bag"
    assert main(["sim", "two_boxes", "--config", str(cfg), "--seconds", "2", "--seed", "4",
                 "--loss-cmd", "30%/5", "--loss-sensor", "10%/5", "--record", str(bag), "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "replayed.mcap"
    assert main(["replay", str(bag), "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ticks"] == 60 and r["frames"] == 60 and r["missing_frames"] == 0
    assert r["identical"] and r["max_dv_mps"] == 0.0 and r["max_domega_radps"] == 0.0

    from cpsnav.record import read_recording

    rec = read_recording(out)
    assert len(rec.commands["/cmd_vel"]) == 60 and len(rec.commands["/cpsnav/cmd_replay"]) == 60

    # another controller law changes the commands, and replay reports it
    other = tmp_path / "o.yaml"
    other.write_text("camera: {width: 80, height: 60}\ncontrol: {law: paper}\nguidance: {mode: paper}\n")
    assert main(["replay", str(bag), "--json", "--config", str(other)]) == 0
    r2 = json.loads(capsys.readouterr().out)
    assert not r2["identical"] and r2["max_domega_radps"] > 0


def test_replay_of_non_cpsnav_bag_is_an_error(tmp_path, capsys):
    from cpsnav.record import Recorder

    p = tmp_path / "x.mcap"
    with Recorder(p) as r:
        r.write_command(1.0, 0.1, 0.0)
    assert main(["replay", str(p)]) == 1
    assert "no cpsnav tick records" in capsys.readouterr().err
