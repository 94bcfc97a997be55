"""Argument types shared by the sub-commands (one check each, one message each)."""

from __future__ import annotations

import argparse
import math

__all__ = ["positive", "finite", "seconds", "int_range", "add_lost_link_arg", "lost_link_kw",
           "MAX_SECONDS", "LOST_LINK_S"]

#: Longest duration any ``--seconds`` accepts (27.8 h); omit the option to run until stopped.
MAX_SECONDS = 1e5
#: the range ``--lost-link-timeout`` accepts [s]: the driver's own default is 0.5 s
LOST_LINK_S = (0.2, 10.0)


def finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def positive(text: str) -> float:
    v = finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def seconds(text: str) -> float:
    """The ``--seconds S`` type of every command: a duration in (0, MAX_SECONDS]."""
    v = finite(text)
    if not 0 < v <= MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds up to {MAX_SECONDS:g}, got {text!r}")
    return v


def int_range(lo: int, hi: int, what: str = "an integer"):
    """An argparse type: an integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be between {lo} and {hi}, got {v}")
        return v

    return parse



def add_lost_link_arg(p, when: str = "") -> None:
    """``--lost-link-timeout S`` (``run``, ``sim --realtime``); checked and turned into
    ``p2os.connect``'s ``lost_link_s`` by :func:`lost_link_kw`."""
    p.add_argument("--lost-link-timeout", type=seconds, default=None, metavar="S",
                   help=f"{when}no SIP for this long = link lost, the robot stopped (default: the driver's "
                        f"0.5 s; more on an overloaded host, as `cpsnav ros _lost_link_timeout:=`)")


def lost_link_kw(args) -> dict:
    """``{"lost_link_s": S}`` for ``p2os.connect`` if ``--lost-link-timeout`` was given, else ``{}``;
    CliError (exit 2) outside :data:`LOST_LINK_S`."""
    v = getattr(args, "lost_link_timeout", None)
    if v is None:
        return {}
    lo, hi = LOST_LINK_S
    if not lo <= v <= hi:
        from cpsnav.cli import CliError

        raise CliError(f"--lost-link-timeout must be {lo:g}..{hi:g} s, got {v:g}")
    return {"lost_link_s": v}
