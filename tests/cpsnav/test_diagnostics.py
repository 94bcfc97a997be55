"""The typed tick record (cpsnav.loop.Decision and its Diagnostics): every field survives the
recorded record (to_dict -> JSON -> from_dict), records written before the typed record read
back to the same keys and values, and a recorded run reads back to the loop's own decisions."""

from __future__ import annotations

import dataclasses
import itertools
import json
import types
import typing
from pathlib import Path

import pytest

from cpsnav.loop import Decision, Diagnostics


def _filled(cls, counter, flag: bool):
    """An instance of a diagnostics dataclass with every field set (sub-records too) to a value
    no reader default can produce: distinct numbers and strings, every bool ``flag``."""
    hints = typing.get_type_hints(cls)
    kw = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            tp = next(a for a in typing.get_args(tp) if a is not type(None))
        if dataclasses.is_dataclass(tp):
            kw[f.name] = _filled(tp, counter, flag)
        elif tp is bool:
            kw[f.name] = flag
        elif tp is int:
            kw[f.name] = next(counter)
        elif tp is float:
            kw[f.name] = next(counter) + 0.25
        elif tp is str:
            kw[f.name] = f"s{next(counter)}"
        else:
            raise AssertionError(f"{cls.__name__}.{f.name}: no test value for {tp!r}")
    return cls(**kw)


@pytest.mark.parametrize("flag", [True, False])
def test_every_field_survives_the_record_round_trip(flag):
    """Fails if a field is added to (or dropped from) the record without its key."""
    d = _filled(Decision, itertools.count(1), flag)
    rec = json.loads(json.dumps(d.to_dict()))
    back = Decision.from_dict(rec)
    assert back == d
    assert back.to_dict() == rec
    # the recorder writes the record without "t" (the tick record has t_exact)
    assert Decision.from_dict(d.to_dict(with_t=False), t_s=d.diagnostics.t_s) == d
    # every leaf field has its own key (goal_bias is written only when True)
    assert len(rec) == _leaves(d) - (0 if flag else 1)


def _leaves(obj) -> int:
    return sum(_leaves(v) if dataclasses.is_dataclass(v) else 1
               for v in (getattr(obj, f.name) for f in dataclasses.fields(obj)))


def test_absent_parts_write_no_keys():
    d = Decision(0.0, 0.0, "waiting", Diagnostics(1.5))
    assert d.to_dict() == {"t": 1.5, "age_depth_s": None, "age_odom_s": None, "frame_lost": False,
                           "reason": "waiting", "v": 0.0, "omega": 0.0, "command_lost": False,
                           "deliver": True, "stop": False}
    assert Decision.from_dict(d.to_dict()) == d
    with pytest.raises(ValueError):
        Diagnostics.from_dict({"reason": "waiting"})


#: tick records as `cpsnav sim --record` wrote them before the typed record (recordings made at
#: 707b394; the recorder's own keys left out), one per set of keys seen
RECORDED = [r["record"] for r in json.loads((Path(__file__).parent / "ticks_707b394.json").read_text())]
#: the branches those recordings do not reach, with the keys the dict-building loop wrote there
BRANCHES = [
    {"age_depth_s": None, "age_odom_s": None, "command_lost": False, "deliver": True, "frame_lost": False,
     "omega": 0.0, "reason": "waiting", "stop": False, "v": 0.0},
    {"age_depth_s": 1.2, "age_odom_s": 0.0, "command_lost": False, "deliver": False, "frame_lost": False,
     "omega": 0.0, "reason": "depth_gap", "stop": True, "v": 0.0},
    {"age_depth_s": 0.0, "age_odom_s": 0.0, "command_lost": False, "deliver": True, "frame_lost": False,
     "goal_bearing_rad": 1.2, "goal_bias": True, "guard_blind_turn": 0.4, "guard_escape": True,
     "guard_limited": True, "guard_nearest_m": 0.3, "guard_points": 3, "guard_v_c_limited": True, "guard_v_d": 0.1,
     "omega": 0.4, "omega_c": 0.4, "omega_d": 0.4, "reason": "track", "s1": 0.0, "s2": 0.0, "saturated": False,
     "stop": False, "theta": 0.0, "theta_e": 0.0, "thetad": 0.0, "v": 0.1, "v_c": 0.1, "v_d": 0.1, "x": 0.0,
     "xd": 0.0, "xe": 0.0, "y": 0.0, "yd": 0.0, "ye": 0.0},
]


@pytest.mark.parametrize("old", RECORDED + BRANCHES)
def test_records_written_before_the_typed_record_read_back_the_same(old):
    rec = {"kind": "tick", "t_exact": 3.0, "frame_seq": 7, "odometry": None, "stamp_s": 3.0, **old}
    d = Decision.from_dict(rec, t_s=rec["t_exact"])
    assert d.diagnostics.t_s == 3.0
    assert d.to_dict(with_t=False) == old
    assert json.dumps(d.to_dict(with_t=False), sort_keys=True) == json.dumps(old, sort_keys=True)


class _Capture:
    def __init__(self):
        self.decisions = []

    def on_tick(self, r):
        if r.decision is not None:
            self.decisions.append(r.decision)


@pytest.mark.parametrize("world,mode,nav,loss", [
    ("goal_behind", "robust", True, None),          # navigator + guard
    ("two_boxes", "robust", False, None),           # goal bias + guard
    ("two_boxes", "paper", False, (0.3, 0.2)),       # lost frames and commands, stale ramps
])
def test_a_recorded_run_reads_back_to_the_loops_own_records(tmp_path, world, mode, nav, loss):
    from cpsnav.config import CpsnavConfig
    from cpsnav.record import Recorder
    from cpsnav.runtime import read_ticks
    from hil.lockstep import Lockstep

    cfg = CpsnavConfig.from_mapping({"camera": {"width": 80, "height": 60}, "guidance": {"mode": mode},
                                     "nav": {"enabled": nav}})
    if loss is not None:
        ge = {"kind": "gilbert_elliott", "p": loss[0], "r": loss[1], "loss_good": 0.0, "loss_bad": 1.0}
        cfg = CpsnavConfig.from_mapping({**cfg.to_dict(), "channels": {"sensor": ge, "command": ge}})
    cap = _Capture()
    bag = tmp_path / "run.bag"
    with Recorder(bag) as rec:
        Lockstep(cfg, world, seconds=3.0, seed=3, recorder=rec, sinks=(cap,)).run()
    ticks = read_ticks(bag).ticks
    assert [t.decision for t in ticks] == cap.decisions
    dgs = [d.diagnostics for d in cap.decisions]
    parts = {"guidance": any(d.guidance for d in dgs), "track": any(d.track for d in dgs)}
    assert all(parts.values()), parts
    if mode == "robust":
        assert all(d.track.guard for d in dgs if d.track)
        assert any(d.track.nav if nav else d.track.goal for d in dgs if d.track)
    if loss is not None:
        assert any(d.frame_lost for d in dgs) and any(d.command_lost for d in cap.decisions)
