"""Real-time transports around the sans-I/O :class:`hil.emulator.ArcosEmulator`.

- :class:`TcpEmulatorServer`: a MobileSim-style TCP server (default 127.0.0.1:8101), one
  client at a time, the next one accepted after a disconnect; peer EOF counts as CLOSE (docs/protocol.md §4.1),
  and so does a client that sends no byte for the emulator's ``idle_timeout_s`` (3 watchdog
  periods): it is dropped so that the next one can connect.
- :class:`PtyEmulator`: a pseudo-terminal whose slave (``device_path``) a serial client opens.
  The slave is made raw when created and held open for the emulator's lifetime, so a client
  that closes and reopens the device (ARIA does) never makes master reads fail (§8).

Both run the emulator in one background thread on ``clock`` (default ``time.monotonic``),
call ``on_truth(Truth)`` for every SIP cycle, and stop with :meth:`close` (or ``with``). All
emulator calls happen under ``lock``; use :meth:`call` / :attr:`truth` from other threads.
The in-process pyserial scheme ``emu://`` lives in :mod:`hil.urlhandler.protocol_emu`.
"""

from __future__ import annotations

import os
import select
import socket
import threading
import time
import tty
from typing import Any, Callable

from hil.emulator import ArcosEmulator, Truth

__all__ = ["TcpEmulatorServer", "PtyEmulator", "parse_hostport"]

_MAX_WAIT_S = 0.05  # the thread never sleeps longer, so truth cycles are reported promptly


def parse_hostport(text: str, default_host: str = "127.0.0.1", default_port: int = 8101) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``HOST`` or ``PORT`` -> (host, port). ValueError on bad input."""
    text = text.strip()
    if not text:
        return default_host, default_port
    if text.startswith("["):  # [v6]:port
        host, _, rest = text[1:].partition("]")
        port_s = rest[1:] if rest.startswith(":") else ""
    elif text.count(":") == 1:
        host, port_s = text.split(":")
    elif text.isdigit():
        host, port_s = "", text
    else:
        host, port_s = text, ""
    host = host or default_host
    if port_s == "":
        return host, default_port
    if not port_s.isdigit() or not 0 <= int(port_s) <= 65535:
        raise ValueError(f"bad port in {text!r}: expected 0..65535")
    return host, int(port_s)


class _EmulatorThread:
    """Shared machinery: the emulator, its lock, a wake-up pipe and the thread."""

    def __init__(self, emulator: ArcosEmulator | Callable[[], ArcosEmulator] | None,
                 clock: Callable[[], float], on_truth: Callable[[Truth], None] | None, name: str) -> None:
        if emulator is None:
            emulator = ArcosEmulator()  # one robot that persists across connections
        if isinstance(emulator, ArcosEmulator):
            self._factory = None
            self.emulator = emulator
        elif callable(emulator):
            self._factory = emulator
            self.emulator = emulator()
        else:
            raise TypeError("emulator must be an ArcosEmulator or a factory returning one")
        self.clock = clock
        self.on_truth = on_truth
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._thread = threading.Thread(target=self._run_guarded, name=name, daemon=True)
        self.error: BaseException | None = None
        self.bytes_in = 0
        self.bytes_out = 0
        self.bytes_dropped = 0

    def call(self, fn: Callable[[ArcosEmulator], Any]) -> Any:
        """Run ``fn(emulator)`` under the lock (the core is not thread-safe)."""
        with self.lock:
            return fn(self.emulator)

    @property
    def truth(self) -> Truth:
        with self.lock:
            return self.emulator.truth

    def _start(self) -> None:
        with self.lock:
            self.emulator.step(self.clock())  # anchor the emulator's time grid now
        self._thread.start()

    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # pragma: no cover - surfaced via .error
            self.error = exc

    def _run(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _timeout(self) -> float:
        with self.lock:
            dl = self.emulator.next_deadline()
        if dl is None:
            return _MAX_WAIT_S
        return max(0.0, min(_MAX_WAIT_S, dl - self.clock()))

    def _emit_truth(self) -> None:
        with self.lock:
            truths = self.emulator.pop_truth_log()
        if self.on_truth is not None:
            for t in truths:
                self.on_truth(t)

    def _drain_wake(self) -> None:
        try:
            while os.read(self._wake_r, 64):
                pass
        except BlockingIOError:
            pass

    def close(self) -> None:
        """Stop the thread and release the transport (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        try:
            os.write(self._wake_w, b"x")
        except OSError:  # pragma: no cover
            pass
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        self._release()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def _release(self) -> None:  # pragma: no cover - overridden
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class TcpEmulatorServer(_EmulatorThread):
    """Serve the emulator on TCP. ``port=0`` picks a free port (see :attr:`address`).

    ``emulator``: an instance (one robot that persists across connections) or a factory
    (a fresh robot per connection). ``eof_is_close=False`` leaves the robot OPEN when a client
    vanishes (a half-open link, for stale-link tests over TCP). Raises OSError if the address
    cannot be bound.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8101,
                 emulator: ArcosEmulator | Callable[[], ArcosEmulator] | None = None,
                 clock: Callable[[], float] = time.monotonic, *,
                 on_truth: Callable[[Truth], None] | None = None, eof_is_close: bool = True) -> None:
        super().__init__(emulator, clock, on_truth, name="emu-tcp")
        self.eof_is_close = eof_is_close
        try:
            self._listener = socket.create_server((host, port), backlog=1)
        except OSError:
            os.close(self._wake_r)
            os.close(self._wake_w)
            raise
        self.address: tuple[str, int] = self._listener.getsockname()[:2]
        self._client: socket.socket | None = None
        self.connections = 0
        self.idle_drops = 0           # clients dropped for sending nothing for idle_timeout_s
        self.connected = threading.Event()
        self._start()

    @property
    def url(self) -> str:
        return f"tcp://{self.address[0]}:{self.address[1]}"

    def _drop_client(self, eof: bool) -> None:
        c = self._client
        self._client = None
        self.connected.clear()
        if c is not None:
            try:
                c.close()
            except OSError:  # pragma: no cover
                pass
        with self.lock:
            if eof and self.eof_is_close:
                self.emulator.disconnect(self.clock())

    def _run(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                out = self.emulator.step(self.clock())
            if out:
                if self._client is not None:
                    try:
                        self._client.sendall(out)
                        self.bytes_out += len(out)
                    except OSError:
                        self._drop_client(eof=True)
                else:
                    self.bytes_dropped += len(out)
            self._emit_truth()
            if self._client is not None:
                with self.lock:
                    idle = self.emulator.idle_timeout_s
                    gone = idle is not None and self.emulator.client_idle_s(self.clock()) >= idle
                if gone:   # silent for a few watchdog periods: release it for the next client
                    self._drop_client(eof=True)
                    self.idle_drops += 1   # counted once done: who sees the count sees the drop
                    continue
            watch = [self._wake_r, self._client if self._client is not None else self._listener]
            try:
                ready, _, _ = select.select(watch, [], [], self._timeout())
            except (OSError, ValueError):
                break
            if self._wake_r in ready:
                self._drain_wake()
            if self._client is None and self._listener in ready:
                try:
                    conn, _ = self._listener.accept()
                except OSError:
                    continue
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn.settimeout(2.0)
                with self.lock:
                    if self._factory is not None:
                        self.emulator = self._factory()
                        self.emulator.step(self.clock())
                    self.emulator.client_connected(self.clock())  # a new byte stream begins
                self._client = conn
                self.connections += 1
                self.connected.set()
            elif self._client is not None and self._client in ready:
                try:
                    data = self._client.recv(4096)
                except OSError:
                    data = b""
                if not data:
                    self._drop_client(eof=True)
                    continue
                self.bytes_in += len(data)
                with self.lock:
                    self.emulator.feed(data, self.clock())

    def _release(self) -> None:
        if self._client is not None:
            try:
                self._client.close()
            except OSError:  # pragma: no cover
                pass
            self._client = None
        self._listener.close()


class PtyEmulator(_EmulatorThread):
    """Serve the emulator on a pseudo-terminal; clients open :attr:`device_path`.

    There is no EOF on a serial line: a client that goes away leaves the robot as it was
    (OPEN and streaming, until its watchdog stops it), exactly the stale-link case of §4.3.
    Output the slave side has no room for is dropped (counted in ``bytes_dropped``).
    """

    def __init__(self, emulator: ArcosEmulator | Callable[[], ArcosEmulator] | None = None,
                 clock: Callable[[], float] = time.monotonic, *,
                 on_truth: Callable[[Truth], None] | None = None) -> None:
        super().__init__(emulator, clock, on_truth, name="emu-pty")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)          # a pty slave starts cooked (echo, CR/NL mapping)
        os.set_blocking(self._master, False)
        self.device_path: str = os.ttyname(self._slave)
        self._start()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                out = self.emulator.step(self.clock())
            if out:
                try:
                    n = os.write(self._master, out)
                except BlockingIOError:
                    n = 0
                except OSError:
                    break
                self.bytes_out += n
                self.bytes_dropped += len(out) - n
            self._emit_truth()
            try:
                ready, _, _ = select.select([self._wake_r, self._master], [], [], self._timeout())
            except (OSError, ValueError):
                break
            if self._wake_r in ready:
                self._drain_wake()
            if self._master in ready:
                try:
                    data = os.read(self._master, 4096)
                except BlockingIOError:
                    continue
                except OSError:  # pragma: no cover - cannot happen while we hold the slave
                    break
                if data:
                    self.bytes_in += len(data)
                    with self.lock:
                        self.emulator.feed(data, self.clock())

    def _release(self) -> None:
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:  # pragma: no cover
                pass
