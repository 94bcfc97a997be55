"""Argument types shared by the sub-commands (one check each, one message each)."""

from __future__ import annotations

import argparse
import math

__all__ = ["positive", "finite", "seconds", "int_range", "MAX_SECONDS"]

#: Longest duration any ``--seconds`` accepts (27.8 h); omit the option to run until stopped.
MAX_SECONDS = 1e5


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
