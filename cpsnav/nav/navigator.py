"""Goal-directed navigation for the robust mode: local map → cost-to-go → heading → (v_d, ω_d).

Per depth frame the :class:`~cpsnav.nav.grid.LocalMap` carves free space and (at most every
``nav.replan_s``) takes the collision guard's obstacle memory as its occupied cells; the planner
(:func:`~cpsnav.nav.planner.cost_to_go`) computes the cost-to-go to the goal over the map — cells
nearer than ``radius + lethal_margin`` to an obstacle are never entered, cells near obstacles cost
more (paths keep to the middle of passages), unknown cells cost ``unknown_cost`` (optimistic: the
plan leads into unexplored space, so a U-trap or a dead end is left as soon as its walls are
seen, and not circled). A goal outside the window is reached through its edge (each edge cell
starts at its straight-line distance to the goal). Without a goal (``wander``) the sources are
the frontier cells (unknown next to known free space) at least a metre away. A point whose cell
was only ever seen from far (depth noise grows with the range squared) is uncertain along its
ray: a cell within the lethal radius only of such points, and not for every place along their
rays' uncertainty, is dear but not lethal (a door closed by noise seen from far is gone to and
looked at; the straight drives and the guard keep their margins from the points as measured).

Per tick :meth:`Navigator.command` follows the plan by pure pursuit: the path is the steepest
descent of the cost-to-go (on its 2x2 blocks, each block standing for its clearest passable
cell, and each point moved across the path to the clearest place within 0.1 m, so it runs down
the middle of a gap barely wider than the robot); the heading is towards the farthest path
point within ``lookahead_m`` (along the path) that the robot can drive to straight, keeping
the planner's clearance on the fine distance transform and, near the robot, its disc in space
seen free (*look before you go*). Cells along the previous path are a little cheaper in the next
plan (hysteresis: two near-equal ways round an obstacle do not alternate). If no path point is
straight ahead in seen space (the path leads behind the robot), the robot faces the path
direction half a metre on. Without a path, 72 straight rays of ``lookahead_m`` are scored by
min over their points of (cost-to-go + ½ × distance) plus penalties for turning and switching.
Steering: a heading error above ``turn_in_place_deg`` turns in place at up to
``omega_max_radps``, slowing down in time (``omega_accel_radps2``) to stop at the heading, in one
direction held until the error is below ``aligned_deg`` or the heading has moved behind the turn;
otherwise ω = k·error (with a small dead band, and a small correction against the last turn
direction is not made: no chatter), and v falls with the error. ω_d changes no faster than
``omega_accel_radps2`` allows (what the robot can follow). Speed is capped by the free length
of the ray ahead (stopping distance) and, as the paper's near-field reflex, by the guidance's
fuzzy speed; the guard's governor still has the last word.

The heard turn (:mod:`cpsnav.nav.heard`): the guard's sonar echoes in cells the camera has not
seen are remembered (at most ``_HEARD_KEEP_S``). A turn in place to the path is not made when
the path's first ``_HEARD_PATH_M`` pass within the lethal radius of one the plan has had (heard
by the last replan: its echo cost did not turn the path), or its heading meets one within
``_HEARD_REACH_M``: the robot takes instead the heading not heard walled within
``lookahead_m`` and clear of the obstacles the map knows, best by the rays' plan score plus a
turn cost, and holds a turn to it to its end. At the start the camera has seen only its fan, so
the optimistic plan may lead through the start cell's walls; turning after it showed one wall
after another (issue 10: 6-9 s before the robot drove).

Stall and escape: if for ``stall_s`` the robot neither moved nor got closer along the plan by
``stall_progress_m``, it escapes: it turns (held direction) to the heading with the longest run
of known free, clear cells — usually back along the way it came, which the map knows is free —
and drives up to ``escape_m`` along it, then plans again. A tracking stop whose straight drive
is short only of never-seen cells planned as occupied (the unseen extent), and clear of what
the guard remembers, creeps on instead (:meth:`Navigator._squeeze`).

Sans-I/O: pose and time come in, a :class:`NavCommand` goes out.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from cpsnav.config import CameraParams, NavParams, SafetyParams
from cpsnav.nav import _kernels, heard
from cpsnav.nav.grid import _FINE, LocalMap, _LazyDistance, _shifted
from cpsnav.nav.planner import _BIG, _LIM, _SQRT2, _TOL, block_reduce, cost_to_go, descend

__all__ = ["Navigator", "NavCommand", "NAV_STATES"]

#: ``NavCommand.state`` values
NAV_STATES = ("track", "turn", "look", "escape", "arrived", "no_plan", "idle")

_N_HEADINGS = 72
_HEADINGS = np.arange(_N_HEADINGS) * (2.0 * math.pi / _N_HEADINGS)
_COS, _SIN = np.cos(_HEADINGS), np.sin(_HEADINGS)
_TURN_COST_M_PER_RAD = 0.12     # score penalty per radian of turn from the current heading
_SWITCH_COST_M = 0.25           # penalty for a heading > 20° away from the previous choice
_GOAL_CELLS_M = 0.25            # goal cells: within this of the goal (grown if all lethal)
_LOOK_AHEAD_M = 0.6             # within this the disc keeps its radius from never-seen cells ...
_UNKNOWN_TOL_M = 0.03           # ... or gets no nearer to them than this (driving along an unseen strip beside it; the
                                # distance is on 0.1 m cells: neighbours differ by ~0.02 m along a straight edge)
_EXTENT_NEAR_M = 1.0           # nav.unseen_extent_m applies within this of the robot (the blind zone and a
                                # little more: farther cells are seen before the robot gets there)
_WANDER_FAR_M = 2.0             # no goal: frontier cells nearer than this are not targets ...
_WANDER_TURN_M = 8.0            # ... and one behind the exploring direction costs this much more
_COARSE = 2                     # the cost-to-go is solved on blocks of _COARSE x _COARSE cells
_PROGRESS_WEIGHT = 0.5          # ray score: min over its points of cost-to-go + this × distance
_HEADING_ALPHA = 0.3            # per-tick weight of a new heading choice in the low-pass
_DEADBAND_RAD = math.radians(2.0)  # heading errors below this do not turn the robot
_CARROT_ALPHA = 0.15            # per-tick weight of a new carrot heading (the carrot moves in cell steps)
_FLIP_OMEGA_RADPS = 0.3         # a tracking correction against the last turn direction smaller than this is not made
_SIGN_OMEGA_RADPS = 0.05        # |ω| above this sets the last turn direction (the metrics' dead band)
_CENTRE_M = 0.1                 # path points are moved across the path by up to this towards the clearest place
_CENTRE_OFFSETS = np.array(sorted(np.arange(-4, 5) * (_CENTRE_M / 4), key=abs))
_PATH_BIAS = 0.15               # cost discount along the previous path (hysteresis of path switching)
_PATH_M = 3.0                   # the planned path is followed (descended) this far ahead
_START_SEARCH_M = 0.4           # a lethal robot cell starts the path at the best finite cell this near
_CARROT_BISECT = 3              # bisection steps for the reachable part of the carrot's next segment
_STILL_STALLS = 2.5             # not moved for this many stall_s, turning or not: escape
_FLIP_TURN_RAD = math.radians(30.0)    # a held turn reverses (once) if the other way is shorter by more than this
_LOOK_MARGIN_RAD = math.radians(6.0)   # a look turn brings never-seen cells this far inside the fan's edge
_LOOK_BEHIND_RAD = math.radians(100.0) # cells further round than this from the camera's axis are not looked for
_LOOK_MIN_RAD = math.radians(5.0)      # a smaller look turn is not made (the cells are accepted at once)
_LOOK_DONE_RAD = math.radians(3.0)     # the look turn is done within this of its heading ...
_LOOK_TIMEOUT_S = 2.5                  # ... or after this long
_ARCHIVE_MARGIN_M = 0.5                # guard points this near its memory range are kept by the navigator ...
_ARCHIVE_VIEW_M = 0.8                  # ... until they are in the camera's fan again, beyond this (then the
                                       # guard has them again, or they were seen through or are hidden)
_NOISE_M_PER_M2 = 0.005         # a depth point seen at range r [m] lies up to this × r² off along its ray (Kinect
                                # disparity noise and quantisation, ∝ Z²; measured in gen_office_105: p99.9 of
                                # the points' true distance in front of the surface 0.03 m at 2.5-3 m, 0.10 m at
                                # 4.5-5 m) ...
_NOISE_MIN_M = 0.025            # ... smaller than this (a fine cell; nearer than 2.2 m) is not modelled ...
_NOISE_MAX_M = 0.15             # ... nor more than this
_HEARD_R_M = 0.1                # a sonar echo the guard takes (nearer than safety.sonar_range_m): something within
                                # this of its axis point (the 30° beam) ...
_HEARD_COST = 10.0              # ... and never-seen cells within the lethal radius of that cost this much more per
                                # cell in the plan (not lethal: the camera has the last word once it looks)
_KEY_MUL = 1_000_003            # a guard cell's key, kx * _KEY_MUL + ky (the guard's memory order)
_STOP_ACCEL_FRAC = 0.7         # turns brake at this fraction of omega_accel_radps2 ...
_STOP_LAG_S = 0.1               # ... after this long at the current rate (the robot's lag behind ω_d)
_HEARD_REACH_M = 0.5           # a heading is walled when the sonar hears something within this much driving ...
_HEARD_PATH_M = 2.0            # ... or the path passes an echo within the lethal radius this far on; the heading
                                # taken instead is not heard walled within lookahead_m and has this much run clear
_HEARD_MIN_CLEAR_M = 0.5       # of the obstacles the map knows
_HEARD_TURN_COST_M_PER_RAD = 0.4  # ... the best by plan score plus this per radian of turn (the nearest open way first)
_HEARD_KEEP_S = 10.0           # echoes are remembered this long at most where the camera has not looked
_FAR_ECHO_M = 2.5              # the navigator hears the ring's echoes (beyond the guard's) up to this range ...
_BEAM_KEEP_S = 3.0             # ... and keeps every reading this long as a beam: a far echo point in the core ...
_BEAM_CORE_DEG = 7.5           # ... (this near its axis) of a beam that heard nothing nearer than this beyond the
_BEAM_CLEAR_M = 0.2            # point is not used (it came from the edge of its own beam); the cells within this
_FAR_REACH_M = 0.2             # of a far echo are marked (not the lethal radius: a wall's echoes heard while turning
                               # lie along it, and a thin leg's do not close the way beside it)
_NO_UNK = np.zeros((1, 1))           # the kernels' unknown-distance argument without one
_NO_PATH = np.zeros((0, 2))          # the cost kernel's previous path without one
_NBRS = tuple((dy, dx, math.hypot(dy, dx)) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx)


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class NavCommand:
    """One navigation decision: desired (v, ω), the state (:data:`NAV_STATES`), the chosen
    heading (odometry frame, None without a plan), the cost-to-go at the robot [m] and the
    heading error [rad]."""

    v_mps: float
    omega_radps: float
    state: str
    heading_rad: float | None
    cost_to_go_m: float | None
    heading_error_rad: float


class Navigator:
    """Map + planner + stop/escape policy (module docstring). ``guard`` is the loop's
    :class:`cpsnav.safety.Guard` (its memory is the map's occupied layer)."""

    def __init__(self, nav: NavParams, safety: SafetyParams, camera: CameraParams, guard,
                 sonar_layout: tuple[tuple[int, int, int], ...] = ()):
        self.params = nav
        self.safety = safety
        self.guard = guard
        self.camera_forward_m = float(camera.forward_m)
        self.map = LocalMap(nav, camera, safety)
        self.goal: tuple[float, float] | None = None
        self.d: np.ndarray | None = None          # cost-to-go [m] of the last plan
        self._blocks = None                       # block cost-to-go and cells of the last plan (_path)
        self._last_path: np.ndarray | None = None # the path last followed (hysteresis of the next plan)
        self.plan_rounds = 0
        self._t_plan: float | None = None
        self._dirty = True
        self._heading: float | None = None        # previous chosen heading
        self._turn_dir = 0                        # held in-place turn direction
        self._turn_flipped = False                # the held turn was reversed once already
        self._hist: deque = deque()               # (t, x, y, score) for the stall test
        self._anchor: tuple[float, float, float] | None = None  # (t, x, y) where the robot last moved from
        self._escape: tuple[float, float, float, float] | None = None  # heading, x0, y0, t0
        self._r_lethal = safety.radius_m + nav.lethal_margin_m
        # straight drives keep the planner's clearance, measured on the fine distance transform
        # (within a fine cell below the truth); the guard's own margin has the last word
        self._r_ray = safety.radius_m + nav.lethal_margin_m
        step = 0.75 * nav.cell_m
        self._s = np.arange(1, int(math.ceil(nav.lookahead_m / step)) + 1) * step
        self.stats = {"plans": 0, "escapes": 0}
        self._known = None
        self._unk: np.ndarray | None = None          # distance [m] to the nearest never-seen cell
        self._tick = 0
        self._heard_walls = heard.HeardWalls(nav.cell_m, _HEARD_KEEP_S)  # echoes where the camera has not looked (turns)
        self._heard_hold: float | None = None     # the heading of a turn taken instead of one into a heard wall
        self._plan_shifts = 0
        self._max_rounds = 10
        self._hv: tuple[float, float] | None = None   # low-passed heading (unit vector)
        self._w_last: tuple[float, float | None] = (0.0, None)  # last ω_d and its time (rate limit)
        self._w_sign = 0                              # sign of the last real turn (hysteresis)
        # the blind zone (a stop beside never-seen cells must end): look, then accept and creep
        K = camera.intrinsics()
        self._half_fov = math.atan2(0.5 * K.width, K.fx)
        self._accepted: np.ndarray | None = None      # never-seen cells accepted after a look (map cells)
        self._acc_origin: tuple[float, float] | None = None  # the map origin ``_accepted`` is aligned with
        self._look: tuple[float, float, np.ndarray] | None = None  # target heading, start, the cells looked for
        self._blocked_since: float | None = None
        self._squeeze_since: float | None = None   # stopped by never-seen cells planned as occupied since (_squeeze)
        self._wander_dir: float | None = None     # the direction the robot explores in (no goal)
        self._last_look: tuple[float, float, float] | None = None  # t, x, y of the last look
        # obstacle points the guard forgets for range (safety.memory_range_m): the map keeps them
        self._archive = np.zeros((0, 5))             # x, y, height, and the ray shift (see _track_points)
        # per guard point (in the guard's order, for the points array ``_t_src``): its cell key, x,
        # y, the nearest range its cell was seen from, and its ray shift (_track_points)
        self._t_src: np.ndarray | None = None
        self._t_key = np.zeros(0, np.int64)
        self._t_xy = np.zeros((0, 2))
        self._t_rmin = np.zeros(0)
        self._t_shift = np.zeros((0, 2))
        self._view_m = min(float(camera.max_range_m), float(nav.free_range_m)) - 0.1
        # map cells near a sonar echo (a surface heard, perhaps never seen: the start's blind zone)
        self._heard: np.ndarray | None = None
        self._heard_origin: tuple[float, float] | None = None
        self._heard_last: tuple | None = None      # (map origin, echo points) last marked
        self._far_last: tuple | None = None        # ... and of the far echoes
        self._goal_dist: tuple | None = None    # (map origin, goal; cells to the goal over the map): _sources
        # the sonar ring's echoes beyond the guard's range (observe_sonar): transducer (x, y, cos, sin) in the
        # robot frame [m], and per transducer its newest far echo point (odometry x, y, NaN) and when it was heard
        self._son_geo = tuple((sx / 1000.0, sy / 1000.0, math.cos(math.radians(sh)), math.sin(math.radians(sh)))
                              for sx, sy, sh in sonar_layout)
        self._far = np.full((len(self._son_geo), 3), np.nan)
        self._far_t = np.full(len(self._son_geo), -np.inf)
        self._beams = np.zeros((0, 6))          # every reading of the last _BEAM_KEEP_S: transducer x, y, axis, range, t
        self._t_sonar = -np.inf

    # ------------------------------------------------------------------ inputs
    def set_goal(self, goal: tuple[float, float] | None) -> None:
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self._dirty = True
        self._hist.clear()
        self._anchor = None
        self._last_path = None

    def observe_sonar(self, readings, pose: tuple[float, float, float], now: float) -> None:
        """Take one SIP's sonar readings ``(index, range_m)``, heard at ``pose``. An echo from
        ``safety.sonar_range_m`` (the guard takes the nearer ones) to ``_FAR_ECHO_M`` becomes that
        transducer's far echo point, on its axis at the range; a farther echo or none clears it.
        Every reading is kept ``_BEAM_KEEP_S`` as a beam (nothing nearer than its range in it),
        to test the far points against (:meth:`_far_points`). The guard hears only within a
        metre: a start room's walls 1.2-1.8 m away were not heard, and the first plan led
        through them (gen_office_117, docs/scenarios.md session 9)."""
        n = len(self._son_geo)
        if not n:
            return
        x, y, th = pose
        near = float(self.safety.sonar_range_m)
        c, s = math.cos(th), math.sin(th)
        rows = []
        for idx, rng in readings:
            idx = int(idx)
            if not 0 <= idx < n:
                continue
            rng = float(rng)
            if not math.isfinite(rng):
                continue
            sx, sy, uc, us = self._son_geo[idx]
            tx, ty = x + c * sx - s * sy, y + s * sx + c * sy
            ux, uy = c * uc - s * us, s * uc + c * us
            rows.append((tx, ty, ux, uy, rng, now))
            if not near <= rng < _FAR_ECHO_M:
                self._far[idx] = np.nan
                continue
            self._far[idx, 0] = tx + rng * ux
            self._far[idx, 1] = ty + rng * uy
            self._far_t[idx] = now
        b = self._beams
        if rows:
            b = np.concatenate([b, np.array(rows)])
        self._beams = b[now - b[:, 5] <= _BEAM_KEEP_S]
        self._t_sonar = now

    def _far_points(self) -> np.ndarray:
        """The far echo points (:meth:`observe_sonar`) not older than ``safety.sonar_max_age_s``
        and not in the core of a beam (within ``_BEAM_CORE_DEG`` of its axis) that heard nothing
        nearer than ``_BEAM_CLEAR_M`` beyond them: an echo from the edge of its beam (a door's
        jamb) lies on its axis in the open door, and a beam through the door says it is open.
        (M, 2) odometry frame."""
        if not self._son_geo:
            return np.zeros((0, 2))
        live = (self._t_sonar - self._far_t <= self.safety.sonar_max_age_s) & ~np.isnan(self._far[:, 0])
        p = self._far[live, :2]
        b = self._beams
        if not p.shape[0] or not b.shape[0]:
            return p
        dx = p[:, None, 0] - b[None, :, 0]
        dy = p[:, None, 1] - b[None, :, 1]
        d = np.hypot(dx, dy)
        along = dx * b[None, :, 2] + dy * b[None, :, 3]
        core = (along > math.cos(math.radians(_BEAM_CORE_DEG)) * d) & (d < b[None, :, 4] - _BEAM_CLEAR_M)
        return p[~core.any(axis=1)]

    @property
    def active(self) -> bool:
        """True when the navigator drives (a goal is set, or wandering is on)."""
        return self.goal is not None or self.params.wander

    def observe(self, frame, pose: tuple[float, float, float], now: float) -> None:
        """Carve one frame's free space into the map; archived obstacle points back in the
        camera's fan are dropped (the guard's memory holds what the camera sees there)."""
        self.map.observe(frame, pose)
        self._track_points(pose)
        self._note_heard()
        self._drop_archived_in_view(pose)

    def _track_points(self, pose) -> None:
        """How sure the map is of each of the guard's points: a depth point seen at range r is
        off along its ray by up to ``_NOISE_M_PER_M2`` × r² (no more than the camera's noise;
        the guard keeps the newest point per cell, so a far view leaves noise samples in cells
        in front of a surface, and nothing removes them until a nearer view sees through
        them). Per point: the nearest range [m] its cell has been seen from (camera to point),
        and the shift (δ(r) along the ray of its latest view) that bounds where the surface may
        really be. Called after every guard update (a point whose coordinates changed was seen
        in this frame, from ``pose``)."""
        g = self.guard.points
        if g is self._t_src:
            return
        n = g.shape[0]
        if not n:
            self._t_src, self._t_key, self._t_xy = g, np.zeros(0, np.int64), np.zeros((0, 2))
            self._t_rmin, self._t_shift = np.zeros(0), np.zeros((0, 2))
            return
        cell = float(self.safety.cell_m)
        x, y, th = pose
        cx, cy = x + self.camera_forward_m * math.cos(th), y + self.camera_forward_m * math.sin(th)
        if _kernels.ENABLED and g.dtype == np.float64:     # in one compiled loop, the same values
            key, rmin, shift = np.empty(n, np.int64), np.empty(n), np.empty((n, 2))
            _kernels.track_points(g, cell, _KEY_MUL, float(cx), float(cy), self._t_key, self._t_rmin, self._t_xy,
                                  self._t_shift, _NOISE_M_PER_M2, _NOISE_MAX_M, _NOISE_MIN_M, key, rmin, shift)
            self._t_src, self._t_key, self._t_xy = g, key, g[:, :2].copy()
            self._t_rmin, self._t_shift = rmin, shift
            return
        key = np.floor(g[:, 0] / cell).astype(np.int64) * _KEY_MUL + np.floor(g[:, 1] / cell).astype(np.int64)
        dx, dy = g[:, 0] - cx, g[:, 1] - cy
        r = np.hypot(dx, dy)
        rmin = r.copy()
        keep = np.zeros(n, dtype=bool)
        pk = self._t_key
        if pk.size:
            if pk.size == 1 or bool((pk[1:] > pk[:-1]).all()):   # the guard keeps its points in key order
                j = np.searchsorted(pk, key)
                jc = np.minimum(j, pk.size - 1)
            else:
                order = np.argsort(pk, kind="stable")
                j = np.searchsorted(pk[order], key)
                jc = order[np.minimum(j, pk.size - 1)]
            found = (j < pk.size) & (pk[jc] == key)
            rmin = np.where(found, np.minimum(self._t_rmin[jc], r), r)
            keep = found & (self._t_xy[jc, 0] == g[:, 0]) & (self._t_xy[jc, 1] == g[:, 1])
            rmin[keep] = self._t_rmin[jc[keep]]
        delta = np.minimum(_NOISE_M_PER_M2 * rmin * rmin, _NOISE_MAX_M)
        delta[delta < _NOISE_MIN_M] = 0.0
        rs = np.maximum(r, 1e-9)
        shift = np.column_stack([dx * delta / rs, dy * delta / rs])
        if keep.any():
            shift[keep] = self._t_shift[jc[keep]]
        self._t_src, self._t_key, self._t_xy = g, key, g[:, :2].copy()
        self._t_rmin, self._t_shift = rmin, shift

    def _heard_mask(self) -> np.ndarray | None:
        """The cells near sonar echoes (:meth:`_note_heard`), aligned with the map's window."""
        m = self.map
        a = self._heard
        if a is None:
            return None
        if self._heard_origin != (m.x0, m.y0):
            a = _realigned(a, self._heard_origin, (m.x0, m.y0), m.cell)
            self._heard, self._heard_origin = a, (m.x0, m.y0)
        return a

    def _note_heard(self) -> None:
        """Mark the map cells within the lethal radius of the guard's live sonar echo points (each
        a surface within ``_HEARD_R_M`` of its transducer's axis point): the sonar ring hears
        what the camera has not shown, the start's blind zone all round the robot. Sticky; the
        plan makes only never-seen ones dear (``_HEARD_COST``). Traced in gen_maze_110: the robot
        starts facing the open way north; the first plan led east through the start cell's
        unseen walls, and the robot turned after it as each wall came into view (0° to -170°),
        then back north: 5 s. The ring had heard those walls 0.5 m away from the first SIP. The far
        echoes the loop hands over (:meth:`observe_sonar`, beyond the guard's range) mark the cells
        within ``_FAR_REACH_M`` of them the same way."""
        far = self._far_points()
        if far.shape[0]:
            self._mark_heard(np.column_stack([far, np.full(far.shape[0], np.nan)]), _FAR_REACH_M, "_far_last")
        self._mark_heard(getattr(self.guard, "sonar_points", None), self._r_lethal + _HEARD_R_M, "_heard_last")

    def _mark_heard(self, sp, reach: float, last_attr: str) -> None:
        """Mark the map cells within ``reach`` of the echo points ``sp`` (:meth:`_note_heard`);
        ``last_attr``: where the (map origin, points) last marked are kept."""
        m = self.map
        if sp is None or not sp.shape[0] or m.x0 is None:
            return
        a = self._heard_mask()
        if a is None:
            a = np.zeros((m.n, m.n), dtype=bool)
            self._heard, self._heard_origin = a, (m.x0, m.y0)
        last = getattr(self, last_attr)
        if last is not None and last[0] == (m.x0, m.y0) and np.array_equal(last[1], sp[:, :2]):
            return      # the same echoes on the same window: their cells are marked already
        setattr(self, last_attr, ((m.x0, m.y0), sp[:, :2].copy()))
        k = int(math.ceil(reach / m.cell))
        if _kernels.ENABLED and sp.dtype == np.float64:     # in one compiled loop, the same cells
            _kernels.heard_mark(np.ascontiguousarray(sp), float(m.x0), float(m.y0), float(m.cell), k, reach * reach, a)
            return
        off = np.arange(-k, k + 1)
        for px, py in sp[:, :2]:
            ix, iy = m.cell_of(float(px), float(py))
            jx, jy = np.meshgrid(ix + off, iy + off)
            ok = (jx >= 0) & (jx < m.n) & (jy >= 0) & (jy < m.n)
            cx, cy = m.centre_of(jx, jy)
            ok &= (cx - px) ** 2 + (cy - py) ** 2 <= reach * reach
            a[jy[ok], jx[ok]] = True

    def _heard_cost(self, cost: np.ndarray, win) -> None:
        """``_HEARD_COST`` more on the window's never-seen cells near sonar echoes (in place)."""
        a = self._heard_mask()
        if a is not None:
            dear = a[win] & ~self.map.seen()[win]
            if dear.any():
                cost[dear] += _HEARD_COST

    def _drop_archived_in_view(self, pose) -> None:
        """Archived points in the camera's fan (``_ARCHIVE_VIEW_M`` to the free-space range) are
        dropped: the guard remembers what the camera sees there now."""
        a = self._archive
        if a.shape[0]:
            x, y, th = pose
            cx, cy = x + self.camera_forward_m * math.cos(th), y + self.camera_forward_m * math.sin(th)
            dx, dy = a[:, 0] - cx, a[:, 1] - cy
            d = np.hypot(dx, dy)
            b = np.abs(_wrap(np.arctan2(dy, dx) - th))
            vis = (b < self._half_fov - _LOOK_MARGIN_RAD) & (d >= _ARCHIVE_VIEW_M) & (d <= self._view_m)
            if vis.any():
                self._archive = a[~vis]

    def _obstacle_points(self, pose) -> np.ndarray:
        """The guard's remembered points plus the archive: the points it had when they came
        within ``_ARCHIVE_MARGIN_M`` of its memory range (it forgets farther ones, and a wall the
        map forgot opens the way through it again: in gen_office_105 the robot drove east to a
        closed way, turned back, forgot it 1.5 m on, and turned east again, every 16 s for 65 s)."""
        return self._obstacle_points_shifts(pose)[0]

    def _guard_shifts(self, g: np.ndarray) -> np.ndarray:
        """The ray shifts (:meth:`_track_points`) of the guard's points ``g`` (zero, sure, for
        points it did not track)."""
        if g is self._t_src and self._t_shift.shape[0] == g.shape[0]:
            return self._t_shift
        return np.zeros((g.shape[0], 2))

    def _obstacle_points_shifts(self, pose) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_obstacle_points` and each point's ray shift (:meth:`_track_points`)."""
        g = self.guard.points
        sh = self._guard_shifts(g)
        x, y = pose[0], pose[1]
        r = float(self.safety.memory_range_m) - _ARCHIVE_MARGIN_M
        if g.shape[0]:
            far = (g[:, 0] - x) ** 2 + (g[:, 1] - y) ** 2 > r * r
            if far.any():
                a = np.concatenate([self._archive, np.column_stack([g[far, :3], sh[far]])])
                # one point per guard cell, the first (oldest) kept
                k = np.floor(a[:, :2] / float(self.safety.cell_m)).astype(np.int64)
                _, idx = np.unique((k[:, 0] << 32) ^ (k[:, 1] & 0xFFFFFFFF), return_index=True)
                self._archive = a[np.sort(idx)]
        m = self.map
        if self._archive.shape[0] and m.x0 is not None:
            # bounded by the map's window, as its free space is (a point outside it is never planned with)
            ix, iy = m.cell_of(self._archive[:, 0], self._archive[:, 1])
            inside = m.inside(ix, iy)
            if not inside.all():
                self._archive = self._archive[inside]
        if not self._archive.shape[0]:
            return g, sh
        return (np.ascontiguousarray(np.concatenate([g[:, :3], self._archive[:, :3]]), dtype=np.float64),
                np.concatenate([sh, self._archive[:, 3:5]]))

    # ------------------------------------------------------------------ planning
    def _sources(self, lethal: np.ndarray, pose, win) -> tuple[np.ndarray, np.ndarray | None] | None:
        """Source cells (and their start values, in cells) of the window ``win``."""
        m = self.map
        cell = m.cell
        sy, sx = win
        h, w = lethal.shape
        if self.goal is None:
            if not self.params.wander:
                return None
            xs, ys = m.centre_of(np.arange(sx.start, sx.stop), np.arange(sy.start, sy.stop))
            known = m.free[win] > 0
            front = cv2_dilate(known) & ~known & ~m.occ[win] & ~lethal
            dx, dy = np.broadcast_arrays(xs[None, :] - pose[0], ys[:, None] - pose[1])
            d2 = dx * dx + dy * dy
            front &= d2 > _WANDER_FAR_M ** 2
            if not front.any():
                return None
            # keep exploring the way the robot set off: a frontier off that direction starts
            # dearer (_WANDER_TURN_M right behind it); once none is left within 90° of it, the
            # direction becomes that of the nearest frontier (the nearest ones are all behind
            # or beside: turn once, then hold the new way). The nearest frontier of all as the
            # target, the old rule, is always beside the robot's view in open space: it circled.
            if self._wander_dir is None:
                self._wander_dir = float(pose[2])
            bearing = np.arctan2(dy, dx)
            off = np.abs(_wrap(bearing - self._wander_dir))
            if not (front & (off < 0.5 * math.pi)).any():
                j = int(np.argmin(np.where(front, d2, np.inf)))
                self._wander_dir = float(bearing.flat[j])
                off = np.abs(_wrap(bearing - self._wander_dir))
            return front, np.where(front, off * (_WANDER_TURN_M / (math.pi * cell)), np.inf)
        gx, gy = self.goal
        key = (m.x0, m.y0, cell, m.n, gx, gy)
        if self._goal_dist is None or self._goal_dist[0] != key:
            # over the whole map, once per origin and goal: the window's part is the same values
            fx, fy = m.centre_of(np.arange(m.n), np.arange(m.n))
            self._goal_dist = (key, np.hypot(fx[None, :] - gx, fy[:, None] - gy) / cell)
        dist = self._goal_dist[1][win]
        gix, giy = m.cell_of(gx, gy)
        if sx.start <= gix < sx.stop and sy.start <= giy < sy.stop:
            r = _GOAL_CELLS_M
            while r <= 1.5:
                src = (dist <= max(r, 0.75 * cell) / cell) & ~lethal
                if src.any():
                    return src, dist
                r += 0.25
            return None
        # the goal is outside the window: enter through its edge, each edge cell starting at its
        # straight-line distance to the goal through unknown space
        edge = np.zeros((h, w), dtype=bool)
        edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
        src = edge & ~lethal
        return (src, dist * self.params.unknown_cost) if src.any() else None

    def _window(self, pose) -> tuple[slice, slice]:
        """The part of the map worth planning over: around the robot (3 m), the goal (1 m, if
        in the map) and every known cell (0.5 m); whole map at most."""
        m = self.map
        n, cell = m.n, m.cell
        rx, ry = m.cell_of(pose[0], pose[1])
        r = int(3.0 / cell)
        lo_x, hi_x, lo_y, hi_y = rx - r, rx + r, ry - r, ry + r
        if self.goal is not None:
            gx, gy = m.cell_of(*self.goal)
            gx, gy = min(max(int(gx), 0), n - 1), min(max(int(gy), 0), n - 1)
            g = int(1.0 / cell)
            lo_x, hi_x, lo_y, hi_y = min(lo_x, gx - g), max(hi_x, gx + g), min(lo_y, gy - g), max(hi_y, gy + g)
        b = m.seen_bounds()
        if b is not None:
            k = int(0.5 / cell)
            lo_x, hi_x = min(lo_x, b[0] - k), max(hi_x, b[1] + k)
            lo_y, hi_y = min(lo_y, b[2] - k), max(hi_y, b[3] + k)
        return (slice(max(0, lo_y), min(n, hi_y + 1)), slice(max(0, lo_x), min(n, hi_x + 1)))

    def _with_unseen_extent(self, points: np.ndarray, pose) -> np.ndarray:
        """The obstacle points plus the centre of every never-seen cell within
        ``unseen_extent_m`` of an obstacle point's cell: what the camera showed of an obstacle
        goes on into the cells it has not shown. Without this the robot drove round a box it had
        seen only on one side and, inside the camera's 0.5 m minimum range, into its unseen far
        corner (the guard remembers only what was seen). Only cells within ``_EXTENT_NEAR_M`` of
        the robot (the camera shows farther ones before the robot is there; applied everywhere,
        it closed doors seen from afar). Seen cells (free or occupied) and the robot's own disc
        (free) never get one; a cell seen free later loses it."""
        r = float(self.params.unseen_extent_m)
        m = self.map
        if r <= 0.0 or m.x0 is None or not points.shape[0]:
            return points
        # the window within _EXTENT_NEAR_M of the robot, and r round it for the distances
        span = _EXTENT_NEAR_M + r + m.cell
        ax0, ay0 = m.cell_of(float(pose[0]) - span, float(pose[1]) - span)
        ax1, ay1 = m.cell_of(float(pose[0]) + span, float(pose[1]) + span)
        ax0, ay0, ax1, ay1 = max(0, int(ax0)), max(0, int(ay0)), min(m.n - 1, int(ax1)), min(m.n - 1, int(ay1))
        if ax1 < ax0 or ay1 < ay0:
            return points
        ix, iy = m.cell_of(points[:, 0], points[:, 1])
        ok = (ix >= ax0) & (ix <= ax1) & (iy >= ay0) & (iy <= ay1)
        if not ok.any():
            return points
        occ = np.zeros((ay1 - ay0 + 1, ax1 - ax0 + 1), dtype=np.uint8)
        occ[iy[ok] - ay0, ix[ok] - ax0] = 1
        # distance [m] from each cell centre to the nearest occupied cell centre
        dist = cv2.distanceTransform(1 - occ, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * m.cell
        ext = (dist <= r + 1e-9) & (occ == 0) & (m.free[ay0:ay1 + 1, ax0:ax1 + 1] == 0)
        if not ext.any():
            return points
        jy, jx = np.nonzero(ext)
        cx, cy = m.centre_of(jx + ax0, jy + ay0)
        near = np.hypot(cx - pose[0], cy - pose[1]) <= _EXTENT_NEAR_M
        if not near.any():
            return points
        cx, cy = cx[near], cy[near]
        extra = np.zeros((cx.size, points.shape[1]))
        extra[:, 0], extra[:, 1] = cx, cy
        return np.ascontiguousarray(np.concatenate([points, extra]), dtype=np.float64)

    def _noise_relief(self, pts: np.ndarray, shifts: np.ndarray, extent: np.ndarray, clear_win: np.ndarray,
                      win) -> np.ndarray:
        """The cells of the window ``win`` (``clear_win``: their clearance on the map) that are
        within the lethal radius of the map's points only if the far-seen ones (a nonzero ray
        shift, :meth:`_track_points`) are exactly where they were measured: not within it of
        the sure points (the unseen extent's cells count as sure), nor of any far-seen point
        wherever along its ray's uncertainty (its shift back towards the camera and on) the
        surface really is, that is not within the radius of both ends. Those cells are not
        lethal in the plan, only dear (the soft cost of a cell within the radius), so the
        robot goes to look at a door that a far view closed with noise, instead of leaving.
        Traced in gen_office_105: seen from the corridor 4.4-5.3 m away, the goal room's
        0.82 m door kept points 7-9 cm in front of its east jamb's face (depth noise along the
        rays; the odometry was 2 mm off), 0.65-0.69 m apart: closed for the 0.31 m radius, and
        the robot explored the other end of the map for a minute. The straight drives (within
        ``lookahead_m``) keep the radius from every point as measured, and the guard keeps
        its margins."""
        m = self.map
        sy, sx = win
        r = self._r_lethal
        far = (shifts[:, 0] != 0.0) | (shifts[:, 1] != 0.0)
        h, w = clear_win.shape
        lethal = clear_win < r
        # the clearance of the sure points alone, on the map's fine grid (as clearance_m reads it)
        pad = int(math.ceil(r / m.cell)) + 1
        cy0, cy1 = max(0, sy.start - pad), min(m.n, sy.stop + pad)
        cx0, cx1 = max(0, sx.start - pad), min(m.n, sx.stop + pad)
        sure = np.concatenate([pts[~far, :2], extent[:, :2]])
        c_sure = _cell_clearance(m, sure, cy0, cy1, cx0, cx1)
        oy, ox = sy.start - cy0, sx.start - cx0
        cand = lethal & (c_sure[oy:oy + h, ox:ox + w] >= r)       # lethal by far-seen points only
        if not cand.any():
            return cand
        fp, fs = pts[far, :2], shifts[far]
        # a cell nearer to a far-seen point than r less the largest shift is in its lens (held): on
        # the fine grid the nearest one is at most read + 0.5 + sqrt(2) fine cells away
        dmax = float(np.sqrt((fs * fs).sum(axis=1)).max())
        c_far = _cell_clearance(m, fp, cy0, cy1, cx0, cx1)[oy:oy + h, ox:ox + w]
        sure_held = c_far + (0.5 + math.sqrt(2.0)) * (m.cell / _FINE) < r - dmax
        cand &= ~sure_held
        if not cand.any():
            return cand
        # each far-seen point's lens (the cells within r of both ends of its ray interval, so within
        # r of the point: only the cells whose centre can be), on the candidate cells
        off = _lens_offsets(r, m.cell)
        k = int(np.abs(off).max())
        if _kernels.ENABLED:     # the lenses in one compiled loop over the candidate cells, the same cells
            held = np.zeros((h, w), dtype=bool)
            _kernels.noise_held(np.ascontiguousarray(fp), np.ascontiguousarray(fs), cand, float(m.x0), float(m.y0),
                                float(m.cell), sx.start, sy.start, k, r * r, held)
            return cand & ~held
        ix, iy = m.cell_of(fp[:, 0], fp[:, 1])
        ix, iy = ix - sx.start, iy - sy.start
        near = cv2.dilate(cand.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)) > 0
        ok = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        ok[ok] = near[iy[ok], ix[ok]]
        held = np.zeros((h, w), dtype=bool)
        if ok.any():
            fp, fs, ix, iy = fp[ok], fs[ok], ix[ok], iy[ok]
            jx, jy = ix[:, None] + off[None, :, 0], iy[:, None] + off[None, :, 1]
            inside = (jx >= 0) & (jx < w) & (jy >= 0) & (jy < h)
            q, o = np.nonzero(inside)
            jx, jy = jx[q, o], jy[q, o]
            c = cand[jy, jx]
            q, jx, jy = q[c], jx[c], jy[c]
            cx = m.x0 + ((jx + sx.start) + 0.5) * m.cell       # LocalMap.centre_of
            cy = m.y0 + ((jy + sy.start) + 0.5) * m.cell
            bx, by = fp[q, 0] - fs[q, 0], fp[q, 1] - fs[q, 1]
            ex, ey = fp[q, 0] + fs[q, 0], fp[q, 1] + fs[q, 1]
            r2 = r * r
            hit = ((cx - bx) ** 2 + (cy - by) ** 2 < r2) & ((cx - ex) ** 2 + (cy - ey) ** 2 < r2)
            held[jy[hit], jx[hit]] = True
        return cand & ~held

    def plan(self, pose) -> None:
        p = self.params
        m = self.map
        pts, shifts = self._obstacle_points_shifts(pose)
        allp = self._with_unseen_extent(pts, pose)
        m.set_obstacles(allp)
        clear = m.clearance_m()
        self._known = m.known_free()
        self._unk = self._unknown()
        win = self._window(pose)
        sy, sx = win
        # far-seen points: the cells they alone make lethal, but not for every place along their rays
        relief = (self._noise_relief(pts, shifts, allp[pts.shape[0]:], clear[win], win)
                  if shifts.shape[0] and shifts.any() else None)
        span = max(1e-6, p.soft_range_m - self._r_lethal)
        if _kernels.ENABLED and _COARSE > 1:   # the cost map and the field in compiled calls, the same values
            self._plan_kernels(pose, clear, win, span, relief)
            return
        lethal = clear[win] < self._r_lethal
        if relief is not None:
            lethal &= ~relief
        soft = np.clip((p.soft_range_m - clear[win]) / span, 0.0, 1.0)
        cost = 1.0 + p.soft_cost * soft * soft
        cost += (p.unknown_cost - 1.0) * (m.free[win] == 0)
        if self._last_path is not None:
            # hysteresis on path switching: the previous path (and its neighbours) is a little
            # cheaper, so two near-equal ways round an obstacle do not alternate from plan to plan
            ix, iy = m.cell_of(self._last_path[:, 0], self._last_path[:, 1])
            ix, iy = ix - sx.start, iy - sy.start
            ok = (ix >= 0) & (ix < cost.shape[1]) & (iy >= 0) & (iy < cost.shape[0])
            if ok.any():
                on = np.zeros(cost.shape, dtype=np.uint8)
                on[iy[ok], ix[ok]] = 1
                on = cv2.dilate(on, np.ones((3, 3), np.uint8)) > 0
                cost[on] *= 1.0 - _PATH_BIAS
        srcs = self._begin_field(cost, lethal, pose, win)
        if srcs is None:
            return
        src, val = srcs
        full = np.full((m.n, m.n), np.inf)
        if _COARSE > 1:
            # plan on 2x2 blocks (a quarter of the cells): a block is passable if any of its cells
            # is (optimistic: a door stays open), at the cheapest of them; the rays then check the
            # fine clearance, and the field is read back per fine cell
            k = _COARSE
            h, w = lethal.shape
            H, W = -(-h // k) * k, -(-w // k) * k
            def pool(a, fill, fn):
                b = np.full((H, W), fill, dtype=a.dtype)
                b[:h, :w] = a
                return block_reduce(b, k, np.minimum if fn is np.min else np.logical_or)
            cost_f = np.where(lethal, np.inf, cost)
            cost_c = pool(cost_f, np.inf, np.min)
            lethal_c = ~np.isfinite(cost_c)
            cost_c = np.where(lethal_c, 1.0, cost_c)
            src_c = pool(src, False, np.any)
            val_c = pool(np.where(src, val if val is not None else 0.0, np.inf), np.inf, np.min) / k
            d, self.plan_rounds = cost_to_go(cost_c, lethal_c, src_c, val_c, max_rounds=self._max_rounds)
            # the path is descended on the blocks (a consistent field: every finite block has a
            # lower neighbour, down to the sources); each block stands for its clearest passable cell
            cw = np.full((H, W), -np.inf)
            cw[:h, :w] = np.where(lethal, -np.inf, clear[win])
            am = cw.reshape(H // k, k, W // k, k).transpose(0, 2, 1, 3).reshape(H // k, W // k, k * k).argmax(axis=2)
            by, bx = np.mgrid[0:H // k, 0:W // k]
            self._blocks = (d * (k * m.cell), np.minimum(by * k + am // k, h - 1) + sy.start,
                            np.minimum(bx * k + am % k, w - 1) + sx.start, sy.start, sx.start, k)
            # bilinear read-back (a blocky field would make the ray scores, and so the heading, jump)
            # over the finite blocks only (_read_back)
            fin = np.isfinite(d)
            dd = np.where(fin, d * k, 0.0).astype(np.float32)
            up, wt = _read_back(dd, fin, W, H)
            up, wt = up[:h, :w].astype(np.float64), wt[:h, :w].astype(np.float64)
            near_inf = cv2.resize((~fin).astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST)[:h, :w] > 0
            d = np.where(lethal | near_inf, np.inf, up / np.where(near_inf, 1.0, wt))
        else:
            d, self.plan_rounds = cost_to_go(cost, lethal, src, val, max_rounds=self._max_rounds)
        full[win] = d * m.cell
        self.d = full

    def _begin_field(self, cost, lethal, pose, win):
        """What both paths of :meth:`plan` do between the cost map and the field: the heard cells'
        cost, the sources (:meth:`_sources`, None: no plan), the plan count and the reset of the
        last field."""
        self._heard_cost(cost, win)
        srcs = self._sources(lethal, pose, win)
        self.stats["plans"] += 1
        self.d = None
        self._blocks = None
        self.plan_rounds = 0
        return srcs

    def _plan_kernels(self, pose, clear, win, span, relief=None) -> None:
        """:meth:`plan` after the window on the kernel path: the cost map, the sources, the
        blocks and their field, the read-back (the same values as the numpy code); ``relief``:
        cells not lethal after all (:meth:`_noise_relief`), or None."""
        p = self.params
        m = self.map
        sy, sx = win
        h, w = sy.stop - sy.start, sx.stop - sx.start
        lethal = np.empty((h, w), dtype=np.bool_)
        cost = np.empty((h, w))
        lp = self._last_path if self._last_path is not None else _NO_PATH
        _kernels.plan_cost(clear, m.free, sy.start, sy.stop, sx.start, sx.stop, float(self._r_lethal),
                           float(p.soft_range_m), float(span), float(p.soft_cost), float(p.unknown_cost - 1.0),
                           np.ascontiguousarray(lp[:, 0]), np.ascontiguousarray(lp[:, 1]), float(m.x0), float(m.y0),
                           float(m.cell), 1.0 - _PATH_BIAS, lethal, cost, np.empty((h, w), np.uint8))
        if relief is not None:
            lethal &= ~relief
        srcs = self._begin_field(cost, lethal, pose, win)
        if srcs is None:
            return
        src, val = srcs
        k = _COARSE
        nb, mb = -(-h // k), -(-w // k)
        d, dblk, dd = np.empty((nb, mb)), np.empty((nb, mb)), np.empty((nb, mb), np.float32)
        fy, fx = np.empty((nb, mb), np.int64), np.empty((nb, mb), np.int64)
        self.plan_rounds = int(_kernels.plan_field(
            cost, lethal, src, np.ascontiguousarray(val) if val is not None else cost, val is not None, clear, sy.start,
            sx.start, k,
            int(self._max_rounds), _BIG * _SQRT2, _SQRT2, _LIM, _TOL, _BIG, float(k * m.cell), d, dblk, fy, fx, dd))
        self._blocks = (dblk, fy, fx, sy.start, sx.start, k)
        up, wt = _read_back(dd, np.isfinite(d), mb * k, nb * k)
        full = np.empty((m.n, m.n))
        _kernels.plan_fill(up, wt, d, lethal, k, float(m.cell), sy.start, sx.start, full)
        self.d = full

    # ------------------------------------------------------------------ headings
    def _rays(self, pose):
        """(score, free_len) per heading: the plan score and the clear run length [m]."""
        m = self.map
        x, y, th = pose
        clear = m.clearance_m()
        if _kernels.ENABLED:     # in one compiled loop (cpsnav.nav._kernels.rays), the same values
            kf = self._known if self._known is not None else m.known_free()
            out = np.empty(_N_HEADINGS), np.empty(_N_HEADINGS), np.empty(_N_HEADINGS)
            s = self._s
            par = (float(m.x0), float(m.y0), float(m.cell), float(self._r_ray), float(self.safety.radius_m),
                   _LOOK_AHEAD_M, _UNKNOWN_TOL_M, _PROGRESS_WEIGHT, float(s[1] - s[0] if s.size > 1 else s[0]),
                   float(s[1] - s[0]), float(m.n), m.fine_cell, m.fine_off)
            _kernels.rays(float(x), float(y), _COS, _SIN, s, clear if self._unk is None else self._unk,
                          clear if self.d is None else self.d, kf, self._unk is not None, self.d is not None, par,
                          *m.fine_view(), *out)
            return out
        px = x + np.outer(_COS, self._s)
        py = y + np.outer(_SIN, self._s)
        c = m.clearance_at(px, py)
        c0 = float(m.clearance_at(x, y))
        ix, iy = m.cell_of(px, py)
        ins = m.inside(ix, iy)
        ixc, iyc = np.clip(ix, 0, m.n - 1), np.clip(iy, 0, m.n - 1)
        rx, ry = m.cell_of(x, y)
        ok = (c >= self._r_ray) | ((c >= c0 - _kernels.NEAR_TOL_M) & (self._s[None, :] <= 0.5))
        # look before you go: near the robot its disc must stay in space seen free (a box face
        # that was never in view is not in the guard's memory either)
        if self._unk is not None:
            u = np.where(ins, self._unk[iyc, ixc], 0.0)
            u0 = float(self._unk[min(max(ry, 0), m.n - 1), min(max(rx, 0), m.n - 1)]) if m.inside(rx, ry) else 0.0
            r = self.safety.radius_m
            # standing in seen space: keep it; not yet (start, a view filled by a near wall): any
            # ray that does not cut deep into the unknown (turning in place reveals the rest)
            thr = r if u0 >= r else max(0.0, u0 - 0.15)
            ok &= (u >= thr) | (u >= u0 - _UNKNOWN_TOL_M) | (self._s[None, :] > _LOOK_AHEAD_M)
        ok = np.logical_and.accumulate(ok, axis=1)
        free_len = ok.sum(axis=1) * (self._s[1] - self._s[0] if self._s.size > 1 else self._s[0])
        if self.d is not None:
            dv = np.where(ins, self.d[iyc, ixc], np.inf)
            sc = np.where(ok, dv + _PROGRESS_WEIGHT * self._s[None, :], np.inf).min(axis=1)
        else:
            sc = np.full(_N_HEADINGS, np.inf)
        kf = self._known if self._known is not None else m.known_free()
        known = np.where(ins, kf[iyc, ixc], False) & ok
        known_len = np.logical_and.accumulate(known, axis=1).sum(axis=1) * (self._s[1] - self._s[0])
        return sc, free_len, known_len

    # ------------------------------------------------------------------ the command
    def command(self, pose: tuple[float, float, float], now: float, v_cap: float | None = None) -> NavCommand:
        """(v_d, ω_d) for this tick from the pose (odometry frame). ``v_cap``: the guidance's
        fuzzy speed (None = no cap). ω_d changes by at most ``omega_accel_radps2`` per second
        (what the robot can follow: a reference it cannot follow makes the controller overshoot
        and correct back, a reversal of ω each time)."""
        nc = self._command(pose, now, v_cap)
        w0, t0 = self._w_last
        if t0 is not None:
            dw = self.params.omega_accel_radps2 * max(0.0, now - t0)
            w = max(w0 - dw, min(w0 + dw, nc.omega_radps))
            if w != nc.omega_radps:
                nc = NavCommand(nc.v_mps, w, nc.state, nc.heading_rad, nc.cost_to_go_m, nc.heading_error_rad)
        self._w_last = (nc.omega_radps, now)
        return nc

    def _command(self, pose, now: float, v_cap: float | None) -> NavCommand:
        p = self.params
        x, y, th = pose
        if self.map.x0 is None:
            return NavCommand(0.0, 0.0, "idle", None, None, 0.0)
        if (self._dirty or self._t_plan is None or now - self._t_plan >= p.replan_s
                or self._plan_shifts != self.map.shifts):
            self._plan_shifts = self.map.shifts
            self.plan(pose)
            self._t_plan = now
            self._dirty = False
        score, free_len, known_len = self._rays(pose)
        self._heard_walls.update(getattr(self.guard, "sonar_points", None), self.map, now)
        cur = None
        if self.d is not None:
            rx, ry = self.map.cell_of(x, y)
            if self.map.inside(rx, ry):
                v = float(self.d[ry, rx])
                cur = v if math.isfinite(v) else None
        finite = np.isfinite(score)
        best_score = float(score[finite].min()) if finite.any() else None

        # stall test: no progress (position or plan score) by stall_progress_m for stall_s
        self._hist.append((now, x, y, best_score if best_score is not None else math.inf))
        while self._hist and now - self._hist[0][0] > p.stall_s:
            self._hist.popleft()
        self._tick += 1
        if self._anchor is None or math.hypot(x - self._anchor[1], y - self._anchor[2]) >= p.stall_progress_m:
            self._anchor = (now, x, y)
        turning = bool(self._turn_dir) or self._look is not None
        if turning:
            # a turn in place is not a stall (it shows the robot what is round it): the test's
            # window starts when it ends; only a robot that has not moved for
            # _STILL_STALLS x stall_s (turning or not) escapes regardless
            self._hist.clear()
        if (self._escape is None and self._tick % 5 == 0 and self._hist
                and now - self._hist[0][0] >= p.stall_s - 1e-9) or (
                self._escape is None and now - self._anchor[0] >= _STILL_STALLS * p.stall_s):
            t0, x0, y0, s0 = self._hist[0] if self._hist else (now, x, y, math.inf)
            # moved less than stall_progress_m: every sample within it (max(...) < it; newest first,
            # the farthest from the oldest when the robot drives, so a moving robot is seen at once)
            pm = p.stall_progress_m
            still = (all(math.hypot(h[1] - x0, h[2] - y0) < pm for h in reversed(self._hist)) if self._hist
                     else 0.0 < pm)
            if still and not s0 - min((h[3] for h in self._hist), default=math.inf) > pm:
                self._anchor = (now, x, y)
                # best known-free heading, preferring lower plan scores, not the one we're stuck on
                cand = known_len + 0.2 * free_len
                if finite.any():
                    cand = cand - 0.1 * np.where(finite, score - best_score, 5.0)
                if self._heading is not None:
                    stuck = np.abs(_wrap(_HEADINGS - self._heading)) < math.radians(30)
                    cand = np.where(stuck, cand - 1.0, cand)
                k = int(np.argmax(cand))
                self._escape = (float(_HEADINGS[k]), x, y, now)
                self._wander_dir = None if self.goal is not None else float(_HEADINGS[k])
                self._turn_dir = 0
                self._turn_flipped = False
                self.stats["escapes"] += 1
                self._hist.clear()

        if self._escape is not None:
            h, ex, ey, et = self._escape
            done = math.hypot(x - ex, y - ey) >= p.escape_m or now - et > 2.0 * p.stall_s
            k = int(round(h / (2 * math.pi / _N_HEADINGS))) % _N_HEADINGS
            if done or (abs(_wrap(h - th)) < math.radians(p.aligned_deg) and free_len[k] < 0.15):
                self._escape = None
                self._hist.clear()
                self._heading = None
                self._hv = None
            else:
                return self._steer(h, pose, free_len, v_cap, "escape", cur, escape=True)

        if self.goal is not None and self.d is not None:
            gd = math.hypot(self.goal[0] - x, self.goal[1] - y)
            if gd < 0.5 * _GOAL_CELLS_M:
                return NavCommand(0.0, 0.0, "arrived", None, cur, 0.0)
        if self._look is not None:
            nc = self._look_step(pose, now, cur)
            if nc is not None:
                return nc
        if best_score is None:
            # no plan through the map: keep moving along the longest clear ray (wander), or turn
            k = int(np.argmax(free_len - 0.05 * np.abs(_wrap(_HEADINGS - th))))
            if free_len[k] <= 0.0:
                return self._turn_only(pose, "no_plan", cur)
            return self._steer(float(_HEADINGS[k]), pose, free_len, v_cap, "no_plan", cur)
        hc = self._carrot(pose, cur)
        if hc is not None:
            # a turn in place to the path: not when the path leads through a wall the sonar
            # hears where the camera has not looked (cpsnav.nav.heard); a turn to the heading
            # taken instead is held to its end
            ho = self._heard_turn(hc, pose, score)
            if ho is None and self._heard_hold is not None and self._turn_dir:
                ho = self._heard_hold
            if ho is not None:
                self._heading = ho
                hs = self._lowpass(ho, _HEADING_ALPHA)
                nc = self._steer(hs, pose, free_len, v_cap, "track", cur)
                self._heard_hold = ho if self._turn_dir else None
                return self._blind(nc, pose, now, cur)
        self._heard_hold = None
        if hc is not None:
            self._heading = hc
            hs = self._lowpass(hc, _CARROT_ALPHA)
            return self._blind(self._steer(hs, pose, free_len, v_cap, "track", cur), pose, now, cur)
        pen = _TURN_COST_M_PER_RAD * np.abs(_wrap(_HEADINGS - th))
        if self._heading is not None:
            pen = pen + _SWITCH_COST_M * (np.abs(_wrap(_HEADINGS - self._heading)) > math.radians(20))
        tot = score + pen
        k = int(np.argmin(tot))
        h = float(_HEADINGS[k])
        # sub-ray resolution: the vertex of the parabola through the best and its neighbours
        a, b, c = float(tot[k - 1]), float(tot[k]), float(tot[(k + 1) % _N_HEADINGS])
        den = a - 2.0 * b + c
        if math.isfinite(den) and den > 1e-9:
            h += max(-0.5, min(0.5, 0.5 * (a - c) / den)) * (2.0 * math.pi / _N_HEADINGS)
        self._heading = h
        # low-pass the chosen heading: the choice moves in whole rays
        hs = self._lowpass(h, _HEADING_ALPHA)
        return self._blind(self._steer(hs, pose, free_len, v_cap, "track", cur), pose, now, cur)

    # ------------------------------------------------------------------ the blind zone
    def _accepted_mask(self) -> np.ndarray | None:
        """The accepted never-seen cells, aligned with the map's current window (None: none)."""
        m = self.map
        a = self._accepted
        if a is None:
            return None
        if self._acc_origin != (m.x0, m.y0):
            a = _realigned(a, self._acc_origin, (m.x0, m.y0), m.cell)
            self._accepted, self._acc_origin = a, (m.x0, m.y0)
        return a

    def _unknown(self) -> np.ndarray:
        """Distance [m] to the nearest never-seen cell (the map's), with accepted cells counted
        as seen."""
        m = self.map
        a = self._accepted_mask()
        if a is None or not a.any():
            return m.unknown_m()
        seen = (m.seen() | a).astype(np.uint8)
        dist = cv2.distanceTransform(seen, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return dist.astype(np.float64) * m.cell - 0.5 * m.cell

    def _sweep_cells(self, pose, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Map cells (ix, iy) and their distance [m] to the segment the robot's centre drives
        straight ahead over ``_LOOK_AHEAD_M``, within ``reach`` of it."""
        m = self.map
        x, y, th = pose
        c, sn = math.cos(th), math.sin(th)
        span = _LOOK_AHEAD_M + reach
        ix0, iy0 = m.cell_of(x - span, y - span)
        ix1, iy1 = m.cell_of(x + span, y + span)
        ix0, iy0 = max(0, int(ix0)), max(0, int(iy0))
        ix1, iy1 = min(m.n - 1, int(ix1)), min(m.n - 1, int(iy1))
        if ix1 < ix0 or iy1 < iy0:
            e = np.zeros(0, dtype=np.int64)
            return e, e, np.zeros(0)
        iy, ix = np.mgrid[iy0:iy1 + 1, ix0:ix1 + 1]
        cx, cy = m.centre_of(ix, iy)
        along = np.clip((cx - x) * c + (cy - y) * sn, 0.0, _LOOK_AHEAD_M)
        dist = np.hypot(cx - (x + along * c), cy - (y + along * sn))
        sel = dist <= reach
        return ix[sel], iy[sel], dist[sel]

    def _clear_run(self, pose) -> float:
        """Length [m] of the straight drive ahead that keeps the planner's clearance (the ray
        rule of :meth:`_rays` without the never-seen cells)."""
        m = self.map
        x, y, th = pose
        px, py = x + math.cos(th) * self._s, y + math.sin(th) * self._s
        c = m.clearance_at(px, py)
        c0 = float(m.clearance_at(x, y))
        ix, iy = m.cell_of(px, py)
        ok = ((c >= self._r_ray) | ((c >= c0 - 1e-9) & (self._s <= 0.5))) & m.inside(ix, iy)
        ok = np.logical_and.accumulate(ok)
        return float(ok.sum()) * float(self._s[1] - self._s[0] if self._s.size > 1 else self._s[0])

    def _blind(self, nc: NavCommand, pose, now: float, cur) -> NavCommand:
        """A tracking stop before never-seen cells that the camera cannot show from here (its
        minimum range and narrow fan): after ``blind_wait_s`` turn to look at them (at most
        once per stop), then accept those still unseen; drive past accepted cells at no more
        than ``creep_mps``."""
        p = self.params
        x, y, th = pose
        m = self.map
        if self._unk is None:
            return nc
        reach = self.safety.radius_m + 2.0 * self.params.lethal_margin_m
        if nc.v_mps > 0.03 or self._turn_dir:
            self._blocked_since = self._squeeze_since = None
            return self._creep(nc, pose, reach)
        # the way the robot is about to drive: along the heading when aligned with it
        h = nc.heading_rad if nc.heading_rad is not None and abs(nc.heading_error_rad) <= math.radians(p.aligned_deg) else th
        way = (x, y, h)
        if self._clear_run(way) < _LOOK_AHEAD_M:
            self._blocked_since = None
            return self._squeeze(nc, way, now)
        self._squeeze_since = None
        ix, iy, _ = self._sweep_cells(way, reach)
        a = self._accepted_mask()
        unseen = ~m.seen()[iy, ix]
        if a is not None:
            unseen &= ~a[iy, ix]
        if not unseen.any():
            self._blocked_since = None
            return nc
        if self._blocked_since is None:
            self._blocked_since = now
        if now - self._blocked_since < p.blind_wait_s:
            return nc
        self._blocked_since = None
        ix, iy = ix[unseen], iy[unseen]
        delta = self._look_turn(pose, ix, iy)
        last = self._last_look
        recent = last is not None and now - last[0] < 2.0 * p.stall_s and math.hypot(x - last[1], y - last[2]) < 0.1
        if delta is not None and nc.heading_rad is not None:
            # no further from the path's heading than the robot drives off with (no turn back in place)
            lim = math.radians(p.turn_in_place_deg) - _LOOK_MARGIN_RAD
            off = float(_wrap(th - nc.heading_rad))
            delta = max(-lim - off, min(lim - off, delta))
            if abs(delta) < _LOOK_MIN_RAD:
                delta = None
        if delta is None or recent:
            self._accept(ix, iy)
            return nc
        self._look = (th + delta, now, np.column_stack([ix, iy]))
        self._last_look = (now, x, y)
        out = self._look_step(pose, now, cur)
        return out if out is not None else nc

    def _squeeze(self, nc: NavCommand, way, now: float) -> NavCommand:
        """A tracking stop whose straight drive along ``way`` is short on the map only for the
        never-seen cells it plans as occupied (``unseen_extent_m`` round a seen obstacle; the
        camera cannot show them from within its minimum range): after ``blind_wait_s``, creep
        (``creep_mps``) along it while ``_LOOK_AHEAD_M`` of it keeps the planner's clearance from
        the points the guard remembers. Traced (gen_maze_119, gen_office_117): stopped aligned with
        the path in a door or at a post's corner, an extent cell 0.1-0.2 m in front of the true
        surface inside the ray's clearance, until the stall escape drove away and back: 19-25 s
        without progress."""
        if nc.state != "track" or self._look is not None:
            self._squeeze_since = None
            return nc
        if self._real_run(way) < _LOOK_AHEAD_M:
            self._squeeze_since = None
            return nc
        if self._squeeze_since is None:
            self._squeeze_since = now
        if now - self._squeeze_since < self.params.blind_wait_s:
            return nc
        return NavCommand(self.params.creep_mps, nc.omega_radps, nc.state, nc.heading_rad, nc.cost_to_go_m,
                          nc.heading_error_rad)

    def _real_run(self, pose) -> float:
        """:meth:`_clear_run` against the guard's remembered points alone (exact distances, no
        never-seen cells planned as occupied)."""
        x, y, th = pose
        g = self.guard.points
        reach = float(self._s[-1]) + self._r_ray + 0.2
        if g.shape[0]:
            g = g[(np.abs(g[:, 0] - x) <= reach) & (np.abs(g[:, 1] - y) <= reach), :2]
        if not g.shape[0]:
            return float(self._s[-1])
        px, py = x + math.cos(th) * self._s, y + math.sin(th) * self._s
        c = np.sqrt(((px[:, None] - g[None, :, 0]) ** 2 + (py[:, None] - g[None, :, 1]) ** 2).min(axis=1))
        c0 = float(np.sqrt(((x - g[:, 0]) ** 2 + (y - g[:, 1]) ** 2).min()))
        ok = (c >= self._r_ray) | ((c >= c0 - 1e-9) & (self._s <= 0.5))
        ok = np.logical_and.accumulate(ok)
        return float(ok.sum()) * float(self._s[1] - self._s[0] if self._s.size > 1 else self._s[0])

    def _look_turn(self, pose, ix, iy) -> float | None:
        """The turn in place [rad] that brings the never-seen cells (ix, iy) into the camera's
        fan (the side with more of them; at most ``look_max_deg``), None if not worth one."""
        m = self.map
        x, y, th = pose
        f = self.camera_forward_m
        camx, camy = x + f * math.cos(th), y + f * math.sin(th)
        cx, cy = m.centre_of(ix, iy)
        b = _wrap(np.arctan2(cy - camy, cx - camx) - th)
        edge = max(0.0, self._half_fov - _LOOK_MARGIN_RAD)
        need = np.where(np.abs(b) > edge, b - np.sign(b) * edge, 0.0)
        need = need[np.abs(b) < _LOOK_BEHIND_RAD]
        if need.size == 0:
            return None
        left, right = need[need > 0], need[need < 0]
        side = left if left.size >= right.size else right
        if side.size == 0:
            return None
        lim = math.radians(self.params.look_max_deg)
        delta = float(np.clip(side.max() if side is left else side.min(), -lim, lim))
        return delta if abs(delta) >= _LOOK_MIN_RAD else None

    def _accept(self, ix, iy) -> None:
        m = self.map
        a = self._accepted_mask()
        if a is None:
            a = np.zeros((m.n, m.n), dtype=bool)
            self._acc_origin = (m.x0, m.y0)
        a[iy, ix] = True
        self._accepted = a
        self._unk = self._unknown()

    def _look_step(self, pose, now: float, cur) -> NavCommand | None:
        """One tick of the look turn; None (and the cells looked for that are still unseen
        accepted) when it is done."""
        h, t0, cells = self._look
        e = float(_wrap(h - pose[2]))
        p = self.params
        if abs(e) > _LOOK_DONE_RAD and now - t0 < _LOOK_TIMEOUT_S:
            wt = self._stop_rate(abs(e))
            self._w_sign = 1 if e > 0 else -1
            return NavCommand(0.0, math.copysign(wt, e), "look", h, cur, e)
        self._look = None
        ix, iy = cells[:, 0], cells[:, 1]
        still = ~self.map.seen()[iy, ix]
        self._accept(ix[still], iy[still])
        self._hv = None
        return None

    def _creep(self, nc: NavCommand, pose, reach: float) -> NavCommand:
        """``creep_mps`` at most while the sweep ahead passes accepted, never-seen cells."""
        a = self._accepted_mask()
        if a is None or nc.v_mps <= self.params.creep_mps:
            return nc
        ix, iy, _ = self._sweep_cells(pose, reach)
        if not (a[iy, ix] & ~self.map.seen()[iy, ix]).any():
            return nc
        return NavCommand(self.params.creep_mps, nc.omega_radps, nc.state, nc.heading_rad, nc.cost_to_go_m,
                          nc.heading_error_rad)

    def _lowpass(self, h: float, alpha: float) -> float:
        """The chosen heading low-passed per tick (a unit-vector average, weight ``alpha``)."""
        if self._hv is None:
            self._hv = (math.cos(h), math.sin(h))
        else:
            self._hv = ((1 - alpha) * self._hv[0] + alpha * math.cos(h), (1 - alpha) * self._hv[1] + alpha * math.sin(h))
        return math.atan2(self._hv[1], self._hv[0])

    def _path(self, pose) -> np.ndarray | None:
        """The planned path from the robot: steepest descent of the block cost-to-go over
        8-connected blocks, from the robot's block (or, if that one is impassable, the best
        finite block within ``_START_SEARCH_M``), ``_PATH_M`` long at most; each block is its
        clearest passable cell. (k, 2) cell centres [m] or None."""
        if self._blocks is None:
            return None
        m = self.map
        dc, fy, fx, oy, ox, k = self._blocks
        nb, mb = dc.shape
        rx, ry = m.cell_of(pose[0], pose[1])
        bx, by = (int(rx) - ox) // k, (int(ry) - oy) // k
        r = int(math.ceil(_START_SEARCH_M / (k * m.cell)))
        y0, y1, x0, x1 = max(0, by - r), min(nb, by + r + 1), max(0, bx - r), min(mb, bx + r + 1)
        if y0 >= y1 or x0 >= x1:
            return None
        sub = dc[y0:y1, x0:x1]
        if not np.isfinite(sub).any():
            return None
        if 0 <= by < nb and 0 <= bx < mb and math.isfinite(dc[by, bx]):
            cx, cy = bx, by
        else:
            jy, jx = np.mgrid[y0:y1, x0:x1]
            dist = np.hypot(jx - bx, jy - by) * (k * m.cell)
            j = int(np.argmin(np.where(np.isfinite(sub), sub + 2.0 * dist, np.inf)))
            cy, cx = int(jy.flat[j]), int(jx.flat[j])
        steps = int(_PATH_M / (k * m.cell))
        if _kernels.ENABLED:     # the descent, the centres and _centred in one compiled call, the same values
            out = np.empty((steps + 1, 2))
            n = _kernels.path_points(dc, fy, fx, int(cx), int(cy), steps, 1e-9, _CENTRE_OFFSETS,
                                     float(self.params.soft_range_m),
                                     (float(m.x0), float(m.y0), float(m.cell), float(m.n), m.fine_cell, m.fine_off),
                                     *m.fine_view(), np.empty(steps + 1, np.int64), np.empty(steps + 1, np.int64), out)
            return out[:n]
        ix, iy = descend(dc, fy, fx, cx, cy, steps)
        xs, ys = m.centre_of(ix, iy)
        return self._centred(np.column_stack([xs, ys]))

    def _centred(self, path: np.ndarray) -> np.ndarray:
        """Each path point moved across the path (up to ``_CENTRE_M``) to where the fine
        clearance is largest, where it is below ``soft_range_m``: through a gap barely wider
        than the robot the path runs down its middle, not a cell off it."""
        if path.shape[0] < 3:
            return path
        m = self.map
        if _kernels.ENABLED:     # in one compiled loop (cpsnav.nav._kernels.centred), the same values
            out = np.empty_like(path)
            _kernels.centred(np.ascontiguousarray(path, dtype=np.float64), _CENTRE_OFFSETS, float(self.params.soft_range_m),
                             (float(m.x0), float(m.y0), float(m.cell), float(m.n), m.fine_cell, m.fine_off),
                             *m.fine_view(), out)
            return out
        d = np.empty_like(path)
        d[1:-1] = path[2:] - path[:-2]
        d[0], d[-1] = path[1] - path[0], path[-1] - path[-2]
        nrm = np.hypot(d[:, 0], d[:, 1])
        nrm[nrm == 0] = 1.0
        nx, ny = -d[:, 1] / nrm, d[:, 0] / nrm
        qx = path[:, 0:1] + nx[:, None] * _CENTRE_OFFSETS[None, :]
        qy = path[:, 1:2] + ny[:, None] * _CENTRE_OFFSETS[None, :]
        c = m.clearance_at(qx, qy)
        # ties go to the smallest shift (the offsets are sorted by size)
        k = np.argmax(c, axis=1)
        near = c[:, 0] < self.params.soft_range_m
        out = path.copy()
        sel = near & (c[np.arange(c.shape[0]), k] > c[:, 0])
        out[sel, 0] = qx[sel, k[sel]]
        out[sel, 1] = qy[sel, k[sel]]
        return out

    def _segment_ok(self, pose, px, py) -> bool:
        """The straight drive from the robot to (px, py) keeps the ray rules of :meth:`_rays`
        (clearance, and near the robot the disc in seen space)."""
        m = self.map
        x, y = pose[0], pose[1]
        L = math.hypot(px - x, py - y)
        if L < 1e-6:
            return True
        if _kernels.ENABLED:     # in one compiled loop (cpsnav.nav._kernels.segment_ok), the same tests
            par = (float(m.x0), float(m.y0), float(m.cell), float(m.n), m.fine_cell, m.fine_off, float(self._r_ray),
                   float(self.safety.radius_m), _LOOK_AHEAD_M, _UNKNOWN_TOL_M)
            unk = self._unk
            return _kernels.segment_ok(float(x), float(y), float(px), float(py), L, par,
                                       unk if unk is not None else _NO_UNK, unk is not None, *m.fine_view())
        s = np.arange(1, int(math.ceil(L / (0.5 * m.cell))) + 1) * (L / math.ceil(L / (0.5 * m.cell)))
        qx, qy = x + (px - x) * s / L, y + (py - y) * s / L
        ix, iy = m.cell_of(qx, qy)
        if not bool(m.inside(ix, iy).all()):
            return False
        c = m.clearance_at(qx, qy)
        rx, ry = m.cell_of(x, y)
        c0 = float(m.clearance_at(x, y))
        ok = (c >= self._r_ray) | ((c >= c0 - _kernels.NEAR_TOL_M) & (s <= 0.5))
        if self._unk is not None:
            u = self._unk[iy, ix]
            u0 = float(self._unk[ry, rx]) if m.inside(rx, ry) else 0.0
            r = self.safety.radius_m
            thr = r if u0 >= r else max(0.0, u0 - 0.15)
            ok &= (u >= thr) | (u >= u0 - _UNKNOWN_TOL_M) | (s > _LOOK_AHEAD_M)
        return bool(ok.all())

    def _carrot(self, pose, cur) -> float | None:
        """Heading to the farthest point of the planned path within ``lookahead_m`` (along the
        path) that the robot can drive to in a straight line (:meth:`_segment_ok`): pure
        pursuit with line-of-sight shortcuts, so the heading moves smoothly as the robot moves
        (no switching between rays). None if the path is empty or not even its first metre
        point is reachable straight."""
        path = self._path(pose)
        self._last_path = path
        if path is None or path.shape[0] < 2:
            return None
        x, y = pose[0], pose[1]
        if _kernels.ENABLED:     # the same lengths in one compiled call
            seg, arc = np.empty(path.shape[0] - 1), np.empty(path.shape[0])
            k_hi = _kernels.arc_lengths(path, float(self.params.lookahead_m), seg, arc)
        else:
            seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
            arc = np.concatenate([[0.0], np.cumsum(seg)])
            k_hi = int(np.searchsorted(arc, self.params.lookahead_m, side="right")) - 1
            k_hi = max(1, min(k_hi, path.shape[0] - 1))
        best = None
        # farthest first; the first reachable one wins
        for k in range(k_hi, 0, -1):
            if math.hypot(path[k, 0] - x, path[k, 1] - y) < 0.5 * self.map.cell:
                continue
            if self._segment_ok(pose, path[k, 0], path[k, 1]):
                best = k
                break
        if best is None:
            # nothing on the path is straight ahead in seen, clear space (typically: the path
            # leads behind the robot, where the camera never looked): face the path's direction
            # half a metre on (a turn in place, which shows what is there); the speed rules keep
            # the robot out of the unknown
            k = min(int(np.searchsorted(arc, 0.5)), path.shape[0] - 1)
            if math.hypot(path[k, 0] - x, path[k, 1] - y) < 0.15:
                return None
            return math.atan2(path[k, 1] - y, path[k, 0] - x)
        # on along the next segment, as far as it is reachable and within the lookahead: the
        # carrot moves continuously as the robot moves (a vertex-to-vertex carrot jumps by a few
        # degrees at each vertex of the blocky path, and each jump is a correction of ω)
        tx, ty = path[best, 0], path[best, 1]
        if best + 1 < path.shape[0] and seg[best] > 1e-9:
            f_hi = min(1.0, (self.params.lookahead_m - arc[best]) / seg[best])
            if f_hi > 0.0:
                ax, ay = path[best]
                bx, by = path[best + 1]
                lo, hi = 0.0, f_hi
                if self._segment_ok(pose, ax + f_hi * (bx - ax), ay + f_hi * (by - ay)):
                    lo = f_hi
                else:
                    for _ in range(_CARROT_BISECT):
                        mid = 0.5 * (lo + hi)
                        if self._segment_ok(pose, ax + mid * (bx - ax), ay + mid * (by - ay)):
                            lo = mid
                        else:
                            hi = mid
                tx, ty = ax + lo * (bx - ax), ay + lo * (by - ay)
        return math.atan2(ty - y, tx - x)

    def _heard_turn(self, h: float, pose, score) -> float | None:
        """The heading to take instead of a turn in place to the path's heading ``h`` when the
        path leads through echoes the camera has not shown (:mod:`cpsnav.nav.heard`; ``score``:
        the rays' plan scores); None: turn to ``h`` (or no turn in place is needed)."""
        # only echoes the plan has had (it makes never-seen cells near them dear: _note_heard);
        # a path through them after that is one the cost did not turn (a stale plan would)
        pts = self._heard_walls.heard_by(self._t_plan if self._t_plan is not None else -math.inf)
        if pts.shape[0] == 0:
            return None
        p = self.params
        if abs(_wrap(h - pose[2])) <= math.radians(p.turn_in_place_deg):
            return None
        k = int(round(h / (2 * math.pi / _N_HEADINGS))) % _N_HEADINGS
        walled = (bool(heard.heard_closed(pts, pose, _COS[k:k + 1], _SIN[k:k + 1], self._r_lethal, _HEARD_REACH_M)[0])
                  or heard.path_heard(self._last_path, pts, self._r_lethal, _HEARD_PATH_M))
        if not walled:
            return None
        closed = heard.heard_closed(pts, pose, _COS, _SIN, self._r_lethal, p.lookahead_m)
        return heard.open_turn(h, pose[2], walled, closed, _HEADINGS, score, self._clear_runs(pose), p.turn_in_place_deg,
                               _HEARD_MIN_CLEAR_M, _HEARD_TURN_COST_M_PER_RAD)

    def _clear_runs(self, pose) -> np.ndarray:
        """Per heading, the length [m] of the straight drive that keeps the planner's clearance
        from the obstacles the map knows (:meth:`_clear_run` for all of ``_HEADINGS``)."""
        m = self.map
        x, y = pose[0], pose[1]
        px, py = x + np.outer(_COS, self._s), y + np.outer(_SIN, self._s)
        c = m.clearance_at(px, py)
        c0 = float(m.clearance_at(x, y))
        ix, iy = m.cell_of(px, py)
        ok = ((c >= self._r_ray) | ((c >= c0 - _kernels.NEAR_TOL_M) & (self._s[None, :] <= 0.5))) & m.inside(ix, iy)
        ok = np.logical_and.accumulate(ok, axis=1)
        return ok.sum(axis=1) * float(self._s[1] - self._s[0] if self._s.size > 1 else self._s[0])

    def _turn_only(self, pose, state, cur) -> NavCommand:
        if not self._turn_dir:
            self._turn_dir = 1
        return NavCommand(0.0, self._turn_dir * self.params.omega_max_radps, state, None, cur, 0.0)

    def _stop_rate(self, rest: float) -> float:
        """The turn rate [rad/s] from which the robot still stops within ``rest`` [rad]: braking at
        ``_STOP_ACCEL_FRAC`` of ``omega_accel_radps2`` after ``_STOP_LAG_S`` at the current rate,
        at most ``omega_max_radps``. (Braking at the full rate asked for exactly what the robot
        can do, so its lag behind ω_d made it overshoot the heading, and law R's correction back
        was a reversal of ω at the end of every turn: eval M5.)"""
        p = self.params
        a = _STOP_ACCEL_FRAC * p.omega_accel_radps2
        # w·lag + w²/(2a) <= rest
        w = a * (math.sqrt(_STOP_LAG_S * _STOP_LAG_S + 2.0 * max(0.0, rest) / a) - _STOP_LAG_S)
        return min(p.omega_max_radps, w)

    def _steer(self, h: float, pose, free_len, v_cap, state, cur, escape: bool = False) -> NavCommand:
        p = self.params
        th = pose[2]
        e = float(_wrap(h - th))
        if self._turn_dir and (abs(e) < math.radians(p.aligned_deg)
                               or (e * self._turn_dir < 0 and abs(e) < math.radians(p.turn_in_place_deg))):
            # aligned, or the target moved behind the turn (new free space seen): stop turning
            # in place; a larger overshoot keeps the held direction (no rocking) ...
            self._turn_dir = 0
            self._turn_flipped = False
        elif (self._turn_dir and e * self._turn_dir < 0 and not self._turn_flipped
              and (2.0 * math.pi - abs(e)) - abs(e) > _FLIP_TURN_RAD):
            # ... unless the heading jumped so far behind (new walls seen) that the other way is
            # much shorter: the direction of a turn is reversed at most once
            self._turn_dir = -self._turn_dir
            self._turn_flipped = True
        if not self._turn_dir and abs(e) > math.radians(p.turn_in_place_deg):
            self._turn_dir = 1 if e > 0 else -1
        if self._turn_dir:
            # held until aligned: the chosen side does not flip while the robot turns
            # at the top rate, slowing down in time to stop at the heading (no overshoot)
            rest = e * self._turn_dir if e * self._turn_dir > 0 else math.pi
            wt = self._stop_rate(rest)
            self._w_sign = self._turn_dir
            return NavCommand(0.0, self._turn_dir * wt, "turn" if not escape else state, h, cur, e)
        ee = 0.0 if abs(e) < _DEADBAND_RAD else e - math.copysign(_DEADBAND_RAD, e)
        wl = self._stop_rate(abs(ee))
        w = max(-wl, min(wl, p.k_heading * ee))
        # direction hysteresis: a small correction against the last turn direction waits until
        # it is worth a reversal (the heading target moves in cell steps; chasing each one is chatter)
        if w * self._w_sign < 0 and abs(w) < _FLIP_OMEGA_RADPS:
            w = 0.0
        elif abs(w) >= _SIGN_OMEGA_RADPS:
            self._w_sign = 1 if w > 0 else -1
        lim = math.radians(p.turn_in_place_deg)
        v = p.v_max_mps * max(0.0, 1.0 - abs(e) / lim) ** 0.5
        k = int(round(th / (2 * math.pi / _N_HEADINGS))) % _N_HEADINGS
        kh = int(round(h / (2 * math.pi / _N_HEADINGS))) % _N_HEADINGS
        ahead = float(free_len[k]) if abs(e) > math.radians(p.aligned_deg) else float(max(free_len[k], free_len[kh]))
        v = min(v, math.sqrt(max(0.0, 2.0 * self.safety.decel_mps2 * max(0.0, ahead - 0.1))))
        if v_cap is not None and v_cap > 0.0:
            v = min(v, max(v_cap, 0.1))
        return NavCommand(v, w, state, h, cur, e)


def _read_back(dd: np.ndarray, fin: np.ndarray, W: int, H: int) -> tuple[np.ndarray, np.ndarray]:
    """The block field's bilinear read-back onto the (W, H) cells, over its finite blocks only:
    (the bilinear sum of ``dd``, the blocks' field where finite and 0 elsewhere, and the bilinear
    sum of the weights of the finite blocks), float32; a cell's value is their ratio where its
    own block is finite. Before, an infinite block entered the sum as 1e6 and a cell that
    weighed it by 1/4 or more was infinite: the cells of a passage one or two cells wide next to
    lethal blocks on both sides had no cost-to-go, though their blocks had (issue 10: no
    cost-to-go at the robot in a gap its map leaves open)."""
    up = cv2.resize(dd, (W, H), interpolation=cv2.INTER_LINEAR)
    wt = cv2.resize(fin.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
    return up, wt


def cv2_dilate(mask: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def _cell_clearance(m: LocalMap, pts: np.ndarray, cy0: int, cy1: int, cx0: int, cx1: int) -> np.ndarray:
    """Per map cell of rows cy0:cy1, columns cx0:cx1: the distance [m] to the nearest of the
    points ``pts`` ((n, >=2), odometry frame) as :meth:`LocalMap.clearance_m` reads it (the
    points on the same fine grid, the smallest fine distance at the cell centre, less half a
    fine cell); points outside those cells are left out (only distances below the lethal
    radius are read: the caller pads the cells by more). 1e3 where there is none."""
    f = _FINE
    fc = m.cell / f
    out_shape = (cy1 - cy0, cx1 - cx0)
    if not pts.shape[0]:
        return np.full(out_shape, 1e3)
    jx = np.floor((pts[:, 0] - m.x0) / fc).astype(np.int64) - cx0 * f
    jy = np.floor((pts[:, 1] - m.y0) / fc).astype(np.int64) - cy0 * f
    ok = (jx >= 0) & (jx < out_shape[1] * f) & (jy >= 0) & (jy < out_shape[0] * f)
    if not ok.any():
        return np.full(out_shape, 1e3)
    focc = np.zeros((out_shape[0] * f, out_shape[1] * f), dtype=bool)
    focc[jy[ok], jx[ok]] = True
    return _LazyDistance(focc).block_centre(f).astype(np.float64) * fc - 0.5 * fc


@functools.lru_cache(maxsize=8)
def _lens_offsets(r: float, cell: float) -> np.ndarray:
    """(k, 2) cell offsets (dx, dy) whose centres can be within ``r`` of a point in the cell at
    (0, 0) (the point anywhere in its cell: at least (|d| - 1/2) cells off along each axis)."""
    n = int(math.ceil(r / cell + 0.5))
    d = np.arange(-n, n + 1)
    dx, dy = np.meshgrid(d, d)
    ax, ay = np.maximum(np.abs(dx) - 0.5, 0.0) * cell, np.maximum(np.abs(dy) - 0.5, 0.0) * cell
    sel = ax * ax + ay * ay < r * r
    out = np.column_stack([dx[sel], dy[sel]]).astype(np.int64)
    out.flags.writeable = False
    return out


def _realigned(a: np.ndarray, old: tuple[float, float], new: tuple[float, float], cell: float) -> np.ndarray:
    """A mask of map cells made for the window origin ``old``, for the window at ``new`` (the map
    moves by whole cells; what falls off is dropped, new cells are False)."""
    ox, oy = old
    return _shifted(a, int(round((new[0] - ox) / cell)), int(round((new[1] - oy) / cell)))
