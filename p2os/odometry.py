"""Odometry from SIPs (sans-I/O): 15-bit x/y unwrap, 4096-unit heading, SI output.

docs/protocol.md §6.1. Each counter is unwrapped modulo its width and the deltas accumulate
as exact integers, so the pose never drifts from the counters however many wraps occur. The
pose starts at the origin (default (0, 0, 0)) on the first SIP after connect, *in the robot's
start frame*: counter deltas are rotated by ``origin_theta - heading_at_baseline`` so that
driving forward from a fresh connect always increases ``x_m``.

Plausibility gates: a checksum-passing SIP can still be corrupt (§10: ~3 % of 2-bit errors
pass). Position/heading jumps larger than ``v_gate * elapsed + margin``, velocities above the
gate and batteries outside a sane range are *reported* (``Odometry.implausible`` and the
reasons returned by :meth:`OdometryTracker.update`), never dropped silently. The jump is still
integrated: counters are absolute, so a single corrupt SIP is undone by the next good one
(the deltas telescope), while dropping it would leave a permanent error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from p2os.codec import Sip
from p2os.models import RobotModel
from p2os.tables import FLAG_BITS

__all__ = ["Odometry", "OdometryTracker", "PlausibilityGates", "wrap_pi"]


def wrap_pi(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Odometry:
    """One odometry sample in SI units, plus the raw SIP counters it came from."""

    stamp_s: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    battery_v: float
    motors_enabled: bool       # FLAGS bit 0 as reported by the robot
    estop: bool                # FLAGS bit 5
    seq: int = 0               # SIPs integrated since connect
    raw_xpos: int = 0
    raw_ypos: int = 0
    raw_thpos: int = 0
    raw_lvel: int = 0
    raw_rvel: int = 0
    raw_flags: int = 0
    raw_stallbump: int = 0
    ticks_x: int = 0           # unwrapped counter totals since the baseline (robot units)
    ticks_y: int = 0
    ticks_th: int = 0
    sip_type: int = 0x32
    sonars: tuple[tuple[int, float], ...] = ()   # (index, range_m) new in this SIP
    implausible: tuple[str, ...] = ()


@dataclass(frozen=True)
class PlausibilityGates:
    v_max_mps: float = 2.5          # above ARIA's 2.2 m/s MaxVelocity
    omega_max_dps: float = 600.0    # above ARIA's 500 deg/s
    margin_m: float = 0.05
    margin_deg: float = 10.0
    min_elapsed_s: float = 0.1      # SIPs batched in one read share a timestamp
    battery_min_v: float = 5.0
    battery_max_v: float = 30.0
    accel_max_mps2: float = 5.0     # CONFIG accelerations above these are not believed
    rot_accel_max_dps2: float = 1500.0


@dataclass
class OdometryTracker:
    """Integrates SIPs into :class:`Odometry`. ``model`` supplies the conversion factors."""

    model: RobotModel
    gates: PlausibilityGates = field(default_factory=PlausibilityGates)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        self.reset(*self.origin)

    # ------------------------------------------------------------------ frame management
    def reset(self, x_m: float = 0.0, y_m: float = 0.0, theta_rad: float = 0.0) -> None:
        """Re-baseline: the next SIP becomes ``(x_m, y_m, theta_rad)``."""
        self.origin = (float(x_m), float(y_m), float(theta_rad))
        self._prev: tuple[int, int, int] | None = None
        self._prev_stamp: float | None = None
        self._tx = self._ty = self._tt = 0
        self._rot = 0.0
        self._seq = 0
        self._zero_expected = False
        self._zero_deadline: float | None = None
        self.last: Odometry | None = None

    def expect_zeroed_counters(self, now: float, timeout_s: float = 1.0) -> None:
        """After SETO: the robot zeroes its counters. SIPs still in flight carry the old ones,
        so hold the pose at the origin until a SIP with counters near zero arrives (or the
        timeout passes), then baseline on the counters' zero."""
        self.reset(0.0, 0.0, 0.0)
        self._zero_expected = True
        self._zero_deadline = now + timeout_s

    def pose(self) -> tuple[float, float, float]:
        if self.last is None:
            return self.origin
        return (self.last.x_m, self.last.y_m, self.last.theta_rad)

    # ------------------------------------------------------------------------ integration
    def _counters(self, sip: Sip) -> tuple[int, int, int]:
        mask = self.model.position_wrap_units - 1
        return (sip.xpos & mask, sip.ypos & mask, sip.thpos % self.model.angle_units_per_turn)

    def update(self, sip: Sip, now: float) -> Odometry:
        m = self.model
        g = self.gates
        wrap = m.position_wrap_units
        half = wrap >> 1
        turn = m.angle_units_per_turn
        hturn = turn >> 1
        conv_m = m.dist_conv_mm_per_unit / 1000.0
        cx, cy, ct = self._counters(sip)
        reasons: list[str] = []

        if self._zero_expected:
            near = max(min(cx, wrap - cx), min(cy, wrap - cy)) * conv_m <= g.v_max_mps * 0.3 + g.margin_m \
                and min(ct, turn - ct) * 360.0 / turn <= g.omega_max_dps * 0.3 + g.margin_deg
            if near:
                self._zero_expected = False
                self._prev = (0, 0, 0)  # integrate from the zeroed counters
                self._rot = self.origin[2]
                self._prev_stamp = now
            elif self._zero_deadline is not None and now >= self._zero_deadline:
                self._zero_expected = False
                reasons.append("SETO not acknowledged: counters never returned to zero")
            else:
                self._prev = None  # keep re-baselining on pre-SETO SIPs

        if self._prev is None:
            self._prev = (cx, cy, ct)
            self._rot = self.origin[2] - ct * 2.0 * math.pi / turn
            self._prev_stamp = now
            dx = dy = dt = 0
        else:
            px, py, pt = self._prev
            dx = ((cx - px + half) % wrap) - half
            dy = ((cy - py + half) % wrap) - half
            dt = ((ct - pt + hturn) % turn) - hturn
            elapsed = max(now - (self._prev_stamp if self._prev_stamp is not None else now), g.min_elapsed_s)
            jump_m = math.hypot(dx, dy) * conv_m
            limit_m = g.v_max_mps * elapsed + g.margin_m
            if jump_m > limit_m:
                reasons.append(f"position jump {jump_m:.3f} m in {elapsed:.3f} s (gate {limit_m:.3f} m)")
            jump_deg = abs(dt) * 360.0 / turn
            limit_deg = g.omega_max_dps * elapsed + g.margin_deg
            if jump_deg > limit_deg:
                reasons.append(f"heading jump {jump_deg:.1f} deg in {elapsed:.3f} s (gate {limit_deg:.1f} deg)")
            self._prev = (cx, cy, ct)
            self._prev_stamp = now
        self._tx += dx
        self._ty += dy
        self._tt += dt

        c, s = math.cos(self._rot), math.sin(self._rot)
        ux, uy = self._tx * conv_m, self._ty * conv_m
        ox, oy, oth = self.origin
        x = ox + c * ux - s * uy
        y = oy + s * ux + c * uy
        th = wrap_pi(oth + self._tt * 2.0 * math.pi / turn)

        v_mps = (sip.lvel + sip.rvel) / 2.0 * m.vel_conv / 1000.0
        if sip.rotvel is not None:
            omega = math.radians(sip.rotvel / 10.0)
        else:
            omega = (sip.rvel - sip.lvel) / 2.0 * m.vel_conv * m.diff_conv
        if abs(v_mps) > g.v_max_mps or max(abs(sip.lvel), abs(sip.rvel)) * m.vel_conv / 1000.0 > 2 * g.v_max_mps:
            reasons.append(f"implausible velocity {v_mps:.3f} m/s (L {sip.lvel}, R {sip.rvel})")
        if abs(math.degrees(omega)) > g.omega_max_dps:
            reasons.append(f"implausible rotational velocity {math.degrees(omega):.1f} deg/s")
        battery_v = (sip.batteryx10 if sip.batteryx10 is not None else sip.battery) / 10.0
        if not g.battery_min_v <= battery_v <= g.battery_max_v:
            reasons.append(f"implausible battery {battery_v:.1f} V")

        self._seq += 1
        odom = Odometry(
            stamp_s=now, x_m=x, y_m=y, theta_rad=th, v_mps=v_mps, omega_radps=omega,
            battery_v=battery_v,
            motors_enabled=sip.flag(FLAG_BITS["motors"]), estop=sip.flag(FLAG_BITS["estop"]),
            seq=self._seq, raw_xpos=sip.xpos, raw_ypos=sip.ypos, raw_thpos=sip.thpos,
            raw_lvel=sip.lvel, raw_rvel=sip.rvel, raw_flags=sip.flags, raw_stallbump=sip.stallbump,
            ticks_x=self._tx, ticks_y=self._ty, ticks_th=self._tt, sip_type=sip.type,
            sonars=tuple((i, r * m.range_conv / 1000.0) for i, r in sip.sonars),
            implausible=tuple(reasons),
        )
        self.last = odom
        return odom
