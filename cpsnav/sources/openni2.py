"""``openni2://`` depth source: OpenNI2 devices through PyPI ``openni`` (pure ctypes).

URL: ``openni2://[URI][?lib=DIR_OR_FILE&width=W&height=H&fps=F]``

- no URI: the first device (``open_any``); ``openni2://Dummy``: OpenNI2's synthetic Dummy
  device (Debian ``libopenni2-0`` ships it; 320x240 DEPTH_1_MM); a path ending in ``.oni``:
  a recording played back through the OniFile driver.
- ``lib``: where ``libOpenNI2.so[.0]`` lives; default ``$OPENNI2_REDIST``, then the Debian
  multiarch directory. Debian installs only ``libOpenNI2.so.0``, which ``openni2.initialize``
  does not look for, so the library is loaded by full path.
- The stream runs in ``DEPTH_1_MM`` (0 = no data). ``width/height/fps`` pick a video mode;
  default 640x480@30 if the device has it, else its first DEPTH_1_MM mode.
- Intrinsics from the stream's horizontal/vertical field of view when the driver reports it,
  else the Kinect v1 defaults rescaled; override with ``fx= fy= cx= cy=``.
- ``stamp_s`` is the device timestamp (microseconds -> seconds); ``host_stamp_s`` the host clock.

OpenNI2 is initialised once per process and never shut down: ``oniShutdown`` crashes with
Debian 2.2.0.33's Dummy driver, so the ``openni`` package's atexit hook is removed.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.depthconv import mm_to_m
from cpsnav.errors import SourceError, SourceUnavailable
from cpsnav.sources._common import BaseSource, intrinsics_overrides, missing_library, parse_source_url, scaled_intrinsics

__all__ = ["OpenNI2Source", "open_url", "initialize"]

_DEFAULT_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib", "/usr/local/lib")
_LIB_FILES = ("libOpenNI2.so", "libOpenNI2.so.0")
_init_lock = threading.Lock()
_initialized = False


def _import_openni():
    try:
        from openni import _openni2 as c_api
        from openni import openni2
    except ImportError:
        raise missing_library("openni2", "the Python package 'openni'",
                              "'pip install openni' (or cpsnav[openni]) and the Debian package libopenni2-0") from None
    return openni2, c_api


def initialize(lib: str | None = None):
    """Load libOpenNI2 (once per process) and return the ``openni2`` module."""
    global _initialized
    openni2, c_api = _import_openni()
    with _init_lock:
        if _initialized:
            return openni2
        places = [lib] if lib else ([os.environ["OPENNI2_REDIST"]] if os.environ.get("OPENNI2_REDIST") else []) + list(_DEFAULT_DIRS)
        files = []
        for place in places:
            p = Path(place)
            files += [p] if p.is_file() else [p / n for n in _LIB_FILES if (p / n).is_file()]
        if not files:
            raise missing_library("openni2", f"libOpenNI2 (looked in {', '.join(places)})",
                                  "the Debian package libopenni2-0 or set ?lib= / OPENNI2_REDIST")
        errors = []
        for f in files:
            try:
                c_api.load_dll(str(f))
                openni2.loaded_dll_directory = str(f.parent)
                openni2.initialize()
                break
            except Exception as exc:  # openni raises bare Exception subclasses from ctypes
                errors.append(f"{f}: {exc}")
        else:
            raise SourceUnavailable(f"openni2: cannot initialise OpenNI2 ({'; '.join(errors)[:200]})")
        import atexit

        atexit.unregister(openni2.unload)
        _initialized = True
        return openni2


def _msg(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:160] if text else type(exc).__name__


def _fov_intrinsics(stream, w: int, h: int) -> Intrinsics | None:
    try:
        hfov, vfov = float(stream.get_horizontal_fov()), float(stream.get_vertical_fov())
    except Exception:
        return None
    if not (0 < hfov < math.pi and 0 < vfov < math.pi):
        return None
    fx = (w / 2) / math.tan(hfov / 2)
    fy = (h / 2) / math.tan(vfov / 2)
    return Intrinsics(fx, fy, (w - 1) / 2, (h - 1) / 2, w, h)


class OpenNI2Source(BaseSource):
    name = "openni2 source"

    def __init__(self, uri: str = "", *, lib: str | None = None, width: int | None = None,
                 height: int | None = None, fps: int | None = None, url=None) -> None:
        super().__init__()
        openni2 = initialize(lib)
        from openni import _openni2 as c_api

        self._dev = self._stream = None
        label = f"openni2://{uri}"
        try:
            if not uri:
                self._dev = openni2.Device.open_any()
            elif uri.lower().endswith(".oni"):
                if not Path(uri).is_file():
                    raise SourceError(f"{label}: no such .oni file")
                self._dev = openni2.Device.open_file(uri.encode())
            else:
                self._dev = openni2.Device(uri.encode())
        except SourceError:
            raise
        except Exception as exc:
            raise SourceUnavailable(f"{label}: no OpenNI2 device ({_msg(exc)})") from None
        try:
            try:
                self._stream = self._dev.create_depth_stream()
            except Exception as exc:
                raise SourceUnavailable(f"{label}: cannot create a depth stream ({_msg(exc)})") from None
            if self._stream is None:
                raise SourceUnavailable(f"{label}: device has no depth sensor")
            modes = [m for m in self._stream.get_sensor_info().videoModes
                     if m.pixelFormat == c_api.OniPixelFormat.ONI_PIXEL_FORMAT_DEPTH_1_MM]
            if not modes:
                raise SourceUnavailable(f"{label}: device has no DEPTH_1_MM mode")
            want = (width or 640, height or 480, fps or 30)
            pick = [m for m in modes if (m.resolutionX, m.resolutionY, m.fps) == want]
            if not pick and (width or height or fps):
                have = ", ".join(f"{m.resolutionX}x{m.resolutionY}@{m.fps}" for m in modes)
                raise SourceError(f"{label}: no DEPTH_1_MM mode {want[0]}x{want[1]}@{want[2]} (has {have})")
            mode = (pick or modes)[0]
            try:
                cur = self._stream.get_video_mode()
                same = (cur.pixelFormat, cur.resolutionX, cur.resolutionY, cur.fps) == \
                    (mode.pixelFormat, mode.resolutionX, mode.resolutionY, mode.fps)
            except Exception:
                same = False
            if not same:
                try:
                    self._stream.set_video_mode(mode)
                except Exception as exc:  # e.g. the Dummy driver: NOT_IMPLEMENTED
                    raise SourceUnavailable(f"{label}: cannot select DEPTH_1_MM "
                                            f"{mode.resolutionX}x{mode.resolutionY}@{mode.fps} ({_msg(exc)})") from None
            try:
                self._stream.start()
            except Exception as exc:
                raise SourceUnavailable(f"{label}: cannot start the depth stream ({_msg(exc)})") from None
        except BaseException:
            self._close()
            raise
        w, h = int(mode.resolutionX), int(mode.resolutionY)
        self.intrinsics = _fov_intrinsics(self._stream, w, h) or scaled_intrinsics(Intrinsics.kinect_v1(), w, h)
        if url is not None:
            self.intrinsics = intrinsics_overrides(url, self.intrinsics)
        self.label = label

    def _read(self) -> DepthFrame | None:
        try:
            f = self._stream.read_frame()
            raw = np.frombuffer(f.get_buffer_as_uint16(), np.uint16, count=f.width * f.height)
            raw = raw.reshape(f.height, f.width).copy()
            stamp_us = int(f.timestamp)
        except Exception as exc:
            raise SourceError(f"{self.label}: read failed ({str(exc).strip()[:160]})") from None
        host = time.time()
        intr = self.intrinsics
        if (intr.width, intr.height) != raw.shape[::-1]:
            intr = scaled_intrinsics(intr, raw.shape[1], raw.shape[0])
        return DepthFrame(stamp_s=stamp_us / 1e6, depth_m=mm_to_m(raw), intrinsics=intr,
                          seq=self._next_seq(), host_stamp_s=host)

    def _close(self) -> None:
        for obj, stop in ((self._stream, True), (self._stream, False), (self._dev, False)):
            if obj is None:
                continue
            try:
                obj.stop() if stop else obj.close()
            except Exception:
                pass
        self._stream = self._dev = None


def open_url(url: str) -> OpenNI2Source:
    u = parse_source_url(url, "openni2")
    # validate before touching the driver: OpenNI2 cannot be shut down cleanly once initialised
    u.check_only("lib", "width", "height", "fps", "fx", "fy", "cx", "cy")
    lib = u.take("lib")
    width = u.take("width", int)
    height = u.take("height", int)
    fps = u.take("fps", int)
    src = OpenNI2Source(u.body, lib=lib, width=width, height=height, fps=fps, url=u)
    try:
        u.finish()
    except SourceError:
        src.close()
        raise
    return src
