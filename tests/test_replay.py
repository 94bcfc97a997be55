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


def _tick_records(bag):
    from cpsnav.record import read_recording

    rec = read_recording(bag)
    return rec, [d.values for d in rec.diagnostics if d.values.get("kind") == "tick"]


def test_replay_of_a_cpsnav_run_recording_is_exact(tmp_path, capsys, monkeypatch):
    """`cpsnav run` over emu:// + a real-time sim source: the recording carries the ground model,
    the seed and which frame/odometry every tick used, so replay reproduces every command bit for bit."""
    import numpy as np

    from cpsnav.record import read_ground

    bag = tmp_path / "run.bag"
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:two_boxes?realtime=1",
                 "--seconds", "2", "--record", str(bag), "--quiet"]) == 0
    capsys.readouterr()
    rec, ticks = _tick_records(bag)
    with_frame = [t for t in ticks if t.get("frame_seq") is not None]
    assert len(ticks) >= 10 and with_frame  # ~60 nominal; a loaded machine delivers fewer in real time
    # per-tick frame identity: the recorded index/stamp name the depth message the tick used
    assert [t["frame_index"] for t in with_frame] == list(range(len(rec.depth)))
    assert all(abs(round(f.stamp_s * 1e9) - t["frame_stamp_ns"]) <= 1000 for f, t in zip(rec.depth, with_frame))
    g = read_ground(bag)
    assert g is not None and g.shape == rec.depth[0].depth_m.shape and np.isfinite(g).any()

    assert main(["replay", str(bag), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ground"] == "recorded" and r["missing_frames"] == 0 and r["ticks"] == len(ticks)
    assert r["identical"] and r["max_dv_mps"] == 0.0 and r["max_domega_radps"] == 0.0
    assert any(t.get("reason") == "track" and abs(t["omega"]) > 0.05 for t in ticks)  # it really steered



def test_paper_mode_replay_needs_the_recorded_ground_model(tmp_path, capsys, monkeypatch):
    """The paper's guidance segments by ground-plane subtraction, so its commands depend on the
    ground model: the recorded one makes replay exact, without it replay differs. (Robust mode's
    navigator maps obstacles by height above the floor plane from the camera geometry, so its
    commands need not change without the ground model.)"""
    cfg = tmp_path / "paper.yaml"
    cfg.write_text("guidance: {mode: paper}\n")
    bag = tmp_path / "run.bag"
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:two_boxes?realtime=1", "--config", str(cfg),
                 "--seconds", "1.5", "--record", str(bag), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["replay", str(bag), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ground"] == "recorded" and r["identical"] and r["guidance_mode"] == "paper"
    import cpsnav.record

    monkeypatch.setattr(cpsnav.record, "read_ground", lambda path: None)
    assert main(["replay", str(bag), "--json"]) == 0
    r2 = json.loads(capsys.readouterr().out)
    assert r2["ground"] == "none" and not r2["identical"]


def test_run_with_a_ground_file_and_lossy_links_replays_exactly(tmp_path, capsys):
    import numpy as np

    from cpsnav.depth import open_source
    from cpsnav.guidance import GroundModel
    from cpsnav.record import read_ground

    with open_source("sim:builtin:empty?noise=0&frames=3") as src:
        gm = GroundModel.from_frames(list(src))
    gm.depth_m[:5] = np.nan  # not the sim floor: a calibration with a few unknown rows
    gpath = gm.save(tmp_path / "ground.npz")
    cfg = tmp_path / "lossy.yaml"  # lossy links seeded by sim.seed: replay must use the same seed
    cfg.write_text("sim: {seed: 7}\nchannels:\n"
                   "  sensor: {kind: gilbert_elliott, p: 0.2, r: 0.3, loss_good: 0.05, loss_bad: 0.8}\n"
                   "  command: {kind: gilbert_elliott, p: 0.2, r: 0.3, loss_good: 0.05, loss_bad: 0.8}\n")
    bag = tmp_path / "run.mcap"
    assert main(["run", "--port", "emu://", "--depth", "sim:builtin:single_box?realtime=1", "--ground", str(gpath),
                 "--config", str(cfg), "--seconds", "1.5", "--record", str(bag), "--quiet"]) == 0
    capsys.readouterr()
    g = read_ground(tmp_path / "run.mcap")
    assert np.array_equal(g, gm.depth_m, equal_nan=True)
    assert main(["replay", str(bag), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["ground"] == "recorded" and r["identical"] and r["ticks"] >= 8  # ~45 nominal in 1.5 s real time
    _, ticks = _tick_records(tmp_path / "run.mcap")
    assert any(t["command_lost"] for t in ticks) and any(t["frame_lost"] for t in ticks)


def test_ground_topic_is_never_taken_for_depth(tmp_path):
    import numpy as np

    from cpsnav.record import Recorder, read_ground, read_recording

    p = tmp_path / "g.bag"
    floor = np.full((4, 6), 2.0, np.float32)
    floor[0, 0] = np.nan
    with Recorder(p) as r:
        r.write_ground(1.0, floor)
        r.write_command(1.0, 0.1, 0.0)
    assert read_recording(p).depth == []
    assert np.array_equal(read_ground(p), floor, equal_nan=True)


def test_replay_gives_the_guard_the_recorded_sonar_echoes(tmp_path, capsys):
    """A leg inside the camera's minimum range, straight ahead: only the sonar knows it. The
    tick records carry each SIP's echoes, so the replay's guard stops for it as the run's did."""
    world = tmp_path / "leg.yaml"
    world.write_text("robot: {x_m: 0.0, y_m: 0.0, theta_deg: 0}\n"
                     "obstacles:\n  - cylinder: {x_m: 0.5, y_m: 0.0, radius_m: 0.015, height_m: 0.45}\n"
                     "goal: {x_m: 3.0, y_m: 0.0}\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("camera: {width: 80, height: 60}\n")
    bag = tmp_path / "run.mcap"
    assert main(["sim", str(world), "--config", str(cfg), "--seconds", "3", "--record", str(bag), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert not s["collided"]
    _, ticks = _tick_records(bag)
    assert any(t["odometry"] and t["odometry"]["sonars"] for t in ticks)
    assert main(["replay", str(bag), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["identical"]
    deaf = tmp_path / "deaf.yaml"
    deaf.write_text("camera: {width: 80, height: 60}\nsafety: {sonar_range_m: 0}\n")
    assert main(["replay", str(bag), "--json", "--config", str(deaf)]) == 0
    assert not json.loads(capsys.readouterr().out)["identical"]       # the echoes did matter
    assert main(["sim", str(world), "--config", str(deaf), "--seconds", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["collided"]            # and without them: a collision
