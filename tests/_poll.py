"""The suite's one way to wait for something: poll a condition until a deadline.

Tests never sleep to synchronise; they wait for the state they need with :func:`poll` (fails
the test, naming what it waited for) or :func:`wait_until` (returns False at the deadline, for a
test that asserts on it itself). The deadline is a hang guard: a generous one costs nothing
when the condition comes true early. (On ``sys.path`` through pytest's ``pythonpath = tests``.)
"""

from __future__ import annotations

import time
from typing import Any, Callable

__all__ = ["poll", "wait_until"]


def wait_until(pred: Callable[[], Any], timeout_s: float, *, every_s: float = 0.005) -> Any:
    """``pred()``'s first truthy value, checked every ``every_s`` until ``timeout_s`` has passed
    (then once more at the deadline); False if it never came true."""
    deadline = time.monotonic() + timeout_s
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() >= deadline:
            return False
        time.sleep(every_s)


def poll(pred: Callable[[], Any], timeout_s: float, what: str, *, every_s: float = 0.02) -> Any:
    """Like :func:`wait_until`, but fails the test (AssertionError naming ``what``) at the deadline."""
    v = wait_until(pred, timeout_s, every_s=every_s)
    if not v:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
    return v
