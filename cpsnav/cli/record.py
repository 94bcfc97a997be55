"""``cpsnav record --depth URL --out PATH``: record a depth source to a ROS bag."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cpsnav.cli._args import seconds

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("record", help="record a depth source to a ROS1 .bag, ROS2 sqlite3 or MCAP bag",
                       description="Record depth frames and CameraInfo from a depth source URL. The format "
                                   "follows --out (.bag = one ROS1 file, .mcap = one MCAP file, .db3 = ROS2 bag directory NAME/ "
                                   "holding NAME.db3, anything else = ROS2 bag directory in --format). Never overwrites. "
                                   "Ctrl-C (or SIGTERM/SIGHUP/SIGQUIT) stops cleanly and leaves a complete bag "
                                   "(exit code 128 + signo).")
    p.add_argument("--depth", required=True, metavar="URL", help="depth source URL")
    p.add_argument("--out", required=True, type=Path, metavar="PATH", help="output bag")
    stop = p.add_mutually_exclusive_group()
    stop.add_argument("--seconds", type=seconds, default=None, metavar="S", help="stop after S seconds")
    stop.add_argument("--frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--format", choices=("ros1", "mcap", "sqlite3"), default=None,
                   help="bag format (default: from the --out suffix, else mcap)")
    p.add_argument("--encoding", choices=("32FC1", "16UC1"), default="32FC1",
                   help="depth encoding: 32FC1 metres on /camera/depth/image (default, exact) or "
                        "16UC1 millimetres on /camera/depth/image_raw")
    p.add_argument("--compress", action="store_true", help="compress (ROS1: lz4 chunks in the form ROS 1's rosbag reads; MCAP: zstd chunks; "
                        "sqlite3: zstd per message)")
    p.set_defaults(func=run)


class _Progress:
    """``recording PATH: N frames, T s`` on stderr: refreshed in place on a terminal (else one
    line every ``every_s``), and brought up to date before the closing line, so the last count
    shown is the number of frames written."""

    def __init__(self, stream, every_s: float = 0.5, clock=time.monotonic) -> None:
        self.stream, self.every_s, self.clock = stream, every_s, clock
        self.tty = stream.isatty()
        self.path: Path | str = ""
        self.t0 = clock()
        self._last_t = -float("inf")
        self._n = 0              # frames written so far
        self._shown = 0          # the count the visible progress line gives
        self._open = False       # a tty line without its newline yet

    def elapsed(self) -> float:
        return self.clock() - self.t0

    def _show(self, n: int) -> None:
        line = f"recording {self.path}: {n} frames, {self.elapsed():.1f} s"
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K")
            self._open = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._shown = n

    def update(self, n: int) -> None:
        self._n = n
        now = self.clock()
        if n == 1 or now - self._last_t >= self.every_s:
            self._last_t = now
            self._show(n)

    def done(self, message: str) -> None:
        if self._shown != self._n:  # the line on screen is behind: give the final count
            self._show(self._n)
        if self._open:
            self.stream.write("\n")
            self._open = False
        self.stream.write(message + "\n")
        self.stream.flush()


def run(args) -> int:
    from cpsnav.cli import CliError

    if args.frames is not None and args.frames < 1:
        raise CliError("--frames must be >= 1")
    import hil  # noqa: F401 - registers the sim: depth scheme
    from cpsnav import signals
    from cpsnav.depth import open_source
    from cpsnav.record import Recorder

    progress = _Progress(sys.stderr)
    n = 0
    stopped = signals.stop_requested
    with signals.cooperative():  # INT/TERM/HUP/QUIT: stop after the current frame, close the bag
        with open_source(args.depth) as src, \
                Recorder(args.out, args.format, depth_encoding=args.encoding, compress=args.compress) as rec:
            progress.path = rec.path
            try:
                while not stopped():
                    if args.seconds is not None and progress.elapsed() >= args.seconds:
                        break
                    frame = src.read()
                    if frame is None:
                        break
                    rec.write_depth(frame)
                    n += 1
                    progress.update(n)
                    if args.frames is not None and n >= args.frames:
                        break
            except BaseException:
                rec.close()
                progress.done(f"cpsnav record: stopped after {n} frames; {rec.path} closed")
                raise
    what = "" if rec.single_file else f" (ROS 2 bag directory: metadata.yaml + {rec.storage_file.name})"
    progress.done(f"cpsnav record: wrote {n} frames to {rec.path}{what}" + (" (interrupted)" if stopped() else ""))
    # Ctrl-C still leaves a complete bag, but the exit code says the run was cut short
    # (128 + signo, like every other command), so scripts do not take it for a finished recording.
    return signals.exit_code() if stopped() else 0
