"""Scenario sweeps: a YAML spec expanded to lockstep runs, run on Dask distributed, one tidy table.

A spec (``cpsnav sweep SPEC.yaml``; see ``docs/sweeps.md``)::

    worlds: [two_boxes, "wall*", {generate: {kind: clutter, seeds: [1, 2]}}]
    modes: [paper, robust]            # guidance.mode
    laws: [R]                         # control.law
    losses: [none, 10%/b5]            # command-link loss settings (hil.suite labels or L%/bB)
    seeds: [0, 1]                     # or {from: 0, count: 10}
    seconds: 20                       # simulated time per run (default: the world's limit)
    camera: [320, 240]
    params: {guidance.kappa1_radps: [0.4, 0.8, 1.2]}   # any config key, a list of values
    expand: product                   # or: list (then ``runs:`` gives each run's keys)

Every run is a plain mapping (:func:`expand`) keyed by a content hash of everything that decides
its result (world file contents, keys, overrides, base config): an interrupted sweep skips the
keys already in its journal. :func:`execute` runs one (any exception becomes a row with a one-line
``error``); :func:`run_sweep` runs them in this process (``workers=0``) or on a Dask cluster
(a ``LocalCluster`` of N processes, or an existing scheduler address) — the scheduler retries runs
lost with a dead worker. Results are written as they arrive (``journal.jsonl``) and at the end as
``results.csv`` (and ``results.parquet`` with pyarrow), sorted by key, without wall times: the
same spec gives byte-identical tables in one process and on N workers.
"""

from __future__ import annotations

import csv
import fnmatch
import glob as _glob
import hashlib
import io
import json
import math
import os
import re
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from cpsnav.errors import ConfigError

__all__ = ["SPEC_KEYS", "load_spec", "expand", "execute", "worker_setup", "run_sweep", "map_local", "read_journal",
           "write_tables", "summary_rows", "summary_totals", "format_summary", "preset_path", "SweepResult"]

SPEC_KEYS = ("worlds", "modes", "laws", "losses", "seeds", "seconds", "camera", "params", "expand", "runs",
             "config", "description", "tuning")
RUN_KEYS = ("world", "mode", "law", "loss", "seed", "seconds", "camera", "params")
#: summary columns in table order after the run keys (the ``sim --json`` fields); wall time is
#: not in the table (it differs between runs of the same spec)
NOT_IN_TABLE = ("wall_time_s", "cpu_time_s")
_DEFAULTS = {"mode": ["robust"], "law": [None], "loss": ["none"], "seed": [0], "seconds": [None], "camera": [None]}
_PLURAL = {"world": "worlds", "mode": "modes", "law": "laws", "loss": "losses", "seed": "seeds"}


def preset_path(name: str) -> Path:
    """A sweep spec shipped with hil (``hil/sweeps/NAME.yaml``)."""
    from importlib import resources

    return Path(str(resources.files("hil") / "sweeps" / f"{name}.yaml"))


# ------------------------------------------------------------------------------------ the spec
def load_spec(path: str | Path) -> tuple[dict, Path]:
    """Read a spec file (or a preset name); returns (mapping, directory for relative paths)."""
    from cpsnav.schema import load_yaml_file

    p = Path(path)
    if not p.is_file() and not p.suffix and re.fullmatch(r"[\w-]+", str(path)) and preset_path(str(path)).is_file():
        p = preset_path(str(path))
    if not p.exists():
        raise ConfigError(f"{path}: no such sweep spec (a YAML file, or a preset: suite, quick)")
    data = load_yaml_file(p, "sweep spec")   # the project's safe YAML loader: one-line errors
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a sweep spec is a mapping (worlds:, modes:, ...)")
    return data, p.parent


def _as_list(key: str, v: Any) -> list:
    if isinstance(v, (list, tuple)):
        if not v:
            raise ConfigError(f"{key}: empty list")
        return list(v)
    return [v]


def _seeds(key: str, v: Any) -> list[int]:
    if isinstance(v, dict):
        unknown = set(v) - {"from", "count"}
        if unknown:
            raise ConfigError(f"{key}.{sorted(unknown)[0]}: unknown key (known: from, count)")
        v = list(range(int(v.get("from", 0)), int(v.get("from", 0)) + int(v.get("count", 1))))
    out = _as_list(key, v)
    for s in out:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ConfigError(f"{key}: seeds are integers >= 0, got {s!r}")
    return out


def _loss(key: str, label: Any) -> tuple[str, float, float]:
    from hil.suite import LOSS_SETTINGS

    known = {l: (l, p, b) for l, p, b in LOSS_SETTINGS}
    if isinstance(label, str) and label in known:
        return known[label]
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)%/b(\d+(?:\.\d+)?)\s*", str(label))
    if not m or not 0 <= float(m.group(1)) < 100 or float(m.group(2)) < 1:
        raise ConfigError(f"{key}: loss setting {label!r} is not one of {', '.join(known)} nor L%/bB "
                          f"(e.g. 20%/b10)")
    return str(label).strip(), float(m.group(1)) / 100.0, float(m.group(2))


def _file_sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _worlds(key: str, v: Any, base: Path) -> list[dict]:
    """World entries -> [{'label', 'ref', 'sha'}]; ref is {'file': path} or {'gen': [kind, seed]}."""
    from hil.paths import builtin_world_path, worlds_dir

    out: list[dict] = []
    for i, w in enumerate(_as_list(key, v)):
        k = f"{key}[{i}]"
        if isinstance(w, dict):
            if set(w) != {"generate"} or not isinstance(w["generate"], dict):
                raise ConfigError(f"{k}: a world is a name, a path, a glob or {{generate: {{kind:, seeds:}}}}")
            g = w["generate"]
            unknown = set(g) - {"kind", "kinds", "seeds"}
            if unknown:
                raise ConfigError(f"{k}.generate.{sorted(unknown)[0]}: unknown key (known: kind, kinds, seeds)")
            from hil.worldgen import KINDS

            kinds = _as_list(f"{k}.generate.kinds", g.get("kinds", g.get("kind", "clutter")))
            for kd in kinds:
                if kd not in KINDS:
                    raise ConfigError(f"{k}.generate.kind: {kd!r} is not one of {', '.join(KINDS)}")
            for j, sd in enumerate(_seeds(f"{k}.generate.seeds", g.get("seeds", [0]))):
                kd = kinds[j % len(kinds)]
                out.append({"label": f"gen_{kd}_{sd}", "ref": {"gen": [kd, sd]}, "sha": f"gen:{kd}:{sd}"})
            continue
        if not isinstance(w, str) or not w.strip():
            raise ConfigError(f"{k}: expected a world name, path or glob, got {w!r}")
        w = w.strip()
        if any(c in w for c in "*?["):
            if "/" in w or w.endswith((".yaml", ".yml")):   # a glob over files (relative to the spec)
                files = sorted(Path(p) for p in _glob.glob(str(Path(w).expanduser() if Path(w).is_absolute()
                                                               else base / w)))
            else:                                            # a glob over the built-in worlds' names
                files = sorted(p for p in worlds_dir().glob("*.yaml") if fnmatch.fnmatch(p.stem, w))
            if not files:
                raise ConfigError(f"{k}: {w!r} matches no world file nor built-in world name")
        else:
            p = Path(w).expanduser()
            p = p if p.is_absolute() else base / p
            if not p.is_file():
                try:
                    p = builtin_world_path(w)
                except Exception:
                    p = None
            if p is None or not Path(p).is_file():
                raise ConfigError(f"{k}: {w!r} is neither a world file nor a built-in world")
            files = [Path(p)]
        for p in files:
            out.append({"label": p.stem, "ref": {"file": str(p.resolve())}, "sha": _file_sha(p)})
    return out


def _params(key: str, v: Any, base_cfg: dict) -> list[tuple[str, list]]:
    if v is None:
        return []
    if not isinstance(v, dict):
        raise ConfigError(f"{key}: a mapping of config keys to value lists, e.g. guidance.kappa1_radps: [0.4, 0.8]")
    out = []
    for name, vals in v.items():
        _config_path(f"{key}.{name}", str(name), base_cfg)
        out.append((str(name), _as_list(f"{key}.{name}", vals)))
    return out


def _config_path(key: str, dotted: str, cfg: dict) -> None:
    node: Any = cfg
    parts = dotted.split(".")
    for j, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            where = ".".join(parts[:j]) or "the config"
            known = ", ".join(sorted(node)) if isinstance(node, dict) else "none"
            raise ConfigError(f"{key}: unknown config key {dotted!r} ({part!r} not in {where}; known: {known})")
        node = node[part]


def _set_path(cfg: dict, dotted: str, value: Any) -> None:
    node = cfg
    parts = dotted.split(".")
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def _canon(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def world_set(label: str, generated: bool, tuning: Sequence[str] | None) -> str:
    """The set a world belongs to in the summary: "tuning" if its label matches one of the spec's
    ``tuning:`` names or globs, else "generated" for a generated world, else "held out" (with a
    ``tuning:`` list) or "shipped" (without one)."""
    if tuning and any(fnmatch.fnmatchcase(label, t) for t in tuning):
        return "tuning"
    if generated:
        return "generated"
    return "held out" if tuning else "shipped"


def expand(spec: dict, base_dir: Path, base_config: Any = None) -> list[dict]:
    """The runs of a spec, each a JSON-able mapping with ``key`` (content hash), the run keys
    (world label, mode, law, loss, seed, seconds, camera, params) and what a worker needs
    (world ref, base config). Raises ConfigError naming the first bad key."""
    from itertools import product

    from cpsnav.config import CpsnavConfig, load_config

    for k in spec:
        if k not in SPEC_KEYS:
            raise ConfigError(f"{k}: unknown sweep spec key (known: {', '.join(SPEC_KEYS)})")
    if "worlds" not in spec and spec.get("expand", "product") != "list":
        raise ConfigError("worlds: missing (a list of world names, paths, globs or generate: entries)")
    if base_config is None:
        cfg_file = spec.get("config")
        base_config = load_config(None if cfg_file is None else (Path(base_dir) / str(cfg_file)))
    base = base_config.to_dict() if isinstance(base_config, CpsnavConfig) else dict(base_config)
    tuning = spec.get("tuning")
    if tuning is not None and (not isinstance(tuning, list) or not all(isinstance(t, str) and t for t in tuning)):
        raise ConfigError(f"tuning: a list of world names or globs (the worlds tuned on), got {tuning!r}")
    mode = spec.get("expand", "product")
    if mode not in ("product", "list"):
        raise ConfigError(f"expand: 'product' or 'list', got {mode!r}")

    def axis_values(src: dict, prefix: str) -> dict:
        vals: dict[str, Any] = {}
        if "worlds" in src:
            vals["world"] = _worlds(f"{prefix}worlds", src["worlds"], base_dir)
        if "modes" in src:
            vals["mode"] = _as_list(f"{prefix}modes", src["modes"])
        if "laws" in src:
            vals["law"] = _as_list(f"{prefix}laws", src["laws"])
        if "losses" in src:
            vals["loss"] = [_loss(f"{prefix}losses", l)[0] for l in _as_list(f"{prefix}losses", src["losses"])]
        if "seeds" in src:
            vals["seed"] = _seeds(f"{prefix}seeds", src["seeds"])
        for k in ("seconds", "camera"):
            if k in src:
                vals[k] = [src[k]]
        return vals

    for m in _as_list("modes", spec.get("modes", ["robust"])):
        if m not in ("paper", "robust"):
            raise ConfigError(f"modes: {m!r} is not paper or robust")
    for l in _as_list("laws", spec.get("laws", [None])):
        if l not in (None, "paper", "R"):
            raise ConfigError(f"laws: {l!r} is not paper or R")
    top = axis_values(spec, "")
    params = _params("params", spec.get("params"), base)
    combos: list[dict] = []
    if mode == "product":
        if "runs" in spec:
            raise ConfigError("runs: only with expand: list")
        keys = ["world", "mode", "law", "loss", "seed", "seconds", "camera"]
        lists = [top.get(k) or _DEFAULTS[k] for k in keys]
        plists = [[(n, x) for x in vs] for n, vs in params]
        for combo in product(*lists, *plists):
            d = dict(zip(keys, combo[:len(keys)]))
            d["params"] = dict(combo[len(keys):])
            combos.append(d)
    else:
        runs = spec.get("runs")
        if not isinstance(runs, list) or not runs:
            raise ConfigError("runs: expand: list needs a non-empty list of runs")
        for i, r in enumerate(runs):
            if not isinstance(r, dict):
                raise ConfigError(f"runs[{i}]: a mapping of run keys")
            for k in r:
                if k not in RUN_KEYS:
                    raise ConfigError(f"runs[{i}].{k}: unknown run key (known: {', '.join(RUN_KEYS)})")
            vals = axis_values({_PLURAL.get(k, k): v for k, v in r.items() if k != "params"}, f"runs[{i}].")
            for k, v in vals.items():
                if len(v) != 1:
                    raise ConfigError(f"runs[{i}].{k}: one value per run")
            d = {}
            for k in ("world", "mode", "law", "loss", "seed", "seconds", "camera"):
                if k in vals:
                    d[k] = vals[k][0]
                elif k in top:
                    if len(top[k]) != 1:
                        raise ConfigError(f"runs[{i}].{k}: missing (the top-level {k} has several values)")
                    d[k] = top[k][0]
                elif k == "world":
                    raise ConfigError(f"runs[{i}].world: missing")
                else:
                    d[k] = _DEFAULTS[k][0]
            pr = r.get("params", {}) or {}
            if not isinstance(pr, dict):
                raise ConfigError(f"runs[{i}].params: a mapping of config keys to values")
            for n in pr:
                _config_path(f"runs[{i}].params.{n}", str(n), base)
            d["params"] = {**{n: vs[0] for n, vs in params}, **pr}
            combos.append(d)
    out = []
    seen = set()
    for d in combos:
        if d["seconds"] is not None and (isinstance(d["seconds"], bool) or not isinstance(d["seconds"], (int, float))
                                         or not d["seconds"] > 0):
            raise ConfigError(f"seconds: a positive number, got {d['seconds']!r}")
        cam = d["camera"]
        if cam is not None and (not isinstance(cam, (list, tuple)) or len(cam) != 2
                                or not all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in cam)):
            raise ConfigError(f"camera: [width, height] in pixels, got {cam!r}")
        w = d["world"]
        keyed = {"world_sha": w["sha"], "mode": d["mode"], "law": d["law"], "loss": d["loss"], "seed": d["seed"],
                 "seconds": d["seconds"], "camera": list(cam) if cam else None, "params": d["params"],
                 "config": base}
        key = hashlib.sha256(_canon(keyed).encode()).hexdigest()[:16]
        if key in seen:
            continue
        seen.add(key)
        out.append({"key": key, "world": w["label"], "world_ref": w["ref"], "mode": d["mode"], "law": d["law"],
                    "loss": d["loss"], "seed": d["seed"], "seconds": d["seconds"],
                    "camera": list(cam) if cam else None, "params": d["params"], "config": base,
                    "set": world_set(w["label"], "gen" in w["ref"], tuning)})
    # every override must be a valid config: check each distinct combination once, up front
    for p in {_canon(r["params"]) for r in out}:
        _run_config({"config": base, "params": json.loads(p), "law": None, "camera": None})
    return out


# ------------------------------------------------------------------------------------ one run
def _run_config(run: dict):
    from cpsnav.config import CpsnavConfig

    cfg = json.loads(json.dumps(run["config"]))
    for name, value in (run.get("params") or {}).items():
        _set_path(cfg, name, value)
    if run.get("law") is not None:
        cfg["control"]["law"] = run["law"]
    if run.get("camera"):
        cfg["camera"]["width"], cfg["camera"]["height"] = run["camera"]
    try:
        return CpsnavConfig.from_mapping(cfg, source="sweep")
    except ConfigError as exc:
        over = ", ".join(f"{k}={v!r}" for k, v in (run.get("params") or {}).items())
        raise ConfigError(f"params: {exc}" + (f" (overrides {over})" if over else "")) from None


def _world(ref: dict):
    if "gen" in ref:
        from hil.worldgen import generate_world

        return generate_world(ref["gen"][0], int(ref["gen"][1]))
    return ref["file"]


#: glibc mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: the heap thresholds a worker gets: glibc's ceiling for its dynamic mmap threshold on 64-bit
#: (DEFAULT_MMAP_THRESHOLD_MAX, 32 MiB) and twice it for trimming, as glibc sets them itself
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD
_SET_UP: dict | None = None


def worker_setup(dask_worker=None) -> dict:
    """Set up this process to run lockstep runs as fast as a plain ``cpsnav sim`` process; once
    per process and worker (:func:`execute` calls it, so every worker of any cluster does; or
    ``client.run(worker_setup)``); returns what it did.

    malloc: Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (the
    ``distributed.nanny.pre-spawn-environ`` default). In glibc, fixing any malloc threshold turns
    off the dynamic mmap threshold, so every block over 128 KiB (a lockstep tick frees and
    allocates many numpy arrays of 0.15-1.5 MB) is mmapped and unmapped again, and the heap is
    trimmed back to the kernel whenever 64 KiB lie free at its top: every such array costs fresh
    zeroed pages (page faults) each time. A plain process instead raises its mmap threshold to the
    largest block it has freed (up to 32 MiB) and trims at twice that. Here both are set to glibc's
    ceiling (:data:`MMAP_THRESHOLD`, :data:`TRIM_THRESHOLD`): at most 64 MiB of freed heap per
    malloc arena stay with the worker. No-op without glibc.

    Dask's sampling: a worker's event loop samples the running task's stack every 10 ms for the
    dashboard's Profile page (``distributed.worker.profile``) and measures its own latency every
    20 ms (``distributed.admin.tick``). Both run in the worker's event-loop thread, which must take
    the GIL from the run to do so: 4.1 % of a core besides the run, 1.0 % without them (at a
    load of 8-10 on 2 cores; memory monitor, system monitor and heartbeats are kept). In a worker (``distributed.get_worker()``)
    they are stopped (:data:`DASK_CALLBACKS_STOPPED`): its Profile page stays empty and it does
    not warn of an unresponsive event loop."""
    global _SET_UP
    if _SET_UP is None:
        _SET_UP = {"malloc": _malloc_setup()}
    out = dict(_SET_UP)
    out["dask"] = _dask_setup(dask_worker)
    return out


#: the periodic callbacks of a Dask worker that :func:`worker_setup` stops: the statistical
#: profiler (sampling, then its cycle) and the event-loop tick (measuring, then its cycle)
DASK_CALLBACKS_STOPPED = ("profile", "profile-cycle", "tick", "ticks")
_WORKERS_SET_UP: dict = {}


def _dask_setup(worker=None) -> str:
    if worker is None:
        if "distributed" not in sys.modules:    # not in a Dask worker (it would have imported it)
            return "not in a Dask worker"
        from distributed import get_worker

        try:
            worker = get_worker()
        except ValueError:
            return "not in a Dask worker"
    wid = getattr(worker, "id", None) or id(worker)
    done = _WORKERS_SET_UP.get(wid)
    if done is None:
        pcs = {n: worker.periodic_callbacks[n] for n in DASK_CALLBACKS_STOPPED if n in worker.periodic_callbacks}

        def stop() -> None:           # on the worker's event loop (PeriodicCallback is not thread-safe)
            for pc in pcs.values():
                pc.stop()

        if worker.thread_id == threading.get_ident():
            stop()
        else:
            worker.loop.add_callback(stop)
        done = _WORKERS_SET_UP[wid] = "stopped " + (", ".join(pcs) or "nothing")
    return done


def _malloc_setup() -> str:
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version.restype = ctypes.c_char_p
        version = libc.gnu_get_libc_version().decode()
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return "not glibc: unchanged"
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    if mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) != 1 or mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) != 1:
        return f"glibc {version}: mallopt refused"
    return f"glibc {version}: mmap threshold {MMAP_THRESHOLD >> 20} MiB, trim threshold {TRIM_THRESHOLD >> 20} MiB"


def execute(run: dict) -> dict:
    """One run -> its table row: the run keys, ``params.*`` columns, every field of the ``sim
    --json`` summary and ``error`` (one line, empty when the run worked)."""
    from hil.lockstep import Lockstep
    from hil.suite import suite_config

    worker_setup()
    row = _row_keys(run)
    t0 = time.perf_counter()
    c0 = time.process_time()
    try:
        cfg = _run_config(run)
        world = _world(run["world_ref"])
        c = suite_config(cfg, run["mode"], _loss("loss", run["loss"]), int(run["seed"]))
        res = Lockstep(c, world, seed=int(run["seed"]), seconds=run["seconds"], keep_trace=False).run()
        summ = res.summary.to_dict()
        for k, v in summ.items():
            row[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        row["error"] = ""
    except Exception as exc:  # a failed run is a row, not a dead sweep
        text = str(exc).strip().splitlines()
        row["error"] = f"{type(exc).__name__}: {text[0] if text else ''}".strip()
    row["wall_time_s"] = round(time.perf_counter() - t0, 3)
    row["cpu_time_s"] = round(time.process_time() - c0, 3)
    return row


def _row_keys(run: dict) -> dict:
    row = {"key": run["key"], "world": run["world"], "mode": run["mode"], "law": run["law"] or "",
           "loss": run["loss"], "seed": run["seed"], "seconds": run["seconds"],
           "camera": "x".join(map(str, run["camera"])) if run.get("camera") else "", "set": run.get("set") or ""}
    for k, v in sorted((run.get("params") or {}).items()):
        row[f"params.{k}"] = json.dumps(v) if isinstance(v, (list, dict)) else v
    return row


# ------------------------------------------------------------------------------------ journal, tables
def read_journal(path: Path) -> dict[str, dict]:
    """Rows already done, by key (the last one wins; a torn last line is ignored)."""
    done: dict[str, dict] = {}
    if not path.is_file():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "key" in row:
            done[row["key"]] = row
    return done


def _columns(rows: Iterable[dict]) -> list[str]:
    head = ["key", "world", "mode", "law", "loss", "seed", "seconds", "camera", "set"]
    params, rest = set(), set()
    for r in rows:
        for k in r:
            if k.startswith("params."):
                params.add(k)
            elif k not in head and k not in NOT_IN_TABLE and k != "error":
                rest.add(k)
    return head + sorted(params) + sorted(rest) + ["error"]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_tables(rows: Sequence[dict], out_dir: Path) -> list[Path]:
    """results.csv (and results.parquet if pyarrow is importable), rows sorted by key, no wall
    times; returns the files written."""
    rows = sorted(rows, key=lambda r: r["key"])
    cols = _columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    written = [out_dir / "results.csv"]
    _atomic_write(written[0], buf.getvalue().encode())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({c: _typed([r.get(c) for r in rows]) for c in cols})
    pq.write_table(table, out_dir / "results.parquet")
    written.append(out_dir / "results.parquet")
    return written


def _typed(vals: list) -> list:
    """A Parquet column: bools, ints or floats as such (None = missing), anything else as text."""
    present = [v for v in vals if v is not None and v != ""]
    if present and all(isinstance(v, bool) for v in present):
        return [None if v is None or v == "" else v for v in vals]
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        if all(isinstance(v, int) for v in present):
            return [None if v is None or v == "" else v for v in vals]
        return [None if v is None or v == "" else float(v) for v in vals]
    return [_cell(v) for v in vals]


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _group_key(r: dict) -> tuple:
    return (r.get("set") or ("generated" if str(r["world"]).startswith("gen_") else "shipped"), r["world"],
            r["loss"], r["mode"], r.get("camera") or "")


def summary_rows(rows: Sequence[dict]) -> list[dict]:
    """Per set x world x loss x mode x camera (over seeds): runs, failed, success rate (goal
    reached of the runs that worked) and issue 10's metrics (:func:`hil.suite.aggregate`: goals
    reached of reachable, collisions, min clearance, longest stall and runs with one above the
    target, ω reversals per minute, mean SPL)."""
    from hil.suite import aggregate

    groups: dict[tuple, list] = {}
    for r in sorted(rows, key=lambda r: r["key"]):
        groups.setdefault(_group_key(r), []).append(r)
    out = []
    for (st, w, l, m, cam), rs in sorted(groups.items()):
        ok = [r for r in rs if not r.get("error")]
        out.append({"set": st, "world": w, "loss": l, "mode": m, "camera": cam, "runs": len(rs),
                    "failed": len(rs) - len(ok),
                    "success_rate": (sum(bool(r.get("reached_goal")) for r in ok) / len(ok)) if ok else None,
                    **{k: v for k, v in aggregate(ok).items() if k != "runs"}})
    return out


def summary_totals(rows: Sequence[dict]) -> list[dict]:
    """Per set x loss x mode x camera, then per loss x mode x camera over all sets (``set`` =
    "all", only with more than one set): :func:`hil.suite.aggregate` over the runs that worked."""
    from hil.suite import aggregate

    ok = [r for r in rows if not r.get("error")]
    groups: dict[tuple, list] = {}
    sets = {_group_key(r)[0] for r in ok}
    for r in ok:
        st, _, l, m, cam = _group_key(r)
        groups.setdefault((st, l, m, cam), []).append(r)
        if len(sets) > 1:
            groups.setdefault(("~all", l, m, cam), []).append(r)
    return [{"set": st.lstrip("~"), "loss": l, "mode": m, "camera": cam, **aggregate(rs)}
            for (st, l, m, cam), rs in sorted(groups.items())]


def _fv(v: Any, fmt: str) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return fmt % v


def format_summary(srows: Sequence[dict], totals: Sequence[dict] = ()) -> str:
    """The per-world table of :func:`summary_rows`, then the totals (:func:`summary_totals`)
    against issue 10's targets."""
    from hil.metrics import TARGETS as T

    w0 = max([8] + [len(r["world"]) for r in srows])
    s0 = max([3] + [len(r["set"]) for r in srows])
    head = (f"{'set':<{s0}} {'world':<{w0}} {'loss':>8} {'mode':>6} {'camera':>7} {'runs':>4} {'fail':>4} "
            f"{'goals':>7} {'coll':>4} {'min clr':>7} {'max stall':>9} {'>5s':>3} {'rev/min':>9} {'SPL':>5}")
    lines = [head, "-" * len(head)]
    for r in srows:
        goals = (f"{r['reached']}/{r['reachable']}" if r["reachable"] else
                 ("unreach" if r["unreachable"] else ("no goal" if r["no_goal"] else "-")))
        rev = f"{_fv(r['reversals_per_min_mean'], '%.1f')}/{_fv(r['reversals_per_min_max'], '%.0f')}"
        lines.append(f"{r['set']:<{s0}} {r['world']:<{w0}} {r['loss']:>8} {r['mode']:>6} {r['camera'] or '-':>7} "
                     f"{r['runs']:>4} {r['failed']:>4} {goals:>7} {r['collisions']:>4} "
                     f"{_fv(r['min_clearance_m'], '%.3f'):>7} {_fv(r['max_stall_s'], '%.1f s'):>9} "
                     f"{r['stall_runs']:>3} {rev:>9} {_fv(r['mean_spl'], '%.2f'):>5}")
    if totals:
        lines.append("")
        lines.append(f"totals against the targets (goals >= {100 * T.goals_fraction:g} % of reachable, no stall > "
                     f"{T.max_stall_s:g} s, reversals <= {T.reversals_per_min:g}/min, mean SPL >= {T.mean_spl:g}, "
                     f"0 collisions, min clearance >= {T.min_clearance_m:g} m):")
    for a in totals:
        pct = f"{100 * a['reached'] / a['reachable']:.0f} %" if a["reachable"] else "-"
        lines.append(
            f"  {a['set']} {a['loss']} {a['mode']} {a['camera'] or ''}: {a['runs']} runs; goals {a['reached']}/"
            f"{a['reachable']} reachable ({pct}; {a['unreachable']} unreachable, {a['no_goal']} without goal apart); "
            f"collisions {a['collisions']}; min clearance {_fv(a['min_clearance_m'], '%.3f')} m "
            f"({a['low_clearance_runs']} runs < {T.min_clearance_m:g} m); stall > {T.max_stall_s:g} s in "
            f"{a['stall_runs']}/{a['reachable']} runs (max {_fv(a['max_stall_s'], '%.1f')} s); reversals > "
            f"{T.reversals_per_min:g}/min in {a['reversal_runs']}/{a['runs']} runs (mean "
            f"{_fv(a['reversals_per_min_mean'], '%.1f')}, max {_fv(a['reversals_per_min_max'], '%.1f')}); "
            f"mean SPL {_fv(a['mean_spl'], '%.2f')}; goals {a['reached_clear']}/{a['reachable_clear']} of those "
            f"reachable with {T.min_clearance_m:g} m clearance; chatter mean {_fv(a['chatter_per_min_mean'], '%.1f')}/min; "
            f"standing still > {T.max_stall_s:g} s in {a['still_runs']}/{a['runs']} runs (max "
            f"{_fv(a['max_still_s'], '%.1f')} s)")
    lines.append("goals = reached/reachable runs; max stall = longest stretch without 0.1 m of shortest-path progress "
                 f"(>5s: runs with one longer than {T.max_stall_s:g} s); rev/min = omega sign reversals per minute, "
                 "mean/max; SPL over the reachable runs; chatter = reversals less than 2 s after the previous one; "
                 "standing still = the longest stretch within 0.1 m of where it began (turning in place counts)")
    return "\n".join(lines)


def plot_heatmap(srows: Sequence[dict], path: Path) -> bool:
    """Success rate per world (rows) x mode/loss (columns); False if matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    import numpy as np

    worlds = sorted({r["world"] for r in srows})
    cols = sorted({(r["mode"], r["loss"], r.get("camera") or "") for r in srows})
    m = np.full((len(worlds), len(cols)), np.nan)
    for r in srows:
        if r["success_rate"] is not None:
            m[worlds.index(r["world"]), cols.index((r["mode"], r["loss"], r.get("camera") or ""))] = r["success_rate"]
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(cols), 0.9 + 0.32 * len(worlds)))
    im = ax.imshow(m, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
    multi_cam = len({c for _, _, c in cols}) > 1
    ax.set_xticks(range(len(cols)), [f"{a}\n{b}" + (f"\n{c}" if multi_cam else "") for a, b, c in cols], fontsize=7)
    ax.set_yticks(range(len(worlds)), worlds, fontsize=7)
    for i in range(len(worlds)):
        for j in range(len(cols)):
            if not math.isnan(m[i, j]):
                ax.text(j, i, f"{100 * m[i, j]:.0f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, label="goal reached (fraction of runs)")
    ax.set_title("sweep: success rate per world x mode/loss", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ------------------------------------------------------------------------------------ running
class SweepResult:
    def __init__(self, rows: list[dict], ran: int, skipped: int, failed: int, files: list[Path],
                 summary: list[dict], interrupted: bool = False, totals: list[dict] | None = None):
        self.rows, self.ran, self.skipped, self.failed = rows, ran, skipped, failed
        self.files, self.summary, self.interrupted = files, summary, interrupted
        self.totals = totals or []


def run_sweep(runs: Sequence[dict], out_dir: Path, *, workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, progress: bool = True, on_result: Callable[[dict], None] | None = None,
              plot: bool = True) -> SweepResult:
    """Run what is not yet in ``out_dir/journal.jsonl``: in this process (``workers=0``), on a
    ``LocalCluster`` of ``workers`` processes (None: one per core) or on the Dask scheduler at
    ``scheduler``. Then write the tables, the summary and the heatmap. Ctrl-C stops the sweep
    (the journal keeps every finished run; ``interrupted`` is set and no tables are written)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = out_dir / "journal.jsonl"
    done = read_journal(journal)
    wanted = {r["key"] for r in runs}
    todo = [r for r in runs if r["key"] not in done or (retry_failed and done[r["key"]].get("error"))]
    skipped = len(runs) - len(todo)
    failed = 0
    bar = _bar(len(todo), progress, skipped)
    interrupted = False
    with open(journal, "a", encoding="utf-8") as jf:
        def record(row: dict) -> None:
            nonlocal failed
            jf.write(json.dumps(row, sort_keys=True) + "\n")
            jf.flush()
            os.fsync(jf.fileno())
            done[row["key"]] = row
            if row.get("error"):
                failed += 1
            if bar is not None:
                bar.set_postfix_str(f"failed={failed}", refresh=False)
                bar.update(1)
            if on_result is not None:
                on_result(row)

        try:
            if todo and workers == 0 and scheduler is None:
                for r in todo:
                    record(execute(r))
            elif todo:
                _run_dask(todo, record, workers, scheduler)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
    sets = {r["key"]: r.get("set") or "" for r in runs}
    # the set is the spec's (its tuning: list), not the journal's: a run done before keeps its result
    rows = [{**done[k], "set": sets[k]} for k in sorted(wanted) if k in done]
    if interrupted:
        return SweepResult(rows, len(rows) - skipped, skipped, failed, [], [], interrupted=True)
    files = write_tables(rows, out_dir)
    srows = summary_rows(rows)
    totals = summary_totals(rows)
    text = format_summary(srows, totals)
    _atomic_write(out_dir / "summary.txt", (text + "\n").encode())
    files.append(out_dir / "summary.txt")
    if plot and srows and plot_heatmap(srows, out_dir / "heatmap.png"):
        files.append(out_dir / "heatmap.png")
    return SweepResult(rows, len(todo), skipped, failed, files, srows, totals=totals)


def _bar(total: int, progress: bool, skipped: int):
    if not progress or total == 0:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=f"sweep ({skipped} done before)" if skipped else "sweep", unit="run",
                file=sys.stderr, dynamic_ncols=True, postfix="failed=0")


def _require_dask() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError("the sweep needs Dask distributed: pip install 'cpsnav[sweep]' "
                          "(or --workers 0 to run in this process)") from None


#: Dask settings of the sweep's own LocalCluster: its scheduler and nannies live in this process
#: and share the machine's cores with the workers. Their event-loop tick (20 ms), the nannies'
#: memory monitors (100 ms) and the system monitors (500 ms) cost this process 0.042-0.049 cores
#: with 2 idle workers, 0.008 at these intervals. The workers' memory monitor (spilling, pausing)
#: checks once a second too; the nanny still ends a worker over its memory limit.
LOCAL_CLUSTER_CONFIG = {
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


def _local_cluster(workers: int | None):
    import logging

    _require_dask()
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):    # read as the scheduler, nannies and workers start
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    return cluster, Client(cluster)


def map_local(fn: Callable, items: Sequence, workers: int | None):
    """``fn`` over ``items`` on a LocalCluster of ``workers`` processes, yielding the results in
    item order as they become available (without Dask distributed: in this process)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        yield from map(fn, items)
        return
    cluster, client = _local_cluster(workers)
    try:
        futs = client.map(_set_up_and_call, list(items), fn=fn, pure=False)
        for f in futs:
            yield f.result()
    finally:
        client.close()
        cluster.close()


def _set_up_and_call(item, fn: Callable):
    worker_setup()
    return fn(item)


def threads_warning(nthreads: dict) -> str:
    """A warning for workers with more than one thread (``Client.nthreads()``), else ''."""
    multi = {a: n for a, n in nthreads.items() if n > 1}
    if not multi:
        return ""
    counts = ", ".join(str(n) for n in sorted(set(multi.values())))
    return (f"{len(multi)} of {len(nthreads)} workers have {counts} threads: the Python code of the runs in one "
            f"worker process cannot run at the same time (the GIL; a run is mostly Python code); start workers "
            f"with one thread each, one process per core (dask worker --nthreads 1 --nworkers N; docs/sweeps.md)")


def _run_dask(todo: Sequence[dict], record: Callable[[dict], None], workers: int | None, scheduler: str | None) -> None:
    _require_dask()
    cluster = None
    if scheduler is None:
        cluster, client = _local_cluster(workers)
    else:
        from dask.distributed import Client

        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler: cannot reach {scheduler}: {str(exc).splitlines()[0]}") from None
        warning = threads_warning(client.nthreads())
        if warning:
            print(f"cpsnav sweep: warning: {warning}", file=sys.stderr)
    from dask.distributed import as_completed

    by_key: dict = {}
    futs: list = []
    try:
        for r in todo:
            f = client.submit(execute, r, key=f"cpsnav-run-{r['key']}", pure=False)
            by_key[f.key] = r
            futs.append(f)
        for f in as_completed(futs):
            try:
                row = f.result()
            except Exception as exc:  # e.g. KilledWorker: the run took its worker down too often
                row = _row_keys(by_key[f.key])
                text = str(exc).strip().splitlines()
                row["error"] = f"{type(exc).__name__}: {text[0] if text else ''}"
                row["wall_time_s"] = None
            record(row)
    finally:
        if futs:
            try:
                client.cancel(futs)   # after Ctrl-C: drop what is queued; nothing left otherwise
            except Exception:
                pass
        client.close()
        if cluster is not None:
            cluster.close()
