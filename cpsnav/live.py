"""Foxglove live view and MCAP export of a run (``--live [HOST:PORT]``, ``--mcap PATH``).

:class:`FoxgloveSink` is a runner sink (docs/loop.md, "Plugging in: sinks"). Its ``on_tick``
only takes a few references out of the :class:`cpsnav.runtime.TickRecord` and puts them on a
bounded queue; a worker thread builds and serialises the messages (depth image, obstacle mask,
annotations, transforms, scene, plot channels) and hands them to the official Foxglove SDK
(``foxglove-sdk``: its WebSocket server and its MCAP writer, in one SDK context). When the
queue is full the tick's snapshot is dropped and counted (``dropped``); the SDK server keeps a
bounded backlog per client and drops the oldest messages of a client that does not read, so a
stalled or vanished viewer never reaches the tick. ``lossless=True`` (lockstep and replay with
``--mcap``: simulated time, no command deadline) makes the tick wait for room instead, so the
MCAP file holds every tick.

Every message is stamped with the run's clock (``TickRecord.t``, in ns). Channels (one schema
each, the same live and in the MCAP file): see :data:`TOPICS`.

The world geometry comes in as plain data (:class:`WorldScene`), built by the command line from
``hil`` worlds: this module does not import ``hil``. The SDK is an optional extra
(``pip install 'cpsnav[live]'``), imported only when a sink is made.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from cpsnav.errors import CpsnavError

__all__ = ["FoxgloveSink", "WorldScene", "Pacer", "LiveError", "parse_live_address", "TOPICS",
           "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765

#: topic -> (schema, what it carries, when)
TOPICS = {
    "/depth": ("foxglove.RawImage", "depth image, 16UC1 millimetres (0 = no data)", "each frame"),
    "/cpsnav/mask": ("foxglove.RawImage", "obstacle mask overlay, rgb8: grey depth, red obstacle pixels "
                     "(bright: in the ROI); half resolution from 320 px wide on", "each frame"),
    "/depth/annotations": ("foxglove.ImageAnnotations", "ROI, centre patch, centroid, regime / passage / stop "
                           "text", "each frame"),
    "/cpsnav/guidance": ("cpsnav.Guidance", "regime, centroid, passage width, stop state as numbers",
                         "each frame"),
    "/cpsnav/control": ("cpsnav.Control", "v_d, ω_d, commanded, measured and true v, ω, SMC s1, s2, errors",
                        "each tick"),
    "/cpsnav/links": ("cpsnav.Links", "frames/commands lost so far and this tick", "each tick"),
    "/cpsnav/events": ("foxglove.Log", "link losses as they happen, start and end", "on events"),
    "/tf": ("foxglove.FrameTransform", "odom→base_link (odometry), world→base_link_true (simulation), "
            "world→odom (simulation)", "each tick"),
    "/cpsnav/path": ("foxglove.PosesInFrame", "odometry path so far (odom frame)", "5 Hz"),
    "/cpsnav/path_true": ("foxglove.PosesInFrame", "true path so far (world frame; simulation)", "5 Hz"),
    "/cpsnav/scene": ("foxglove.SceneUpdate", "world obstacles and goal", "at start, then every 2 s"),
}

#: path channels are re-sent at most this often [s of run time]; a point is kept every PATH_STEP_M
PATH_PERIOD_S = 0.2
#: image channels of a live (not lossless) sink at most this often [Hz]: a person watching needs no
#: more, and the worker's share of the CPU (and of the GIL) stays small
LIVE_IMAGE_HZ = 10.0
PATH_STEP_M = 0.02
SCENE_PERIOD_S = 2.0


class LiveError(CpsnavError):
    """The live view or MCAP export could not start (SDK missing, address in use, bad path)."""


def parse_live_address(text: str | None) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or None/"" (the default 127.0.0.1:8765) -> (host, port).
    ValueError with a one-line message otherwise. Port 0 picks a free port."""
    if text is None or text == "":
        return DEFAULT_HOST, DEFAULT_PORT
    t = str(text).strip()
    host, sep, port_s = t.rpartition(":")
    if not sep:
        host, port_s = "", t
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"--live: expected HOST:PORT (e.g. 127.0.0.1:8765), got {text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"--live: port must be 0..65535, got {port}")
    return host, port


@dataclass(frozen=True)
class WorldScene:
    """A world's geometry as plain data (metres, radians): boxes as (x, y, length, width, yaw,
    height), cylinders as (x, y, radius, height), the goal as (x, y, radius), the bounds as
    (x_min, x_max, y_min, y_max). ``frame``: the frame they are given in."""

    name: str = ""
    boxes: tuple = ()
    cylinders: tuple = ()
    goal: tuple | None = None
    bounds: tuple | None = None
    frame: str = "world"


class Pacer:
    """A sink that paces a simulated clock to ``rate`` × real time (lockstep ``--live``): its
    ``on_tick`` waits until the wall clock has caught up with the run's clock."""

    def __init__(self, rate: float = 1.0, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep):
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"--live-rate: must be a positive number or 'max', got {rate!r}")
        self.rate = float(rate)
        self.clock = clock
        self.sleep = sleep
        self._origin: tuple[float, float] | None = None

    def on_tick(self, rec: Any) -> None:
        now = self.clock()
        if self._origin is None:
            self._origin = (rec.t, now)
            return
        due = self._origin[1] + (rec.t - self._origin[0]) / self.rate
        if due > now:
            self.sleep(due - now)   # pacing a simulated clock to the wall clock, not synchronisation


# ------------------------------------------------------------------------------- snapshots
@dataclass(frozen=True)
class _Snap:
    """What the worker needs of one tick (references only; everything here is immutable or
    not modified after the tick)."""

    t: float
    t_rel: float
    k: int
    frame: Any
    odometry: Any
    diagnostics: Any
    reason: str | None
    command: tuple | None
    truth: Any
    frames_lost: int
    commands_lost: int
    gout: Any
    clearance_m: float | None = None


def _dg(diag: Any, key: str, default: Any = None) -> Any:
    """A decision diagnostic by name, from a dict or a typed record."""
    if diag is None:
        return default
    if isinstance(diag, dict):
        return diag.get(key, default)
    return getattr(diag, key, default)


def _num(v: Any) -> float | None:
    """A JSON-able float (None for missing / non-finite)."""
    if v is None or isinstance(v, bool):
        return None if v is None else float(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


def _json_schema(name: str, props: dict[str, str]) -> Any:
    import foxglove

    types = {"number": {"type": ["number", "null"]}, "integer": {"type": ["integer", "null"]},
             "boolean": {"type": ["boolean", "null"]}, "string": {"type": ["string", "null"]}}
    body = {"title": name, "type": "object", "properties": {k: dict(types[v]) for k, v in props.items()}}
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())


_GUIDANCE_FIELDS = {"t": "number", "seq": "integer", "regime": "string", "regime_code": "integer",
                    "xc_n": "number", "xc_px": "number", "passage_width_m": "number", "stopped": "boolean",
                    "stop_code": "integer", "facing": "boolean", "obstacle_fraction": "number",
                    "valid_fraction": "number", "center_depth_m": "number", "min_obstacle_depth_m": "number",
                    "v_d": "number", "omega_d": "number", "latch": "integer"}
_CONTROL_FIELDS = {"t": "number", "k": "integer", "reason": "string", "v_d": "number", "omega_d": "number",
                   "v_c": "number", "omega_c": "number", "v": "number", "omega": "number",
                   "v_meas": "number", "omega_meas": "number", "v_true": "number", "omega_true": "number",
                   "s1": "number", "s2": "number", "xe": "number", "ye": "number", "theta_e": "number",
                   "stop": "boolean", "command_lost": "boolean", "clearance_m": "number"}
_LINK_FIELDS = {"t": "number", "frames_lost": "integer", "commands_lost": "integer",
                "frame_lost": "boolean", "command_lost": "boolean", "viewer_dropped": "integer"}
_REGIMES = {"open": 0, "facing": 1, "narrow": 2, "invalid": 3}


# ------------------------------------------------------------------------------- the sink
class FoxgloveSink:
    """Streams a run to a Foxglove WebSocket server (``live=(host, port)``) and/or writes it to
    one MCAP file (``mcap=PATH``) through the Foxglove SDK, off the tick (module docstring).

    ``scene``: the world's geometry (:class:`WorldScene`) or None; ``guidance_params``: the
    config's ``GuidanceParams`` (ROI and segmentation for the mask); ``guidance_output()``: the
    loop's newest ``GuidanceOutput`` (passage width, centroid in pixels), read on the tick;
    ``world_frame``: odometry shares the world frame (simulation: its origin is the start pose
    in world coordinates), published as an identity world→odom transform.

    The server starts in the constructor (an address in use raises :class:`LiveError` before
    the run starts). ``port``: the bound port. ``dropped``: ticks not streamed (queue full);
    ``published``: ticks streamed. ``image_hz``: the image channels (depth, mask, annotations,
    guidance) at most this often (frames in between are skipped and counted in
    ``images_skipped``; not with ``lossless``)."""

    def __init__(self, *, live: tuple[str, int] | None = None, mcap: str | Path | None = None,
                 scene: WorldScene | None = None, guidance_params: Any = None, ground: Any = None,
                 guidance_output: Callable[[], Any] | None = None, world_frame: bool = False,
                 queue_size: int = 8, lossless: bool = False, allow_overwrite: bool = False,
                 image_hz: float | None = None):
        if live is None and mcap is None:
            raise ValueError("FoxgloveSink: nothing to do (neither live nor mcap)")
        try:
            import foxglove
        except ImportError:
            raise LiveError("--live/--mcap need the Foxglove SDK: pip install 'cpsnav[live]'") from None
        self.scene = scene
        self.guidance_params = guidance_params
        self.ground = ground
        self.guidance_output = guidance_output
        self.world_frame = world_frame
        self.lossless = lossless
        # image channels at most this often (None: every frame); lossless sinks keep every frame
        self.image_hz = None if lossless or not image_hz else float(image_hz)
        self.images_skipped = 0
        self._last_img_t: float | None = None
        self.dropped = 0
        self.published = 0
        self.error: BaseException | None = None
        self._q: queue.Queue = queue.Queue(maxsize=max(1, int(queue_size)))
        self._ctx = foxglove.Context()
        self.server = None
        self.writer = None
        self.port: int | None = None
        if live is not None:
            host, port = live
            try:
                self.server = foxglove.start_server(name="cpsnav", host=host, port=int(port), context=self._ctx)
            except Exception as exc:  # noqa: BLE001 - the SDK raises RuntimeError(FoxgloveError: ...)
                msg = str(exc).split(": ", 1)[-1] if "FoxgloveError" in str(exc) else str(exc)
                raise LiveError(f"--live {host}:{port}: cannot listen ({msg})") from None
            self.port = int(self.server.port)
        if mcap is not None:
            p = Path(mcap)
            if p.exists() and not allow_overwrite:
                self.close()
                raise LiveError(f"--mcap {p}: file exists (not overwritten)")
            if not p.parent.is_dir():
                self.close()
                raise LiveError(f"--mcap {p}: no such directory {p.parent}")
            try:
                from foxglove.mcap import MCAPCompression, MCAPWriteOptions

                self.writer = foxglove.open_mcap(str(p), allow_overwrite=allow_overwrite, context=self._ctx,
                                                 writer_options=MCAPWriteOptions(compression=MCAPCompression.Lz4))
            except Exception as exc:  # noqa: BLE001
                self.close()
                raise LiveError(f"--mcap {p}: cannot write ({exc})") from None
        self.mcap_path = None if mcap is None else Path(mcap)
        self._make_channels()
        self._thread: threading.Thread | None = None
        self._info: Any = None
        self._closed = False

    # ------------------------------------------------------------------ channels
    def _make_channels(self) -> None:
        import foxglove
        from foxglove import channels as fc

        c = self._ctx
        self.ch_depth = fc.RawImageChannel("/depth", context=c)
        self.ch_mask = fc.RawImageChannel("/cpsnav/mask", context=c)
        self.ch_ann = fc.ImageAnnotationsChannel("/depth/annotations", context=c)
        self.ch_guid = foxglove.Channel("/cpsnav/guidance", schema=_json_schema("cpsnav.Guidance", _GUIDANCE_FIELDS),
                                        message_encoding="json", context=c)
        self.ch_ctl = foxglove.Channel("/cpsnav/control", schema=_json_schema("cpsnav.Control", _CONTROL_FIELDS),
                                       message_encoding="json", context=c)
        self.ch_links = foxglove.Channel("/cpsnav/links", schema=_json_schema("cpsnav.Links", _LINK_FIELDS),
                                         message_encoding="json", context=c)
        self.ch_log = fc.LogChannel("/cpsnav/events", context=c)
        self.ch_tf = fc.FrameTransformChannel("/tf", context=c)
        self.ch_path = fc.PosesInFrameChannel("/cpsnav/path", context=c)
        self.ch_path_true = None   # advertised with the first true pose (simulation)
        self.ch_scene = fc.SceneUpdateChannel("/cpsnav/scene", context=c)

    # ------------------------------------------------------------------ sink interface
    def bind_stack(self, stack: Any) -> None:
        """Called by :class:`cpsnav.runtime.Runner`: the loop whose newest guidance output
        (passage width, centroid in pixels) the annotations show."""
        if self.guidance_output is None:
            self.guidance_output = lambda: getattr(stack, "_gout", None)

    def on_start(self, info: Any) -> None:
        self._info = info
        if self.ground is None:
            self.ground = getattr(info, "ground", None)
        if self.guidance_params is None:
            self.guidance_params = getattr(getattr(info, "config", None), "guidance", None)
        self._path: list = []
        self._path_true: list = []
        self._last_path_t: float | None = None
        self._last_scene_t: float | None = None
        self._lost = (0, 0)
        self._thread = threading.Thread(target=self._work, name="cpsnav-live", daemon=True)
        self._thread.start()
        self._put(("start", info))

    def on_tick(self, rec: Any) -> None:
        d = rec.decision
        gout = None
        if rec.frame is not None and self.guidance_output is not None:
            try:
                gout = self.guidance_output()
            except Exception:  # noqa: BLE001 - a viewer never breaks the loop
                gout = None
        snap = _Snap(rec.t, rec.t_rel, rec.k, rec.frame, rec.odometry,
                     None if d is None else d.diagnostics, None if d is None else d.reason, rec.command,
                     rec.truth, rec.frames_lost, rec.commands_lost, gout, rec.clearance_m)
        self._put(("tick", snap))

    def on_end(self, outcome: Any) -> None:
        self._put(("end", outcome), force=True)
        self.close()

    def _put(self, item: tuple, force: bool = False) -> None:
        if self._thread is None or not self._thread.is_alive():
            if item[0] == "tick":
                self.dropped += 1
            return
        if self.lossless or force:
            while self._thread.is_alive():
                try:
                    self._q.put(item, timeout=0.2)
                    return
                except queue.Full:
                    continue
            return
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop the worker (after it has written what is queued), close the MCAP file, stop the
        server. Idempotent."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        th = getattr(self, "_thread", None)
        if th is not None and th.is_alive():
            try:
                self._q.put(("stop", None), timeout=timeout_s)
            except queue.Full:
                pass
            th.join(timeout_s)
        if self.writer is not None:
            try:
                self.writer.close()
            finally:
                self.writer = None
        if self.server is not None:
            try:
                self.server.stop()
            finally:
                self.server = None

    # ------------------------------------------------------------------ worker
    def _work(self) -> None:
        while True:
            kind, item = self._q.get()
            if kind == "stop":
                return
            try:
                if kind == "tick":
                    self._publish_tick(item)
                    self.published += 1
                elif kind == "start":
                    self._publish_start(item)
                elif kind == "end":
                    self._publish_end(item)
            except Exception as exc:  # noqa: BLE001 - reported at the end, never raised into the loop
                if self.error is None:
                    self.error = exc

    def _log(self, level: str, text: str, t: float) -> None:
        from foxglove.messages import Log, LogLevel

        self.ch_log.log(Log(timestamp=_ts(t), level=getattr(LogLevel, level), message=text, name="cpsnav"),
                        log_time=_ns(t))

    def _publish_start(self, info: Any) -> None:
        t = float(info.t)
        self._log("Info", f"run started: world {info.world or '-'}, seed {info.seed}, "
                  f"guidance {info.config.guidance.mode}, law {info.config.control.law}", t)
        self._publish_scene(t)

    def _publish_end(self, out: Any) -> None:
        t = out.t_last if out.t_last is not None else (self._info.t if self._info is not None else 0.0)
        self._log("Info", f"run ended: {out.end_reason}, {out.ticks} ticks, robot stopped: {out.robot_stopped}, "
                  f"viewer dropped {self.dropped} ticks", float(t))

    def _publish_scene(self, t: float) -> None:
        from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose,
                                       SceneEntity, SceneUpdate, Vector3)

        self._last_scene_t = t
        sc = self.scene
        goal = None
        frame = "world" if self.world_frame else "odom"
        if sc is not None:
            frame = sc.frame
            goal = sc.goal
        elif self._info is not None and self._info.goal is not None:
            goal = (self._info.goal[0], self._info.goal[1], self._info.goal_radius_m or 0.4)
            frame = "odom"
        ents = []
        ts = _ts(t)
        if sc is not None and (sc.boxes or sc.cylinders):
            grey = Color(r=0.55, g=0.55, b=0.6, a=0.9)
            cubes = [CubePrimitive(pose=_pose(x, y, h / 2.0, yaw), size=Vector3(x=ln, y=wd, z=h), color=grey)
                     for (x, y, ln, wd, yaw, h) in sc.boxes]
            cyls = [CylinderPrimitive(pose=_pose(x, y, h / 2.0, 0.0), size=Vector3(x=2 * r, y=2 * r, z=h),
                                      bottom_scale=1.0, top_scale=1.0, color=grey) for (x, y, r, h) in sc.cylinders]
            ents.append(SceneEntity(timestamp=ts, frame_id=frame, id="obstacles", cubes=cubes, cylinders=cyls))
        if sc is not None and sc.bounds is not None:
            x0, x1, y0, y1 = sc.bounds
            pts = [Point3(x=x0, y=y0), Point3(x=x1, y=y0), Point3(x=x1, y=y1), Point3(x=x0, y=y1)]
            from foxglove.messages import LinePrimitiveLineType

            ents.append(SceneEntity(timestamp=ts, frame_id=frame, id="bounds", lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineLoop, pose=_pose(0, 0, 0, 0), thickness=0.03, points=pts,
                color=Color(r=0.9, g=0.9, b=0.2, a=1.0))]))
        if goal is not None:
            gx, gy, gr = goal
            ents.append(SceneEntity(timestamp=ts, frame_id=frame, id="goal", cylinders=[CylinderPrimitive(
                pose=_pose(gx, gy, 0.01, 0.0), size=Vector3(x=2 * gr, y=2 * gr, z=0.02), bottom_scale=1.0,
                top_scale=1.0, color=Color(r=0.1, g=0.8, b=0.2, a=0.5))]))
        self.ch_scene.log(SceneUpdate(entities=ents), log_time=_ns(t))

    def _publish_tick(self, s: _Snap) -> None:
        from foxglove.messages import FrameTransform, PosesInFrame, Quaternion, Vector3

        t, ns, dg = s.t, _ns(s.t), s.diagnostics
        ts = _ts(t)
        if s.frame is not None:
            if self.image_hz is None or self._last_img_t is None or t - self._last_img_t >= 1.0 / self.image_hz - 1e-6:
                self._last_img_t = t
                self._publish_frame(s, ts, ns)
            else:
                self.images_skipped += 1
        # transforms
        if self.world_frame:
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="odom",
                                          translation=Vector3(), rotation=Quaternion(w=1.0)), log_time=ns)
        od = s.odometry
        if od is not None:
            x, y, th = float(od.x_m), float(od.y_m), float(od.theta_rad)
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="odom", child_frame_id="base_link",
                                          translation=Vector3(x=x, y=y), rotation=_quat(th)), log_time=ns)
            _append(self._path, x, y, th)
        tr = s.truth
        if tr is not None:
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="base_link_true",
                                          translation=Vector3(x=tr.x_m, y=tr.y_m), rotation=_quat(tr.theta_rad)),
                           log_time=ns)
            _append(self._path_true, tr.x_m, tr.y_m, tr.theta_rad)
        if self._last_path_t is None or t - self._last_path_t >= PATH_PERIOD_S:
            self._last_path_t = t
            if self._path:
                self.ch_path.log(PosesInFrame(timestamp=ts, frame_id="odom",
                                              poses=[_pose(x, y, 0.0, th) for x, y, th in self._path]), log_time=ns)
            if self._path_true:
                if self.ch_path_true is None:
                    from foxglove import channels as fc

                    self.ch_path_true = fc.PosesInFrameChannel("/cpsnav/path_true", context=self._ctx)
                self.ch_path_true.log(PosesInFrame(timestamp=ts, frame_id="world",
                                                   poses=[_pose(x, y, 0.0, th) for x, y, th in self._path_true]),
                                      log_time=ns)
        if self._last_scene_t is None or t - self._last_scene_t >= SCENE_PERIOD_S:
            self._publish_scene(t)
        # plottable numbers
        v, w = (s.command if s.command is not None else (None, None))
        self.ch_ctl.log({
            "t": t, "k": s.k, "reason": s.reason,
            "v_d": _num(_dg(dg, "v_d")), "omega_d": _num(_dg(dg, "omega_d")),
            "v_c": _num(_dg(dg, "v_c")), "omega_c": _num(_dg(dg, "omega_c")),
            "v": _num(v), "omega": _num(w),
            "v_meas": None if od is None else _num(od.v_mps), "omega_meas": None if od is None else _num(od.omega_radps),
            "v_true": None if tr is None else _num(tr.v_mps), "omega_true": None if tr is None else _num(tr.omega_radps),
            "s1": _num(_dg(dg, "s1")), "s2": _num(_dg(dg, "s2")),
            "xe": _num(_dg(dg, "xe")), "ye": _num(_dg(dg, "ye")), "theta_e": _num(_dg(dg, "theta_e")),
            "stop": bool(_dg(dg, "stop", False)), "command_lost": bool(_dg(dg, "command_lost", False)),
            "clearance_m": _num(s.clearance_m),
        }, log_time=ns)
        frame_lost = bool(_dg(dg, "frame_lost", False))
        cmd_lost = bool(_dg(dg, "command_lost", False))
        self.ch_links.log({"t": t, "frames_lost": s.frames_lost, "commands_lost": s.commands_lost,
                           "frame_lost": frame_lost, "command_lost": cmd_lost, "viewer_dropped": self.dropped},
                          log_time=ns)
        lf, lc = self._lost
        if s.frames_lost > lf:
            self._log("Warning", f"sensor link: guidance packet lost (tick {s.k}, {s.frames_lost} so far)", t)
        if s.commands_lost > lc:
            self._log("Warning", f"command link: command lost (tick {s.k}, {s.commands_lost} so far)", t)
        self._lost = (s.frames_lost, s.commands_lost)

    def _publish_frame(self, s: _Snap, ts: Any, ns: int) -> None:
        import numpy as np
        from foxglove.messages import (CircleAnnotation, Color, ImageAnnotations, Point2, PointsAnnotation,
                                       PointsAnnotationType, RawImage, TextAnnotation)

        fr = s.frame
        d = np.asarray(fr.depth_m, dtype=np.float32)
        h, w = d.shape
        with np.errstate(invalid="ignore"):
            mm = np.where(np.isfinite(d) & (d > 0), np.clip(d * 1000.0, 0, 65535), 0).astype(np.uint16)
        fid = "camera"
        self.ch_depth.log(RawImage(timestamp=ts, frame_id=fid, width=w, height=h, encoding="16UC1", step=2 * w,
                                   data=mm.tobytes()), log_time=ns)
        gp = self.guidance_params
        roi = None
        if gp is not None:
            from cpsnav.guidance import roi_bounds, segment

            mask = segment(d, self.ground if _shape_ok(self.ground, d.shape) else None, gp)
            r0, r1, c0, c1 = roi = roi_bounds(h, w, gp)
            # the overlay: grey depth (near = bright) with the obstacle pixels in red, at half
            # resolution from 320 px wide on (a quarter of the bytes to serialise and send)
            f = 2 if w >= 320 else 1
            sm, sd = mask[::f, ::f], mm[::f, ::f]
            hh, ww = sm.shape
            grey = np.where(sd > 0, 230 - np.minimum(sd, 5000) // 25, 30).astype(np.uint8)
            rgb = np.repeat(grey[:, :, None], 3, axis=2)
            inroi = np.zeros((hh, ww), bool)
            inroi[r0 // f:(r1 + f - 1) // f, c0 // f:(c1 + f - 1) // f] = True
            rgb[sm & ~inroi] = (150, 40, 40)
            rgb[sm & inroi] = (255, 0, 0)
            self.ch_mask.log(RawImage(timestamp=ts, frame_id=fid, width=ww, height=hh, encoding="rgb8", step=3 * ww,
                                      data=rgb.tobytes()), log_time=ns)
        g, dg = s.gout, s.diagnostics
        regime = getattr(g, "regime", None) or _dg(dg, "regime")
        xc_n = _num(getattr(g, "xc_n", None) if g is not None else _dg(dg, "xc_n"))
        xc_px = _num(getattr(g, "xc_px", None)) if g is not None else None
        pw = _num(getattr(g, "passage_width_m", None)) if g is not None else _num(_dg(dg, "passage_width_m"))
        stopped = getattr(g, "stopped", None) if g is not None else _dg(dg, "g_stopped")
        green, cyan, white = (Color(r=0.1, g=0.9, b=0.1, a=1.0), Color(r=0.1, g=0.9, b=0.9, a=1.0),
                              Color(r=1.0, g=1.0, b=1.0, a=1.0))
        points, circles, texts = [], [], []
        if roi is not None:
            r0, r1, c0, c1 = roi
            points.append(PointsAnnotation(timestamp=ts, type=PointsAnnotationType.LineLoop, points=[
                Point2(x=c0, y=r0), Point2(x=c1, y=r0), Point2(x=c1, y=r1), Point2(x=c0, y=r1)],
                outline_color=green, thickness=2.0))
            if xc_n is not None:
                half = (c1 - c0) / 2.0
                xcol = c0 + half - (xc_px if xc_px is not None else xc_n * half)
                points.append(PointsAnnotation(timestamp=ts, type=PointsAnnotationType.LineStrip, points=[
                    Point2(x=xcol, y=r0), Point2(x=xcol, y=r1)], outline_color=cyan, thickness=2.0))
                circles.append(CircleAnnotation(timestamp=ts, position=Point2(x=xcol, y=(r0 + r1) / 2.0),
                                                diameter=12.0, thickness=2.0, outline_color=cyan))
        pw_s = "unbounded" if pw is None else f"{pw:.2f} m"
        texts.append(TextAnnotation(timestamp=ts, position=Point2(x=6, y=18), font_size=14.0, text_color=white,
                                    background_color=Color(r=0, g=0, b=0, a=0.6),
                                    text=f"{regime or '-'}  xc_n {xc_n if xc_n is not None else float('nan'):+.3f}  "
                                         f"passage {pw_s}  {'STOP' if stopped else ''}".rstrip()))
        self.ch_ann.log(ImageAnnotations(timestamp=ts, circles=circles, points=points, texts=texts), log_time=ns)
        gd = {"t": s.t, "seq": getattr(fr, "seq", None), "regime": regime,
              "regime_code": _REGIMES.get(regime) if regime is not None else None,
              "xc_n": xc_n, "xc_px": xc_px, "passage_width_m": pw,
              "stopped": None if stopped is None else bool(stopped),
              "stop_code": None if stopped is None else int(bool(stopped)),
              "facing": None if g is None else bool(getattr(g, "facing", False)),
              "obstacle_fraction": _num(getattr(g, "obstacle_fraction", None) if g is not None
                                        else _dg(dg, "obstacle_fraction")),
              "valid_fraction": _num(getattr(g, "valid_fraction", None)) if g is not None else None,
              "center_depth_m": _num(getattr(g, "center_depth_m", None) if g is not None else _dg(dg, "center_depth_m")),
              "min_obstacle_depth_m": _num(getattr(g, "min_obstacle_depth_m", None) if g is not None
                                           else _dg(dg, "min_obstacle_depth_m")),
              "v_d": _num(getattr(g, "v_d_mps", None) if g is not None else _dg(dg, "g_v_d")),
              "omega_d": _num(getattr(g, "omega_d_radps", None) if g is not None else _dg(dg, "g_omega_d")),
              "latch": None if g is None else int(getattr(g, "latch", 0))}
        self.ch_guid.log(gd, log_time=ns)


# ------------------------------------------------------------------------------- helpers
def _ts(t: float):
    from foxglove.messages import Timestamp

    n = _ns(t)
    return Timestamp(n // 1_000_000_000, n % 1_000_000_000)


def _quat(theta: float):
    from foxglove.messages import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0))


def _pose(x: float, y: float, z: float, yaw: float):
    from foxglove.messages import Pose, Vector3

    return Pose(position=Vector3(x=float(x), y=float(y), z=float(z)), orientation=_quat(float(yaw)))


def _append(path: list, x: float, y: float, th: float) -> None:
    if not path or math.hypot(x - path[-1][0], y - path[-1][1]) >= PATH_STEP_M:
        path.append((float(x), float(y), float(th)))


def _shape_ok(ground: Any, shape: tuple) -> bool:
    return ground is not None and tuple(getattr(ground, "shape", ())) == tuple(shape)
