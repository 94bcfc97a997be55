"""``freenect2://`` depth source: Kinect v2 through pylibfreenect2 (libfreenect2).

URL: ``freenect2://[SERIAL][?pipeline=cpu|opengl|opencl|cuda&timeout_ms=1000]``

Frames are 512x424 float32 millimetres at 30 Hz; non-positive, NaN and infinite values are no
data. libfreenect2's default depth clip is 0.5-4.5 m. Intrinsics come from the device's
``getIrCameraParams()``. ``stamp_s`` is the device timestamp (libfreenect2: 0.1 ms units),
``host_stamp_s`` the host wall clock at receipt.

Requirements (not packaged for Debian): build libfreenect2 from source
(github.com/OpenKinect/libfreenect2, USB 3.0 needed), then
``LIBFREENECT2_INSTALL_PREFIX=/usr/local pip install pylibfreenect2``.
"""

from __future__ import annotations

import time

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import SourceError, SourceTimeout, SourceUnavailable
from cpsnav.sources._common import BaseSource, missing_library, parse_source_url

__all__ = ["Freenect2Source", "open_url", "depth_mm_to_m", "WIDTH", "HEIGHT", "PIPELINES"]

WIDTH, HEIGHT = 512, 424
PIPELINES = {"cpu": "CpuPacketPipeline", "opengl": "OpenGLPacketPipeline",
             "opencl": "OpenCLPacketPipeline", "cuda": "CudaPacketPipeline"}
TIMESTAMP_UNIT_S = 1e-4  # libfreenect2 Frame::timestamp: 0.1 ms


def depth_mm_to_m(mm: np.ndarray) -> np.ndarray:
    """libfreenect2 float millimetres -> float32 metres; <= 0, NaN and +-Inf -> NaN."""
    mm = np.asarray(mm, dtype=np.float32)
    out = mm * np.float32(0.001)
    with np.errstate(invalid="ignore"):
        out[~(np.isfinite(mm) & (mm > 0))] = np.nan
    return out


def _import():
    try:
        import pylibfreenect2  # noqa: F401
    except ImportError:
        raise missing_library("freenect2", "the Python package 'pylibfreenect2' and libfreenect2",
                              "libfreenect2 from source, then 'pip install pylibfreenect2' (see docs/depth-sources.md)") from None
    return pylibfreenect2


def _msg(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:160] if text else type(exc).__name__


class Freenect2Source(BaseSource):
    name = "freenect2 source"

    def __init__(self, serial: str = "", *, pipeline: str = "cpu", timeout_ms: int = 1000, module=None) -> None:
        super().__init__()
        if pipeline not in PIPELINES:
            raise SourceError(f"freenect2 pipeline {pipeline!r}: use {'|'.join(PIPELINES)}")
        m = module if module is not None else _import()
        self.label = f"freenect2://{serial}"
        self.timeout_ms = int(timeout_ms)
        self._device = self._listener = None
        try:
            pipe = getattr(m, PIPELINES[pipeline])()
        except Exception as exc:  # pipeline not compiled into this libfreenect2
            raise SourceUnavailable(f"{self.label}: pipeline {pipeline!r} unavailable ({_msg(exc)})") from None
        self._fn = m.Freenect2()
        if self._fn.enumerateDevices() <= 0:
            raise SourceUnavailable(f"{self.label}: no Kinect v2 connected")
        if not serial:
            serial = self._fn.getDefaultDeviceSerialNumber()
        serial_b = serial.encode() if isinstance(serial, str) else serial
        try:
            self._device = self._fn.openDevice(serial_b, pipeline=pipe)
        except Exception as exc:
            raise SourceUnavailable(f"{self.label}: cannot open Kinect v2 ({_msg(exc)})") from None
        if self._device is None:
            raise SourceUnavailable(f"{self.label}: cannot open Kinect v2 {serial!r}")
        try:
            self._listener = m.SyncMultiFrameListener(m.FrameType.Depth)
            self._device.setIrAndDepthFrameListener(self._listener)
            self._device.startStreams(rgb=False, depth=True)
            p = self._device.getIrCameraParams()
            self.intrinsics = Intrinsics(float(p.fx), float(p.fy), float(p.cx), float(p.cy), WIDTH, HEIGHT)
        except BaseException:
            self._close()
            raise

    def _read(self) -> DepthFrame | None:
        try:
            frames = self._listener.waitForNewFrame(self.timeout_ms)
        except Exception as exc:
            raise SourceError(f"{self.label}: no frame ({_msg(exc)})") from None
        if not frames:
            raise SourceTimeout(f"{self.label}: no depth frame within {self.timeout_ms} ms")
        try:
            f = frames["depth"]
            mm = np.array(f.asarray(np.float32), dtype=np.float32, copy=True).reshape(HEIGHT, WIDTH)
            stamp = int(f.timestamp) * TIMESTAMP_UNIT_S
        finally:
            self._listener.release(frames)
        host = time.time()
        return DepthFrame(stamp_s=stamp, depth_m=depth_mm_to_m(mm), intrinsics=self.intrinsics,
                          seq=self._next_seq(), host_stamp_s=host)

    def _close(self) -> None:
        dev, self._device = self._device, None
        if dev is not None:
            for step in (dev.stop, dev.close):
                try:
                    step()
                except Exception:
                    pass


def open_url(url: str) -> Freenect2Source:
    u = parse_source_url(url, "freenect2")
    pipeline = u.take("pipeline", str, "cpu", choices=tuple(PIPELINES))
    timeout_ms = u.take("timeout_ms", int, 1000)
    u.finish()
    return Freenect2Source(u.body.strip("/"), pipeline=pipeline, timeout_ms=timeout_ms)
