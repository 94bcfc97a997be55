"""A serial line nobody answers on, for connect-timeout tests (on ``sys.path`` through pytest's
``pythonpath = tests``).

A timeout is measured from the client's first byte on the line, not from the call: what comes
before it (argument parsing, imports, opening the port) is no part of the handshake, and on a
loaded host it alone took 1.7 s (a CLI test timed the whole ``main()`` and failed at 2.7 s for
a 1 s timeout).
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty

__all__ = ["SilentLine"]


class SilentLine:
    """A raw pty; :attr:`device` is its slave. The master side is read (never answered) on a
    thread that notes when the first byte came (:attr:`first_byte_s`, ``time.monotonic``)."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)
        self.first_byte_s: float | None = None
        self.bytes_in = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="silent-line", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if data and self.first_byte_s is None:
                self.first_byte_s = time.monotonic()
            self.bytes_in += len(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "SilentLine":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
