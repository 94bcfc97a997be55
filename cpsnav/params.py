"""Parameters of the paper's guidance and sliding-mode controller as frozen dataclasses.

Every parameter the paper leaves open (docs/paper.md §5.5) is exposed here with the defaults of
docs/paper.md §6.5. ``X.from_mapping(dict)`` validates a (YAML-loaded) mapping: unknown keys, wrong
types and out-of-range values raise :class:`cpsnav.errors.ConfigError` naming the key, e.g.
``guidance.fuzzy.v_peaks_mps: expected 3 numbers``. ``load_yaml(path, cls)`` reads a file.

Units are SI and part of the names (``_m``, ``_mps``, ``_radps``); fractions are in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Mapping

from cpsnav.errors import ConfigError
from cpsnav.schema import build, load_file, spec

__all__ = [
    "FuzzyParams",
    "GuidanceParams",
    "ControlParams",
    "RobotLimits",
    "P3DX_LIMITS",
    "load_yaml",
]


_spec = spec  # field rules (range, choices, length) for the type-driven validator (cpsnav.schema)


class _Params:
    """Mixin: validated construction from a mapping (:func:`cpsnav.schema.build`)."""

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = ""):
        return build(cls, data, prefix)

    def _validate(self, prefix: str) -> None:  # cross-field checks; override
        pass

    def with_(self, **changes):
        """A copy with some fields changed (validated like from_mapping)."""
        return type(self).from_mapping({**self.to_dict(shallow=True), **changes})

    def to_dict(self, shallow: bool = False) -> dict:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, _Params) and not shallow:
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


@dataclass(frozen=True)
class FuzzyParams(_Params):
    """Fuzzy linear velocity (Tables I/II, eq. 4). Memberships peak at ``centers_m`` with
    half-width ``half_width_m``; shape "R" makes Far a right shoulder, "triangles" keeps the
    three pure triangles (for comparison only: it stops the robot at 3 m)."""

    shape: str = _spec("R", choices=("R", "triangles"))
    centers_m: tuple[float, ...] = _spec((0.75, 1.5, 2.25), lo=0.0, length=3)
    half_width_m: float = _spec(0.75, lo=0.0, open_lo=True)
    v_peaks_mps: tuple[float, ...] = _spec((0.075, 0.15, 0.225), lo=0.0, hi=2.0, length=3)
    max_input_m: float = _spec(3.0, lo=0.0, open_lo=True)   # input clamped to [0, max_input_m]
    open_space_depth_m: float = _spec(3.0, lo=0.0)           # used when the raw centre is invalid

    def _validate(self, prefix: str) -> None:
        c = self.centers_m
        if not (c[0] < c[1] < c[2]):
            raise ConfigError(f"{prefix}centers_m: must be strictly increasing, got {list(c)}")


@dataclass(frozen=True)
class GuidanceParams(_Params):
    """Guidance (paper Sec. III) and the open parameters of docs/paper.md §5.5."""

    mode: str = _spec("paper", choices=("paper", "robust"))
    kappa1_radps: float = _spec(0.09, lo=0.0)        # law (2)
    kappa2_radps: float = _spec(0.1, lo=0.0)         # law (3)
    threshold_m: float = _spec(0.10, lo=0.0)         # tau: obstacle if ground - depth > tau
    max_range_m: float = _spec(4.5, lo=0.0, open_lo=True)  # R_max: farther pixels are background
    roi_top_frac: float = _spec(0.5, lo=0.0, hi=1.0)     # ROI rows [top, bottom) as fractions of H
    roi_bottom_frac: float = _spec(1.0, lo=0.0, hi=1.0)
    roi_width_frac: float = _spec(0.5, lo=0.0, hi=1.0, open_lo=True)  # centred band of W_roi columns
    center_region: str = _spec("roi", choices=("roi", "image"))   # where the centre pixel is taken
    center_patch_px: int = _spec(5, lo=1, hi=101)    # odd side of the centre patch (1 = one pixel)
    robot_width_m: float = _spec(0.425, lo=0.0)      # P3-DX
    passage_margin_m: float = _spec(0.15, lo=0.0)
    column_blocked_frac: float = _spec(0.02, lo=0.0, hi=1.0)  # ROI column blocked if this share is obstacle
    latch: bool = _spec(True)                        # turn-direction hysteresis in facing mode
    latch_deadband: float = _spec(0.02, lo=0.0, hi=1.0)   # delta on |xc_n|
    latch_release_frames: int = _spec(5, lo=1)       # N frames outside facing mode release the latch
    latch_default: int = _spec(1, lo=-1, hi=1)       # +1 left, -1 right when |xc_n| < delta
    robust_weight: str = _spec("inverse", choices=("inverse", "range"))  # 1/Z or R_max - Z
    stop_depth_m: float = _spec(0.6, lo=0.0)         # robust: v_d = 0 if an obstacle is nearer
    # robust: only obstacles nearer than this count for the facing and passage tests; 0 = auto,
    # stop_depth_m + the distance a kappa1 arc at the top speed needs to swing half the robot
    # width + margin out of the obstacle's line (see Guidance.react_range_m)
    react_range_m: float = _spec(0.0, lo=0.0)
    min_valid_frac: float = _spec(0.01, lo=0.0, hi=1.0)  # fewer valid ROI pixels -> safe output
    fuzzy: FuzzyParams = field(default_factory=FuzzyParams)

    def _validate(self, prefix: str) -> None:
        if self.roi_bottom_frac <= self.roi_top_frac:
            raise ConfigError(f"{prefix}roi_bottom_frac: must be > roi_top_frac ({self.roi_top_frac})")
        if self.center_patch_px % 2 == 0:
            raise ConfigError(f"{prefix}center_patch_px: must be odd, got {self.center_patch_px}")
        if self.latch_default == 0:
            raise ConfigError(f"{prefix}latch_default: must be +1 or -1")


@dataclass(frozen=True)
class RobotLimits(_Params):
    """Actuator limits the controller saturates to (P3-DX CONFIG TransVelMax / RotVelMax)."""

    v_max_mps: float = _spec(1.2, lo=0.0, open_lo=True, allow_inf=True)  # .inf = no saturation
    omega_max_radps: float = _spec(math.radians(300.0), lo=0.0, open_lo=True, allow_inf=True)


P3DX_LIMITS = RobotLimits()


@dataclass(frozen=True)
class ControlParams(_Params):
    """Sliding-mode controller (paper Sec. V, law (30)) and variant R (docs/paper.md §5.1)."""

    law: str = _spec("R", choices=("R", "paper"))
    k1_mps: float = _spec(0.6, lo=0.0)
    k2_radps: float = _spec(1.0, lo=0.0)
    lambda_per_m: float = _spec(2.0, lo=0.0)      # R's surface gain; ignored by `paper`
    omega_in_v: str = _spec("command", choices=("command", "measured"))  # which omega enters v_c
    v_max_mps: float = _spec(1.2, lo=0.0, open_lo=True, allow_inf=True)  # .inf = no saturation
    omega_max_radps: float = _spec(math.radians(300.0), lo=0.0, open_lo=True, allow_inf=True)

    @property
    def limits(self) -> RobotLimits:
        return RobotLimits(self.v_max_mps, self.omega_max_radps)

    @classmethod
    def paper_gains(cls, law: str = "R") -> "ControlParams":
        """k1 = 5, k2 = 2, lambda = 1 and no saturation: the paper's simulation setting."""
        return cls(law=law, k1_mps=5.0, k2_radps=2.0, lambda_per_m=1.0, v_max_mps=math.inf,
                   omega_max_radps=math.inf)

    def with_limits(self, limits: RobotLimits) -> "ControlParams":
        return replace(self, v_max_mps=limits.v_max_mps, omega_max_radps=limits.omega_max_radps)


def load_yaml(path: str | Path, cls, section: str | None = None):
    """Read ``path`` (YAML) and build ``cls`` from it (or from its ``section`` key)."""
    return load_file(path, cls, section=section)
