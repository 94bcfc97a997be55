"""Where the shipped configuration lives (``config/`` at the repository root).

``CPSNAV_CONFIG_DIR`` overrides the location, e.g. for an installed package or a test fixture.
"""

from __future__ import annotations

import os
from pathlib import Path

from cpsnav.errors import ConfigError

__all__ = ["config_dir", "worlds_dir", "builtin_world_path", "builtin_world_names", "CONFIG_ENV"]

CONFIG_ENV = "CPSNAV_CONFIG_DIR"


def config_dir() -> Path:
    """The config directory: ``$CPSNAV_CONFIG_DIR`` if set, else ``<repo root>/config``."""
    env = os.environ.get(CONFIG_ENV)
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parents[1] / "config"


def worlds_dir() -> Path:
    """The directory of built-in worlds (``<config>/worlds``)."""
    return config_dir() / "worlds"


def builtin_world_names() -> list[str]:
    """Sorted names of the built-in worlds (file stems of ``<config>/worlds/*.yaml``)."""
    d = worlds_dir()
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.yaml"))


def builtin_world_path(name: str) -> Path:
    """Path of built-in world ``name``; ConfigError naming the known worlds if there is none."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise ConfigError(f"bad built-in world name {name!r}")
    p = worlds_dir() / f"{name}.yaml"
    if not p.is_file():
        known = ", ".join(builtin_world_names()) or "none"
        raise ConfigError(f"no built-in world {name!r} in {worlds_dir()} (known: {known})")
    return p
