"""Shared pieces of the depth backends: URL option parsing and a base class with the
context-manager / iteration plumbing every :class:`cpsnav.depth.DepthSource` needs."""

from __future__ import annotations

import math
from typing import Callable, Iterator, Mapping
from urllib.parse import parse_qsl, unquote

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import SourceError, SourceUnavailable

__all__ = ["SourceURL", "parse_source_url", "BaseSource", "missing_library", "scaled_intrinsics",
           "intrinsics_overrides"]


class SourceURL:
    """A depth URL split into scheme, body (netloc/path after ``scheme:`` or ``scheme://``)
    and query options. Options are consumed with :meth:`take`; :meth:`finish` rejects any
    option that no backend code asked for, so a typo is an error rather than silently ignored."""

    def __init__(self, url: str, scheme: str, body: str, options: dict[str, str]) -> None:
        self.url = url
        self.scheme = scheme
        self.body = body
        self._options = dict(options)

    def take(self, name: str, conv: Callable[[str], object] = str, default: object = None,
             choices: tuple[str, ...] | None = None):
        if name not in self._options:
            return default
        text = self._options.pop(name)
        if choices is not None and text not in choices:
            raise SourceError(f"{self.url!r}: option {name}={text!r} must be one of {'|'.join(choices)}")
        try:
            value = conv(text)
        except (TypeError, ValueError):
            raise SourceError(f"{self.url!r}: option {name}={text!r} is not a valid {getattr(conv, '__name__', 'value')}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise SourceError(f"{self.url!r}: option {name}={text!r} must be finite")
        return value

    def check_only(self, *allowed: str) -> None:
        """Reject unknown options early (before opening a device), without consuming any."""
        unknown = set(self._options) - set(allowed)
        if unknown:
            raise SourceError(f"{self.url!r}: unknown option(s) {', '.join(sorted(unknown))}")

    def finish(self) -> None:
        if self._options:
            raise SourceError(f"{self.url!r}: unknown option(s) {', '.join(sorted(self._options))}")


def parse_source_url(url: str, scheme: str) -> SourceURL:
    """Split ``scheme://body?k=v&...`` or ``scheme:body?...`` (or a bare path for ``file``)."""
    rest = url
    head, sep, tail = url.partition(":")
    if sep and head.lower() == scheme:
        rest = tail
        if rest.startswith("//"):
            rest = rest[2:]
    body, _, query = rest.partition("?")
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query))
    except ValueError:
        raise SourceError(f"{url!r}: malformed options {query!r} (expected key=value&key=value)") from None
    options: dict[str, str] = {}
    for key, value in pairs:
        if key in options:
            raise SourceError(f"{url!r}: option {key!r} given twice")
        options[key] = value
    return SourceURL(url, scheme, unquote(body), options)


def missing_library(scheme: str, what: str, install: str) -> SourceUnavailable:
    """The one-line error for a backend whose optional library is not installed."""
    return SourceUnavailable(f"depth scheme {scheme!r} needs {what}; install {install}")


def scaled_intrinsics(base: Intrinsics, width: int, height: int) -> Intrinsics:
    """``base`` rescaled to an image of ``width`` x ``height`` (identity when sizes match)."""
    if (base.width, base.height) == (width, height):
        return base
    sx, sy = width / base.width, height / base.height
    return Intrinsics(base.fx * sx, base.fy * sy, base.cx * sx, base.cy * sy, width, height)


def intrinsics_overrides(u: SourceURL, base: Intrinsics) -> Intrinsics:
    """Apply ``fx= fy= cx= cy=`` URL options to ``base``."""
    vals = {k: u.take(k, float) for k in ("fx", "fy", "cx", "cy")}
    if all(v is None for v in vals.values()):
        return base
    for k, v in vals.items():
        if v is not None and (k in ("fx", "fy")) and v <= 0:
            raise SourceError(f"{u.url!r}: option {k} must be > 0")
    return Intrinsics(
        vals["fx"] if vals["fx"] is not None else base.fx,
        vals["fy"] if vals["fy"] is not None else (vals["fx"] if vals["fx"] is not None else base.fy),
        vals["cx"] if vals["cx"] is not None else base.cx,
        vals["cy"] if vals["cy"] is not None else base.cy,
        base.width, base.height,
    )


class BaseSource:
    """Context manager + iteration on top of ``_read()``; counts ``seq`` for subclasses.

    Subclasses implement ``_read() -> DepthFrame | None`` and ``_close()``. ``read()`` after
    ``close()`` raises :class:`SourceError`; ``close()`` is idempotent.
    """

    name = "depth source"

    def __init__(self) -> None:
        self._closed = False
        self._seq = 0

    def _next_seq(self) -> int:
        s = self._seq
        self._seq += 1
        return s

    def _read(self) -> DepthFrame | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _close(self) -> None:  # pragma: no cover - abstract
        pass

    def read(self) -> DepthFrame | None:
        if self._closed:
            raise SourceError(f"{self.name}: read() after close()")
        return self._read()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __iter__(self) -> Iterator[DepthFrame]:
        while True:
            frame = self.read()
            if frame is None:
                return
            yield frame

    def __del__(self) -> None:  # best effort; explicit close() is the contract
        try:
            if not getattr(self, "_closed", True):
                self.close()
        except Exception:
            pass

