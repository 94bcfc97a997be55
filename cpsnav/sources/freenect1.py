"""``freenect://`` depth source: Kinect v1 through libfreenect's sync API (ctypes binding).

URL: ``freenect://INDEX[?mode=11bit|mm]`` (INDEX defaults to 0).

- ``mode=11bit`` (default): raw 11-bit disparity, converted with
  :func:`cpsnav.depthconv.kinect_raw_to_m` (2047 and out-of-fit values = no data).
- ``mode=mm``: libfreenect's ``DEPTH_MM`` (per-device calibrated millimetres, 0 = no data).
  Debian's fakenect 0.5.3 supports 11-bit only.

The binding is a small ctypes wrapper over ``libfreenect_sync.so`` (Debian ``libfreenect-dev``
or ``libfreenect0.5``), so no compiled Python module is needed. The library's buffer is copied
before the next call. Frames are 640x480 at 30 Hz. ``DepthFrame.stamp_s`` and ``host_stamp_s``
are the host wall clock at receipt; the device's 32-bit timestamp counter is kept in
:attr:`FreenectSource.device_timestamp`. A missing device is a :class:`SourceUnavailable` error.

For the hardware-free path, run under libfreenect's replay library::

    LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/fakenect FAKENECT_PATH=DUMP_DIR cpsnav frames freenect://0

The library is loaded with RTLD_LAZY because Debian's fakenect lacks
``freenect_camera_to_world``, which ``libfreenect_sync`` imports but depth grabbing never calls.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import tempfile
import threading
import time

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.depthconv import kinect_raw_to_m, mm_to_m
from cpsnav.errors import SourceError, SourceUnavailable
from cpsnav.sources._common import BaseSource, intrinsics_overrides, missing_library, parse_source_url

__all__ = ["FreenectSource", "open_url", "load_sync_library", "DEPTH_FORMATS", "WIDTH", "HEIGHT"]

WIDTH, HEIGHT = 640, 480
# libfreenect.h freenect_depth_format
DEPTH_FORMATS = {"11bit": 0, "mm": 5}
_LIB_NAMES = ("libfreenect_sync.so.0.5", "libfreenect_sync.so.0", "libfreenect_sync.so")

_lib = None
_lib_lock = threading.Lock()


def load_sync_library(names: tuple[str, ...] = _LIB_NAMES):
    """Load libfreenect_sync with RTLD_LAZY | RTLD_GLOBAL (see module doc); cached."""
    global _lib
    with _lib_lock:
        if _lib is not None:
            return _lib
        errors = []
        candidates = list(names)
        found = ctypes.util.find_library("freenect_sync")
        if found:
            candidates.append(found)
        for name in candidates:
            try:
                lib = ctypes.CDLL(name, mode=os.RTLD_LAZY | os.RTLD_GLOBAL)
                break
            except OSError as exc:
                errors.append(str(exc))
        else:
            raise missing_library("freenect", "libfreenect's sync library (libfreenect_sync.so)",
                                  "the Debian package libfreenect-dev (or libfreenect0.5)")
        lib.freenect_sync_get_depth.argtypes = [ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_uint32),
                                                ctypes.c_int, ctypes.c_int]
        lib.freenect_sync_get_depth.restype = ctypes.c_int
        lib.freenect_sync_stop.argtypes = []
        lib.freenect_sync_stop.restype = None
        _lib = lib
        return lib


@contextlib.contextmanager
def _captured_stderr():
    """Redirect file descriptors 1 and 2 (what C libraries print to) to a temporary file; yields
    a function returning what was written. Restores both on exit."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # pragma: no cover
            pass
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # pragma: no cover - no fd 1/2
        yield lambda: ""
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            def said() -> str:
                tmp.seek(0)
                return tmp.read().decode("utf-8", "replace")
            yield said
        finally:
            for fd, old in zip((1, 2), saved):
                os.dup2(old, fd)
                os.close(old)


class FreenectSource(BaseSource):
    """Kinect v1 depth via ``freenect_sync_get_depth``. ``lib`` may be injected for tests."""

    name = "freenect source"

    def __init__(self, index: int = 0, mode: str = "11bit", *, intrinsics: Intrinsics | None = None,
                 lib=None, clock=time.time) -> None:
        super().__init__()
        if mode not in DEPTH_FORMATS:
            raise SourceError(f"freenect mode {mode!r}: use {' or '.join(DEPTH_FORMATS)}")
        self.index = index
        self.mode = mode
        self._fmt = DEPTH_FORMATS[mode]
        self._lib = lib if lib is not None else load_sync_library()
        self._clock = clock
        self.intrinsics = intrinsics or Intrinsics.kinect_v1()
        self.device_timestamp: int | None = None
        self._started = False
        # Fail now, not on the first read, when there is no device. libfreenect prints its own
        # diagnostics to fd 2 while opening; capture them so the error stays one line.
        with _captured_stderr() as said:
            try:
                self._first: DepthFrame | None = self._grab()
            except SourceUnavailable as exc:
                text = " ".join(said().split())
                raise SourceUnavailable(f"{exc} — libfreenect: {text[:160]}" if text else str(exc)) from None

    def _grab(self) -> DepthFrame:
        buf = ctypes.c_void_p()
        ts = ctypes.c_uint32()
        rc = self._lib.freenect_sync_get_depth(ctypes.byref(buf), ctypes.byref(ts), self.index, self._fmt)
        if rc != 0 or not buf.value:
            if not self._started:
                raise SourceUnavailable(f"freenect://{self.index}: no Kinect v1 at index {self.index} "
                                        f"(libfreenect could not open it)")
            raise SourceError(f"freenect://{self.index}: lost the Kinect (freenect_sync_get_depth failed)")
        self._started = True
        host = self._clock()
        view = np.ctypeslib.as_array(ctypes.cast(buf, ctypes.POINTER(ctypes.c_uint16)), shape=(HEIGHT, WIDTH))
        raw = view.copy()  # the sync library reuses its buffer on the next call
        self.device_timestamp = int(ts.value)
        depth = kinect_raw_to_m(raw) if self.mode == "11bit" else mm_to_m(raw)
        return DepthFrame(stamp_s=host, depth_m=depth, intrinsics=self.intrinsics, seq=self._next_seq(),
                          host_stamp_s=host)

    def _read(self) -> DepthFrame | None:
        if self._first is not None:
            f, self._first = self._first, None
            return f
        return self._grab()

    def _close(self) -> None:
        if self._started:
            self._lib.freenect_sync_stop()


def open_url(url: str) -> FreenectSource:
    u = parse_source_url(url, "freenect")
    body = u.body.strip("/") or "0"
    try:
        index = int(body)
    except ValueError:
        raise SourceError(f"{url!r}: device index {body!r} is not an integer (freenect://0)") from None
    if index < 0:
        raise SourceError(f"{url!r}: device index must be >= 0")
    mode = u.take("mode", str, "11bit", choices=tuple(DEPTH_FORMATS))
    intr = intrinsics_overrides(u, Intrinsics.kinect_v1())
    u.finish()
    return FreenectSource(index, mode, intrinsics=intr)
