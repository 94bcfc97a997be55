"""Kinect v1 through libfreenect's fakenect replay, OpenNI2's Dummy device, and Kinect v2 with a
stand-in pylibfreenect2 module. The hardware paths run in subprocesses: fakenect is selected with
LD_LIBRARY_PATH at process start, and OpenNI2 is loaded once per process."""

from __future__ import annotations

import ctypes
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from cpsnav.depthconv import kinect_raw_to_m
from cpsnav.errors import SourceError, SourceUnavailable

FAKENECT_DIR = Path("/usr/lib/x86_64-linux-gnu/fakenect")
OPENNI2_LIB = Path("/usr/lib/x86_64-linux-gnu/libOpenNI2.so.0")
OPENNI2_DUMMY = Path("/usr/lib/x86_64-linux-gnu/OpenNI2/Drivers/libDummyDevice.so.0")

needs_fakenect = pytest.mark.skipif(not (FAKENECT_DIR / "libfreenect.so.0.5").exists(),
                                    reason="fakenect not installed (Debian libfreenect0.5 / libfreenect-dev)")
needs_openni2 = pytest.mark.skipif(not (OPENNI2_LIB.exists() and OPENNI2_DUMMY.exists()),
                                   reason="OpenNI2 not installed (Debian libopenni2-0)")


def _openni_module_available() -> bool:
    try:
        import openni  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------------------ Kinect v1
@needs_fakenect
def test_fakenect_replay_frames_are_the_dumped_frames(fakenect_dump, cli, tmp_path):
    dump, raws = fakenect_dump
    script = (
        "import json, numpy as np\n"
        "from cpsnav.depth import open_source\n"
        "with open_source('freenect://0') as s:\n"
        "    for i in range(4):\n"
        "        f = s.read()\n"
        f"        np.save(r'{tmp_path}/f%d.npy' % i, f.depth_m)\n"
        "        print(json.dumps([f.seq, f.stamp_s, s.device_timestamp, list(f.depth_m.shape)]))\n"
    )
    import os
    import subprocess

    env = dict(os.environ, LD_LIBRARY_PATH=str(FAKENECT_DIR), FAKENECT_PATH=str(dump))
    r = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert [row[0] for row in rows] == [0, 1, 2, 3]
    assert [row[2] for row in rows] == [2000000, 4000000, 6000000, 8000000]  # device stamps as dumped
    assert all(row[3] == [480, 640] for row in rows)
    assert rows[0][1] > 1e9 and all(b[1] > a[1] for a, b in zip(rows, rows[1:]))  # host wall clock
    for i in range(4):
        got = np.load(tmp_path / f"f{i}.npy")
        assert np.array_equal(got, kinect_raw_to_m(raws[i]), equal_nan=True)


@needs_fakenect
def test_fakenect_through_the_frames_cli(fakenect_dump, cli):
    dump, raws = fakenect_dump
    r = cli("frames", "freenect://0?mode=11bit", "--count", "3",
            env={"LD_LIBRARY_PATH": str(FAKENECT_DIR), "FAKENECT_PATH": str(dump)})
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    want = kinect_raw_to_m(raws[0])
    assert rows[0]["valid_fraction"] == pytest.approx(np.isfinite(want).mean(), abs=1e-6)
    assert rows[0]["median_m"] == pytest.approx(float(np.nanmedian(want)), abs=1e-4)
    assert [row["seq"] for row in rows] == [0, 1, 2]


@needs_fakenect
def test_missing_kinect_is_an_error_not_none(cli, tmp_path):
    empty = tmp_path / "nodump"
    # fakenect with a dump that has no frames: libfreenect cannot open the device
    r = cli("frames", "freenect://3", env={"LD_LIBRARY_PATH": str(FAKENECT_DIR), "FAKENECT_PATH": str(empty)})
    assert r.returncode == 1
    assert "Traceback" not in r.stderr


class _FakeSync:
    """A stand-in for libfreenect_sync: one static buffer it rewrites on every call."""

    def __init__(self, frames, fail_after=None):
        self.buf = (ctypes.c_uint16 * (640 * 480))()
        self.frames, self.i, self.fail_after, self.stopped = frames, 0, fail_after, 0

    def freenect_sync_get_depth(self, pbuf, pts, index, fmt):
        if index != 0 or (self.fail_after is not None and self.i >= self.fail_after):
            return -1
        arr = np.ctypeslib.as_array(self.buf)
        arr[:] = self.frames[self.i % len(self.frames)].reshape(-1)
        ctypes.cast(pbuf, ctypes.POINTER(ctypes.c_void_p))[0] = ctypes.addressof(self.buf)
        ctypes.cast(pts, ctypes.POINTER(ctypes.c_uint32))[0] = 1000 * self.i
        self.i += 1
        return 0

    def freenect_sync_stop(self):
        self.stopped += 1


def test_freenect_copies_the_library_buffer_and_reports_failures():
    from cpsnav.sources.freenect1 import FreenectSource

    a = np.full((480, 640), 700, np.uint16)
    b = np.full((480, 640), 2047, np.uint16)
    lib = _FakeSync([a, b], fail_after=3)
    src = FreenectSource(0, "11bit", lib=lib, clock=lambda: 5.0)
    f0, f1 = src.read(), src.read()  # f0 must survive the library rewriting its buffer
    assert np.array_equal(f0.depth_m, kinect_raw_to_m(a)) and np.isnan(f1.depth_m).all()
    assert (f0.seq, f1.seq, f0.stamp_s, src.device_timestamp) == (0, 1, 5.0, 1000)
    src.read()
    with pytest.raises(SourceError, match="lost the Kinect"):
        src.read()
    src.close()
    assert lib.stopped == 1
    mm = FreenectSource(0, "mm", lib=_FakeSync([np.full((480, 640), 1234, np.uint16)])).read()
    assert mm.depth_m[0, 0] == np.float32(1234) * np.float32(0.001)
    with pytest.raises(SourceUnavailable, match="no Kinect v1 at index 1"):
        FreenectSource(1, lib=_FakeSync([a]))


def test_freenect_url_errors():
    from cpsnav.depth import open_source

    for url, needle in (("freenect://x", "not an integer"), ("freenect://0?mode=10bit", "mode"),
                        ("freenect://-1", "index")):
        with pytest.raises(SourceError, match=needle):
            open_source(url)


# ------------------------------------------------------------------------------ OpenNI2
@needs_openni2
@pytest.mark.skipif(not _openni_module_available(), reason="PyPI 'openni' not installed (cpsnav[openni])")
def test_openni2_dummy_device(cli):
    r = cli("frames", "openni2://Dummy", "--count", "4")
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert [(row["width"], row["height"]) for row in rows] == [(320, 240)] * 4
    assert [row["seq"] for row in rows] == [0, 1, 2, 3]
    stamps = [row["stamp_s"] for row in rows]
    # device clock: increasing, ~33 ms apart (the Dummy driver's thread can lag under CPU load)
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert all(0.02 < g < 0.5 for g in gaps) and min(gaps) < 0.05, gaps
    assert all(row["min_m"] is None or 0 < row["min_m"] <= 2.0 for row in rows)


@needs_openni2
@pytest.mark.skipif(not _openni_module_available(), reason="PyPI 'openni' not installed (cpsnav[openni])")
@pytest.mark.parametrize("url, needle", [
    ("openni2://", "no OpenNI2 device"),
    ("openni2://Dummy?width=640", "no DEPTH_1_MM mode 640x480@30"),
    ("openni2://Dummy?bogus=1", "unknown option"),
    ("openni2:///missing.oni", "no such .oni"),
    ("openni2://?lib=/nonexistent", "libOpenNI2"),
])
def test_openni2_errors_are_one_line(cli, url, needle):
    r = cli("frames", url)
    assert r.returncode == 1, r.stdout
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_openni2_missing_module_names_what_to_install(monkeypatch):
    from cpsnav.sources import openni2

    monkeypatch.setitem(sys.modules, "openni", None)
    with pytest.raises(SourceUnavailable, match="pip install openni"):
        openni2._import_openni()


# ------------------------------------------------------------------------------ Kinect v2
def _fake_pylibfreenect2(n_devices=1, frames=(), open_ok=True):
    m = types.ModuleType("pylibfreenect2")
    log = []

    class Frame:
        def __init__(self, arr, ts):
            self.arr, self.timestamp = arr, ts

        def asarray(self, dtype=None):
            return self.arr

    class Listener:
        def __init__(self, types_):
            self.queue = list(frames)

        def waitForNewFrame(self, ms=None):
            if not self.queue:
                raise RuntimeError("timeout")
            arr, ts = self.queue.pop(0)
            return {"depth": Frame(arr, ts)}

        def release(self, frames_):
            log.append("release")

    class Params:
        fx, fy, cx, cy = 365.456, 365.456, 254.878, 205.395

    class Device:
        def setIrAndDepthFrameListener(self, listener):
            log.append("listener")

        def startStreams(self, rgb, depth):
            log.append(("start", rgb, depth))

        def getIrCameraParams(self):
            return Params()

        def stop(self):
            log.append("stop")

        def close(self):
            log.append("close")

    class Freenect2:
        def enumerateDevices(self):
            return n_devices

        def getDefaultDeviceSerialNumber(self):
            return b"0123"

        def openDevice(self, serial, pipeline=None):
            log.append(("open", serial, type(pipeline).__name__))
            return Device() if open_ok else None

    m.Freenect2, m.SyncMultiFrameListener = Freenect2, Listener
    m.FrameType = types.SimpleNamespace(Ir=1, Color=2, Depth=4)
    for name in ("CpuPacketPipeline", "OpenGLPacketPipeline", "OpenCLPacketPipeline", "CudaPacketPipeline"):
        setattr(m, name, type(name, (), {}))
    m.log = log
    return m


def test_freenect2_with_stand_in_module(monkeypatch):
    from cpsnav.depth import Intrinsics, open_source
    from cpsnav.sources.freenect2 import depth_mm_to_m

    mm = np.full((424, 512), 1500.0, np.float32)
    mm[0, :4] = [0.0, -3.0, np.nan, np.inf]
    m = _fake_pylibfreenect2(frames=[(mm, 12345)])
    monkeypatch.setitem(sys.modules, "pylibfreenect2", m)
    with open_source("freenect2://?pipeline=opengl") as src:
        f = src.read()
        assert f.intrinsics == Intrinsics(365.456, 365.456, 254.878, 205.395, 512, 424)
        assert f.stamp_s == pytest.approx(1.2345) and f.seq == 0
        assert np.isnan(f.depth_m[0, :4]).all() and f.depth_m[1, 1] == pytest.approx(1.5)
        assert np.array_equal(f.depth_m, depth_mm_to_m(mm), equal_nan=True)
        with pytest.raises(SourceError, match="no frame"):
            src.read()
    assert ("open", b"0123", "OpenGLPacketPipeline") in m.log and ("start", False, True) in m.log
    assert m.log.count("release") == 1 and m.log[-2:] == ["stop", "close"]


def test_freenect2_errors(monkeypatch):
    from cpsnav.depth import open_source

    monkeypatch.setitem(sys.modules, "pylibfreenect2", _fake_pylibfreenect2(n_devices=0))
    with pytest.raises(SourceUnavailable, match="no Kinect v2"):
        open_source("freenect2://")
    monkeypatch.setitem(sys.modules, "pylibfreenect2", _fake_pylibfreenect2(open_ok=False))
    with pytest.raises(SourceUnavailable, match="cannot open"):
        open_source("freenect2://XYZ")
    with pytest.raises(SourceError, match="pipeline"):
        open_source("freenect2://?pipeline=vulkan")
    monkeypatch.setitem(sys.modules, "pylibfreenect2", None)
    with pytest.raises(SourceUnavailable, match="pylibfreenect2") as ei:
        open_source("freenect2://")
    assert "\n" not in str(ei.value)


def test_freenect2_no_frame_in_time_is_a_timeout_error(monkeypatch):
    from cpsnav.depth import open_source
    from cpsnav.errors import SourceTimeout

    m = _fake_pylibfreenect2()
    m.SyncMultiFrameListener.waitForNewFrame = lambda self, ms=None: {}  # nothing within timeout_ms
    monkeypatch.setitem(sys.modules, "pylibfreenect2", m)
    with open_source("freenect2://?timeout_ms=50") as src:
        with pytest.raises(TimeoutError, match="within 50 ms") as ei:
            src.read()
    assert isinstance(ei.value, SourceTimeout)
