"""The closed loop's one configuration file (``config/cpsnav.yaml``), validated.

Top-level sections (every one optional; missing keys take the defaults below)::

    robot:     {model: p3dx-sh}                       # config/robots/<model>.yaml
    loop:      LoopParams     (rate, staleness, ramp, depth-gap stop, lease, safety limits)
    guidance:  cpsnav.params.GuidanceParams            (mode paper|robust, gains, ROI, fuzzy)
    control:   cpsnav.params.ControlParams             (law paper|R, k1, k2, lambda, limits)
    channels:  {sensor: ChannelSpec, command: ChannelSpec, on_command_loss: hold|zero}
    camera:    CameraParams   (synthetic camera for ``cpsnav sim``: size, rate, mount, range)
    sim:       SimParams      (default world, duration, seed, robot radius, link latency)

Loading is strict: an unknown key, a wrong type or an out-of-range value raises
:class:`cpsnav.errors.ConfigError` whose message starts with the file and the dotted key, e.g.
``cpsnav.yaml: loop.stale_s: must be > 0, got -1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Mapping

from cpsnav.errors import ConfigError
from cpsnav.params import ControlParams, FuzzyParams, GuidanceParams

__all__ = [
    "LoopParams", "ChannelSpec", "ChannelsParams", "CameraParams", "SafetyParams", "SimParams", "CpsnavConfig",
    "load_config", "default_config_path", "CHANNEL_KINDS",
]

CHANNEL_KINDS = ("ideal", "delay", "gilbert_elliott")


# ------------------------------------------------------------------------------- validation
def _num(key: str, v: Any, *, lo: float | None = None, hi: float | None = None, open_lo: bool = False,
         integer: bool = False, allow_inf: bool = False) -> float | int:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key}: expected {'an integer' if integer else 'a number'}, got {v!r}")
    if integer:
        if isinstance(v, float):
            if not v.is_integer():
                raise ConfigError(f"{key}: expected an integer, got {v!r}")
            v = int(v)
    else:
        v = float(v)
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise ConfigError(f"{key}: must be finite, got {v!r}")
    if lo is not None and (v < lo or (open_lo and v == lo)):
        raise ConfigError(f"{key}: must be {'>' if open_lo else '>='} {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise ConfigError(f"{key}: must be <= {hi}, got {v!r}")
    return v


def _choice(key: str, v: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in choices:
        raise ConfigError(f"{key}: {v!r} is not one of {', '.join(choices)}")
    return v


def _bool(key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{key}: expected true or false, got {v!r}")
    return v


def _mapping(key: str, v: Any) -> Mapping:
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise ConfigError(f"{key}: expected a mapping, got {type(v).__name__}")
    return v


def _known(prefix: str, data: Mapping, cls) -> None:
    known = {f.name for f in fields(cls)}
    for k in data:
        if k not in known:
            raise ConfigError(f"{prefix}{k}: unknown key (known: {', '.join(sorted(known))})")


# Per-field rules: name -> (kind, options). Kinds: num, int, bool, choice, str.
def _build(cls, data: Any, prefix: str, rules: Mapping[str, tuple]):
    data = _mapping(prefix.rstrip(".") or cls.__name__, data)
    _known(prefix, data, cls)
    kw = {}
    for k, v in data.items():
        kind, opts = rules[k]
        key = f"{prefix}{k}"
        if kind == "num":
            kw[k] = _num(key, v, **opts)
        elif kind == "int":
            kw[k] = _num(key, v, integer=True, **opts)
        elif kind == "bool":
            kw[k] = _bool(key, v)
        elif kind == "choice":
            kw[k] = _choice(key, v, opts["choices"])
        elif kind == "str":
            if not isinstance(v, str) or not v.strip():
                raise ConfigError(f"{key}: expected a non-empty string, got {v!r}")
            kw[k] = v
        elif kind == "opt_num":
            kw[k] = None if v is None else _num(key, v, **opts)
        elif kind == "opt_int":
            kw[k] = None if v is None else _num(key, v, integer=True, **opts)
        else:  # pragma: no cover - table error
            raise AssertionError(kind)
    return cls(**kw)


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

    rate_hz: float = 30.0
    stale_s: float = 0.3
    ramp_s: float = 0.3
    depth_gap_s: float = 1.0
    lease_s: float = 0.5
    v_max_mps: float = 0.5
    omega_max_radps: float = 1.5
    predict_odometry: bool = True
    reanchor_on_resume: bool = True
    allow_reverse: bool = False
    goal_gain_radps: float = 0.3

    _RULES = {
        "rate_hz": ("num", {"lo": 0.0, "open_lo": True, "hi": 1000.0}),
        "stale_s": ("num", {"lo": 0.0, "open_lo": True}),
        "ramp_s": ("num", {"lo": 0.0}),
        "depth_gap_s": ("num", {"lo": 0.0, "open_lo": True}),
        "lease_s": ("num", {"lo": 0.0, "open_lo": True, "hi": 2.0}),
        "v_max_mps": ("num", {"lo": 0.0, "hi": 2.0}),
        "omega_max_radps": ("num", {"lo": 0.0, "hi": 10.0}),
        "predict_odometry": ("bool", {}),
        "reanchor_on_resume": ("bool", {}),
        "allow_reverse": ("bool", {}),
        "goal_gain_radps": ("num", {"lo": 0.0, "hi": 5.0}),
    }

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "loop.") -> "LoopParams":
        obj = _build(cls, data, prefix, cls._RULES)
        if obj.depth_gap_s < obj.stale_s:
            raise ConfigError(f"{prefix}depth_gap_s: must be >= stale_s ({obj.stale_s}), got {obj.depth_gap_s}")
        return obj

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class ChannelSpec:
    """One link: ``ideal``; ``delay`` by ``delay_s`` (rounded to whole ticks); or
    ``gilbert_elliott`` burst loss with p = P(G→B), r = P(B→G) per packet and loss
    probabilities ``loss_good`` / ``loss_bad`` in the two states (docs/paper.md §6.3), seeded."""

    kind: str = "ideal"
    delay_s: float = 0.0
    p: float = 0.0
    r: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 1.0
    seed: int | None = None

    _RULES = {
        "kind": ("choice", {"choices": CHANNEL_KINDS}),
        "delay_s": ("num", {"lo": 0.0, "hi": 10.0}),
        "p": ("num", {"lo": 0.0, "hi": 1.0}),
        "r": ("num", {"lo": 0.0, "hi": 1.0}),
        "loss_good": ("num", {"lo": 0.0, "hi": 1.0}),
        "loss_bad": ("num", {"lo": 0.0, "hi": 1.0}),
        "seed": ("opt_int", {"lo": 0}),
    }

    @classmethod
    def from_mapping(cls, data: Any, prefix: str) -> "ChannelSpec":
        obj = _build(cls, data, prefix, cls._RULES)
        if obj.kind == "gilbert_elliott" and obj.p + obj.r <= 0.0:
            raise ConfigError(f"{prefix}r: p + r must be > 0 for a Gilbert-Elliott channel")
        return obj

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
    on_command_loss: str = "hold"

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "channels.") -> "ChannelsParams":
        data = _mapping(prefix.rstrip("."), data)
        _known(prefix, data, cls)
        kw: dict[str, Any] = {}
        for k in ("sensor", "command"):
            if k in data:
                kw[k] = ChannelSpec.from_mapping(data[k], f"{prefix}{k}.")
        if "on_command_loss" in data:
            kw["on_command_loss"] = _choice(f"{prefix}on_command_loss", data["on_command_loss"], ("hold", "zero"))
        return cls(**kw)


@dataclass(frozen=True)
class CameraParams:
    """The synthetic depth camera of ``cpsnav sim`` (:class:`hil.depthcam.SimDepthCamera`).

    Kinect v1 intrinsics scaled to ``width`` x ``height`` (640x480: fx = 520.9 px); the camera
    sits ``forward_m`` ahead of the robot centre, ``height_m`` above the floor, pitched down by
    ``tilt_deg``; depths outside [``min_range_m``, ``max_range_m``] are NaN; ``noise`` switches
    the seeded Kinect v1 noise model (disparity noise, quantisation, dropout, shadows)."""

    width: int = 640
    height: int = 480
    height_m: float = 0.5
    tilt_deg: float = 15.0
    forward_m: float = 0.1
    min_range_m: float = 0.5
    max_range_m: float = 4.5
    noise: bool = True

    _RULES = {
        "width": ("int", {"lo": 8, "hi": 4096}),
        "height": ("int", {"lo": 8, "hi": 4096}),
        "height_m": ("num", {"lo": 0.0, "open_lo": True, "hi": 3.0}),
        "tilt_deg": ("num", {"lo": -89.0, "hi": 89.0}),
        "forward_m": ("num", {"lo": -1.0, "hi": 1.0}),
        "min_range_m": ("num", {"lo": 0.0}),
        "max_range_m": ("num", {"lo": 0.0, "open_lo": True, "hi": 100.0}),
        "noise": ("bool", {}),
    }

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "camera.") -> "CameraParams":
        obj = _build(cls, data, prefix, cls._RULES)
        if obj.max_range_m <= obj.min_range_m:
            raise ConfigError(f"{prefix}max_range_m: must be > min_range_m ({obj.min_range_m})")
        return obj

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
    """

    enabled: bool = True
    radius_m: float = 0.26
    margin_m: float = 0.06
    decel_mps2: float = 0.3
    hold_s: float = 0.1
    min_height_m: float = 0.04
    height_noise_per_m2: float = 0.012
    max_height_m: float = 2.0
    memory_s: float = 300.0
    memory_range_m: float = 6.0
    cell_m: float = 0.04
    escape_omega_radps: float = 0.6

    _RULES = {
        "enabled": ("bool", {}),
        "radius_m": ("num", {"lo": 0.0, "hi": 2.0}),
        "margin_m": ("num", {"lo": 0.0, "hi": 1.0}),
        "decel_mps2": ("num", {"lo": 0.0, "open_lo": True, "hi": 10.0}),
        "hold_s": ("num", {"lo": 0.0, "hi": 2.0}),
        "min_height_m": ("num", {"lo": 0.0, "hi": 2.0}),
        "height_noise_per_m2": ("num", {"lo": 0.0, "hi": 1.0}),
        "max_height_m": ("num", {"lo": 0.0, "open_lo": True, "hi": 10.0}),
        "memory_s": ("num", {"lo": 0.0, "hi": 600.0}),
        "memory_range_m": ("num", {"lo": 0.0, "open_lo": True, "hi": 20.0}),
        "cell_m": ("num", {"lo": 0.0, "open_lo": True, "hi": 1.0}),
        "escape_omega_radps": ("num", {"lo": 0.0, "hi": 5.0}),
    }

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "safety.") -> "SafetyParams":
        obj = _build(cls, data, prefix, cls._RULES)
        if obj.max_height_m <= obj.min_height_m:
            raise ConfigError(f"{prefix}max_height_m: must be > min_height_m ({obj.min_height_m}), got {obj.max_height_m}")
        return obj


@dataclass(frozen=True)
class SimParams:
    """Defaults of ``cpsnav sim``: the world (a name under config/worlds or a path), the
    duration used when the world sets no time limit, the seed, the collision radius, and the
    link latency (seconds each way between driver and emulated controller)."""

    world: str = "two_boxes"
    seconds: float = 40.0
    seed: int = 0
    robot_radius_m: float = 0.26
    link_latency_s: float = 0.0
    stop_at_goal: bool = True
    stop_on_collision: bool = True

    _RULES = {
        "world": ("str", {}),
        "seconds": ("num", {"lo": 0.0, "open_lo": True, "hi": 3600.0}),
        "seed": ("int", {"lo": 0}),
        "robot_radius_m": ("num", {"lo": 0.0, "hi": 2.0}),
        "link_latency_s": ("num", {"lo": 0.0, "hi": 1.0}),
        "stop_at_goal": ("bool", {}),
        "stop_on_collision": ("bool", {}),
    }

    @classmethod
    def from_mapping(cls, data: Any, prefix: str = "sim.") -> "SimParams":
        return _build(cls, data, prefix, cls._RULES)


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

    robot_model: str = "p3dx-sh"
    loop: LoopParams = field(default_factory=LoopParams)
    guidance: GuidanceParams = ROBOT_GUIDANCE
    control: ControlParams = ROBOT_CONTROL
    channels: ChannelsParams = field(default_factory=ChannelsParams)
    camera: CameraParams = field(default_factory=CameraParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    sim: SimParams = field(default_factory=SimParams)
    source: str | None = None

    _SECTIONS = ("robot", "loop", "guidance", "control", "channels", "camera", "safety", "sim")

    @classmethod
    def from_mapping(cls, data: Any, source: str | None = None) -> "CpsnavConfig":
        data = _mapping("config", data)
        for k in data:
            if k not in cls._SECTIONS:
                raise ConfigError(f"{k}: unknown section (known: {', '.join(cls._SECTIONS)})")
        kw: dict[str, Any] = {"source": source}
        robot = _mapping("robot", data.get("robot"))
        for k in robot:
            if k != "model":
                raise ConfigError(f"robot.{k}: unknown key (known: model)")
        if "model" in robot:
            model = robot["model"]
            if not isinstance(model, str) or not model.strip():
                raise ConfigError(f"robot.model: expected a robot subtype name, got {model!r}")
            from p2os.models import known_subtypes

            known = known_subtypes()
            if known and model.strip().lower() not in known:
                raise ConfigError(f"robot.model: no robot model {model!r} (known: {', '.join(known)})")
            kw["robot_model"] = model.strip().lower()
        if "loop" in data:
            kw["loop"] = LoopParams.from_mapping(data["loop"])
        if "guidance" in data:
            kw["guidance"] = GuidanceParams.from_mapping(_mapping("guidance", data["guidance"]), prefix="guidance.")
        if "control" in data:
            kw["control"] = ControlParams.from_mapping(_mapping("control", data["control"]), prefix="control.")
        if "channels" in data:
            kw["channels"] = ChannelsParams.from_mapping(data["channels"])
        if "camera" in data:
            kw["camera"] = CameraParams.from_mapping(data["camera"])
        if "safety" in data:
            kw["safety"] = SafetyParams.from_mapping(data["safety"])
        if "sim" in data:
            kw["sim"] = SimParams.from_mapping(data["sim"])
        return cls(**kw)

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
            "sim": plain(self.sim),
        }


CONFIG_ENV = "CPSNAV_CONFIG_DIR"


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
    """Load and validate a config file; ``None`` loads the shipped ``config/cpsnav.yaml``
    (or the built-in defaults if it is missing). Errors name the file and the key."""
    import yaml

    from p2os import yamlcompat

    explicit = path is not None
    p = Path(path) if explicit else default_config_path()
    if not p.is_file():
        if explicit:
            raise ConfigError(f"{p}: config file not found")
        return CpsnavConfig()
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    try:
        data = yamlcompat.load(text)  # YAML 1.2 numbers: 1e-3 is a float
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {str(exc).splitlines()[0]}") from None
    try:
        return CpsnavConfig.from_mapping(data, source=str(p))
    except ConfigError as exc:
        raise ConfigError(f"{p.name}: {exc}") from None
