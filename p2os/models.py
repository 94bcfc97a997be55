"""Robot models (conversion factors and limits) loaded from YAML, selected by SYNC2 subclass.

Models ship as package data, ``p2os/robots/<subtype>.yaml`` (read with
:mod:`importlib.resources`, so an installed wheel has them; a checkout also shows them as
``config/robots/``); set ``P2OS_ROBOTS_DIR`` to use another directory.
``RobotModel.replace`` gives overrides.

p2os sits below cpsnav (layering), so it keeps this minimal loader of its own model tables:
PyYAML's safe loader and a check of every value against the field's type. The project's one
validator (YAML 1.2 numbers, duplicate keys, depth and size limits) is :mod:`cpsnav.schema`;
the model tables need none of it (plain decimals, no exponents).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from p2os.errors import P2OSError, UnknownRobot

__all__ = ["RobotModel", "load_model", "known_subtypes", "robots_dir"]


@dataclass(frozen=True)
class RobotModel:
    subtype: str
    robot_class: str = "Pioneer"
    dist_conv_mm_per_unit: float = 1.0
    angle_units_per_turn: int = 4096
    vel_conv: float = 1.0
    range_conv: float = 1.0
    diff_conv: float = 0.0056
    vel2_divisor_mmps: float = 20.0
    position_bits: int = 15
    robot_radius_m: float = 0.25
    width_m: float = 0.425
    length_m: float = 0.511
    max_trans_vel_mps: float = 1.2
    max_rot_vel_dps: float = 300.0
    max_trans_accel_mps2: float = 0.3
    max_rot_accel_dps2: float = 100.0
    sip_cycle_ms: int = 100
    watchdog_ms: int = 2000
    has_move_command: bool = True
    sonar_count: int = 16
    #: transducers (x mm forward, y mm left, heading deg), index = SIP sonar number; the
    #: default is the P3-DX ring (docs/protocol.md §6.3, AriaCoda's table)
    sonar_layout: tuple[tuple[int, int, int], ...] = (
        (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10),
        (166, -27, -10), (148, -78, -30), (114, -119, -50), (69, -136, -90),
        (-157, -136, -90), (-203, -119, -130), (-237, -78, -150), (-255, -27, -170),
        (-255, 27, 170), (-237, 78, 150), (-203, 119, 130), (-157, 136, 90),
    )
    sonar_beam_deg: float = 30.0       # full width of a transducer's beam (p2os2: ~30 deg)
    sonar_max_range_mm: int = 5000     # ARIA's maximum sonar range

    @property
    def angle_conv_rad(self) -> float:
        return 2.0 * math.pi / self.angle_units_per_turn

    @property
    def position_wrap_units(self) -> int:
        return 1 << self.position_bits

    def replace(self, **changes) -> "RobotModel":
        return dataclasses.replace(self, **changes)


def robots_dir() -> Path:
    """``$P2OS_ROBOTS_DIR`` if set, else the package's own ``p2os/robots`` directory."""
    env = os.environ.get("P2OS_ROBOTS_DIR")
    if env:
        return Path(env)
    return Path(str(resources.files("p2os") / "robots"))


def known_subtypes() -> list[str]:
    d = robots_dir()
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else []


_FIELDS = {f.name: f for f in dataclasses.fields(RobotModel)}


def load_model(subtype: str) -> RobotModel:
    """Load the model for a SYNC2 subclass (case-insensitive, as ARIA lower-cases it)."""
    key = subtype.strip().lower()
    path = robots_dir() / f"{key}.yaml"
    if not key or "/" in key or not path.is_file():
        raise UnknownRobot(
            f"no robot model for subtype {subtype!r} (known: {', '.join(known_subtypes()) or 'none'})")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise P2OSError(f"cannot read robot model {path}: {exc}") from None
    if not isinstance(data, dict):
        raise P2OSError(f"robot model {path}: expected a mapping")
    unknown = set(data) - set(_FIELDS)
    if unknown:
        raise P2OSError(f"robot model {path}: unknown keys {', '.join(sorted(unknown))}")
    kw = {}
    for k, v in data.items():
        typ = _FIELDS[k].type
        if typ in ("float", float) and isinstance(v, (int, float)) and not isinstance(v, bool):
            kw[k] = float(v)
        elif typ in ("int", int) and isinstance(v, int) and not isinstance(v, bool):
            kw[k] = v
        elif typ in ("bool", bool) and isinstance(v, bool):
            kw[k] = v
        elif typ in ("str", str) and isinstance(v, str):
            kw[k] = v
        elif k == "sonar_layout" and isinstance(v, list) and all(
                isinstance(t, list) and len(t) == 3 and all(isinstance(e, int) and not isinstance(e, bool) for e in t)
                for t in v):
            kw[k] = tuple(tuple(t) for t in v)
        else:
            raise P2OSError(f"robot model {path}: {k} = {v!r} is not a valid {typ}")
    model = RobotModel(**kw)
    if len(model.sonar_layout) != model.sonar_count:
        raise P2OSError(f"robot model {path}: sonar_layout has {len(model.sonar_layout)} transducers, "
                        f"sonar_count says {model.sonar_count}")
    return model
