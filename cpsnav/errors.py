"""The cpsnav exception tree: everything cpsnav raises on bad input derives from CpsnavError."""

from __future__ import annotations

__all__ = [
    "CpsnavError", "ConfigError", "SourceError", "SourceUnavailable", "SourceTimeout", "BagError",
    "RecordError", "FrameError",
]


class CpsnavError(Exception):
    """Root of every error cpsnav raises deliberately. The CLI prints it as one line."""


class ConfigError(CpsnavError):
    """A configuration file, world file or parameter is wrong (names the key and the problem)."""


class SourceError(CpsnavError):
    """A depth source failed: bad URL, missing device, unreadable file."""


class SourceUnavailable(SourceError):
    """A depth source's optional library or device is not present on this machine."""


class SourceTimeout(SourceError, TimeoutError):
    """A live depth source delivered no frame in time (also a builtin TimeoutError)."""


class BagError(SourceError):
    """A bag is corrupt, truncated, of an unknown format or lacks the wanted topic."""


class RecordError(CpsnavError):
    """Recording failed (refused to overwrite, unwritable path, ...)."""


class FrameError(CpsnavError):
    """A depth frame cannot be used (not a 2-D image, frames of different sizes, no frames).

    A runtime failure (exit 1), unlike :class:`ConfigError` (exit 2)."""
