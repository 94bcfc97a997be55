"""Where the shipped worlds live: package data ``hil/worlds/`` (read with :mod:`importlib.resources`,
so an installed wheel has them; a checkout also shows them as ``config/worlds/``).

``CPSNAV_CONFIG_DIR`` overrides the config directory: its ``worlds/`` replaces the shipped
worlds and its ``cpsnav.yaml`` the shipped default configuration (see :mod:`cpsnav.config`).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from cpsnav.errors import ConfigError

__all__ = ["config_dir", "worlds_dir", "builtin_world_path", "builtin_world_names", "CONFIG_ENV"]

CONFIG_ENV = "CPSNAV_CONFIG_DIR"


def config_dir() -> Path | None:
    """The override config directory ``$CPSNAV_CONFIG_DIR``, or None (use the package data)."""
    env = os.environ.get(CONFIG_ENV)
    return Path(env).expanduser() if env else None


def worlds_dir() -> Path:
    """The directory of built-in worlds: ``$CPSNAV_CONFIG_DIR/worlds`` or the package's ``hil/worlds``."""
    d = config_dir()
    if d is not None:
        return d / "worlds"
    return Path(str(resources.files("hil") / "worlds"))


def builtin_world_names() -> list[str]:
    """Sorted names of the built-in worlds (file stems of ``<worlds dir>/*.yaml``)."""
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
