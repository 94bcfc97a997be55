"""Stateful model of the connection (hypothesis RuleBasedStateMachine): random owner calls,
time steps, e-stops, unplugs and reconnects against the scripted robot, in lockstep.

Invariants: no motion frame other than zero ever reaches the robot outside a lease the owner
granted (ended early by stop/disable/e-stop/lost link/close); motors count as enabled only
when the robot's last SIP says so, no e-stop, and that SIP is at most ``motors_stale_s`` old
(while SIPs are overdue, e.g. unplugged, the motors are "not confirmed"); no exception escapes
feed/tick.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hypothesis import settings, strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

sys.path.insert(0, str(Path(__file__).parent))
from _fake_arcos import FakeArcos  # noqa: E402

from p2os.connection import Connection, ConnectionConfig, ConnectionLost, State  # noqa: E402
from p2os.errors import EStopActive, MotorsNotEnabled, P2OSError  # noqa: E402

DT = 0.01


class ConnectionMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.robot = FakeArcos(subtype="p3dx")
        self.conn = Connection(ConnectionConfig(connect_timeout_s=3.0))
        self.t = 0.0
        self.valid_until = -1.0       # motion other than zero is allowed only before this
        self.seen = 0                 # robot.received entries already checked
        self.unplugged = False
        self.conn.start(self.t)
        self._run(1.0)

    # ------------------------------------------------------------ plumbing
    def _step(self) -> None:
        out = self.conn.tick(self.t)
        if not self.unplugged:
            self.robot.feed(out, self.t)
        data = self.robot.step(self.t)
        if not self.unplugged:
            self.conn.feed(data, self.t)
        for ev in self.conn.events():
            if isinstance(ev, ConnectionLost):
                self.valid_until = min(self.valid_until, ev.stamp_s)
        self._check_motion()
        self.t = round(self.t + DT, 9)

    def _run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / DT))):
            self._step()

    def _check_motion(self) -> None:
        rec = self.robot.received
        for t, name, arg in rec[self.seen:]:
            if name in ("VEL", "RVEL", "VEL2") and arg:
                assert t < self.valid_until + 1e-9, f"motion {name} {arg} at {t} after lease end {self.valid_until}"
        self.seen = len(rec)

    def _end_lease(self) -> None:
        self.valid_until = min(self.valid_until, self.t)

    # ---------------------------------------------------------------- rules
    @rule(seconds=st.sampled_from([0.01, 0.05, 0.1, 0.3, 0.6, 1.0]))
    def wait(self, seconds):
        self._run(seconds)

    @rule(v=st.floats(-2.0, 2.0), w=st.floats(-3.0, 3.0), lease=st.sampled_from([None, 0.2, 0.5, 1.0]))
    def command(self, v, w, lease):
        try:
            self.conn.command(v, w, self.t, lease_s=lease)
        except (MotorsNotEnabled, EStopActive):
            assert not self.conn.motors_enabled
            return
        except P2OSError:
            assert self.conn.state is not State.READY
            return
        # accepted only with motors confirmed; the confirmation may since have gone stale
        assert self.conn.state is State.READY and (self.conn.motors_enabled or self.unplugged)
        self.valid_until = self.t + (0.5 if lease is None else lease)

    @rule(v=st.floats(-2.0, 2.0), w=st.floats(-3.0, 3.0), lease=st.sampled_from([None, 0.2, 0.5]),
          seconds=st.sampled_from([0.1, 0.4, 0.8]))
    def enable_and_drive(self, v, w, lease, seconds):
        self.enable()
        self.command(v, w, lease)
        self._run(seconds)

    @rule()
    def enable(self):
        try:
            self.conn.enable(self.t)
        except EStopActive:
            assert self.conn.estop_active
        except P2OSError:
            assert self.conn.state is not State.READY
        else:
            self._run(0.25)

    @rule()
    def disable(self):
        self.conn.disable(self.t)
        self._end_lease()

    @rule()
    def stop(self):
        self.conn.stop(self.t)
        self._end_lease()

    @rule()
    def estop_button(self):
        self.robot.estop = not self.robot.estop
        if self.robot.estop:
            self.robot.motors = False
            self.robot.v = self.robot.w = 0.0
        # the driver learns of it with the next SIP; until then a lease may still run
        self._run(0.15)
        if self.robot.estop:
            self._end_lease()

    @rule()
    def robot_drops_motors(self):
        """MOTORS button / stall: the robot turns the motors off by itself."""
        self.robot.motors = False
        self.robot.v = self.robot.w = 0.0
        self._run(0.15)
        if self.unplugged:
            # no SIP can tell the driver; it must stop claiming the motors once its news is stale
            self._run(self.conn.cfg.motors_stale_s)
        assert not self.conn.motors_enabled
        self._end_lease()

    @rule()
    def estop_command(self):
        self.conn.estop(self.t)
        self._end_lease()

    @precondition(lambda self: not self.unplugged)
    @rule()
    def unplug(self):
        self.unplugged = True

    @precondition(lambda self: self.unplugged)
    @rule()
    def replug(self):
        self.unplugged = False

    @rule()
    def reconnect(self):
        self._end_lease()
        self.conn.reconnect(self.t)
        self._run(1.5)
        if self.conn.state is State.READY:
            assert not self.conn.motors_enabled          # never inherited after a reconnect

    @rule()
    def seto(self):
        try:
            self.conn.seto(self.t)
        except P2OSError:
            assert self.conn.state is not State.READY

    @rule()
    def close_and_restart(self):
        self.conn.close(self.t)
        self._end_lease()
        assert self.conn.state is State.CLOSED
        self._run(0.05)
        self.conn.start(self.t)
        self._run(1.5)

    # ----------------------------------------------------------- invariants
    @invariant()
    def motors_only_when_robot_confirms(self):
        c = self.conn
        if c.motors_enabled:
            assert c.state is State.READY
            assert c.odometry is not None and c.odometry.motors_enabled and not c.odometry.estop
            # "enabled" is only ever claimed on fresh news (the last tick ran at t - DT)
            assert self.t - DT - c.odometry.stamp_s <= c.cfg.motors_stale_s + 1e-9

    @invariant()
    def no_lease_without_motors(self):
        if self.conn.lease_active:
            assert self.conn.state is State.READY and not self.conn.estop_active

    @invariant()
    def lost_when_unplugged_long(self):
        if self.unplugged and self.conn.state is State.READY:
            last = self.conn.odometry.stamp_s if self.conn.odometry else 0.0
            assert self.t - last <= self.conn.cfg.lost_link_s + 2 * DT


ConnectionMachine.TestCase.settings = settings(max_examples=40, stateful_step_count=25, deadline=None)
TestConnectionStateful = ConnectionMachine.TestCase
