"""The one validator: safe YAML loading (depth, huge integers, duplicate keys, paths) and the
type-driven builder, for config, guidance and world files alike."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpsnav.config import CpsnavConfig, load_config
from cpsnav.errors import ConfigError
from cpsnav.params import GuidanceParams, load_yaml
from cpsnav.schema import MAX_DEPTH, build, load_yaml_text, spec
from hil.world import World


def _one_line_error(fn, *a):
    with pytest.raises(ConfigError) as ei:
        fn(*a)
    msg = str(ei.value)
    assert "\n" not in msg and msg
    return msg


@pytest.mark.parametrize("loader", [load_config, World.load, lambda p: load_yaml(p, GuidanceParams)])
@pytest.mark.parametrize("text, fragment", [
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", f"nested deeper than {MAX_DEPTH} levels"),
    ("x: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n", "nested deeper than"),
    ("loop:\n  rate_hz: " + "9" * 400 + "\n", "integer with 400 digits is too large"),
    ("time_limit_s: 1\ntime_limit_s: 2\n", "duplicate key 'time_limit_s'"),
    ("a: [1,\n", "invalid YAML at line"),
])
def test_hostile_yaml_is_one_line_error_naming_the_file(tmp_path, loader, text, fragment):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    msg = _one_line_error(loader, f)
    assert str(f) in msg or msg.startswith("bad.yaml: ")
    assert fragment in msg


@pytest.mark.parametrize("loader", [load_config, World.load])
def test_paths_that_are_not_yaml_files(tmp_path, loader):
    assert "is a directory" in _one_line_error(loader, tmp_path)
    assert "not found" in _one_line_error(loader, tmp_path / "nope.yaml")
    b = tmp_path / "b.yaml"
    b.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    assert "not a YAML text file" in _one_line_error(loader, b)


def test_yaml_1_2_numbers_and_huge_values_in_range_checks(tmp_path):
    assert load_yaml_text("a: 1e-3\nb: 5E+2\n") == {"a": 0.001, "b": 500.0}
    f = tmp_path / "c.yaml"
    f.write_text("loop: {rate_hz: 1e300}\n")
    assert "loop.rate_hz: must be <= 1000" in _one_line_error(load_config, f)
    w = tmp_path / "w.yaml"
    w.write_text("time_limit_s: 1e300\n")
    assert "time_limit_s: must be <= 3600" in _one_line_error(World.load, w)   # capped like --seconds
    w.write_text("time_limit_s: 3600\n")
    assert World.load(w).time_limit_s == 3600.0


def test_partial_sections_take_the_code_defaults():
    c = CpsnavConfig.from_mapping({"guidance": {"mode": "paper"}, "control": {"law": "paper"}})
    d = CpsnavConfig()
    assert c.guidance == dataclasses.replace(d.guidance, mode="paper")
    assert c.control == dataclasses.replace(d.control, law="paper")


@dataclasses.dataclass(frozen=True)
class _Inner:
    k: float = spec(1.0, lo=0.0)


@dataclasses.dataclass(frozen=True)
class _Outer:
    req: bool = spec()
    n: int = spec(3, lo=1, hi=10)
    s: str = spec("a", choices=("a", "b"))
    xs: tuple[float, ...] = spec((1.0, 2.0), length=2)
    inner: _Inner = dataclasses.field(default_factory=_Inner)
    items: tuple[_Inner, ...] = ()
    opt: float | None = None


@pytest.mark.parametrize("data, msg", [
    ({}, "req: missing required key"),
    ({"req": 1}, "req: must be true or false"),
    ({"req": True, "n": 0}, "n: must be >= 1, got 0"),
    ({"req": True, "n": 2.5}, "n: must be an integer"),
    ({"req": True, "s": "c"}, "s: 'c' is not one of a, b"),
    ({"req": True, "xs": [1]}, "xs: must have 2 items, got 1"),
    ({"req": True, "xs": [1, "x"]}, "xs[1]: must be a number"),
    ({"req": True, "inner": {"k": -1}}, "inner.k: must be >= 0"),
    ({"req": True, "inner": {"q": 1}}, "inner.q: unknown key (expected one of: k)"),
    ({"req": True, "items": [{"k": 1}, {"k": float("nan")}]}, "items[1].k: must be finite"),
    ({"req": True, "opt": 10 ** 400}, "opt: number too large"),
    ([1, 2], "must be a mapping"),
])
def test_type_driven_build_errors(data, msg):
    assert msg in _one_line_error(build, _Outer, data)


def test_type_driven_build_values():
    o = build(_Outer, {"req": False, "n": 4.0, "items": [{"k": 2}], "opt": None, "xs": [3, 4]})
    assert o == _Outer(req=False, n=4, xs=(3.0, 4.0), items=(_Inner(2.0),), opt=None)


_yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 40, 10 ** 40) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=20)
_sections = st.dictionaries(st.sampled_from(["loop", "guidance", "control", "channels", "camera", "safety", "sim",
                                             "robot", "bogus"]), _yaml_values, max_size=4)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_sections)
def test_any_mapping_is_a_config_or_one_config_error(data):
    try:
        CpsnavConfig.from_mapping(data)
    except ConfigError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["robot", "goal", "bounds", "obstacles", "floor", "time_limit_s", "name"]),
                       _yaml_values, max_size=4))
def test_any_mapping_is_a_world_or_one_config_error(data):
    try:
        World.from_mapping(data)
    except ConfigError as exc:
        assert "\n" not in str(exc)
