"""The depth-source interface shared by every backend (Kinect v1/v2, OpenNI2, bags, synthetic).

Every source yields :class:`DepthFrame` objects: float32 metres, NaN = no data, with the camera
intrinsics and a sequence number. Sources are chosen by URL through :func:`open_source`; the
scheme registry maps a scheme to an import path that is imported lazily, so a missing optional
library only matters when its scheme is used.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Iterator, Protocol, runtime_checkable

import numpy as np

from cpsnav.errors import SourceError

__all__ = ["Intrinsics", "DepthFrame", "DepthSource", "open_source", "register_scheme", "SCHEMES"]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def kinect_v1(cls) -> "Intrinsics":
        """Typical Kinect v1 depth intrinsics at 640x480 (TUM fr2 calibration values)."""
        return cls(520.9, 521.0, 325.1, 249.7, 640, 480)


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image. ``depth_m`` is float32 [height, width] in metres, NaN = no data."""

    stamp_s: float
    depth_m: np.ndarray
    intrinsics: Intrinsics
    seq: int
    host_stamp_s: float | None = None

    @property
    def width(self) -> int:
        return int(self.depth_m.shape[1])

    @property
    def height(self) -> int:
        return int(self.depth_m.shape[0])


@runtime_checkable
class DepthSource(Protocol):
    """What every depth backend provides. ``read()`` returns None at the end of a finite source."""

    def read(self) -> DepthFrame | None: ...

    def close(self) -> None: ...

    def __enter__(self) -> "DepthSource": ...

    def __exit__(self, *exc) -> None: ...

    def __iter__(self) -> Iterator[DepthFrame]: ...


# scheme -> "module:callable". The callable takes the full URL string and returns a DepthSource.
# Packages above cpsnav add their own: ``import hil`` registers ``sim:`` (the synthetic camera).
SCHEMES: dict[str, str] = {
    "freenect": "cpsnav.sources.freenect1:open_url",
    "freenect2": "cpsnav.sources.freenect2:open_url",
    "openni2": "cpsnav.sources.openni2:open_url",
    "bag": "cpsnav.sources.bag:open_url",
    "file": "cpsnav.sources.files:open_url",
}


def register_scheme(scheme: str, target: str) -> None:
    """Register (or override) a depth URL scheme: ``target`` is ``"module:callable"``."""
    SCHEMES[scheme] = target


def _scheme_of(url: str) -> str:
    head, sep, _ = url.partition(":")
    if not sep or not head or not head.replace("2", "").isalpha():
        return "file"
    return head.lower()


def open_source(url: str) -> DepthSource:
    """Open a depth source by URL, e.g. ``freenect://0``, ``bag:run.mcap?topic=/depth``,
    ``sim:world.yaml?pose=0,0,0``, ``openni2://``, or a plain image path / directory."""
    scheme = _scheme_of(url)
    target = SCHEMES.get(scheme)
    if target is None:
        raise SourceError(f"unknown depth source scheme {scheme!r} in {url!r} (known: {', '.join(sorted(SCHEMES))})")
    mod_name, _, func_name = target.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:  # backend module itself missing: a packaging error, say so plainly
        raise SourceError(f"depth scheme {scheme!r}: cannot import {mod_name}: {exc}") from exc
    return getattr(mod, func_name)(url)
