"""One config truth: the shipped YAML files spell out exactly the code defaults."""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

from cpsnav.config import CONFIG_ENV, CpsnavConfig, default_config_path, load_config
from cpsnav.params import ControlParams, GuidanceParams, load_yaml

DEFAULTS = Path(str(resources.files("cpsnav") / "defaults"))


def _diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k), b.get(k)
        if isinstance(x, dict) and isinstance(y, dict):
            out += _diff(x, y, f"{prefix}{k}.")
        elif x != y:
            out.append(f"{prefix}{k}: code {x!r}, yaml {y!r}")
    return out


def test_shipped_cpsnav_yaml_equals_the_code_defaults():
    shipped = load_config(DEFAULTS / "cpsnav.yaml")
    assert _diff(CpsnavConfig().to_dict(), shipped.to_dict()) == []
    assert dataclasses.replace(shipped, source=None) == CpsnavConfig()


def test_load_config_without_a_file_is_the_shipped_file_and_the_code_defaults(tmp_path, monkeypatch):
    assert default_config_path() == DEFAULTS / "cpsnav.yaml"
    assert dataclasses.replace(load_config(), source=None) == CpsnavConfig()
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path))           # an override dir without cpsnav.yaml
    assert load_config() == CpsnavConfig()


def test_shipped_guidance_and_control_yaml_are_the_paper_defaults():
    assert load_yaml(DEFAULTS / "guidance.yaml", GuidanceParams) == GuidanceParams()
    assert load_yaml(DEFAULTS / "control.yaml", ControlParams) == ControlParams()


def test_robot_guidance_differs_from_the_paper_only_where_tuned():
    robot, paper = CpsnavConfig().guidance.to_dict(), GuidanceParams().to_dict()
    assert robot["mode"] == "robust" and paper["mode"] == "paper"
    assert set(_diff(robot, paper)) and all(k.split(":")[0] in {
        "mode", "kappa1_radps", "kappa2_radps", "threshold_m", "roi_top_frac", "roi_bottom_frac",
        "roi_width_frac", "stop_depth_m", "fuzzy.v_peaks_mps"} for k in _diff(robot, paper))
