"""Threaded wrapper around :class:`p2os.connection.Connection` over any pyserial URL.

    with p2os.connect("socket://127.0.0.1:8101") as robot:
        robot.enable()
        while running:
            robot.command(0.3, 0.0)      # renews the lease; call at least every lease_s
        # leaving the block: zero velocity, ENABLE 0, CLOSE 1, port closed

One reader thread reads the port (with a read timeout, never a busy loop), feeds the core and
writes what :meth:`Connection.tick` returns. With ``resend_in_tick=False`` (the default here)
that is only handshake bytes, the single zero command at lease expiry and the close sequence:
every motion frame comes from the owner's :meth:`Robot.command` call. When the device vanishes
(``SerialException``), the port is closed and reopened at most every ``reopen_s``; the core
reports ``ConnectionLost`` after ``lost_link_s``; :meth:`Robot.reconnect` resyncs (motors stay
disabled until :meth:`Robot.enable`).
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import fields, replace
from typing import Callable

import serial

from p2os.connection import BaudChange, ConnectFailed, Connection, ConnectionConfig, Event, State
from p2os.errors import ConnectionLostError
from p2os.errors import ConnectTimeout, EStopActive, MotorsNotEnabled, P2OSError, PortError
from p2os.models import RobotModel
from p2os.odometry import Odometry

__all__ = ["Robot", "connect", "open_port"]

_CFG_FIELDS = {f.name for f in fields(ConnectionConfig)}


def _check_url(url: str, baud: int) -> None:
    """Reject what pyserial would report obscurely (``socket://host`` without a port gives
    "'<=' not supported ...", port 99999 gives "'debug|info|warning|error'")."""
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise PortError(f"cannot open {url}: baud rate must be a positive integer, got {baud!r}")
    scheme, sep, rest = url.partition("://")
    if sep and scheme.lower() in ("socket", "rfc2217"):
        hostport = rest.split("?", 1)[0].rstrip("/")
        host, colon, port = hostport.rpartition(":")
        if not colon or not host:
            raise PortError(f"cannot open {url}: expected {scheme}://HOST:PORT")
        if not port.isdigit() or not 0 < int(port) <= 65535:
            raise PortError(f"cannot open {url}: port must be 1..65535, got {port!r}")


def open_port(url: str, baud: int = 9600, read_timeout_s: float = 0.05) -> serial.SerialBase:
    """Open a pyserial URL (device path, ``socket://``, ``spy://``, ``rfc2217://``, or any
    registered scheme) in raw 8N1 with a read timeout. Raises PortError."""
    _check_url(url, baud)
    try:
        port = serial.serial_for_url(url, baudrate=baud, timeout=read_timeout_s, write_timeout=2.0,
                                     do_not_open=True)
        port.open()
    except (serial.SerialException, OSError, ValueError) as exc:
        text = str(exc).strip().splitlines()
        raise PortError(f"cannot open {url}: {text[0] if text else type(exc).__name__}") from None
    return port


def _wait_s(timeout_s: float | None) -> float | None:
    """A timeout threading accepts: huge values (1e300 s) overflow its time_t, so clamp them."""
    if timeout_s is None:
        return None
    return min(max(0.0, timeout_s), threading.TIMEOUT_MAX)


def _is_serial_device(url: str) -> bool:
    return "://" not in url


class Robot:
    """A connected robot. Create with :func:`connect`. Thread-safe; one owner should call
    :meth:`command` (the lease) — the reader thread never renews motion."""

    def __init__(self, url: str, *, baud: int, config: ConnectionConfig, model: RobotModel | None,
                 clock: Callable[[], float], reopen_s: float = 0.25, read_timeout_s: float = 0.05,
                 on_event: Callable[[Event], None] | None = None,
                 port_factory: Callable[[], serial.SerialBase] | None = None) -> None:
        self.url = url
        self._clock = clock
        self._conn = Connection(config, model=model)
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._reopen_s = reopen_s
        self._read_timeout_s = read_timeout_s
        self._on_event = on_event
        self._factory = port_factory or (lambda: open_port(url, self._conn.baud, read_timeout_s))
        self._port: serial.SerialBase | None = None
        self._dead_port: serial.SerialBase | None = None
        self._port_error: str | None = None
        self._next_reopen = 0.0
        self._log: collections.deque[Event] = collections.deque(maxlen=256)
        self._counts: collections.Counter[str] = collections.Counter()
        self._last_failure: ConnectFailed | None = None
        self._closed = False
        self._thread: threading.Thread | None = None
        self.reopens = 0

    # ------------------------------------------------------------------ plumbing
    def _dispatch(self, evs: list[Event]) -> None:
        for ev in evs:
            self._counts[type(ev).__name__] += 1
            self._log.append(ev)
            if isinstance(ev, ConnectFailed):
                self._last_failure = ev
            elif isinstance(ev, BaudChange) and self._port is not None:
                try:
                    self._port.flush()
                    self._port.baudrate = ev.baud
                except (serial.SerialException, OSError, ValueError):
                    pass
            if self._on_event is not None:
                self._on_event(ev)
        if evs:
            self._cond.notify_all()

    def _write(self, data: bytes) -> None:
        if not data:
            return
        port = self._port
        if port is None:
            return  # device gone: the core's lost-link timer will notice
        try:
            port.write(data)
        except (serial.SerialException, OSError) as exc:
            self._drop_port(exc)

    def _flush_locked(self) -> None:
        """Advance the core, write its output, dispatch its events (lock held)."""
        now = self._clock()
        self._write(self._conn.tick(now))
        self._dispatch(self._conn.events())

    def _drop_port(self, exc: BaseException) -> None:
        port, self._port = self._port, None
        if port is not None:
            self._dead_port = port
        self._port_error = str(exc) or type(exc).__name__
        self._next_reopen = self._clock() + self._reopen_s
        self._conn.transport_lost(self._port_error, self._clock())
        self._dispatch(self._conn.events())
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - closing a vanished device may fail any way
                pass
        self._cond.notify_all()

    def _try_reopen(self) -> None:
        now = self._clock()
        if now < self._next_reopen:
            return
        self._next_reopen = now + self._reopen_s
        try:
            port = self._dead_port
            if port is not None:
                # reopen the same object: same device path, and an in-process robot survives
                port.open()
            else:
                port = self._factory()
        except (P2OSError, serial.SerialException, OSError, ValueError) as exc:
            self._port_error = str(exc)
            return
        with self._lock:
            self._port = port
            self._port_error = None
            self.reopens += 1
            self._conn.parser.reset()
            self._cond.notify_all()

    def _reader(self) -> None:
        while not self._stop.is_set():
            port = self._port
            if port is None:
                with self._lock:
                    self._flush_locked()
                if self._stop.wait(min(self._reopen_s, self._read_timeout_s)):
                    break
                self._try_reopen()
                continue
            t0 = time.monotonic()
            try:
                n = port.in_waiting
                data = port.read(n if n > 0 else 1)
                if data and port.in_waiting:
                    data += port.read(port.in_waiting)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                with self._lock:
                    if self._port is port:
                        self._drop_port(exc)
                continue
            with self._lock:
                if data:
                    self._conn.feed(data, self._clock())
                self._flush_locked()
            if not data and time.monotonic() - t0 < self._read_timeout_s / 2:
                # a transport that returns at once with nothing: never spin
                if self._stop.wait(self._read_timeout_s):
                    break

    # ------------------------------------------------------------------ lifecycle
    def _start(self, timeout_s: float) -> None:
        self._port = self._factory()
        self._thread = threading.Thread(target=self._reader, name=f"p2os-reader {self.url}", daemon=True)
        with self._lock:
            self._conn.start(self._clock())
            self._flush_locked()
        self._thread.start()
        try:
            self._await_connect(timeout_s)
        except BaseException:
            self._shutdown()
            raise

    def _await_connect(self, timeout_s: float) -> None:
        with self._lock:
            ok = self._cond.wait_for(
                lambda: self._conn.state in (State.READY, State.FAILED, State.CLOSED),
                _wait_s(timeout_s + 0.5))
            if self._conn.state is State.READY:
                return
            fail = self._last_failure
            if fail is not None and self._conn.state is State.FAILED:
                raise fail.error(fail.reason)
            extra = f" (port: {self._port_error})" if self._port_error else ""
            if not ok:
                self._conn.close(self._clock())
                self._flush_locked()
            raise ConnectTimeout(f"no connection to {self.url} within {timeout_s:g} s{extra}")

    def reconnect(self, timeout_s: float = 5.0) -> None:
        """Resync after a lost link (waits for the device to come back). Motors stay disabled."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            if self._closed:
                raise P2OSError("robot is closed")
            if not self._cond.wait_for(lambda: self._port is not None, _wait_s(timeout_s)):
                raise PortError(f"cannot reopen {self.url}: {self._port_error or 'device absent'}")
            self._last_failure = None
            self._conn.start(self._clock())
            self._flush_locked()
        self._await_connect(max(0.1, deadline - time.monotonic()))

    def close(self) -> None:
        """Zero velocity, ENABLE 0, CLOSE 1, stop the reader, close the port. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._conn.close(self._clock())
                self._flush_locked()
                port = self._port
                if port is not None:
                    try:
                        port.flush()
                    except (serial.SerialException, OSError):
                        pass
            finally:
                pass
        self._shutdown()

    def _shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread() and self._thread.is_alive():
            self._thread.join(timeout=2.0)
        with self._lock:
            port, self._port = self._port, None
            self._closed = True
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001
                pass

    def __enter__(self) -> "Robot":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ owner API
    def command(self, v_mps: float, omega_radps: float, lease_s: float | None = None) -> tuple[float, float]:
        """Command (v, omega) for ``lease_s`` (default 0.5 s); returns the clamped command."""
        with self._lock:
            try:
                return self._conn.command(v_mps, omega_radps, self._clock(), lease_s)
            finally:
                self._flush_locked()

    def stop(self) -> None:
        with self._lock:
            self._conn.stop(self._clock())
            self._flush_locked()

    def pulse(self) -> None:
        with self._lock:
            self._conn.pulse(self._clock())
            self._flush_locked()

    def enable(self, timeout_s: float = 1.5) -> None:
        """ENABLE 1, then wait until the SIP FLAGS confirm (bit 0 on, bit 5 off)."""
        with self._lock:
            before = self._counts["EnableFailed"]
            self._conn.enable(self._clock())
            self._flush_locked()
            self._cond.wait_for(
                lambda: self._conn.motors_enabled or self._counts["EnableFailed"] > before
                or self._conn.state is not State.READY, timeout_s)
            if self._conn.motors_enabled:
                return
            if self._conn.estop_active:
                raise EStopActive("the robot reports its e-stop: enable refused")
            if self._conn.state is State.LOST:
                raise ConnectionLostError("link lost while enabling")
            self._conn.disable(self._clock())
            self._flush_locked()
            raise MotorsNotEnabled("the robot did not confirm ENABLE (FLAGS bit 0 stayed clear)")

    def disable(self) -> None:
        with self._lock:
            self._conn.disable(self._clock())
            self._flush_locked()

    def estop(self) -> None:
        with self._lock:
            self._conn.estop(self._clock())
            self._flush_locked()

    def set_sonar(self, on: bool) -> None:
        with self._lock:
            self._conn.set_sonar(on, self._clock())
            self._flush_locked()

    def seto(self) -> None:
        with self._lock:
            self._conn.seto(self._clock())
            self._flush_locked()

    def reset_odometry(self, x_m: float = 0.0, y_m: float = 0.0, theta_rad: float = 0.0) -> None:
        with self._lock:
            self._conn.reset_odometry(x_m, y_m, theta_rad)

    def wait_for(self, predicate: Callable[["Robot"], bool], timeout_s: float) -> bool:
        """Wait until ``predicate(robot)`` holds (re-checked after every event); False on timeout."""
        with self._lock:
            return self._cond.wait_for(lambda: predicate(self), _wait_s(timeout_s))

    def wait_event(self, kind: type, timeout_s: float, after: int | None = None) -> bool:
        """Wait until an event of ``kind`` arrives (counted from ``after``, default now)."""
        name = kind.__name__
        with self._lock:
            start = self._counts[name] if after is None else after
            return self._cond.wait_for(lambda: self._counts[name] > start, _wait_s(timeout_s))

    def event_count(self, kind: type) -> int:
        with self._lock:
            return self._counts[kind.__name__]

    # ------------------------------------------------------------------ state
    @property
    def connection(self) -> Connection:
        """The core (for inspection; hold no reference across threads without the lock)."""
        return self._conn

    @property
    def odometry(self) -> Odometry | None:
        return self._conn.odometry

    @property
    def state(self) -> State:
        return self._conn.state

    @property
    def connected(self) -> bool:
        return self._conn.state is State.READY

    @property
    def motors_enabled(self) -> bool:
        return self._conn.motors_enabled

    @property
    def estop_active(self) -> bool:
        return self._conn.estop_active

    @property
    def sync_info(self):
        return self._conn.sync_info

    @property
    def model(self) -> RobotModel | None:
        return self._conn.model

    @property
    def config(self) -> dict:
        return self._conn.config

    @property
    def limits(self):
        return self._conn.limits

    @property
    def port_open(self) -> bool:
        return self._port is not None

    @property
    def transport(self) -> serial.SerialBase | None:
        """The pyserial object currently open (None while the device is absent)."""
        return self._port

    @property
    def recent_events(self) -> list[Event]:
        with self._lock:
            return list(self._log)


def connect(url: str, *, baud: int = 9600, timeout_s: float = 5.0, model: RobotModel | None = None,
            clock: Callable[[], float] = time.monotonic, config: ConnectionConfig | None = None,
            on_event: Callable[[Event], None] | None = None, reopen_s: float = 0.25,
            read_timeout_s: float = 0.05, **cfg) -> Robot:
    """Open ``url`` (any pyserial URL), run the handshake and return a connected :class:`Robot`
    (a context manager). ``cfg`` overrides :class:`ConnectionConfig` fields, e.g.
    ``lost_link_s=1.0, drive="vel2", sonar=False``. Raises PortError, ConnectTimeout,
    UnknownRobot."""
    unknown = set(cfg) - _CFG_FIELDS
    if unknown:
        raise TypeError(f"unknown connection options: {', '.join(sorted(unknown))}")
    if not (isinstance(timeout_s, (int, float)) and timeout_s > 0):
        raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
    base = config or ConnectionConfig(resend_in_tick=False)
    cfg.setdefault("connect_timeout_s", timeout_s)
    cfg.setdefault("baud", baud)
    cfg.setdefault("serial", _is_serial_device(url))
    conf = replace(base, **cfg)
    robot = Robot(url, baud=baud, config=conf, model=model, clock=clock, reopen_s=reopen_s,
                  read_timeout_s=read_timeout_s, on_event=on_event)
    robot._start(timeout_s)
    return robot
