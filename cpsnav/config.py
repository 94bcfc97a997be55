"""The closed loop's one configuration file (``config/cpsnav.yaml``), validated.

Top-level sections (every one optional; missing keys take the defaults below)::

    robot:     {model: p3dx-sh}                       # config/robots/<model>.yaml
    loop:      LoopParams     (rate, staleness, ramp, depth-gap stop, lease, safety limits)
    guidance:  cpsnav.params.GuidanceParams            (mode paper|robust, gains, ROI, fuzzy)
    control:   cpsnav.params.ControlParams             (law paper|R, k1, k2, lambda, limits)
    channels:  {sensor: ChannelSpec, command: ChannelSpec, on_command_loss: hold|zero}
    camera:    CameraParams   (synthetic camera for ``cpsnav sim``: size, rate, mount, range)
    nav:       NavParams      (robust mode: local map, planner, escape; cpsnav.nav)
    sim:       SimParams      (default world, duration, seed, robot radius, link latency)

Loading is strict: an unknown key, a wrong type or an out-of-range value raises
:class:`cpsnav.errors.ConfigError` whose message starts with the file and the dotted key, e.g.
``cpsnav.yaml: loop.stale_s: must be > 0, got -1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Mapping

from cpsnav.errors import ConfigError
from cpsnav.params import ControlParams, FuzzyParams, GuidanceParams
from cpsnav.schema import build, load_yaml_file, spec

__all__ = [
    "LoopParams", "ChannelSpec", "ChannelsParams", "CameraParams", "SafetyParams", "NavParams", "SimParams", "CpsnavConfig",
    "load_config", "default_config_path", "CHANNEL_KINDS", "ROBOT_GUIDANCE", "ROBOT_CONTROL", "RobotSection",
]

CHANNEL_KINDS = ("ideal", "delay", "gilbert_elliott")


# ------------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class LoopParams:
    """The loop's own timing and safety rules.

    - ``rate_hz``: the tick rate (the depth rate; 30 Hz for a Kinect).
    - ``stale_s``: an input older than this (depth delivered to the controller, or odometry)
      ramps the command linearly to zero over ``ramp_s``.
    - ``depth_gap_s``: no depth delivered for longer than this stops the robot (driver STOP).
    - ``lease_s``: the command lease handed to the driver with every command; a dead loop or
      a dead command link stops the robot after it.
    - ``v_max_mps`` / ``omega_max_radps``: a final safety clamp on every emitted command
      (at most the controller's own saturation).
    - ``predict_odometry``: propagate the last odometry sample to ``now`` with its (v, ω)
      before the controller uses it (SIPs come at 10 Hz, the loop ticks at 30 Hz).
    - ``allow_reverse``: if false (default) v is clamped to >= 0: the camera cannot see
      behind the robot, so the controller's transient reversing would be blind.
    - ``goal_gain_radps``: robust mode only, when a goal is set (:meth:`cpsnav.loop.Loop.set_goal`,
      odometry frame; ``cpsnav sim`` sets the world's goal): in the open regime with no obstacle
      in the ROI within the reaction range (``Guidance.react_range_m``) the guidance turn rate
      gets ``goal_gain·tanh(2·e)`` added, e the goal's bearing relative to the heading, unless
      the collision guard remembers an obstacle ahead on that side within the reaction range
      (it left the camera's view); 0 = off. Facing, narrow and stop decisions and the guard are
      unchanged, so the bias never overrides avoidance.
    - ``reanchor_on_resume``: re-anchor the controller's reference at the robot pose when
      tracking resumes after an interruption (stale input, depth gap), so the controller does
      not chase a reference it last saw before the robot was ramped down.
    """

    rate_hz: float = spec(30.0, lo=0.0, open_lo=True, hi=1000.0)
    stale_s: float = spec(0.3, lo=0.0, open_lo=True)
    ramp_s: float = spec(0.3, lo=0.0)
    depth_gap_s: float = spec(1.0, lo=0.0, open_lo=True)
    lease_s: float = spec(0.5, lo=0.0, open_lo=True, hi=2.0)
    v_max_mps: float = spec(0.5, lo=0.0, hi=2.0)
    omega_max_radps: float = spec(1.5, lo=0.0, hi=10.0)
    predict_odometry: bool = spec(True)
    reanchor_on_resume: bool = spec(True)
    allow_reverse: bool = spec(False)
    goal_gain_radps: float = spec(0.3, lo=0.0, hi=5.0)


    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "loop.") -> "LoopParams":
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:
        if self.depth_gap_s < self.stale_s:
            raise ConfigError(f"{prefix}depth_gap_s: must be >= stale_s ({self.stale_s}), got {self.depth_gap_s}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class ChannelSpec:
    """One link: ``ideal``; ``delay`` by ``delay_s`` (rounded to whole ticks); or
    ``gilbert_elliott`` burst loss with p = P(G→B), r = P(B→G) per packet and loss
    probabilities ``loss_good`` / ``loss_bad`` in the two states (docs/paper.md §6.3), seeded."""

    kind: str = spec("ideal", choices=CHANNEL_KINDS)
    delay_s: float = spec(0.0, lo=0.0, hi=10.0)
    p: float = spec(0.0, lo=0.0, hi=1.0)
    r: float = spec(1.0, lo=0.0, hi=1.0)
    loss_good: float = spec(0.0, lo=0.0, hi=1.0)
    loss_bad: float = spec(1.0, lo=0.0, hi=1.0)
    seed: int | None = spec(None, lo=0)


    @classmethod
    def from_mapping(cls, data: Any, prefix: str) -> "ChannelSpec":
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:
        if self.kind == "gilbert_elliott" and self.p + self.r <= 0.0:
            raise ConfigError(f"{prefix}r: p + r must be > 0 for a Gilbert-Elliott channel")

    @classmethod
    def burst_loss(cls, p: float, r: float, seed: int | None = None) -> "ChannelSpec":
        """Gilbert–Elliott with loss 0 in Good and 1 in Bad (mean loss p/(p+r), burst 1/r)."""
        return cls.from_mapping({"kind": "gilbert_elliott", "p": p, "r": r, "seed": seed}, "channel.")

    @classmethod
    def for_target(cls, loss: float, mean_burst: float, seed: int | None = None) -> "ChannelSpec":
        """The (p, r) giving stationary ``loss`` with mean bursts of ``mean_burst`` packets."""
        if not (0.0 <= loss < 1.0) or mean_burst < 1.0:
            raise ConfigError(f"channel: need 0 <= loss < 1 and mean burst >= 1, got {loss}, {mean_burst}")
        if loss == 0.0:
            return cls()
        r = 1.0 / mean_burst
        return cls.burst_loss(loss * r / (1.0 - loss), r, seed)

    @property
    def mean_loss(self) -> float:
        if self.kind != "gilbert_elliott":
            return 0.0
        pb = self.p / (self.p + self.r)
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good


@dataclass(frozen=True)
class ChannelsParams:
    sensor: ChannelSpec = field(default_factory=ChannelSpec)
    command: ChannelSpec = field(default_factory=ChannelSpec)
    on_command_loss: str = spec("hold", choices=("hold", "zero"))

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "channels.") -> "ChannelsParams":
        return build(cls, data, prefix)


@dataclass(frozen=True)
class CameraParams:
    """The synthetic depth camera of ``cpsnav sim`` (:class:`hil.depthcam.SimDepthCamera`).

    Kinect v1 intrinsics scaled to ``width`` x ``height`` (640x480: fx = 520.9 px); the camera
    sits ``forward_m`` ahead of the robot centre, ``height_m`` above the floor, pitched down by
    ``tilt_deg``; depths outside [``min_range_m``, ``max_range_m``] are NaN; ``noise`` switches
    the seeded Kinect v1 noise model (disparity noise, quantisation, dropout, shadows)."""

    width: int = spec(640, lo=8, hi=4096)
    height: int = spec(480, lo=8, hi=4096)
    height_m: float = spec(0.5, lo=0.0, open_lo=True, hi=3.0)
    tilt_deg: float = spec(15.0, lo=-89.0, hi=89.0)
    forward_m: float = spec(0.1, lo=-1.0, hi=1.0)
    min_range_m: float = spec(0.5, lo=0.0)
    max_range_m: float = spec(4.5, lo=0.0, open_lo=True, hi=100.0)
    noise: bool = spec(True)


    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "camera.") -> "CameraParams":
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:
        if self.max_range_m <= self.min_range_m:
            raise ConfigError(f"{prefix}max_range_m: must be > min_range_m ({self.min_range_m})")

    def intrinsics(self):
        """Kinect v1 intrinsics scaled to this image size."""
        from cpsnav.depth import Intrinsics

        k = Intrinsics.kinect_v1()
        sx, sy = self.width / k.width, self.height / k.height
        return Intrinsics(k.fx * sx, k.fy * sy, k.cx * sx, k.cy * sy, self.width, self.height)


@dataclass(frozen=True)
class SafetyParams:
    """The robust mode's collision guard (:mod:`cpsnav.safety`), applied by the loop only when
    ``guidance.mode`` is ``robust`` (the ``paper`` mode stays the paper's law).

    - ``enabled``: switch the guard off (for comparisons).
    - ``radius_m`` + ``margin_m``: the robot disc the swept path must keep clear of remembered
      obstacle points (the P3-DX is a 0.26 m disc for collisions).
    - ``decel_mps2``: the braking deceleration assumed after the command stops (the P3-DX
      default translational acceleration is 0.3 m/s²).
    - ``hold_s``: extra time a command may persist beyond the lease (latency, tick jitter); the
      horizon is ``loop.lease_s + hold_s`` at constant command, then braking.
    - ``min_height_m`` / ``max_height_m``: depth points at these heights above the floor are
      obstacles, the lower bar raised by ``height_noise_per_m2``·Z² for depth noise (the camera mount is ``camera.height_m/tilt_deg/forward_m``).
    - ``memory_s``: how long an obstacle point that left the field of view is remembered;
      ``memory_range_m``: points farther than this from the robot are forgotten (6 m: a room;
      with 2.5 m a box passed earlier was forgotten, and the robot later turned into it from
      the side, where the ±31° view and the 0.5 m minimum range never showed it); ``cell_m``:
      the grid the points are thinned to.
    - ``escape_omega_radps``: turn rate applied when the guard holds the robot (v → 0) while
      guidance asks for (almost) no turn, away from the nearer remembered obstacles.
    - ``sonar_range_m``: sonar echoes (the robot model's ring, from the SIPs) nearer than this
      to their transducer are obstacle points too, each on its transducer's axis, the newest per
      transducer and none older than ``sonar_max_age_s``: they cover what the camera cannot see
      (nearer than its minimum range, below the tilt, beside and behind). 0 = sonar unused.
    """

    enabled: bool = spec(True)
    radius_m: float = spec(0.26, lo=0.0, hi=2.0)
    margin_m: float = spec(0.06, lo=0.0, hi=1.0)
    decel_mps2: float = spec(0.3, lo=0.0, open_lo=True, hi=10.0)
    hold_s: float = spec(0.1, lo=0.0, hi=2.0)
    min_height_m: float = spec(0.04, lo=0.0, hi=2.0)
    height_noise_per_m2: float = spec(0.012, lo=0.0, hi=1.0)
    max_height_m: float = spec(2.0, lo=0.0, open_lo=True, hi=10.0)
    memory_s: float = spec(300.0, lo=0.0, hi=600.0)
    memory_range_m: float = spec(6.0, lo=0.0, open_lo=True, hi=20.0)
    cell_m: float = spec(0.04, lo=0.0, open_lo=True, hi=1.0)
    escape_omega_radps: float = spec(0.6, lo=0.0, hi=5.0)
    sonar_range_m: float = spec(1.0, lo=0.0, hi=5.0)
    sonar_max_age_s: float = spec(1.0, lo=0.0, open_lo=True, hi=10.0)


    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "safety.") -> "SafetyParams":
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:
        if self.max_height_m <= self.min_height_m:
            raise ConfigError(f"{prefix}max_height_m: must be > min_height_m ({self.min_height_m}), "
                              f"got {self.max_height_m}")


@dataclass(frozen=True)
class NavParams:
    """Goal-directed navigation of the robust mode (:mod:`cpsnav.nav`): a rolling local map in
    the odometry frame, a cost-to-go planner over it, and the stop/escape policy. Used only
    when ``guidance.mode`` is ``robust`` and the safety guard is on (the map's obstacles are
    the guard's memory); the ``paper`` mode never sees it.

    - ``enabled``: false = the reactive robust mode (centroid laws, goal bias, guard) as before.
    - ``cell_m`` / ``size_m``: map cell and side of the square window, re-centred on the robot
      (whole cells) when it comes within ``size_m``/4 of an edge.
    - ``lethal_margin_m``: the planner never enters cells nearer than ``safety.radius_m`` + this
      to a remembered obstacle, and a straight drive keeps that clearance (measured on a grid
      4x finer than ``cell_m``, so a 0.75 m gap stays open to the 0.52 m robot); ``soft_range_m``: beyond that, a cost that falls to 0 at this
      clearance keeps paths in the middle of passages (``soft_cost`` at the lethal edge).
    - ``unknown_cost``: cost per metre of cells never seen (free space is 1): optimistic, so the
      plan explores, but prefers known free space (so a trap, once seen, is left through it).
    - ``unseen_extent_m``: never-seen cells this near an obstacle cell, and within 1 m of the
      robot, are planned as occupied: an obstacle seen in part goes on into what the camera has
      not shown (the far corner of a box passed on its seen side, inside the 0.5 m minimum range;
      0 = off).
    - ``free_range_m``: free space is carved from the camera along each image column up to the
      first obstacle or the farthest floor pixel, at most this far.
    - ``replan_s``: cost-to-go recomputed at most this often (and at every new goal).
    - ``lookahead_m``: the planned path is tracked by pure pursuit: the heading is towards the
      farthest point of the path within this distance (along it) that the robot can reach
      straight through clear, seen space; straight rays of this length are the fallback
      without a path, and the free length along them caps the speed; ``v_max_mps`` the cruise speed (the guidance's fuzzy speed and the guard
      still cap it); ``turn_in_place_deg``: a larger heading error turns in place, held in
      one direction until the error is below ``aligned_deg`` (or the heading moved behind the
      turn by less than ``turn_in_place_deg``); ``omega_max_radps``, ``k_heading``: turn rate
      ``k·error``, clamped, and never faster than the robot can stop at the heading with
      ``omega_accel_radps2`` (the P3-DX's 100°/s²), which also bounds how fast ω_d changes.
    - ``stall_s`` / ``stall_progress_m``: no progress (neither closer along the plan nor moved)
      by this much for this long starts an escape: turn to the best free heading in the map
      and drive up to ``escape_m`` along it.
    - ``blind_wait_s`` / ``look_max_deg`` / ``creep_mps``: the blind zone. Stopped for
      ``blind_wait_s`` with the way ahead clear in the map except for never-seen cells beside the
      disc's sweep (the camera sees nothing nearer than its minimum range and nothing outside
      its fan), the robot turns in place by up to ``look_max_deg`` to bring them into the fan
      (the free-space carve then reaches them), then accepts those still unseen (they are
      where the camera cannot look from here) and drives on at no more than ``creep_mps``
      while its sweep ahead passes them; the guard's governor has the last word.
    - ``wander``: without a goal, explore the nearest frontier (unknown next to free space) and
      keep moving; false = stand still without a goal.
    """

    enabled: bool = spec(True)
    cell_m: float = spec(0.1, lo=0.02, hi=1.0)
    size_m: float = spec(12.8, lo=2.0, hi=100.0)
    lethal_margin_m: float = spec(0.05, lo=0.0, hi=1.0)
    soft_range_m: float = spec(0.75, lo=0.0, hi=5.0)
    soft_cost: float = spec(4.0, lo=0.0, hi=100.0)
    unknown_cost: float = spec(1.3, lo=1.0, hi=100.0)
    unseen_extent_m: float = spec(0.25, lo=0.0, hi=2.0)
    free_range_m: float = spec(3.5, lo=0.0, hi=20.0)
    replan_s: float = spec(0.3, lo=0.0, hi=10.0)
    lookahead_m: float = spec(1.0, lo=0.1, open_lo=False, hi=5.0)
    v_max_mps: float = spec(0.3, lo=0.0, hi=2.0)
    turn_in_place_deg: float = spec(50.0, lo=0.0, hi=180.0)
    aligned_deg: float = spec(12.0, lo=0.0, hi=180.0)
    omega_max_radps: float = spec(1.2, lo=0.0, open_lo=True, hi=5.0)
    omega_accel_radps2: float = spec(1.7, lo=0.0, open_lo=True, hi=50.0)
    k_heading: float = spec(1.5, lo=0.0, hi=20.0)
    stall_s: float = spec(4.0, lo=0.1, hi=600.0)
    stall_progress_m: float = spec(0.2, lo=0.0, hi=10.0)
    escape_m: float = spec(0.8, lo=0.0, hi=10.0)
    blind_wait_s: float = spec(0.3, lo=0.0, hi=10.0)
    look_max_deg: float = spec(45.0, lo=0.0, hi=90.0)
    creep_mps: float = spec(0.12, lo=0.0, hi=1.0)
    wander: bool = spec(True)

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "nav.") -> "NavParams":
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:
        if self.size_m < 4 * self.cell_m:
            raise ConfigError(f"{prefix}size_m: must be >= 4 cells ({4 * self.cell_m} m), got {self.size_m}")
        if self.aligned_deg > self.turn_in_place_deg:
            raise ConfigError(f"{prefix}aligned_deg: must be <= turn_in_place_deg ({self.turn_in_place_deg}), "
                              f"got {self.aligned_deg}")


@dataclass(frozen=True)
class SimParams:
    """Defaults of ``cpsnav sim``: the world (a name under config/worlds or a path), the
    duration used when the world sets no time limit, the seed, the collision radius, and the
    link latency (seconds each way between driver and emulated controller)."""

    world: str = spec("two_boxes", nonempty=True)
    seconds: float = spec(40.0, lo=0.0, open_lo=True, hi=3600.0)
    seed: int = spec(0, lo=0)
    robot_radius_m: float = spec(0.26, lo=0.0, hi=2.0)
    link_latency_s: float = spec(0.0, lo=0.0, hi=1.0)
    stop_at_goal: bool = spec(True)
    stop_on_collision: bool = spec(True)


    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "sim.") -> "SimParams":
        return build(cls, data, prefix)


@dataclass(frozen=True)
class RobotSection:
    """The ``robot:`` section: the robot model (``p2os/robots/<model>.yaml``)."""

    model: str = spec("p3dx-sh", nonempty=True)

    def _validate(self, prefix: str) -> None:
        from p2os.models import known_subtypes

        known = known_subtypes()
        if known and self.model.strip().lower() not in known:
            raise ConfigError(f"{prefix}model: no robot model {self.model!r} (known: {', '.join(known)})")


#: Guidance on the robot: the robust mode with the gains, ROI and speeds tuned on the scenario
#: suite (docs/scenarios.md). ``GuidanceParams()`` alone keeps the paper's values (paper.md §6.5).
ROBOT_GUIDANCE = GuidanceParams(
    mode="robust", kappa1_radps=0.8, kappa2_radps=0.3, threshold_m=0.05, roi_top_frac=0.25,
    roi_bottom_frac=0.75, roi_width_frac=0.8, stop_depth_m=0.7, fuzzy=FuzzyParams(v_peaks_mps=(0.1, 0.2, 0.3)))

#: The controller on the robot: the P3-DX tuning, saturated at the loop's safety limits.
ROBOT_CONTROL = ControlParams(v_max_mps=0.5, omega_max_radps=1.5)


@dataclass(frozen=True)
class CpsnavConfig:
    """Everything the loop needs, from one file. Build with :func:`load_config` or
    :meth:`from_mapping`; derive variants with :meth:`replace` / :meth:`with_overrides`.

    The defaults here are the one source of truth: the shipped ``cpsnav/defaults/cpsnav.yaml``
    spells out exactly these values (a test keeps the two equal), so ``CpsnavConfig()``,
    ``load_config()`` and the CLI drive the robot with the same gains."""

    robot_model: str = spec("p3dx-sh", internal=True)   # the file's robot.model
    loop: LoopParams = field(default_factory=LoopParams)
    guidance: GuidanceParams = ROBOT_GUIDANCE
    control: ControlParams = ROBOT_CONTROL
    channels: ChannelsParams = field(default_factory=ChannelsParams)
    camera: CameraParams = field(default_factory=CameraParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    nav: NavParams = field(default_factory=NavParams)
    sim: SimParams = field(default_factory=SimParams)
    source: str | None = spec(None, internal=True)

    @classmethod
    def from_mapping(cls, data: Any, source: str | None = None) -> "CpsnavConfig":
        """Validate a config mapping (the file's sections); keys a section leaves out take the
        values of ``CpsnavConfig()``."""
        if data is None:
            data = {}
        if isinstance(data, Mapping) and isinstance(data.get("guidance"), Mapping):
            data = {**data, "guidance": _merged(ROBOT_GUIDANCE.to_dict(), data["guidance"])}
        if isinstance(data, Mapping) and isinstance(data.get("control"), Mapping):
            data = {**data, "control": _merged(ROBOT_CONTROL.to_dict(), data["control"])}
        robot = None
        if isinstance(data, Mapping) and "robot" in data:
            robot = build(RobotSection, data["robot"], "robot.")
            data = {k: v for k, v in data.items() if k != "robot"}
        cfg = build(cls, data)
        return replace(cfg, robot_model=robot.model.strip().lower() if robot else cfg.robot_model, source=source)

    def replace(self, **changes) -> "CpsnavConfig":
        return replace(self, **changes)

    def with_guidance_mode(self, mode: str) -> "CpsnavConfig":
        return replace(self, guidance=GuidanceParams.from_mapping({**self.guidance.to_dict(), "mode": mode},
                                                                  prefix="guidance."))

    def with_channels(self, *, sensor: ChannelSpec | None = None, command: ChannelSpec | None = None,
                      on_command_loss: str | None = None) -> "CpsnavConfig":
        ch = self.channels
        return replace(self, channels=ChannelsParams(
            sensor=sensor if sensor is not None else ch.sensor,
            command=command if command is not None else ch.command,
            on_command_loss=on_command_loss if on_command_loss is not None else ch.on_command_loss))

    def to_dict(self) -> dict:
        """A plain mapping that :meth:`from_mapping` accepts (for logs and recordings)."""
        def plain(obj) -> dict:
            return {f.name: getattr(obj, f.name) for f in fields(obj)}

        def chan(c: ChannelSpec) -> dict:
            return plain(c)

        return {
            "robot": {"model": self.robot_model},
            "loop": plain(self.loop),
            "guidance": self.guidance.to_dict(),
            "control": self.control.to_dict(),
            "channels": {"sensor": chan(self.channels.sensor), "command": chan(self.channels.command),
                         "on_command_loss": self.channels.on_command_loss},
            "camera": plain(self.camera),
            "safety": plain(self.safety),
            "nav": plain(self.nav),
            "sim": plain(self.sim),
        }


CONFIG_ENV = "CPSNAV_CONFIG_DIR"


def _merged(base: dict, over: Mapping) -> dict:
    """``over`` on top of ``base``, nested mappings merged key by key (unknown keys stay, so the
    validator reports them)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(base[k], v) if isinstance(base.get(k), dict) and isinstance(v, Mapping) else v
    return out


def default_config_path() -> Path:
    """``$CPSNAV_CONFIG_DIR/cpsnav.yaml`` if that variable is set, else the shipped
    ``cpsnav/defaults/cpsnav.yaml`` (package data; ``config/cpsnav.yaml`` in a checkout)."""
    import os
    from importlib import resources

    env = os.environ.get(CONFIG_ENV)
    if env:
        return Path(env).expanduser() / "cpsnav.yaml"
    return Path(str(resources.files("cpsnav") / "defaults" / "cpsnav.yaml"))


def load_config(path: str | Path | None = None) -> CpsnavConfig:
    """Load and validate a config file; ``None`` loads the shipped ``cpsnav/defaults/cpsnav.yaml``
    (or ``$CPSNAV_CONFIG_DIR/cpsnav.yaml``; the built-in defaults if that is missing). Errors are
    one line naming the file and the key (:mod:`cpsnav.schema`)."""
    explicit = path is not None
    p = Path(path) if explicit else default_config_path()
    if not explicit and not p.is_file():
        return CpsnavConfig()
    data = load_yaml_file(p, "config")
    try:
        return CpsnavConfig.from_mapping(data, source=str(p))
    except ConfigError as exc:
        raise ConfigError(f"{p.name}: {exc}") from None
