"""Foxglove live view and MCAP export of a run (``--live [HOST:PORT]``, ``--mcap PATH``).

:class:`FoxgloveSink` is a runner sink (docs/loop.md, "Plugging in: sinks"). The official
Foxglove SDK (``foxglove-sdk``: its WebSocket server and its MCAP writer, in one SDK context)
runs in a **process of its own**, which builds and serialises every message (depth image,
obstacle mask, annotations, transforms, scene, plot channels). On the tick the sink copies a few
numbers out of the :class:`cpsnav.runtime.TickRecord`, pickles them (about 1 KiB) and writes
them with one non-blocking write to a pipe: a record of at most ``PIPE_BUF`` bytes goes whole or
not at all, and when the pipe is full the tick is dropped and counted (``dropped``). When an
image is due (at most 10 Hz live) the depth array is copied into a free shared-memory slot
that the process frees again; no free slot, no image that tick. There is no helper thread in
the loop's process, so nothing there competes with the loop for the interpreter lock. The SDK
server keeps a bounded backlog per client and drops the oldest messages of a client that does
not read, so a stalled or vanished viewer never reaches the pipe, let alone the tick.
``lossless=True`` (lockstep and replay with ``--mcap``: simulated time, no command deadline)
makes the tick wait for room instead (while the process lives) and sends the depth in the
record, so the MCAP file holds every tick.

Every message is stamped with the run's clock (``TickRecord.t``, in ns). Channels (one schema
each, the same live and in the MCAP file): see :data:`TOPICS`.

The world geometry comes in as plain data (:class:`WorldScene`), built by the command line from
``hil`` worlds: this module does not import ``hil``. The SDK is an optional extra
(``pip install 'cpsnav[live]'``), imported only in the serialising process.
"""

from __future__ import annotations

import importlib.util
import json
import math
import multiprocessing
import os
import pickle
import select
import signal
import struct
import threading
import time
from dataclasses import dataclass, replace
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
    "/cpsnav/scene": ("foxglove.SceneUpdate", "world obstacles and goal", "at start, every 2 s, and when a viewer "
                      "subscribes"),
}

#: path channels are re-sent at most this often [s of run time]; a point is kept every PATH_STEP_M
PATH_PERIOD_S = 0.2
#: image channels of a live (not lossless) sink at most this often [Hz]: a person watching needs no
#: more, and the worker's share of the CPU (and of the GIL) stays small
LIVE_IMAGE_HZ = 10.0
PATH_STEP_M = 0.02
SCENE_PERIOD_S = 2.0
#: the serialising process: how long the sink waits for it to start (a fresh interpreter imports
#: the SDK and binds the port) and to finish on close (write what is queued), how often an idle
#: process checks that its parent lives, how often a waiting put re-checks that the process lives [s]
START_TIMEOUT_S = 60.0
CLOSE_TIMEOUT_S = 20.0
PARENT_POLL_S = 0.5
PUT_RETRY_S = 0.2
#: the serialising process runs this much nicer than the loop's process. 0: at +10 on a machine
#: shared with other nice-0 work (load 14 on 2 cores) it got so little CPU that it published 8
#: of 90 ticks (the rest dropped); the loop does not need it (the process cannot block the tick)
PROCESS_NICE = 0
#: shared-memory slots for the depth of imaged frames (live): a frame finds none free (the
#: process is behind) and is not imaged
IMAGE_SLOTS = 3
#: after the process said it is done (the MCAP file complete), it may take this long to stop the
#: server before it is ended [s]
SERVER_STOP_GRACE_S = 2.0
#: at the end the server stays up at most this long for viewers to receive what is queued for
#: them (the run's end event last); it stops as soon as every viewer has gone. The SDK's stop()
#: closes a viewer that is behind with its queued messages unsent (seen with foxglove-sdk 0.30.3:
#: a reader 5 ms per message behind got 143 of 300, the end event not among them) [s]
END_LINGER_S = 3.0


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
#: the decision diagnostics the channels show (flat recorded keys, docs/loop.md)
_DIAG_KEYS = ("v_d", "omega_d", "v_c", "omega_c", "s1", "s2", "xe", "ye", "theta_e", "stop", "command_lost",
              "frame_lost", "regime", "xc_n", "passage_width_m", "g_stopped", "obstacle_fraction", "center_depth_m",
              "min_obstacle_depth_m", "g_v_d", "g_omega_d")


@dataclass(frozen=True)
class _Image:
    """A frame to image: the depth array (lossless: in the record itself), or where it was
    copied (``slot``: shared-memory name, slot index, shape, dtype), its seq, and the loop's
    guidance output for it (passage width, centroid in pixels; None if unknown)."""

    depth_m: Any
    seq: int | None
    gout: Any
    slot: tuple | None = None


@dataclass(frozen=True)
class _Snap:
    """What the serialising process needs of one tick: plain numbers, the image if one is due."""

    t: float
    k: int
    reason: str | None
    command: tuple | None
    odometry: tuple | None          # (x, y, θ, v, ω)
    truth: tuple | None             # (x, y, θ, v, ω), simulation
    diag: dict
    frames_lost: int
    commands_lost: int
    clearance_m: float | None
    dropped: int
    image: _Image | None


@dataclass(frozen=True)
class _Start:
    t: float
    text: str
    goal: tuple | None              # (x, y, radius), odometry frame
    scene: WorldScene | None
    world_frame: bool
    guidance_params: Any
    ground: Any


@dataclass(frozen=True)
class _End:
    t: float
    text: str


def _flat(diag: Any) -> dict:
    """The diagnostics the channels show, by recorded key, from a dict or a typed record
    (``to_dict``)."""
    if diag is None:
        return {}
    m = diag if isinstance(diag, dict) else diag.to_dict()
    return {k: m[k] for k in _DIAG_KEYS if k in m}


def _default_goal_radius() -> float:
    from cpsnav.runtime import GOAL_RADIUS_M

    return GOAL_RADIUS_M


def _pose5(p: Any) -> tuple | None:
    if p is None:
        return None
    return (float(p.x_m), float(p.y_m), float(p.theta_rad), float(p.v_mps), float(p.omega_radps))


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
    one MCAP file (``mcap=PATH``) through the Foxglove SDK, in a serialising process of its own
    (module docstring).

    ``scene``: the world's geometry (:class:`WorldScene`) or None; ``scene_for(info)``: or the
    scene made from the :class:`cpsnav.runtime.RunInfo` at the start (replay: the recorded
    world), None if unknown; ``guidance_params``: the config's ``GuidanceParams`` (ROI and
    segmentation for the mask); ``guidance_output()``: the loop's newest ``GuidanceOutput``
    (passage width, centroid in pixels), read on the tick when a frame is imaged;
    ``world_frame``: odometry shares the world frame (simulation: its origin is the start pose
    in world coordinates), published as an identity world→odom transform (with ``scene_for``:
    whenever it gives a scene).

    The process starts in the constructor and binds the server before it returns (an address in
    use raises :class:`LiveError` before the run starts). ``port``: the bound port.
    ``dropped``: ticks not streamed (pipe full, or the process gone); ``published``: ticks the
    process streamed (known after :meth:`close`). ``image_hz``: the image channels (depth, mask,
    annotations, guidance) at most this often (frames in between are not sent and are counted in
    ``images_skipped``; not with ``lossless``). ``error``: what went wrong in the process (a
    line), else None."""

    def __init__(self, *, live: tuple[str, int] | None = None, mcap: str | Path | None = None,
                 scene: WorldScene | None = None, scene_for: Callable[[Any], WorldScene | None] | None = None,
                 guidance_params: Any = None, ground: Any = None, guidance_output: Callable[[], Any] | None = None,
                 world_frame: bool = False, queue_size: int = 8, lossless: bool = False,
                 allow_overwrite: bool = False, image_hz: float | None = None,
                 start_timeout_s: float = START_TIMEOUT_S):
        if live is None and mcap is None:
            raise ValueError("FoxgloveSink: nothing to do (neither live nor mcap)")
        if importlib.util.find_spec("foxglove") is None:
            raise LiveError("--live/--mcap need the Foxglove SDK: pip install 'cpsnav[live]'")
        self.scene = scene
        self.scene_for = scene_for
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
        self.error: str | None = None
        self.port: int | None = None
        self.mcap_path = None if mcap is None else Path(mcap)
        self._closed = False
        self._ready = False
        self._proc = None
        if self.mcap_path is not None:
            p = self.mcap_path
            if p.exists() and not allow_overwrite:
                raise LiveError(f"--mcap {p}: file exists (not overwritten)")
            if not p.parent.is_dir():
                raise LiveError(f"--mcap {p}: no such directory {p.parent}")
        ctx = multiprocessing.get_context("spawn")   # a fresh interpreter: no threads or locks inherited
        # the records go down a pipe that the tick writes itself, without waiting (no feeder
        # thread in this process): a record of at most PIPE_BUF bytes is written whole or not at
        # all; the pipe holds about ``queue_size`` records of that size
        rd, self._wr = ctx.Pipe(duplex=False)
        self._wfd = self._wr.fileno()
        os.set_blocking(self._wfd, False)
        try:
            import fcntl

            fcntl.fcntl(self._wfd, fcntl.F_SETPIPE_SZ, max(1, int(queue_size)) * select.PIPE_BUF)
        except (ImportError, AttributeError, OSError):   # not Linux: the system's pipe size
            pass
        self._broken = False     # a record was cut short (the process died mid-write): no more
        self._slots: _Slots | None = None
        self._back, back_w = ctx.Pipe(duplex=False)   # the process's few messages, written synchronously
        opts = (None if live is None else (str(live[0]), int(live[1])),
                None if mcap is None else str(mcap), bool(allow_overwrite))
        self._proc = ctx.Process(target=_serve, args=(rd, back_w, opts), name="cpsnav-live", daemon=True)
        self._proc.start()
        rd.close()
        back_w.close()
        msg = self._await(start_timeout_s)
        if msg is None or msg[0] != "ready":
            if msg is None:
                self._proc.join(PUT_RETRY_S)   # silent: gone (its pipe closed) or still starting
            why = msg[1] if msg is not None else (f"the live process did not start within {start_timeout_s:g} s"
                                                  if self._proc.is_alive() else
                                                  f"the live process ended (exit code {self._proc.exitcode}; a "
                                                  f"script that makes the sink needs the `if __name__ == "
                                                  f"'__main__':` guard)")
            self.close()
            raise LiveError(why)
        self.port = msg[1]
        self._ready = True

    @property
    def pid(self) -> int | None:
        """The serialising process's id."""
        return None if self._proc is None else self._proc.pid

    def _await(self, timeout_s: float):
        """The process's next message, or None if it is gone or silent for ``timeout_s``."""
        try:
            if self._back.poll(timeout_s):
                return self._back.recv()
        except (EOFError, OSError):   # the process is gone
            pass
        return None

    # ------------------------------------------------------------------ sink interface
    def bind_stack(self, stack: Any) -> None:
        """Called by :class:`cpsnav.runtime.Runner`: the loop whose newest guidance output
        (passage width, centroid in pixels) the annotations show."""
        if self.guidance_output is None:
            self.guidance_output = lambda: getattr(stack, "_gout", None)

    def on_start(self, info: Any) -> None:
        self._put(("start", self.start_record(info)), force=True)

    def start_record(self, info: Any) -> _Start:
        """What the process gets at the start: the scene, frames, goal, segmentation inputs."""
        ground = self.ground if self.ground is not None else getattr(info, "ground", None)
        gp = self.guidance_params
        if gp is None:
            gp = getattr(getattr(info, "config", None), "guidance", None)
        scene, world_frame = self.scene, self.world_frame
        if scene is None and self.scene_for is not None:
            try:
                scene = self.scene_for(info)
            except Exception:  # noqa: BLE001 - no scene is not a reason to stop a run
                scene = None
            world_frame = world_frame or scene is not None
        goal = None
        if getattr(info, "goal", None) is not None:
            goal = (float(info.goal[0]), float(info.goal[1]), float(info.goal_radius_m or _default_goal_radius()))
        cfg = getattr(info, "config", None)
        text = (f"run started: world {getattr(info, 'world', None) or '-'}, seed {getattr(info, 'seed', '-')}, "
                f"guidance {getattr(getattr(cfg, 'guidance', None), 'mode', '-')}, "
                f"law {getattr(getattr(cfg, 'control', None), 'law', '-')}")
        return _Start(float(info.t), text, goal, scene, world_frame, gp, ground)

    def on_tick(self, rec: Any) -> None:
        if self._closed:
            self.dropped += 1
            return
        snap = self.snapshot(rec)
        slot = None
        if snap.image is not None and not self.lossless:
            # the depth goes by shared memory (one copy); no free slot: this frame is not imaged
            slot = self._take_slot(snap.image.depth_m)
            snap = replace(snap, image=None if slot is None else replace(snap.image, depth_m=None, slot=slot))
            if slot is None:
                self.images_skipped += 1
        if not self._send(("tick", snap), None if self.lossless else False):
            self.dropped += 1
            if slot is not None:
                self._slots.give_back(slot[2])

    def _take_slot(self, depth: Any) -> tuple | None:
        import numpy as np

        a = np.ascontiguousarray(depth)
        if self._slots is None:
            try:
                self._slots = _Slots(a.nbytes, IMAGE_SLOTS)
            except OSError:   # no shared memory here: no images
                return None
        return self._slots.take(a)

    def snapshot(self, rec: Any) -> _Snap:
        """What the process gets of one tick (plain numbers; the frame's depth array when an
        image is due, see ``image_hz``)."""
        d = rec.decision
        image = None
        fr = rec.frame
        if fr is not None:
            if self.image_hz is None or self._last_img_t is None or rec.t - self._last_img_t >= 1.0 / self.image_hz - 1e-6:
                self._last_img_t = rec.t
                gout = None
                if self.guidance_output is not None:
                    try:
                        gout = self.guidance_output()
                    except Exception:  # noqa: BLE001 - a viewer never breaks the loop
                        gout = None
                image = _Image(fr.depth_m, getattr(fr, "seq", None), gout)
            else:
                self.images_skipped += 1
        return _Snap(float(rec.t), int(rec.k), None if d is None else d.reason, rec.command, _pose5(rec.odometry),
                     _pose5(rec.truth), _flat(d), int(rec.frames_lost),
                     int(rec.commands_lost), rec.clearance_m, self.dropped, image)

    def on_end(self, outcome: Any) -> None:
        t = outcome.t_last if outcome.t_last is not None else 0.0
        self._put(("end", _End(float(t), f"run ended: {outcome.end_reason}, {outcome.ticks} ticks, robot stopped: "
                                         f"{outcome.robot_stopped}, viewer dropped {self.dropped} ticks")), force=True)
        self.close()

    def _put(self, item: tuple, force: bool = False) -> None:
        """A tick never waits for the process unless the sink is lossless (then only while the
        process lives); a full pipe drops the tick and counts it."""
        wait = CLOSE_TIMEOUT_S if force else (None if self.lossless else False)
        if (self._closed or not self._send(item, wait)) and item[0] == "tick":
            self.dropped += 1

    def _send(self, item: tuple, wait: float | None | bool) -> bool:
        """Write one record (mp.connection framing: a 4-byte length, then the pickle).
        ``wait=False``: one non-blocking write of at most PIPE_BUF bytes, whole or nothing;
        otherwise write it all, waiting for room while the process lives (at most ``wait``
        seconds; None: as long as it lives)."""
        if self._broken:
            return False
        data = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        buf = struct.pack("!i", len(data)) + data
        if wait is False:
            if len(buf) > select.PIPE_BUF:
                return False
            try:
                return os.write(self._wfd, buf) == len(buf)
            except OSError:   # BlockingIOError: the pipe is full; BrokenPipeError: the process is gone
                return False
        deadline = None if wait is None else time.monotonic() + float(wait)
        view = memoryview(buf)
        while view:
            try:
                view = view[os.write(self._wfd, view):]
                continue
            except BlockingIOError:
                pass
            except OSError:
                self._broken = len(view) < len(buf)
                return False
            if not self._proc.is_alive() or (deadline is not None and time.monotonic() >= deadline):
                self._broken = len(view) < len(buf)
                return False
            select.select([], [self._wfd], [], PUT_RETRY_S)   # room in the pipe, or look again
        return True

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        """Let the process write what is queued, close the MCAP file and stop the server; wait
        for it (at most ``timeout_s`` for each step, then it is killed). Idempotent."""
        if self._closed:
            return
        self._closed = True
        p = self._proc
        if p is None:
            return
        done = None
        if p.is_alive() and self._send(("stop", None), timeout_s):
            while True:
                msg = self._await(timeout_s)
                if msg is None or msg[0] == "done":
                    done = msg
                    break
        # after "done" the MCAP file is complete; the process then stops the server, which
        # waits for every client (a stalled one: for ever), so it gets a grace period, then ends
        p.join(END_LINGER_S + SERVER_STOP_GRACE_S if done is not None else timeout_s)
        if p.is_alive():
            p.kill()
            p.join(timeout_s)
        if done is not None:
            self.published = int(done[1]["published"])
            if done[1]["error"] and self.error is None:
                self.error = done[1]["error"]
        elif self.error is None and self._ready:
            self.error = f"the live process ended early (exit code {p.exitcode})"
        self._wr.close()
        self._back.close()
        if self._slots is not None:
            self._slots.release()
            self._slots = None


class _Slots:
    """``n`` slots of ``size`` bytes in one shared-memory block, each with a flag byte at the
    start of the block (0 free, 1 filled): the tick fills a free one (one copy) and sets its
    flag; the process copies it out and clears the flag. Each flag has one writer at a time."""

    def __init__(self, size: int, n: int):
        from multiprocessing import shared_memory

        self.size, self.n = int(size), int(n)
        self.shm = shared_memory.SharedMemory(create=True, size=self.n + self.n * self.size)
        self.shm.buf[:self.n] = bytes(self.n)

    @staticmethod
    def view(shm: Any, n: int, i: int, shape: tuple, dtype: str):
        """Slot ``i`` of a block of ``n`` slots, as an array (in the process)."""
        import numpy as np

        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        return np.ndarray(shape, dtype=dtype, buffer=shm.buf, offset=n + i * size)

    def take(self, a: Any) -> tuple | None:
        """Copy ``a`` into a free slot: (name, slots, index, shape, dtype), or None (none free,
        or not this size)."""
        import numpy as np

        if a.nbytes != self.size:
            return None
        flags = self.shm.buf
        for i in range(self.n):
            if flags[i] == 0:
                np.ndarray(a.shape, dtype=a.dtype, buffer=self.shm.buf, offset=self.n + i * self.size)[...] = a
                flags[i] = 1
                return (self.shm.name, self.n, i, a.shape, a.dtype.str)
        return None

    def give_back(self, i: int) -> None:
        self.shm.buf[i] = 0

    def release(self) -> None:
        try:
            self.shm.close()
        finally:
            self.shm.unlink()


# ------------------------------------------------------------------------------- the process
def _serve(q: Any, back: Any, opts: tuple) -> None:
    """The serialising process: start the SDK's server and MCAP writer, say ``ready`` (or
    ``error``) on the pipe ``back``, publish what arrives until ``stop`` (or until the parent is
    gone), close the MCAP file, say ``done`` with the count of published ticks and the first
    error, then stop the server."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(s, signal.SIG_IGN)   # a Ctrl-C reaches the whole group: the parent ends this process
    if PROCESS_NICE:
        try:
            os.nice(PROCESS_NICE)
        except OSError:   # not allowed here: same priority as the loop
            pass
    try:
        pub = _Publisher(*opts)   # binds the port first: an address in use is reported at once
        # then everything the first frame needs, before "ready": importing cpsnav.guidance loads
        # numba (about 1 s of CPU), which at the first image would fill the pipe and drop ticks
        import cpsnav.guidance  # noqa: F401
        import foxglove.messages  # noqa: F401
        import numpy  # noqa: F401
    except LiveError as exc:
        back.send(("error", str(exc)))
        return
    except Exception as exc:  # noqa: BLE001 - reported to the parent as one line
        back.send(("error", f"the live view could not start: {type(exc).__name__}: {exc}"))
        return
    back.send(("ready", pub.port))
    parent = multiprocessing.parent_process()
    try:
        while True:
            try:
                if not q.poll(PARENT_POLL_S):
                    if parent is not None and not parent.is_alive():
                        break
                    continue
                kind, item = q.recv()
            except (EOFError, OSError):   # the parent closed the pipe or is gone
                break
            if kind == "stop":
                break
            pub.handle(kind, item)
    finally:
        pub.close_writer()
        try:
            back.send(("done", {"published": pub.published, "error": pub.error}))
        except OSError:   # the parent is gone
            pass
        pub.close()


class _Listener:
    """The SDK server's callbacks (on its own thread): a viewer that subscribes to the scene gets
    it with the next tick instead of at the next period (it changes rarely)."""

    def __init__(self, pub: "_Publisher"):
        self.pub = pub

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if getattr(channel, "topic", None) == "/cpsnav/scene":
            self.pub.scene_wanted = True
        with self.pub.viewers_changed:
            self.pub.viewers.setdefault(client.id, set()).add(getattr(channel, "id", None))

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """Also called for each of its subscriptions when a viewer disconnects."""
        with self.pub.viewers_changed:
            subs = self.pub.viewers.get(client.id)
            if subs is not None:
                subs.discard(getattr(channel, "id", None))
                if not subs:
                    del self.pub.viewers[client.id]
            self.pub.viewers_changed.notify_all()

    def __getattr__(self, name: str):   # the SDK calls every other callback too: nothing to do
        if name.startswith("on_"):
            return lambda *args, **kwargs: None
        raise AttributeError(name)


class _Publisher:
    """The SDK side (in the serialising process): one context, its server and MCAP writer, the
    channels, and what the channels need across ticks (paths, last scene and image times)."""

    def __init__(self, live: tuple[str, int] | None, mcap: str | None, allow_overwrite: bool):
        import foxglove

        self._ctx = foxglove.Context()
        self.server = None
        self.writer = None
        self.port: int | None = None
        self.published = 0
        self.error: str | None = None
        if live is not None:
            host, port = live
            try:
                self.server = foxglove.start_server(name="cpsnav", host=host, port=int(port), context=self._ctx,
                                                    server_listener=_Listener(self))
            except Exception as exc:  # noqa: BLE001 - the SDK raises RuntimeError(FoxgloveError: ...)
                msg = str(exc).split(": ", 1)[-1] if "FoxgloveError" in str(exc) else str(exc)
                raise LiveError(f"--live {host}:{port}: cannot listen ({msg})") from None
            self.port = int(self.server.port)
        if mcap is not None:
            try:
                from foxglove.mcap import MCAPCompression, MCAPWriteOptions

                self.writer = foxglove.open_mcap(mcap, allow_overwrite=allow_overwrite, context=self._ctx,
                                                 writer_options=MCAPWriteOptions(compression=MCAPCompression.Lz4))
            except Exception as exc:  # noqa: BLE001
                self.close()
                raise LiveError(f"--mcap {mcap}: cannot write ({exc})") from None
        self._make_channels()
        self.start = _Start(0.0, "", None, None, False, None, None)
        self._path: list = []
        self._path_true: list = []
        self._last_path_t: float | None = None
        self._last_scene_t: float | None = None
        self.scene_wanted = False   # a viewer subscribed to the scene: send it with the next tick
        self.viewers: dict = {}     # client id -> ids of the channels it is subscribed to
        self.viewers_changed = threading.Condition()
        self._shm: dict = {}        # the parent's image slots, attached by name
        self._lost = (0, 0)

    def handle(self, kind: str, item: Any) -> None:
        try:
            if kind == "tick":
                self._publish_tick(item)
                self.published += 1
            elif kind == "start":
                self.start = item
                self._log("Info", item.text, item.t)
                self._publish_scene(item.t)
            elif kind == "end":
                self._log("Info", item.text, item.t)
        except Exception as exc:  # noqa: BLE001 - reported at the end, never raised into the loop
            if self.error is None:
                self.error = f"{type(exc).__name__}: {exc}"

    def close_writer(self) -> None:
        """Finish the MCAP file (its summary and index)."""
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception as exc:  # noqa: BLE001 - reported to the parent
                if self.error is None:
                    self.error = f"--mcap: closing the file failed: {exc}"
            finally:
                self.writer = None

    def close(self) -> None:
        """Close the MCAP file, then stop the server (the SDK waits for every client to go: a
        client that stopped reading holds it, until the parent ends this process)."""
        self.close_writer()
        for shm in self._shm.values():
            shm.close()
        self._shm.clear()
        if self.server is not None:
            # let the viewers receive what is queued for them (the end event last): until every
            # viewer has gone, at most END_LINGER_S
            with self.viewers_changed:
                self.viewers_changed.wait_for(lambda: not self.viewers, END_LINGER_S)
            try:
                self.server.stop()
            finally:
                self.server = None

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

    def _log(self, level: str, text: str, t: float) -> None:
        from foxglove.messages import Log, LogLevel

        self.ch_log.log(Log(timestamp=_ts(t), level=getattr(LogLevel, level), message=text, name="cpsnav"),
                        log_time=_ns(t))

    def _publish_scene(self, t: float) -> None:
        from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, LinePrimitive,
                                       LinePrimitiveLineType, Point3, SceneEntity, SceneUpdate, Vector3)

        self._last_scene_t = t
        st = self.start
        sc = st.scene
        if sc is not None:
            frame, goal = sc.frame, sc.goal
        else:   # no world: the run's goal (odometry frame), if any
            frame, goal = "odom", st.goal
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

        t, ns, dg = s.t, _ns(s.t), s.diag
        ts = _ts(t)
        if s.image is not None:
            self._publish_frame(s, ts, ns)
        # transforms
        if self.start.world_frame:
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="odom",
                                          translation=Vector3(), rotation=Quaternion(w=1.0)), log_time=ns)
        od = s.odometry
        if od is not None:
            x, y, th = od[0], od[1], od[2]
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="odom", child_frame_id="base_link",
                                          translation=Vector3(x=x, y=y), rotation=_quat(th)), log_time=ns)
            _append(self._path, x, y, th)
        tr = s.truth
        if tr is not None:
            self.ch_tf.log(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="base_link_true",
                                          translation=Vector3(x=tr[0], y=tr[1]), rotation=_quat(tr[2])), log_time=ns)
            _append(self._path_true, tr[0], tr[1], tr[2])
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
        if self.scene_wanted or self._last_scene_t is None or t - self._last_scene_t >= SCENE_PERIOD_S:
            self.scene_wanted = False
            self._publish_scene(t)
        # plottable numbers
        v, w = (s.command if s.command is not None else (None, None))
        self.ch_ctl.log({
            "t": t, "k": s.k, "reason": s.reason,
            "v_d": _num(dg.get("v_d")), "omega_d": _num(dg.get("omega_d")),
            "v_c": _num(dg.get("v_c")), "omega_c": _num(dg.get("omega_c")),
            "v": _num(v), "omega": _num(w),
            "v_meas": None if od is None else _num(od[3]), "omega_meas": None if od is None else _num(od[4]),
            "v_true": None if tr is None else _num(tr[3]), "omega_true": None if tr is None else _num(tr[4]),
            "s1": _num(dg.get("s1")), "s2": _num(dg.get("s2")),
            "xe": _num(dg.get("xe")), "ye": _num(dg.get("ye")), "theta_e": _num(dg.get("theta_e")),
            "stop": bool(dg.get("stop", False)), "command_lost": bool(dg.get("command_lost", False)),
            "clearance_m": _num(s.clearance_m),
        }, log_time=ns)
        frame_lost = bool(dg.get("frame_lost", False))
        cmd_lost = bool(dg.get("command_lost", False))
        self.ch_links.log({"t": t, "frames_lost": s.frames_lost, "commands_lost": s.commands_lost,
                           "frame_lost": frame_lost, "command_lost": cmd_lost, "viewer_dropped": s.dropped},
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

        im = s.image
        if im.slot is not None:
            name, n, i, shape, dtype = im.slot
            shm = self._shm.get(name)
            if shm is None:
                from multiprocessing import shared_memory

                shm = self._shm[name] = shared_memory.SharedMemory(name=name)
            view = _Slots.view(shm, n, i, shape, dtype)
            try:
                d = np.array(view, dtype=np.float32)   # a copy: the slot is free again at once
            finally:
                del view
                shm.buf[i] = 0
        else:
            d = np.asarray(im.depth_m, dtype=np.float32)
        h, w = d.shape
        with np.errstate(invalid="ignore"):
            mm = np.where(np.isfinite(d) & (d > 0), np.clip(d * 1000.0, 0, 65535), 0).astype(np.uint16)
        fid = "camera"
        self.ch_depth.log(RawImage(timestamp=ts, frame_id=fid, width=w, height=h, encoding="16UC1", step=2 * w,
                                   data=mm.tobytes()), log_time=ns)
        gp = self.start.guidance_params
        ground = self.start.ground
        roi = None
        if gp is not None:
            from cpsnav.guidance import roi_bounds, segment

            mask = segment(d, ground if _shape_ok(ground, d.shape) else None, gp)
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
        g, dg = im.gout, s.diag
        regime = getattr(g, "regime", None) or dg.get("regime")
        xc_n = _num(getattr(g, "xc_n", None) if g is not None else dg.get("xc_n"))
        xc_px = _num(getattr(g, "xc_px", None)) if g is not None else None
        pw = _num(getattr(g, "passage_width_m", None)) if g is not None else _num(dg.get("passage_width_m"))
        stopped = getattr(g, "stopped", None) if g is not None else dg.get("g_stopped")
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

        def gd_(attr: str, key: str | None = None):
            return _num(getattr(g, attr, None)) if g is not None else (_num(dg.get(key)) if key else None)

        gd = {"t": s.t, "seq": im.seq, "regime": regime,
              "regime_code": _REGIMES.get(regime) if regime is not None else None,
              "xc_n": xc_n, "xc_px": xc_px, "passage_width_m": pw,
              "stopped": None if stopped is None else bool(stopped),
              "stop_code": None if stopped is None else int(bool(stopped)),
              "facing": None if g is None else bool(getattr(g, "facing", False)),
              "obstacle_fraction": gd_("obstacle_fraction", "obstacle_fraction"),
              "valid_fraction": gd_("valid_fraction"),
              "center_depth_m": gd_("center_depth_m", "center_depth_m"),
              "min_obstacle_depth_m": gd_("min_obstacle_depth_m", "min_obstacle_depth_m"),
              "v_d": gd_("v_d_mps", "g_v_d"), "omega_d": gd_("omega_d_radps", "g_omega_d"),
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
