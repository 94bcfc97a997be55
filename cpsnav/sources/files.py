"""``file:`` depth source: 16-bit PNG / PGM images from a path, a directory or a glob.

URL forms (a bare path without a scheme routes here too)::

    /data/depth/0001.png                 one image
    file:/data/depth?fps=30              every .png/.pgm in the directory, sorted by name
    file:/data/depth/*.png?tum=1         a glob (``*`` and ``[..]``; ``?`` starts the options)

Options: ``scale=MM_PER_UNIT`` (default 1: values are millimetres, 0 = no data),
``tum=1`` (TUM RGB-D: 5000 units per metre, i.e. scale=0.2), ``fps=HZ`` (stamps are
``seq / fps``; default 30), ``fx= fy= cx= cy=`` (pixels; default the Kinect v1 intrinsics of
:meth:`Intrinsics.kinect_v1`, rescaled to the image size), ``loop=1`` (restart at the end, for
ever), ``rate=realtime`` (deliver at ``fps`` like a camera; default ``max``).

The unit cannot be guessed reliably from the pixel values, so it is never guessed: a TUM PNG read
without ``tum=1`` comes out 5x too far.
"""

from __future__ import annotations

import glob
import os
import time
import zlib
from pathlib import Path

import numpy as np

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.depthconv import mm_to_m, tum_to_m
from cpsnav.errors import SourceError
from cpsnav.sources._common import BaseSource, intrinsics_overrides, parse_source_url, scaled_intrinsics

__all__ = ["FileSource", "open_url", "read_depth_image", "IMAGE_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".pgm")


#: largest image side and pixel count accepted (depth cameras: at most 1280x1024)
MAX_IMAGE_SIDE = 16384
MAX_IMAGE_PIXELS = 1 << 25
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _check_size(p: Path, w: int, h: int) -> None:
    if not (0 < w <= MAX_IMAGE_SIDE and 0 < h <= MAX_IMAGE_SIDE and w * h <= MAX_IMAGE_PIXELS):
        raise SourceError(f"{p}: image header claims {w}x{h} pixels; at most {MAX_IMAGE_SIDE} a side and "
                          f"{MAX_IMAGE_PIXELS} pixels are read")


def _check_png(p: Path, b: memoryview) -> None:
    """Walk the chunks (length, type, data, CRC) up to IEND before libpng sees the file: a
    truncated or garbled PNG is one clear error here instead of a ``libpng error`` line on
    stderr, and an absurd IHDR size is refused before anything is allocated."""
    o, n, first = 8, len(b), True
    while True:
        if o + 12 > n:
            raise SourceError(f"{p}: not a readable PNG/PGM image (PNG cut short at byte {o} of {n}: no IEND chunk)")
        length = int.from_bytes(b[o:o + 4], "big")
        ctype = bytes(b[o + 4:o + 8])
        end = o + 8 + length
        if length > n or end + 4 > n:
            raise SourceError(f"{p}: not a readable PNG/PGM image (PNG cut short: chunk "
                              f"{ctype.decode('latin-1')!r} at byte {o} runs past the end of the file)")
        if zlib.crc32(b[o + 4:end]) != int.from_bytes(b[end:end + 4], "big"):
            raise SourceError(f"{p}: not a readable PNG/PGM image (chunk {ctype.decode('latin-1')!r} at byte {o} "
                              f"fails its CRC)")
        if first:
            if ctype != b"IHDR" or length != 13:
                raise SourceError(f"{p}: not a readable PNG/PGM image (no IHDR chunk first)")
            _check_size(p, int.from_bytes(b[o + 8:o + 12], "big"), int.from_bytes(b[o + 12:o + 16], "big"))
            first = False
        if ctype == b"IEND":
            return
        o = end + 4


def _check_pgm(p: Path, b: memoryview) -> None:
    """Binary PGM (P5) header: width, height, maxval (comments allowed); size and data length."""
    head = bytes(b[:512])
    fields: list[bytes] = []
    i = 2
    while len(fields) < 3 and i < len(head):
        c = head[i:i + 1]
        if c == b"#":
            j = head.find(b"\n", i)
            i = len(head) if j < 0 else j + 1
        elif c.isspace():
            i += 1
        else:
            j = i
            while j < len(head) and not head[j:j + 1].isspace() and head[j:j + 1] != b"#":
                j += 1
            fields.append(head[i:j])
            i = j
    if len(fields) < 3 or not all(f.isdigit() for f in fields) or i >= len(head):
        raise SourceError(f"{p}: not a readable PNG/PGM image (PGM header damaged: expected width, height and maxval)")
    w, h, maxval = (int(f) for f in fields)
    _check_size(p, w, h)
    need = i + 1 + w * h * (2 if maxval > 255 else 1)
    if len(b) < need:
        raise SourceError(f"{p}: not a readable PNG/PGM image (PGM cut short: {len(b)} of {need} bytes)")


def read_depth_image(path: str | os.PathLike) -> np.ndarray:
    """Read a single-channel 16-bit PNG/PGM as uint16 [H, W]; SourceError on anything else."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise SourceError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    try:
        data = np.fromfile(p, np.uint8)
    except OSError as exc:
        raise SourceError(f"{p}: cannot read ({exc.strerror or exc})") from None
    mv = memoryview(data)
    if mv[:8] == _PNG_MAGIC:
        _check_png(p, mv)
    elif mv[:2] == b"P5":
        _check_pgm(p, mv)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except cv2.error:  # whatever OpenCV still refuses (its own pixel limit, ...)
        img = None
    if img is None:
        raise SourceError(f"{p}: not a readable PNG/PGM image")
    if img.ndim != 2 or img.dtype != np.uint16:
        kind = f"{img.dtype}" + ("" if img.ndim == 2 else f" with {img.shape[2]} channels")
        raise SourceError(f"{p}: not a 16-bit single-channel depth image ({kind})")
    return img


def _expand(spec: str) -> list[Path]:
    spec = os.path.expanduser(spec)
    if any(c in spec for c in "*["):
        paths = sorted(Path(p) for p in glob.glob(spec))
        paths = [p for p in paths if p.is_file()]
        if not paths:
            raise SourceError(f"{spec}: glob matches no files")
        return paths
    p = Path(spec)
    if p.is_dir():
        paths = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.is_file())
        if not paths:
            raise SourceError(f"{p}: directory holds no .png/.pgm images")
        return paths
    if not p.exists():
        raise SourceError(f"{p}: no such file or directory")
    return [p]


class FileSource(BaseSource):
    """Depth frames from a list of image files, converted with a fixed unit scale."""

    name = "file source"

    def __init__(self, paths: list[Path], *, mm_per_unit: float = 1.0, fps: float = 30.0,
                 intrinsics: Intrinsics | None = None, loop: bool = False, realtime: bool = False) -> None:
        super().__init__()
        if mm_per_unit <= 0:
            raise SourceError(f"file source: scale must be > 0 (got {mm_per_unit})")
        if fps <= 0:
            raise SourceError(f"file source: fps must be > 0 (got {fps})")
        self.paths = list(paths)
        self.mm_per_unit = float(mm_per_unit)
        self.fps = float(fps)
        self.loop = loop
        self._base = intrinsics or Intrinsics.kinect_v1()
        self._fixed = intrinsics is not None
        self._i = 0
        self.realtime = realtime
        self._t0: float | None = None

    def _convert(self, raw: np.ndarray) -> np.ndarray:
        if self.mm_per_unit == 1.0:
            return mm_to_m(raw)
        return tum_to_m(raw, 1000.0 / self.mm_per_unit)

    def _read(self) -> DepthFrame | None:
        if self._i >= len(self.paths):
            if not self.loop:
                return None
            self._i = 0
        path = self.paths[self._i]
        self._i += 1
        raw = read_depth_image(path)
        h, w = raw.shape
        intr = self._base if self._fixed and (self._base.width, self._base.height) == (w, h) \
            else scaled_intrinsics(self._base, w, h)
        seq = self._next_seq()
        if self.realtime:
            now = time.monotonic()
            if self._t0 is None:
                self._t0 = now
            due = self._t0 + seq / self.fps
            if due > now:
                time.sleep(due - now)
        # whole nanoseconds, so a bag round trip (ns stamps) returns the identical float
        return DepthFrame(stamp_s=round(seq * 1e9 / self.fps) / 1e9, depth_m=self._convert(raw), intrinsics=intr, seq=seq)

    def _close(self) -> None:
        pass


def open_url(url: str) -> FileSource:
    u = parse_source_url(url, "file")
    if not u.body:
        raise SourceError(f"{url!r}: no path given")
    tum = u.take("tum", str, "0", choices=("0", "1"))
    scale = u.take("scale", float)
    if tum == "1" and scale is not None:
        raise SourceError(f"{url!r}: give either tum=1 or scale=, not both")
    mm_per_unit = 0.2 if tum == "1" else (1.0 if scale is None else scale)
    fps = u.take("fps", float, 30.0)
    loop = u.take("loop", str, "0", choices=("0", "1")) == "1"
    realtime = u.take("rate", str, "max", choices=("max", "realtime")) == "realtime"
    paths = _expand(u.body)
    # Intrinsics: defaults rescaled to the first image's size, then fx/fy/cx/cy overrides.
    first = read_depth_image(paths[0])
    h, w = first.shape
    base = scaled_intrinsics(Intrinsics.kinect_v1(), w, h)
    intr = intrinsics_overrides(u, base)
    u.finish()
    return FileSource(paths, mm_per_unit=mm_per_unit, fps=fps, intrinsics=intr, loop=loop, realtime=realtime)
