"""Navigation metrics of one run, as pure functions over its tick trace.

Inputs are per-tick arrays of the robot's TRUE pose and the commanded turn rate, and the world's
:class:`hil.reach.GoalField` (shortest collision-free paths on the true geometry inflated by the
robot radius). Definitions:

- ``path_length_m``: the length of the true path, Σ |p_k − p_(k−1)| over the ticks of the run
  (a run that reaches the goal ends there).
- ``time_to_goal_s``: the time the robot centre entered the goal disc; None if it never did.
- ``shortest_path_m``: the shortest collision-free path from the start to the goal disc; +inf
  (and ``goal_reachable`` False) if there is none. Runs with an unreachable goal are counted apart:
  their ``spl``, ``stalled_s`` and ``max_stall_s`` are None.
- ``spl`` (success weighted by path length, Anderson et al. 2018): S · L* / max(L, L*) with S = 1
  if the goal was reached without a collision, L* = ``shortest_path_m``, L = ``path_length_m``.
- **Progress and stalls.** D(t) is the shortest-path distance from the robot's true position to
  the goal disc. A *progress event* happens at the first tick where D falls at least
  ``progress_m`` (0.10 m) below its value at the previous progress event (the run start is the
  first event). So moving back and forth, turning in place, or wandering away and back is not
  progress; only getting closer to the goal along a collision-free path than before is. The time
  between two consecutive events (and from the last event to the end of the run) is a
  *no-progress stretch*. ``stalled_s`` is the total duration of the stretches longer than
  ``window_s`` (2 s: slower than 0.05 m/s of progress), ``max_stall_s`` the longest stretch.
  Only while a reachable goal remains: None without a goal or with an unreachable one.
- ``omega_reversals``: sign changes of the commanded turn rate ω, ignoring |ω| ≤ ``deadband``
  (0.05 rad/s) and missing ticks (NaN): the sign of each command outside the dead band is
  compared with the previous such command. ``omega_reversals_per_min`` divides by the run time.
- ``goal_reachable_clear``: the goal is reachable by a disc ``Targets.min_clearance_m``
  (0.05 m) larger, i.e. without coming nearer than the clearance target to anything (None: no
  goal). A goal reachable only through a gap narrower than that (a door a few centimetres wider
  than the robot) cannot be reached and meet the clearance target at once; the summaries count
  the goals of these runs apart, as a second figure beside ``goal_reachable``'s.
- ``omega_chatter_per_min``: the reversals that come less than ``chatter_s`` (2 s) after the
  previous reversal, per minute: the jitter of a robot turning back and forth (about once a
  second), as against the bends of a path (each turn after some straight driving).
- ``max_still_s``: the longest stretch in which the robot's true position stays within
  ``still_m`` (0.10 m) of where the stretch began (turning in place is standing still): a robot
  that stops and stays stopped, as against one that explores without getting closer.
- ``min_clearance_m``: the smallest clearance between the robot disc and any obstacle surface
  (world clearance at the centre minus the radius); +inf in a world without obstacles.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Sequence

import numpy as np

__all__ = ["NavFields", "NavMetrics", "nav_metrics", "world_goal_field", "MetricsSink", "path_length", "omega_reversals", "no_progress_stretches",
           "spl", "omega_chatter", "still_stretches", "PROGRESS_M", "STILL_M", "CHATTER_S", "STALL_WINDOW_S", "OMEGA_DEADBAND_RADPS", "Targets", "TARGETS"]

PROGRESS_M = 0.10
STALL_WINDOW_S = 2.0
OMEGA_DEADBAND_RADPS = 0.05
STILL_M = 0.10
CHATTER_S = 2.0


@dataclass(frozen=True)
class Targets:
    """Issue 10's targets for the robust mode, per run (a run meets a target or not) and over a
    set of runs (goals, mean SPL); the suite and sweep summaries count the runs that miss each."""

    goals_fraction: float = 0.95        # goals reached of the reachable runs
    max_stall_s: float = 5.0            # no stretch longer than this without progress
    reversals_per_min: float = 6.0      # ω sign reversals per minute, at most
    mean_spl: float = 0.8               # over the reachable runs, at least
    min_clearance_m: float = 0.05       # the disc's closest approach, at least


TARGETS = Targets()


@dataclass(frozen=True, kw_only=True)
class NavFields:
    """The metric fields a run summary or a suite row carries (keyword-only, default None:
    not applicable, e.g. no goal or an unreachable one); see the module docstring."""

    goal_reachable: bool | None = None
    shortest_path_m: float | None = None
    path_length_m: float | None = None
    time_to_goal_s: float | None = None
    spl: float | None = None
    stalled_s: float | None = None
    max_stall_s: float | None = None
    omega_reversals: int | None = None
    omega_reversals_per_min: float | None = None
    omega_chatter_per_min: float | None = None
    max_still_s: float | None = None
    goal_reachable_clear: bool | None = None

    def nav_fields(self) -> dict:
        """Just the :class:`NavFields` values, by name."""
        return {f.name: getattr(self, f.name) for f in fields(NavFields)}


@dataclass(frozen=True, kw_only=True)
class NavMetrics(NavFields):
    """The metrics of one run: :class:`NavFields` plus the minimum clearance."""

    min_clearance_m: float = math.inf

    def to_dict(self) -> dict:
        return asdict(self)


def path_length(x: Sequence[float], y: Sequence[float]) -> float:
    """Length [m] of the polyline through the points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size < 2:
        return 0.0
    return float(np.hypot(np.diff(x), np.diff(y)).sum())


def omega_reversals(omega: Sequence[float], deadband: float = OMEGA_DEADBAND_RADPS) -> int:
    """Number of sign changes of ω outside the dead band |ω| <= ``deadband`` (NaN ignored)."""
    w = np.asarray(omega, dtype=float)
    w = w[np.isfinite(w)]
    s = np.sign(w[np.abs(w) > deadband])
    if s.size < 2:
        return 0
    return int(np.count_nonzero(s[1:] != s[:-1]))


def _reversal_times(t: np.ndarray, w: np.ndarray, deadband: float) -> np.ndarray:
    ok = np.isfinite(w) & (np.abs(w) > deadband)
    tt, s = t[ok], np.sign(w[ok])
    return tt[1:][s[1:] != s[:-1]]


def omega_chatter(t: Sequence[float], omega: Sequence[float], deadband: float = OMEGA_DEADBAND_RADPS,
                  window_s: float = CHATTER_S) -> int:
    """Number of ω reversals (as :func:`omega_reversals`) less than ``window_s`` after the previous
    reversal; ``t`` are the times of the ``omega`` samples."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(omega, dtype=float)
    if t.shape != w.shape:
        raise ValueError("omega_chatter needs one time per omega sample")
    rt = _reversal_times(t, w, deadband)
    return int(np.count_nonzero(np.diff(rt) < window_s)) if rt.size >= 2 else 0


def still_stretches(t: Sequence[float], x: Sequence[float], y: Sequence[float],
                    still_m: float = STILL_M) -> list[tuple[float, float]]:
    """(start, end) times of the stretches in which the position stays within ``still_m`` of the
    stretch's first position (a new stretch begins at the first sample that leaves that disc)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size == 0:
        return []
    out = []
    k0 = 0
    while True:
        far = np.flatnonzero(np.hypot(x[k0:] - x[k0], y[k0:] - y[k0]) >= still_m)
        if far.size == 0:
            out.append((float(t[k0]), float(t[-1])))
            return out
        k1 = k0 + int(far[0])
        out.append((float(t[k0]), float(t[k1])))
        k0 = k1


def no_progress_stretches(t: Sequence[float], d: Sequence[float],
                          progress_m: float = PROGRESS_M) -> list[tuple[float, float]]:
    """(start, end) times of the no-progress stretches of a distance-to-goal series ``d``
    sampled at times ``t`` (see the module docstring). Non-finite distances are never progress."""
    t = np.asarray(t, dtype=float)
    d = np.asarray(d, dtype=float)
    if t.size == 0:
        return []
    out = []
    t_ev = float(t[0])
    anchor = float(d[0]) if math.isfinite(d[0]) else math.inf
    for k in range(1, t.size):
        dk = float(d[k])
        if not math.isfinite(dk):
            continue
        if not math.isfinite(anchor):     # the first finite distance is the reference
            anchor = dk
            continue
        if dk <= anchor - progress_m:
            out.append((t_ev, float(t[k])))
            t_ev, anchor = float(t[k]), dk
    if float(t[-1]) > t_ev or not out:
        out.append((t_ev, float(t[-1])))
    return out


def spl(success: bool, shortest_m: float, path_m: float) -> float:
    """Success weighted by (normalised inverse) path length: S · L* / max(L, L*)."""
    if not success:
        return 0.0
    if not (math.isfinite(shortest_m) and shortest_m >= 0):
        raise ValueError("spl needs a finite shortest path")
    den = max(path_m, shortest_m)
    return 1.0 if den <= 0.0 else float(shortest_m / den)


def nav_metrics(t: Sequence[float], x: Sequence[float], y: Sequence[float], omega_cmd: Sequence[float],
                *, field: Any = None, field_clear: Any = None, start: tuple[float, float] | None = None,
                reached_goal: bool = False,
                goal_time_s: float | None = None, collided: bool = False,
                clearance: Sequence[float] | None = None, progress_m: float = PROGRESS_M,
                window_s: float = STALL_WINDOW_S, deadband: float = OMEGA_DEADBAND_RADPS) -> NavMetrics:
    """All metrics of one run. ``t, x, y, omega_cmd``: per-tick time [s], true position [m] and
    commanded ω [rad/s]; ``field``: the world's :class:`hil.reach.GoalField` (None: no goal);
    ``field_clear``: the same for a disc ``TARGETS.min_clearance_m`` larger (None: not judged);
    ``start``: where the shortest path starts (default: the first trace point);
    ``clearance``: per-tick disc clearance [m] (default: not given, min_clearance_m = +inf)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    L = path_length(x, y)
    dur = float(t[-1] - t[0]) if t.size >= 2 else 0.0
    nrev = omega_reversals(omega_cmd, deadband)
    rev_pm = nrev / (dur / 60.0) if dur > 0 else 0.0
    w = np.asarray(omega_cmd, dtype=float)
    nch = omega_chatter(t, w, deadband) if w.size == t.size else 0
    still = still_stretches(t, x, y)
    max_still = max((b - a for a, b in still), default=0.0)
    min_c = math.inf
    if clearance is not None and len(clearance):
        c = np.asarray(clearance, dtype=float)
        c = c[~np.isnan(c)]
        if c.size:
            min_c = float(c.min())
    reachable = shortest = s = stalled = max_stall = reach_clear = None
    if start is None and x.size:
        start = (float(x[0]), float(y[0]))
    if field_clear is not None and start is not None:
        reach_clear = bool(math.isfinite(field_clear.shortest_path_m(*start)))
    if field is not None:
        shortest = field.shortest_path_m(*start) if start is not None else math.inf
        reachable = bool(math.isfinite(shortest))
        if reachable:
            s = spl(bool(reached_goal) and not collided, shortest, L)
            if t.size:
                d = field.distances_along(x, y)
                st = no_progress_stretches(t, d, progress_m)
                lens = [b - a for a, b in st]
                max_stall = float(max(lens))
                stalled = float(sum(v for v in lens if v > window_s))
            else:
                max_stall = stalled = 0.0
    return NavMetrics(goal_reachable=reachable, shortest_path_m=None if shortest is None else _r(shortest),
                      path_length_m=_r(L), time_to_goal_s=_r(goal_time_s) if reached_goal else None,
                      spl=_r(s), stalled_s=_r(stalled), max_stall_s=_r(max_stall), omega_reversals=nrev,
                      omega_reversals_per_min=_r(rev_pm),
                      omega_chatter_per_min=_r(nch / (dur / 60.0) if dur > 0 else 0.0), max_still_s=_r(max_still),
                      goal_reachable_clear=reach_clear, min_clearance_m=_r(min_c))


class MetricsSink:
    """A per-tick observer (``on_start`` / ``on_tick`` / ``on_end``, the runner's sink interface)
    that keeps what the metrics need — tick time, true position, commanded ω — and computes
    :class:`NavMetrics` at the end (``self.metrics``). ``world``: the run's :class:`hil.world.World`
    (its goal and true geometry); without a true pose (a real robot, replay) it uses the
    odometry the loop saw, and without a world only path length and reversals mean anything."""

    def __init__(self, world: Any = None, radius_m: float = 0.26):
        self.world = world
        self.radius_m = float(radius_m)
        self.start: tuple[float, float] | None = None
        self.t: list[float] = []
        self.x: list[float] = []
        self.y: list[float] = []
        self.w: list[float] = []
        self.metrics: NavMetrics | None = None

    def on_start(self, info: Any) -> None:
        sp = getattr(info, "start_pose", None)
        if sp is not None:
            self.start = (float(sp[0]), float(sp[1]))
            self.t.append(0.0)
            self.x.append(self.start[0])
            self.y.append(self.start[1])
            self.w.append(math.nan)

    def on_tick(self, rec: Any) -> None:
        p = rec.truth if getattr(rec, "truth", None) is not None else getattr(rec, "odometry", None)
        if p is None:
            return
        self.t.append(float(rec.t_rel))
        self.x.append(float(p.x_m))
        self.y.append(float(p.y_m))
        d = rec.decision
        self.w.append(float(d.omega_radps) if d is not None else math.nan)

    def on_end(self, outcome: Any = None) -> NavMetrics:
        ref = getattr(outcome, "referee", None)
        reached = bool(getattr(ref, "reached", False))
        field = world_goal_field(self.world, self.radius_m) if self.world is not None else None
        field_clear = (world_goal_field(self.world, round(self.radius_m + TARGETS.min_clearance_m, 6))
                       if field is not None else None)
        self.metrics = nav_metrics(self.t, self.x, self.y, self.w, field=field, field_clear=field_clear, start=self.start,
                                   reached_goal=reached, goal_time_s=getattr(ref, "goal_t", None),
                                   collided=bool(getattr(ref, "collided", False)))
        return self.metrics


@functools.lru_cache(maxsize=16)
def world_goal_field(world: Any, radius_m: float):
    """:func:`hil.reach.goal_field` of a world, cached per (world, radius) in this process (the
    suite runs each world in several settings); None if the world has no goal."""
    from hil.reach import goal_field

    return goal_field(world, radius_m=radius_m)


def _r(v: float | None, nd: int = 4) -> float | None:
    if v is None or not math.isfinite(v):
        return v
    return round(float(v), nd)
