"""cpsnav.loop: the sans-I/O loop's safety rules, links and decisions (fakes for guidance/odometry)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from cpsnav.config import LoopParams
from cpsnav.control import SlidingModeController
from cpsnav.loop import Channels, Decision, Diagnostics, Loop, apply_decision
from cpsnav.params import ControlParams


@dataclass(frozen=True)
class G:
    v_d_mps: float
    omega_d_radps: float
    seq: int = 0
    regime: str = "open"


class FakeGuidance:
    def __init__(self, v=0.3, w=0.1, fail_at=None):
        self.v, self.w, self.n, self.fail_at = v, w, 0, fail_at

    def step(self, frame):
        self.n += 1
        if self.fail_at is not None and self.n >= self.fail_at:
            raise RuntimeError("guidance blew up")
        return G(self.v, self.w, getattr(frame, "seq", 0))


@dataclass(frozen=True)
class Frame:
    seq: int


@dataclass(frozen=True)
class Od:
    stamp_s: float
    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    v_mps: float = 0.0
    omega_radps: float = 0.0


class ScriptLink:
    """Loses the packets whose index is in ``lost``."""

    def __init__(self, lost=()):
        self.lost, self.i = set(lost), 0

    def transmit(self, msg, now):
        i, self.i = self.i, self.i + 1
        return [] if i in self.lost else [msg]


class DelayLink:
    def __init__(self, k):
        self.k, self.q = k, []

    def transmit(self, msg, now):
        self.q.append(msg)
        return [self.q.pop(0)] if len(self.q) > self.k else []


P = LoopParams(predict_odometry=False)
DT = P.period_s


def make(params=P, channels=None, guidance=None):
    ctl = SlidingModeController(ControlParams(v_max_mps=0.5, omega_max_radps=1.5))
    return Loop(params, guidance or FakeGuidance(), ctl, channels)


def run(loop, t0, t1, frames=True, odom=True):
    out = []
    k = 0
    t = t0
    while t < t1 - 1e-9:
        out.append(loop.tick(t, Frame(k) if frames else None, Od(t) if odom else None))
        k += 1
        t = t0 + k * DT
    return out


def test_waits_for_depth_and_odometry_then_tracks():
    lp = make()
    d = lp.tick(0.0, None, None)
    assert (d.reason, d.v_mps, d.omega_radps, d.deliver, d.stop) == ("waiting", 0.0, 0.0, True, False)
    d = lp.tick(DT, Frame(0), None)
    assert d.reason == "waiting"
    d = lp.tick(2 * DT, Frame(1), Od(2 * DT))
    assert d.reason == "track" and d.deliver and d.v_mps > 0.2
    # R law from zero error: v_c = v_d cos 0 = v_d, omega_c = omega_d
    assert d.v_mps == pytest.approx(0.3) and d.omega_radps == pytest.approx(0.1)
    dg = d.diagnostics
    assert dg.track is not None and dg.age_depth_s is not None and dg.guidance is not None
    assert (dg.track.v_d_mps, dg.track.omega_d_radps) == (pytest.approx(0.3), pytest.approx(0.1))


def test_stale_depth_ramps_to_zero_then_gap_stops_then_resumes():
    lp = make()
    ds = run(lp, 0.0, 1.0)
    assert ds[-1].reason == "track"
    # depth stops arriving, odometry keeps coming
    ds2 = run(lp, 1.0, 2.5, frames=False)
    reasons = [d.reason for d in ds2]
    i_stale = reasons.index("stale_depth")
    # first stale tick: age > 0.3 s
    assert 0.3 < ds2[i_stale].diagnostics.age_depth_s <= 0.3 + DT + 1e-9
    vs = [d.v_mps for d in ds2 if d.reason == "stale_depth"]
    assert ds2[i_stale - 1].reason == "track" and vs[0] == ds2[i_stale - 1].v_mps
    assert all(a >= b for a, b in zip(vs, vs[1:]))  # monotone ramp
    assert vs[-1] == 0.0
    # reaches zero within ramp_s (+1 tick) of becoming stale
    n_ramp = next(i for i, v in enumerate(vs) if v == 0.0)
    assert n_ramp * DT <= P.ramp_s + DT
    gap = [d for d in ds2 if d.reason == "depth_gap"]
    assert gap and all(d.stop and not d.deliver and d.v_mps == 0.0 for d in gap)
    assert gap[0].diagnostics.age_depth_s > 1.0
    assert lp.stats.gap_stops == 1
    # depth returns: tracking resumes, re-anchored (zero error)
    d = lp.tick(2.5, Frame(99), Od(2.5, x_m=1.0, y_m=0.5, theta_rad=0.3))
    assert d.reason == "track"
    assert abs(d.diagnostics.track.control.xe_m) < 1e-12 and abs(d.diagnostics.track.control.ye_m) < 1e-12


def test_stale_odometry_ramps():
    lp = make()
    run(lp, 0.0, 0.5)
    # odometry frozen at t=0.5
    out = []
    for k in range(20):
        t = 0.5 + k * DT
        out.append(lp.tick(t, Frame(k), Od(0.5)))
    assert "stale_odometry" in [d.reason for d in out]
    assert out[-1].v_mps == 0.0 and out[-1].reason == "stale_odometry" and not out[-1].stop


def test_command_loss_hold_leaves_the_driver_alone_and_zero_sends_zero():
    lost = {30, 31, 32}
    for policy in ("hold", "zero"):
        lp = make(channels=Channels(command=ScriptLink(lost), on_command_loss=policy))
        ds = run(lp, 0.0, 1.5)
        before = ds[29]
        for i in lost:
            d = ds[i]
            assert d.command_lost
            if policy == "hold":
                assert not d.deliver and (d.v_mps, d.omega_radps) == (before.v_mps, before.omega_radps)
            else:
                assert d.deliver and (d.v_mps, d.omega_radps) == (0.0, 0.0)
        assert ds[33].deliver and not ds[33].command_lost
        assert lp.stats.commands_lost == 3


def test_sensor_loss_counts_and_long_burst_goes_stale():
    lost = set(range(10, 30))  # 20 frames = 0.67 s
    lp = make(channels=Channels(sensor=ScriptLink(lost)))
    ds = run(lp, 0.0, 2.0)
    assert lp.stats.frames_lost == 20
    reasons = [d.reason for d in ds]
    assert "stale_depth" in reasons[10:31] and "depth_gap" not in reasons
    assert reasons[-1] == "track"


def test_delayed_sensor_link_uses_delivered_packet_age():
    lp = make(channels=Channels(sensor=DelayLink(3)))
    ds = run(lp, 0.0, 1.0)
    tracked = [d for d in ds if d.reason == "track"]
    assert tracked
    assert all(d.diagnostics.age_depth_s == pytest.approx(3 * DT) for d in tracked)


def test_guidance_exception_propagates():
    lp = make(guidance=FakeGuidance(fail_at=5))
    with pytest.raises(RuntimeError):
        run(lp, 0.0, 1.0)


def test_time_must_not_go_backwards_and_limits_clamp():
    lp = make(params=LoopParams(v_max_mps=0.1, omega_max_radps=0.05, predict_odometry=False),
              guidance=FakeGuidance(v=0.3, w=1.0))
    ds = run(lp, 0.0, 0.5)
    assert max(abs(d.v_mps) for d in ds) <= 0.1 and max(abs(d.omega_radps) for d in ds) <= 0.05
    with pytest.raises(ValueError):
        lp.tick(0.1, None, None)


def test_predict_odometry_propagates_pose():
    lp = make(params=LoopParams(predict_odometry=True))
    lp.tick(0.0, Frame(0), Od(0.0))
    d = lp.tick(0.1, Frame(1), Od(0.0, v_mps=0.5))
    assert d.diagnostics.track.x_m == pytest.approx(0.05)


class FakeConn:
    def __init__(self):
        self.calls = []

    def command(self, v, w, now, lease_s=None):
        self.calls.append(("command", v, w, now, lease_s))

    def stop(self, now):
        self.calls.append(("stop", now))


def test_apply_decision():
    c = FakeConn()
    apply_decision(c, Decision(0.1, 0.2, "track", Diagnostics(1.0)), 1.0, 0.5)
    apply_decision(c, Decision(0.0, 0.0, "depth_gap", Diagnostics(2.0),
                            deliver=False, stop=True), 2.0, 0.5)
    apply_decision(c, Decision(0.1, 0.2, "track", Diagnostics(3.0),
                            deliver=False, command_lost=True), 3.0, 0.5)
    assert c.calls == [("command", 0.1, 0.2, 1.0, 0.5), ("stop", 2.0)]
