"""The one validator of every cpsnav and hil file: safe YAML loading and type-driven dataclasses.

**Loading** (:func:`load_yaml_text`, :func:`load_yaml_file`): PyYAML's safe loader with

- YAML 1.2 numbers: ``1e-3`` is a float (YAML 1.1, which PyYAML implements, reads it as a string);
- duplicate keys refused (YAML says keys are unique; PyYAML silently keeps the last);
- nesting limited to :data:`MAX_DEPTH` levels (a 5000-deep file would exhaust Python's recursion);
- integers limited to :data:`MAX_INT_DIGITS` digits (a 400-digit number is no parameter; it would
  overflow every float conversion later);
- a path that is missing, a directory, unreadable, binary or not UTF-8 named as such.

**Building** (:func:`build`): a frozen dataclass from a mapping, driven by its field types
(``float``, ``int``, ``bool``, ``str``, ``tuple[float, ...]``, ``tuple[Spec, ...]``, nested
dataclasses, ``X | None`` and ``bool | Spec``) and the field metadata set with :func:`spec`
(range, choices, length, infinity allowed). Fields without a default are required. A class may
define ``_validate(self, prefix)`` for checks across fields.

Every problem is one :class:`cpsnav.errors.ConfigError` line, ``file: key.path: problem``, e.g.
``c.yaml: loop.stale_s: must be > 0, got -1`` or ``w.yaml: obstacles[2].box.lenght_m: unknown
key (expected one of: ...)``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Mapping

from cpsnav.errors import ConfigError

__all__ = ["spec", "build", "load_yaml_text", "load_yaml_file", "load_file", "fail", "describe",
           "MAX_DEPTH", "MAX_INT_DIGITS"]

MAX_DEPTH = 64          # nesting levels of a YAML document
MAX_INT_DIGITS = 30     # digits of a YAML integer


def spec(default: Any = dataclasses.MISSING, *, lo: float | None = None, hi: float | None = None,
         open_lo: bool = False, allow_inf: bool = False, choices: tuple | None = None, length: int | None = None,
         nonempty: bool = False, default_factory: Any = dataclasses.MISSING, internal: bool = False):
    """A dataclass field with validation rules: ``lo``/``hi`` bounds (``open_lo``: > instead of >=),
    ``allow_inf`` (+inf accepted: "no limit"), ``choices`` for strings, ``length`` for tuples,
    ``nonempty`` for strings; ``internal``: not a key of the file (set by the code)."""
    meta = {"lo": lo, "hi": hi, "open_lo": open_lo, "allow_inf": allow_inf, "choices": choices,
            "length": length, "nonempty": nonempty, "internal": internal}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def fail(path: str, problem: str) -> ConfigError:
    """A one-line ConfigError ``path: problem``."""
    return ConfigError(" ".join(f"{path}: {problem}".split()) if path else " ".join(problem.split()))


def describe(v: Any) -> str:
    r = repr(v)
    if len(r) > 40:
        r = r[:37] + "..."
    return f"{r} ({type(v).__name__})"


# ------------------------------------------------------------------------------- YAML
def _yaml():
    import yaml

    return yaml


_LOADER = None


def _loader():
    global _LOADER
    if _LOADER is not None:
        return _LOADER
    yaml = _yaml()
    from yaml.constructor import ConstructorError
    from yaml.composer import ComposerError

    class Loader(yaml.SafeLoader):
        """SafeLoader with YAML 1.2 floats, unique keys, a depth limit and an integer size limit."""

        def __init__(self, stream):
            super().__init__(stream)
            self._depth = 0

        def compose_node(self, parent, index):
            self._depth += 1
            try:
                if self._depth > MAX_DEPTH:
                    raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels",
                                        self.peek_event().start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

        def construct_mapping(self, node, deep=False):
            if isinstance(node, yaml.MappingNode):
                self.flatten_mapping(node)
                seen = set()
                for key_node, _ in node.value:
                    key = self.construct_object(key_node, deep=True)
                    try:
                        dup = key in seen
                    except TypeError:
                        continue  # unhashable key: the base constructor reports it
                    if dup:
                        raise ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
                    seen.add(key)
            return super().construct_mapping(node, deep=deep)

        def construct_yaml_int(self, node):
            digits = sum(ch.isdigit() for ch in str(node.value))
            if digits > MAX_INT_DIGITS:
                raise ConstructorError(None, None, f"integer with {digits} digits is too large",
                                       node.start_mark)
            return super().construct_yaml_int(node)

    Loader.add_constructor("tag:yaml.org,2002:int", Loader.construct_yaml_int)
    # YAML 1.2 floats such as 1e-3 and 5E+2 (no dot), which YAML 1.1 reads as strings
    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"""),
        list("-+0123456789"),
    )
    _LOADER = Loader
    return Loader


_QUOTED = re.compile(r'"(?:[^"\\\n]|\\.)*"|\'(?:[^\'\n]|\'\')*\'')


def _flow_depth(text: str) -> int:
    """The deepest ``[``/``{`` nesting outside quoted strings (PyYAML's scanner is quadratic in
    it, so a deep flow collection is refused before parsing)."""
    depth = best = 0
    for ch in _QUOTED.sub("", text):
        if ch in "[{":
            depth += 1
            if depth > best:
                best = depth
        elif ch in "]}":
            depth = max(0, depth - 1)
    return best


def load_yaml_text(text: str, label: str = "") -> Any:
    """Parse YAML text with the rules above; errors are one line ``label: invalid YAML ...``."""
    yaml = _yaml()
    if ("[" in text or "{" in text) and _flow_depth(text) > MAX_DEPTH:
        raise fail(label, f"invalid YAML: nested deeper than {MAX_DEPTH} levels")
    try:
        return yaml.load(text, Loader=_loader())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise fail(label, f"invalid YAML{where}: {problem}") from None
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise fail(label, f"invalid YAML: nested deeper than {MAX_DEPTH} levels") from None


def load_yaml_file(path: str | Path, what: str = "config") -> Any:
    """Read and parse a YAML file; a missing file, a directory, an unreadable or binary file is a
    one-line ConfigError naming the path. An empty file gives None."""
    p = Path(path)
    label = str(p)
    if p.is_dir():
        raise fail(label, f"is a directory, not a {what} file")
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise fail(label, f"{what} file not found") from None
    except OSError as exc:
        raise fail(label, f"cannot read {what} file: {exc.strerror or exc}") from None
    if b"\x00" in raw:
        raise fail(label, f"not a YAML text file (binary data)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise fail(label, "not a YAML text file (not UTF-8)") from None
    return load_yaml_text(text, label)


def load_file(path: str | Path, cls: type, *, what: str = "config", section: str | None = None):
    """Read ``path`` and build ``cls`` from it (or from its top-level ``section``)."""
    p = Path(path)
    data = load_yaml_file(p, what)
    if data is None:
        data = {}
    prefix = ""
    if section is not None:
        if not isinstance(data, Mapping) or section not in data:
            raise fail(str(p), f"missing top-level key {section!r}")
        data, prefix = data[section], f"{section}."
    try:
        return build(cls, data, prefix)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


# ------------------------------------------------------------------------------- building
_HINTS: dict[type, dict] = {}


def _hints(cls: type) -> dict:
    h = _HINTS.get(cls)
    if h is None:
        h = _HINTS[cls] = typing.get_type_hints(cls)
    return h


def _key(prefix: str, k: str) -> str:
    return f"{prefix}{k}"


def build(cls: type, data: Any, prefix: str = ""):
    """Build dataclass ``cls`` from ``data`` (a mapping, None = {}), validating every field by its
    type and metadata; error paths start with ``prefix`` (e.g. ``"loop."``)."""
    if data is None:
        data = {}
    if isinstance(data, cls):
        return data
    where = prefix.rstrip(".")
    if not isinstance(data, Mapping):
        raise fail(where, f"must be a mapping, got {describe(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls)
              if f.init and not f.name.startswith("_") and not f.metadata.get("internal")}
    hints = _hints(cls)
    kw = {}
    for k, v in data.items():
        if not isinstance(k, str):
            raise fail(where, f"keys must be strings, got {k!r}")
        f = fields.get(k)
        if f is None:
            raise fail(_key(prefix, k), f"unknown key (expected one of: {', '.join(sorted(fields))})")
        kw[k] = _value(hints[k], v, _key(prefix, k), f.metadata)
    for name, f in fields.items():
        if name not in kw and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise fail(_key(prefix, name), "missing required key")
    obj = cls(**kw)
    check = getattr(obj, "_validate", None)
    if check is not None:
        check(prefix)
    return obj


def _args(tp) -> tuple:
    return typing.get_args(tp)


def _is_union(tp) -> bool:
    return typing.get_origin(tp) is typing.Union or isinstance(tp, types.UnionType)


def _value(tp: Any, v: Any, key: str, meta: Mapping):
    if _is_union(tp):
        opts = [a for a in _args(tp) if a is not type(None)]
        if v is None and len(opts) < len(_args(tp)):
            return None
        if len(opts) == 1:
            return _value(opts[0], v, key, meta)
        for a in opts:  # bool | Spec: by the value's kind
            if a is bool and isinstance(v, bool):
                return v
            if dataclasses.is_dataclass(a) and isinstance(v, Mapping):
                return build(a, v, key + ".")
        names = " or ".join("true/false" if a is bool else ("a mapping" if dataclasses.is_dataclass(a) else a.__name__)
                            for a in opts)
        raise fail(key, f"must be {names}, got {describe(v)}")
    if dataclasses.is_dataclass(tp):
        return build(tp, v, key + ".")
    origin = typing.get_origin(tp)
    if origin is tuple or tp is tuple:
        args = _args(tp)
        elem = args[0] if args else float
        if not isinstance(v, (list, tuple)):
            raise fail(key, f"must be a list, got {describe(v)}")
        if meta.get("length") is not None and len(v) != meta["length"]:
            raise fail(key, f"must have {meta['length']} items, got {len(v)}")
        if dataclasses.is_dataclass(elem):
            return tuple(build(elem, x, f"{key}[{i}].") for i, x in enumerate(v))
        return tuple(_value(elem, x, f"{key}[{i}]", meta) for i, x in enumerate(v))
    if tp is bool:
        if not isinstance(v, bool):
            raise fail(key, f"must be true or false, got {describe(v)}")
        return v
    if tp is str:
        if not isinstance(v, str):
            raise fail(key, f"must be a string, got {describe(v)}")
        if meta.get("nonempty") and not v.strip():
            raise fail(key, "must be a non-empty string")
        ch = meta.get("choices")
        if ch and v not in ch:
            raise fail(key, f"{v!r} is not one of {', '.join(ch)}")
        return v
    if tp is int:
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int):
            raise fail(key, f"must be an integer, got {describe(v)}")
        _range(key, v, meta)
        return v
    if tp is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise fail(key, f"must be a number, got {describe(v)}")
        try:
            f = float(v)
        except OverflowError:
            raise fail(key, f"number too large, got {describe(v)}") from None
        if not math.isfinite(f) and not (meta.get("allow_inf") and f == math.inf):
            raise fail(key, f"must be finite, got {v!r}")
        _range(key, f, meta)
        return f
    if tp is Any:
        return v
    raise TypeError(f"schema: unsupported field type {tp!r} for {key}")  # pragma: no cover - a class error


def _range(key: str, v: float, meta: Mapping) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (v < lo or (meta.get("open_lo") and v == lo)):
        raise fail(key, f"must be {'>' if meta.get('open_lo') else '>='} {lo:g}, got {v!r}")
    if hi is not None and v > hi:
        raise fail(key, f"must be <= {hi:g}, got {v!r}")
