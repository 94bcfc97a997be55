"""Shared CLI argument types (one ``--seconds`` check for every command) and the record
progress line."""

from __future__ import annotations

import argparse
import io

import pytest

from cpsnav.cli import build_parser
from cpsnav.cli._args import MAX_SECONDS, seconds

COMMANDS = {  # every command with --seconds, with its other required arguments
    "sim": ["sim"],
    "run": ["run", "--port", "emu://", "--depth", "sim:"],
    "record": ["record", "--depth", "sim:", "--out", "x.bag"],
    "drive": ["drive", "--port", "emu://", "--v", "0", "--w", "0"],
    "status": ["status", "--port", "emu://"],
    "dump": ["dump", "--port", "emu://"],
}


def test_seconds_type():
    assert seconds("2.5") == 2.5 and seconds(str(MAX_SECONDS)) == MAX_SECONDS
    for bad in ("0", "-1", "nan", "inf", "1e300", "soon", "2e5"):
        with pytest.raises(argparse.ArgumentTypeError):
            seconds(bad)


def test_every_seconds_flag_uses_the_shared_type():
    parser = build_parser()
    assert set(COMMANDS) == {name for name, sp in parser._subparsers._group_actions[0].choices.items()
                             if any("--seconds" in a.option_strings for a in sp._actions)}
    for argv in COMMANDS.values():
        assert parser.parse_args([*argv, "--seconds", "3"]).seconds == 3.0
        for bad in ("0", "nan", "1e9"):
            with pytest.raises(SystemExit) as ei:
                parser.parse_args([*argv, "--seconds", bad])
            assert ei.value.code == 2, (argv, bad)


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("stream", [io.StringIO, _Tty])
def test_record_progress_shows_the_final_count(stream):
    from cpsnav.cli.record import _Progress

    t = [0.0]
    out = stream()
    pr = _Progress(out, every_s=0.5, clock=lambda: t[0])
    pr.path = "run.bag"
    for n in range(1, 21):  # 20 frames in 0.2 s: only the first is shown while recording
        t[0] = n * 0.01
        pr.update(n)
    assert "1 frames" in out.getvalue() and "20 frames" not in out.getvalue()
    pr.done("cpsnav record: wrote 20 frames to run.bag")
    shown = out.getvalue().replace("\r", "\n").splitlines()
    progress = [ln for ln in shown if ln.startswith("recording")]
    assert progress[-1].startswith("recording run.bag: 20 frames, 0.2 s")
    assert shown[-1] == "cpsnav record: wrote 20 frames to run.bag"
    assert out.getvalue().endswith("\n")
