"""The runtime layer: runner order and exit paths, referee, sinks, SIGINT path, recorder round trip."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
from types import SimpleNamespace

import pytest

from cpsnav.config import load_config
from cpsnav.loop import Diagnostics
from cpsnav.runtime import (Referee, RunInfo, Runner, SimClock, TickRecord, TruePose, read_ticks, stop_on_signals)


class _Stack:
    """A loop stand-in: echoes the tick time as v, counts ticks; may fail at a tick."""

    def __init__(self, fail_at: int | None = None):
        self.stats = SimpleNamespace(frames_lost=0, commands_lost=0)
        self.n = 0
        self.fail_at = fail_at

    def tick(self, t, frame, od):
        self.n += 1
        if self.fail_at is not None and self.n == self.fail_at:
            raise RuntimeError("guidance failed")
        return SimpleNamespace(v_mps=t, omega_radps=0.0, stop=False, deliver=True,
                               diagnostics=Diagnostics(t))


class _Driver:
    def __init__(self):
        self.calls: list = []
        self.odometry = None

    def advance(self, t):
        self.calls.append(("advance", t))
        self.odometry = SimpleNamespace(x_m=t, y_m=0.0, theta_rad=0.0, omega_radps=0.0)

    def apply(self, d, t):
        self.calls.append(("apply", t))

    def stop_safely(self):
        self.calls.append(("stop",))
        return True


class _Sink:
    def __init__(self):
        self.records: list[TickRecord] = []
        self.started = self.ended = None

    def on_start(self, info):
        self.started = info

    def on_tick(self, r):
        self.records.append(r)

    def on_end(self, out):
        self.ended = out


def test_runner_ticks_in_order_and_stops_the_robot_at_the_end():
    drv, sink = _Driver(), _Sink()
    frames = []
    run = Runner(_Stack(), drv, lambda t, k, truth: frames.append((t, k)) or None, SimClock(0.0, 0.1, 0.3),
                 sinks=[sink])
    out = run.run()
    assert out.end_reason == "time" and out.ticks == 3 and out.robot_stopped
    assert [c[0] for c in drv.calls] == ["advance", "apply"] * 3 + ["stop"]
    assert [k for _, k in frames] == [1, 2, 3]
    assert [r.k for r in sink.records] == [1, 2, 3]
    assert sink.records[1].command == (pytest.approx(0.2), 0.0) and sink.records[1].odometry.x_m == pytest.approx(0.2)
    assert sink.ended is out


def test_runner_stops_the_robot_when_the_stack_raises():
    drv = _Driver()
    with pytest.raises(RuntimeError, match="guidance failed"):
        Runner(_Stack(fail_at=2), drv, lambda t, k, tr: None, SimClock(0.0, 0.1, 1.0)).run()
    assert drv.calls[-1] == ("stop",)


def test_referee_ends_the_run_and_judges_the_true_pose():
    # a wall at x = 1 (clearance 1 - x); the robot moves +0.1 m per tick
    ref = Referee(clearance=lambda x, y: 1.0 - x, radius_m=0.25, goal=(5.0, 0.0), goal_radius_m=0.3)
    pos = {"x": 0.0}

    def truth():
        pos["x"] += 0.1
        return TruePose(pos["x"], 0.0, 0.0, 0.1, 0.2)

    sink = _Sink()
    out = Runner(_Stack(), _Driver(), lambda t, k, tr: None, SimClock(0.0, 0.1, 10.0), referee=ref, truth=truth,
                 sinks=[sink]).run()
    assert out.end_reason == "collision" and ref.collided
    assert out.ticks == 8                                  # x = 0.8: clearance 0.2 < radius
    assert ref.collision_t == pytest.approx(0.8) and ref.distance == pytest.approx(0.7)
    assert ref.min_clearance == pytest.approx(1.0 - 0.8 - 0.25)
    assert ref.mean_abs_omega == pytest.approx(0.2)
    assert sink.records[-1].clearance_m == pytest.approx(-0.05) and sink.records[-1].truth.x_m == pytest.approx(0.8)


def test_referee_goal_and_bounds_without_a_world():
    ref = Referee(goal=(1.0, 0.0), goal_radius_m=0.2, goal_reason="goal reached")
    assert ref.observe(0.0, 0.0, 0.0) is None and ref.end_reason is None
    ref.observe(1.0, 0.85, 0.0)
    assert ref.reached and ref.end_reason == "goal reached" and ref.last_goal_distance == pytest.approx(0.15)
    b = Referee(inside=lambda x, y: x < 2.0)
    b.observe(0.0, 1.0, 0.0)
    b.observe(0.1, 2.5, 0.0)
    assert b.end_reason == "left_bounds"


def test_stop_request_ends_the_run_as_interrupted():
    stop = threading.Event()

    class _S(_Sink):
        def on_tick(self, r):
            super().on_tick(r)
            if r.k == 2:
                stop.set()

    out = Runner(_Stack(), _Driver(), lambda t, k, tr: None, SimClock(0.0, 0.1, 5.0), sinks=[_S()], stop=stop).run()
    assert out.end_reason == "interrupted" and out.ticks == 2


def test_one_signal_asks_to_stop_a_second_raises():
    stop = threading.Event()
    with stop_on_signals(stop):
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.wait(2.0)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            threading.Event().wait(2.0)  # the handler raises in the main thread
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_lockstep_sinks_see_every_tick_and_the_recording_reads_back(tmp_path):
    from cpsnav.record import Recorder
    from hil.lockstep import Lockstep

    cfg = load_config()
    cfg = cfg.replace(camera=dataclasses.replace(cfg.camera, width=160, height=120))
    sink = _Sink()
    summaries = []
    sink.on_summary = summaries.append
    path = tmp_path / "r.bag"
    with Recorder(path) as rec:
        res = Lockstep(cfg, "two_boxes", seconds=1.0, recorder=rec, sinks=[sink]).run()
    assert isinstance(sink.started, RunInfo) and sink.started.world == "two_boxes"
    assert len(sink.records) == res.summary.ticks == 30 and summaries == [res.summary]
    assert all(r.truth is not None and r.decision is not None for r in sink.records)
    assert [r.clearance_m for r in sink.records] == pytest.approx(list(res.trace.clearance))
    back = read_ticks(path)
    assert back.ground is not None and back.config_record["world"] == "two_boxes"
    assert [t.t for t in back.ticks] == [r.t for r in sink.records]
    assert [t.command for t in back.ticks] == [r.command for r in sink.records]
    assert all(t.frame is not None and not t.frame_missing for t in back.ticks)
    assert math.isfinite(back.ticks[-1].odometry.x_m)
