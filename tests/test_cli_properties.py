"""Property test: generated bad arguments at every CLI entry point give one line on stderr and
exit 1 or 2 (or run, exit 0, when the value happens to be valid) -- never a traceback, never a
NumPy RuntimeWarning, never more than one line.

Each example is one in-process ``cpsnav.cli.main`` call: a command with quick, valid base
arguments (bounded work: ``--seconds``/``--frames``/``--count`` small, the in-process emulator)
and one option's value (or an extra argument) replaced by a drawn one. (``analyze`` is left out:
a valid value there means seconds of numerical work per example.)
"""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cpsnav.cli import main
from cpsnav.cli._args import seconds as seconds_type

cv2 = pytest.importorskip("cv2")

# values a user (or a script) gets wrong: signs, exponents, non-finite, huge, empty, junk, unicode
NASTY = ["-1", "-1e-3", "-0", "0", "1e-300", "1e300", "1e10", "nan", "-nan", "inf", "-inf", "", " ", "abc",
         "1,2,3", "€uro", "9" * 400, "-" + "9" * 400, "0x10", "1_000", "--", "-", "=", "%s", "\\", "../..",
         "/dev/null", "/etc", "/nonexistent/x", "emu://?model=zzz", "bag:/nonexistent", "sim:nosuch"]
values = st.one_of(st.sampled_from(NASTY),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(min_value=-10 ** 30, max_value=10 ** 30).map(str),
                   st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("props")
    img = np.full((48, 64), 1500, np.uint16)
    assert cv2.imwrite(str(d / "d.png"), img)
    from cpsnav.record import Recorder

    with Recorder(d / "src.bag") as rec:
        from cpsnav.depth import DepthFrame, Intrinsics

        for i in range(3):
            rec.write_depth(DepthFrame(0.1 * i, np.full((24, 32), 2.0, np.float32),
                                       Intrinsics(28.0, 28.0, 16.0, 12.0, 32, 24), i))
    (d / "small.yaml").write_text("camera: {width: 80, height: 60}\n")
    return d


def _commands(d):
    """(argv, {option: index of its value in argv}) with bounded work even when valid."""
    png, bag, out = str(d / "d.png"), str(d / "src.bag"), str(d / "out")
    return [
        (["guide", png, "--scale", "1", "--mode", "paper"], ["--scale", "--mode"]),
        (["calibrate-ground", png, "--frames", "1", "--out", out + ".npz", "--min-valid", "0.5", "--force"],
         ["--frames", "--min-valid", "source"]),
        (["frames", png, "--count", "1", "--max-m", "5"], ["--count", "--max-m", "url"]),
        (["frames", f"bag:{bag}", "--count", "2"], ["--count", "url"]),
        (["drive", "--port", "emu://", "--v", "0.1", "--w", "0", "--seconds", "0.05", "--rate", "10"],
         ["--v", "--w", "--seconds", "--rate", "--port", "--baud"]),
        (["status", "--port", "emu://"], ["--port", "--baud", "--robot"]),
        (["replay", bag, "--json"], ["path"]),
        (["sim", "empty", "--seconds", "0.3", "--config", str(d / "small.yaml"), "--json"],
         ["--seconds", "--seed", "--loss-cmd", "--loss-sensor", "world"]),
        (["run", "--port", "emu://", "--depth", f"bag:{bag}", "--seconds", "0.2", "--quiet"],
         ["--seconds", "--goal", "--goal-radius", "--depth", "--port"]),
        (["record", "--depth", f"bag:{bag}", "--out", out, "--frames", "1"], ["--frames", "--seconds", "--depth"]),
    ]


def _seconds_or_none(text: str) -> float | None:
    try:
        return seconds_type(text)
    except Exception:  # noqa: BLE001 - argparse.ArgumentTypeError, ValueError: not a valid duration
        return None


def _with(argv: list[str], option: str, value: str) -> list[str]:
    a = list(argv)
    if not option.startswith("-"):  # a positional: the first argument after the command words
        a[1] = value
        return a
    if option in a:
        a[a.index(option) + 1] = value
    else:
        a += [option, value]
    return a


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(data=st.data())
def test_bad_cli_arguments_one_line_exit_1_or_2(files, data):
    cmds = _commands(files)
    argv, options = data.draw(st.sampled_from(cmds), label="command")
    option = data.draw(st.sampled_from(options), label="option")
    value = data.draw(values, label="value")
    # a drawn --seconds that happens to be valid and long ("1_000", "537") just runs, in real time
    # for drive and run: not this property, and unbounded work (it hung a run for minutes)
    assume(option != "--seconds" or _seconds_or_none(value) is None or _seconds_or_none(value) <= 1.0)
    argv = _with(argv, option, value)
    if argv[0] in ("record", "calibrate-ground"):  # outputs never overwrite: a fresh name each time
        out = files / f"o{data.draw(st.integers(0, 10 ** 9), label='name')}"
        argv = [str(out) + (".npz" if argv[0] == "calibrate-ground" else "") if a.startswith(str(files / "out"))
                else a for a in argv]
    err = io.StringIO()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a NumPy warning would leak onto stderr
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse: usage errors, --help
                rc = exc.code
    text = err.getvalue()
    assert "Traceback" not in text, (argv, text)
    assert rc in (0, 1, 2), (argv, rc, text)
    if rc != 0:
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if argv[0] == "run" and lines and lines[0].startswith("cpsnav run: warning: no ground model"):
            lines = lines[1:]  # a bag source has no ground: said once before the error
        assert len(lines) == 1, (argv, rc, text)


# ------------------------------------------------------------------------------------ YAML
CONFIG_KEYS = {"robot": ["model"], "loop": ["rate_hz", "lease_s", "v_max_mps", "predict_odometry"],
               "guidance": ["mode", "kappa1_radps", "threshold_m", "roi_top_frac", "fuzzy"],
               "control": ["law", "k1_mps", "lambda_per_m"], "channels": ["sensor", "command", "on_command_loss"],
               "camera": ["width", "height", "tilt_deg", "noise"], "sim": ["world", "seconds", "seed"]}
WORLD_KEYS = {"robot": ["x_m", "y_m", "theta_rad"], "goal": ["x_m", "y_m", "radius_m"],
              "bounds": ["x_min_m", "x_max_m", "walled"], "time_limit_s": [], "obstacles": [], "description": []}
SCALARS = ["-1", "0", "1e400", ".nan", ".inf", "-.inf", "null", "~", "yes", "'1'", "[]", "{}", "[1, 2]", "x",
           "100000", "-1e-3", "0x10", "1_000", "'€'", "!!binary aGk=", "&a 1", "*a", "!!python/object:os.system"]


def _scalar():
    return st.one_of(st.sampled_from(SCALARS), st.floats().map(repr), st.integers(-10 ** 12, 10 ** 12).map(str))


def _mapping(keys: dict) -> st.SearchStrategy[str]:
    """A YAML document: the schema's sections with some keys set to drawn (mostly bad) values."""
    def section(name):
        subs = keys[name]
        if not subs:
            return _scalar().map(lambda v: f"{name}: {v}\n")
        return st.lists(st.tuples(st.sampled_from(subs + ["no_such_key"]), _scalar()), min_size=1, max_size=3).map(
            lambda kv: f"{name}:\n" + "".join(f"  {k}: {v}\n" for k, v in kv))
    return st.lists(st.sampled_from(sorted(keys)), min_size=1, max_size=3).flatmap(
        lambda names: st.tuples(*[section(n) for n in names]).map("".join))


junk_yaml = st.one_of(
    st.sampled_from(["{", "[1, 2", "a: b: c", "\t- x", "--- !!set {a, b}", "? [a]\n: 1", "%YAML 9.9\n---\na: 1",
                     "key: [unclosed", "- - - -", "a: 1\n a: 2", "\x00\x01\x02", "'", '"\\q"']),
    st.binary(max_size=40).map(lambda b: b.decode("latin-1")),
    st.text(max_size=40),
)


@pytest.mark.parametrize("kind", ["config", "world"])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(data=st.data())
def test_bad_yaml_configs_and_worlds_one_line_exit_1_or_2(files, kind, data):
    text = data.draw(st.one_of(_mapping(CONFIG_KEYS if kind == "config" else WORLD_KEYS), junk_yaml), label="yaml")
    path = files / f"bad-{kind}.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    small = str(files / "small.yaml")
    argv = (["sim", "empty", "--seconds", "0.1", "--config", str(path), "--json"] if kind == "config"
            else ["sim", str(path), "--seconds", "0.1", "--config", small, "--json"])
    err = io.StringIO()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
    out = err.getvalue()
    assert "Traceback" not in out, (text, out)
    assert rc in (0, 1, 2), (text, rc, out)
    if rc != 0:
        assert len([ln for ln in out.splitlines() if ln.strip()]) == 1, (text, rc, out)


# the YAML loader's own limits (issue 9): each is one line, exit 2
YAML_LIMIT_CASES = {
    "deep nesting (config)": ("config", "loop: " + "[" * 5000 + "]" * 5000 + "\n"),
    "deep nesting (world)": ("world", "obstacles: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n"),
    "400-digit rate_hz": ("config", "loop:\n  rate_hz: " + "9" * 400 + "\n"),
    "400-digit world number": ("world", "robot: {x_m: " + "9" * 400 + ", y_m: 0, theta_rad: 0}\n"),
    "duplicate key (config)": ("config", "loop:\n  rate_hz: 10\n  rate_hz: 20\n"),
    "duplicate key (world)": ("world", "time_limit_s: 5\ntime_limit_s: 6\n"),
}


@pytest.mark.parametrize("name", sorted(YAML_LIMIT_CASES))
def test_yaml_limits_one_line_exit_2(files, name, capsys):
    kind, text = YAML_LIMIT_CASES[name]
    path = files / f"limit-{kind}.yaml"
    path.write_text(text)
    argv = (["sim", "empty", "--seconds", "0.1", "--config", str(path), "--json"] if kind == "config"
            else ["sim", str(path), "--seconds", "0.1", "--config", str(files / "small.yaml"), "--json"])
    assert main(argv) == 2, name
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
