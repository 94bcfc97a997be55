"""Lockstep runs end to end through the real byte protocol; determinism; safety paths."""

from __future__ import annotations

import math

import pytest

from cpsnav.config import CameraParams, ChannelSpec, load_config
from hil.lockstep import BytePump, Lockstep, SimFault, default_world, simulate


def small_config(**loop):
    c = load_config()
    c = c.replace(camera=CameraParams(width=160, height=120, noise=True))
    if loop:
        from dataclasses import replace

        c = c.replace(loop=replace(c.loop, **loop))
    return c


def test_end_to_end_through_bytes_moves_and_stops():
    r = simulate(small_config(), "two_boxes", seconds=6.0, seed=1)
    s = r.summary
    assert s.ticks == 180 and s.sim_time_s == pytest.approx(6.0)
    # the robot really moved through VEL/RVEL bytes and SIP odometry
    assert s.distance_m > 0.8
    assert s.bytes_to_robot > 500 and s.bytes_from_robot > 1000
    assert s.robot_stopped and not s.collided
    tr = r.trace
    # the driver's odometry (decoded from SIPs, origin re-set to the start pose) follows the truth
    assert abs(tr.odo_x[-1] - tr.x[-1]) < 0.05 and abs(tr.odo_y[-1] - tr.y[-1]) < 0.05
    assert set(r.loop_stats["reasons"]) == {"track"}


def test_same_seed_same_result_and_other_seed_differs():
    c = small_config()
    a = simulate(c, "two_boxes", seconds=3.0, seed=7).summary.to_dict()
    b = simulate(c, "two_boxes", seconds=3.0, seed=7).summary.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    c3 = c.with_channels(command=ChannelSpec.for_target(0.3, 5))
    x = simulate(c3, "two_boxes", seconds=3.0, seed=7).summary
    y = simulate(c3, "two_boxes", seconds=3.0, seed=8).summary
    assert x.commands_lost != y.commands_lost or x.final_pose != y.final_pose


def test_builtin_default_world_when_no_file():
    w = default_world()
    assert w.n_obstacles >= 2 and w.goal is not None
    r = simulate(small_config(), w, seconds=2.0)
    assert r.summary.world == "two_boxes_builtin"


def _moving(ls):
    return abs(ls.emu.truth.v_mps) > 0.05


def test_stale_depth_ramps_and_gap_stops_the_emulated_robot():
    seen = {}

    def drop_after(t, frame):
        return None if t > 3.0 else frame

    def probe(t, ls, d):
        if abs(t - 2.9) < 0.02:
            seen["moving"] = _moving(ls)
        if t > 4.6:
            seen.setdefault("v_late", []).append(ls.emu.truth.v_mps)

    r = simulate(small_config(), "empty", seconds=6.0, frame_filter=drop_after, on_tick=probe)
    assert seen["moving"]
    reasons = r.loop_stats["reasons"]
    assert reasons.get("stale_depth", 0) > 0 and reasons.get("depth_gap", 0) > 0
    assert r.summary.gap_stops == 1
    assert max(abs(v) for v in seen["v_late"]) == 0.0   # stopped well before the end
    assert r.summary.robot_stopped


def test_dead_command_link_lease_stops_the_emulated_robot():
    class DeadAfter:
        def __init__(self):
            self.t_dead = None

        def transmit(self, msg, now):
            if self.t_dead is None:
                self.t_dead = now + 3.0
            return [] if now >= self.t_dead else [msg]

    from cpsnav.loop import Channels

    seen = []
    ls = Lockstep(small_config(), "empty", seconds=5.0, channels=Channels(command=DeadAfter()),
                  on_tick=lambda t, ls, d: seen.append((t, ls.emu.truth.v_mps)))
    r = ls.run()
    assert r.summary.commands_lost > 0
    moving_at_3 = [v for t, v in seen if 2.8 < t < 3.0]
    assert moving_at_3 and min(moving_at_3) > 0.05
    # lease 0.5 s + decel 0.3 m/s^2 from <= 0.3 m/s: zero within ~1.6 s of the link dying
    late = [v for t, v in seen if t > 4.7]
    assert late and max(abs(v) for v in late) == 0.0


def test_hung_loop_deadman_stops_within_lease():
    seen = []
    ls = Lockstep(small_config(), "empty", seconds=5.0, hang_at_s=3.0,
                  on_tick=lambda t, ls, d: seen.append((t, ls.emu.truth.v_mps, d)))
    ls.run()
    assert min(v for t, v, d in seen if 2.8 < t < 3.0) > 0.05
    assert all(d is None for t, v, d in seen if t >= 3.0)
    # STOP sent when the lease (0.5 s) expires; the emulator decelerates to 0
    assert max(abs(v) for t, v, d in seen if t > 3.0 + 0.5 + 1.1) == 0.0


class Boom(RuntimeError):
    pass


def test_exception_in_guidance_stops_the_robot():
    from cpsnav.guidance import Guidance

    cfg = small_config()

    class Flaky(Guidance):
        n = 0

        def step(self, frame):
            self.n += 1
            if self.n == 60:
                raise Boom("guidance failed")
            return super().step(frame)

    ls = Lockstep(cfg, "empty", seconds=5.0)
    ls.loop.guidance = Flaky(cfg.guidance, ground=ls.loop.guidance.ground)
    with pytest.raises(Boom):
        ls.run()
    t = ls.emu.truth
    assert t.v_mps == 0.0 and t.omega_radps == 0.0


def test_keyboard_interrupt_stops_the_robot():
    def interrupt(t, ls, d):
        if t > 2.0:
            raise KeyboardInterrupt

    ls = Lockstep(small_config(), "empty", seconds=5.0, on_tick=interrupt)
    with pytest.raises(KeyboardInterrupt):
        ls.run()
    assert ls.emu.truth.v_mps == 0.0 and ls.emu.truth.omega_radps == 0.0


def test_collision_is_detected_and_run_ends():
    from dataclasses import dataclass

    from hil.world import World

    w = World.from_mapping({"robot": {"x_m": 0, "y_m": 0, "theta_rad": 0},
                            "obstacles": [{"wall": {"x1_m": 1.2, "y1_m": -3, "x2_m": 1.2, "y2_m": 3}}]})

    @dataclass(frozen=True)
    class Out:
        v_d_mps: float = 0.3
        omega_d_radps: float = 0.0

    class Reckless:  # ignores the depth: drives straight at the wall
        def step(self, frame):
            return Out()

    cfg = small_config()
    r = simulate(cfg, w, seconds=20.0, guidance=Reckless())
    s = r.summary
    assert s.collided and s.end_reason == "collision" and s.min_clearance_m < 0
    # contact when the disc (0.26 m) touches the wall face at x = 1.15
    assert r.trace.x[-1] == pytest.approx(1.15 - 0.26, abs=0.02)
    assert s.robot_stopped
    # the real guidance sees the wall and does not hit it
    assert not simulate(cfg, w, seconds=20.0).summary.collided


def test_byte_pump_latency_delays_delivery():
    from hil.emulator import ArcosEmulator
    from p2os.connection import Connection

    emu = ArcosEmulator("p3dx-sh")
    conn = Connection(model=None)
    pump = BytePump(emu, conn, latency_s=0.05)
    conn.start(0.0)
    pump.flush_driver(0.0)
    t = 0.0
    while not conn.connected and t < 3.0:
        t = round(t + 0.01, 6)
        pump.advance(t)
    assert conn.connected
    # three SYNC round trips alone need >= 3 x 0.1 s with 50 ms each way
    assert t >= 0.3


def test_connect_failure_is_a_sim_fault(monkeypatch):
    ls = Lockstep(small_config(), "empty", seconds=1.0)
    monkeypatch.setattr(ls.emu, "feed", lambda data, now: None)  # a mute robot
    with pytest.raises(SimFault):
        ls.run()


def test_run_seconds_is_the_one_duration_check_of_lockstep_and_realtime():
    import math as _m

    from cpsnav.config import CpsnavConfig
    from cpsnav.errors import ConfigError
    from hil.lockstep import Lockstep, resolve_world, run_seconds

    cfg = CpsnavConfig()
    w = resolve_world("two_boxes", cfg)
    assert run_seconds(3, w, cfg) == 3.0
    assert run_seconds(None, w, cfg) == (w.time_limit_s or cfg.sim.seconds)
    for bad in (0, -1.0, _m.nan, _m.inf):
        with pytest.raises(ConfigError, match="seconds: must be a positive number"):
            run_seconds(bad, w, cfg)
    with pytest.raises(ConfigError):
        Lockstep(cfg, w, seconds=_m.nan)
