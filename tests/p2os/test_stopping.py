"""How fast the robot stops on each exit path of the driver, measured on the emulated P3DX-SH in
lockstep (simulated clock, zero latency). The figures are the ones in docs/driver.md and
docs/emulator.md; the tests fail if the code or the docs change without the other.

Exit paths, all from a steady (v, 0) drive with the model's decel (SETA -300 mm/s^2 from CONFIG):

- lease expiry: the owner stops calling ``command()``; the driver sends the zero command at the
  end of the 0.5 s lease, the robot ramps down at its decel;
- watchdog / lost link: nothing reaches the robot any more (process frozen or killed on a
  serial line, cable cut): the ARCOS watchdog trips 2 s after the last command and ramps down;
- close: ``close()`` (leaving the ``with`` block, CLOSE, TCP EOF): zero, ENABLE 0, CLOSE 1.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_protocol_compliance import _connected  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DECEL = 0.3          # p3dx-sh CONFIG TransDecel (m/s^2)
WATCHDOG_S = 2.0
LEASE_S = 0.5


def _drive_then(v: float, path: str) -> tuple[float, float]:
    """Drive at v until steady, take the exit ``path``; return (time to rest, distance)."""
    ls = _connected()
    conn, emu = ls.conn, ls.emu
    assert ls.run_until(lambda: abs(emu.truth.v_mps - v) < 1e-9, 8.0,
                        each=lambda s: conn.command(v, 0.0, s.t))
    if path == "watchdog":                  # worst case: the link dies just after a motion frame
        assert ls.run_until(lambda: ls.tx[-1][0] == ls.t and ls.tx[-1][1] in ("VEL", "RVEL"), 1.0,
                            each=lambda s: conn.command(v, 0.0, s.t))
    t0, x0 = ls.t, emu.truth.x_m           # the last owner command went out in this step
    if path == "close":
        conn.close(ls.t)
        ls.pump()
    elif path == "watchdog":
        ls.pump = lambda: ls.emu.step(ls.t)   # nothing crosses the link any more
    assert ls.run_until(lambda: emu.truth.v_mps == 0.0, 10.0)
    return ls.t - t0, emu.truth.x_m - x0


def _expected(v: float, path: str) -> tuple[float, float]:
    hold = {"lease": LEASE_S, "watchdog": WATCHDOG_S, "close": 0.0}[path]
    ramp = 0.0 if path == "close" else v / DECEL
    return hold + ramp, v * hold + (v * ramp / 2.0)


@pytest.mark.parametrize("v", [0.5, 1.2])
@pytest.mark.parametrize("path", ["lease", "watchdog", "close"])
def test_stopping_time_and_distance(path, v):
    t, d = _drive_then(v, path)
    te, de = _expected(v, path)
    # the emulator integrates on a 10 ms grid: one tick of time, two of distance
    assert t == pytest.approx(te, abs=0.011)
    assert d == pytest.approx(de, abs=v * 0.021)


LABELS = {"lease": "lease expiry", "watchdog": "watchdog / lost link", "close": "close, CLOSE, TCP EOF"}


def _doc_row(path: str, v: float) -> str:
    t, d = _drive_then(v, path)            # the measured figures, as the docs print them
    return f"| {LABELS[path]} | {v:.1f} m/s | {t:.2f} s | {d:.2f} m |"


@pytest.mark.parametrize("doc,paths", [("docs/emulator.md", ["watchdog"]),
                                       ("docs/driver.md", ["lease", "watchdog", "close"])])
def test_docs_state_the_measured_figures(doc, paths):
    text = (ROOT / doc).read_text(encoding="utf-8")
    for path in paths:
        for v in (0.5, 1.2):
            row = _doc_row(path, v)
            assert row in text, f"{doc} lacks the {path} row {row!r}"
    assert math.isclose(_expected(1.2, "watchdog")[0], 6.0)
