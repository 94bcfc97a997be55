"""cpsnav.config: the shipped file loads, and every bad value is a ConfigError naming its key."""

from __future__ import annotations

import math

import pytest

from cpsnav.config import ChannelSpec, CpsnavConfig, LoopParams, load_config
from cpsnav.errors import ConfigError


def test_shipped_config_loads_and_matches_defaults_of_the_paper():
    c = load_config()
    assert c.source and c.source.endswith("cpsnav.yaml")
    assert c.robot_model == "p3dx-sh"
    assert c.loop.rate_hz == 30 and c.loop.stale_s == 0.3 and c.loop.depth_gap_s == 1.0
    assert c.control.law == "R" and (c.control.k1_mps, c.control.k2_radps, c.control.lambda_per_m) == (0.6, 1.0, 2.0)
    assert c.guidance.mode == "robust"
    assert c.channels.on_command_loss == "hold"
    # round trip through to_dict
    assert CpsnavConfig.from_mapping(c.to_dict()).to_dict() == c.to_dict()


@pytest.mark.parametrize("text, key", [
    ("loop: {stale_s: -1}", "loop.stale_s"),
    ("loop: {stale_s: 0.5, depth_gap_s: 0.2}", "loop.depth_gap_s"),
    ("loop: {rate_hz: fast}", "loop.rate_hz"),
    ("loop: {bogus: 1}", "loop.bogus"),
    ("loop: {predict_odometry: 1}", "loop.predict_odometry"),
    ("guidance: {mode: clever}", "guidance.mode"),
    ("control: {law: Q}", "control.law"),
    ("control: {k1_mps: -2}", "control.k1_mps"),
    ("channels: {command: {kind: lossy}}", "channels.command.kind"),
    ("channels: {sensor: {p: 1.5}}", "channels.sensor.p"),
    ("channels: {on_command_loss: retry}", "channels.on_command_loss"),
    ("channels: {command: {kind: gilbert_elliott, p: 0, r: 0}}", "channels.command.r"),
    ("camera: {width: 3}", "camera.width"),
    ("camera: {noise: 2}", "camera.noise"),
    ("camera: {min_range_m: 5, max_range_m: 4}", "camera.max_range_m"),
    ("sim: {seed: -1}", "sim.seed"),
    ("robot: {model: r2d2}", "robot.model"),
    ("robot: {colour: red}", "robot.colour"),
    ("extras: {}", "extras"),
    ("loop: [1, 2]", "loop"),
])
def test_bad_values_name_the_key(tmp_path, text, key):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_config(f)
    msg = str(ei.value)
    assert msg.startswith("c.yaml: ") and key in msg
    assert "\n" not in msg


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")
    f = tmp_path / "b.yaml"
    f.write_text("loop: {stale_s: [\n")
    with pytest.raises(ConfigError, match="invalid YAML at line"):
        load_config(f)


def test_empty_file_gives_defaults(tmp_path):
    f = tmp_path / "e.yaml"
    f.write_text("")
    assert load_config(f).loop == LoopParams()


def test_channel_targets_follow_paper_table():
    # docs/paper.md §6.3: (p, r) for 10 % / 30 % loss with mean bursts 5 and 20
    for loss, burst, p, r in [(0.1, 5, 0.0222, 0.2), (0.3, 5, 0.0857, 0.2), (0.1, 20, 0.00556, 0.05),
                              (0.3, 20, 0.0214, 0.05)]:
        s = ChannelSpec.for_target(loss, burst)
        assert s.kind == "gilbert_elliott"
        assert math.isclose(s.p, p, rel_tol=5e-3) and s.r == r
        assert math.isclose(s.mean_loss, loss, rel_tol=1e-9)
    assert ChannelSpec.for_target(0.0, 5).kind == "ideal"
    with pytest.raises(ConfigError):
        ChannelSpec.for_target(1.0, 5)


def test_with_guidance_mode_and_channels():
    c = CpsnavConfig()
    assert c.with_guidance_mode("paper").guidance.mode == "paper"
    with pytest.raises(ConfigError):
        c.with_guidance_mode("nope")
    c2 = c.with_channels(command=ChannelSpec.for_target(0.3, 20), on_command_loss="zero")
    assert c2.channels.command.r == 0.05 and c2.channels.on_command_loss == "zero"
    assert c2.channels.sensor.kind == "ideal"
