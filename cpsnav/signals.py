"""One stop path for every terminating signal a process can catch (INT, TERM, HUP, QUIT).

The command line calls :func:`install` once, first thing. From then on the *first* terminating
signal is a stop request and every later one is ignored (recorded, never raised), so a burst of
Ctrl-Cs, or a TERM from a supervisor followed by a HUP from a closing terminal, is one clean stop:
the robot commanded to zero, ENABLE 0, CLOSE, recordings closed with their index, exit code
``128 + signo`` (:func:`exit_code`; 130 for Ctrl-C).

What the first signal does depends on where the main thread is:

- inside :func:`cooperative` (a control loop, a recorder loop, a server loop): it calls the
  block's callbacks (e.g. ``loop.stop_requested.set``) and sets :func:`stop_event`; the loop
  notices at its next tick and stops the robot itself. Nothing is raised.
- elsewhere: it raises :class:`Interrupted` (a ``KeyboardInterrupt``) at once, so ``with`` blocks
  and ``finally`` clauses (``Robot.close``, ``Recorder.close``) run as on Ctrl-C.
- inside :func:`deferred` (a bag write, a close): the raise waits for the end of the block, so a
  signal never lands inside a half-written record.

Without :func:`install` (library use) only SIGINT is Python's, and :func:`deferred` holds it off
the same way, by swapping in a recording handler for the duration of the block.

Pure stdlib; handlers are set from the main thread only (elsewhere everything here is a no-op).
Used by ``cpsnav drive``, ``run``, ``record``, ``emulate``, ``sim --realtime`` and the recorder.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Callable, Iterator

__all__ = ["TERMINATING", "Interrupted", "install", "uninstall", "installed", "settle", "cooperative", "deferred",
           "stop_event", "stop_requested", "first_signal", "exit_code", "signal_name"]

#: the terminating signals a process can catch (those this platform has)
TERMINATING: tuple[int, ...] = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                                     if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """The first terminating signal, raised outside a :func:`cooperative` block."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class _State:
    def __init__(self) -> None:
        self.previous: dict[int, object] = {}
        self.signum: int | None = None
        self.count = 0
        self.event = threading.Event()
        self.callbacks: list[list[Callable[[], None]]] = []   # one list per open cooperative block
        self.deferring = 0
        self.pending = False
        self.pipe: tuple[int, int] | None = None
        self.relay: threading.Thread | None = None


_state = _State()


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handle(signum: int, _frame) -> None:
    # Runs in the main thread between two bytecodes, possibly while that thread holds a lock
    # (an Event's, the robot's): so it takes none. The event and the callbacks are run by the
    # relay thread, woken through a pipe (a plain write(2) is safe here).
    s = _state
    s.count += 1
    if s.signum is not None:
        return  # already stopping: one clean stop, whatever comes after
    s.signum = int(signum)
    if s.pipe is not None:
        try:
            os.write(s.pipe[1], b"!")
        except OSError:  # pragma: no cover - the pipe is gone (uninstall racing a signal)
            pass
    if s.callbacks:
        return
    if s.deferring:
        s.pending = True
        return
    raise Interrupted(signum)


def _relay(rfd: int) -> None:
    """Sets the stop event and runs the open cooperative blocks' callbacks, off the main thread."""
    while True:
        try:
            b = os.read(rfd, 1)
        except OSError:
            return
        if b != b"!":  # EOF or the quit byte from uninstall()
            return
        _state.event.set()
        for cbs in list(_state.callbacks):
            for cb in list(cbs):
                try:
                    cb()
                except Exception:  # noqa: BLE001 - one failing callback must not stop the others
                    pass


def install() -> bool:
    """Route every terminating signal through the stop path (main thread only; idempotent).
    Returns whether the handlers are installed."""
    if _state.previous:
        return True
    if not _main_thread():
        return False
    r, w = os.pipe()
    _state.pipe = (r, w)
    _state.relay = threading.Thread(target=_relay, args=(r,), name="cpsnav-signals", daemon=True)
    _state.relay.start()
    for sig in TERMINATING:
        try:
            _state.previous[sig] = signal.signal(sig, _handle)
        except (OSError, ValueError):  # pragma: no cover - a signal this platform will not hand over
            pass
    return bool(_state.previous)


def uninstall() -> None:
    """Put the previous handlers back and forget any stop request (tests, embedding)."""
    prev, _state.previous = _state.previous, {}
    for sig, h in prev.items():
        try:
            signal.signal(sig, h)  # type: ignore[arg-type]
        except (OSError, ValueError, TypeError):  # pragma: no cover
            pass
    pipe, relay = _state.pipe, _state.relay
    _state.pipe = _state.relay = None
    if pipe is not None:
        os.write(pipe[1], b"q")
        if relay is not None:
            relay.join(timeout=1.0)
        for fd in pipe:
            os.close(fd)
    _state.signum = None
    _state.count = 0
    _state.event = threading.Event()
    _state.callbacks = []
    _state.deferring = 0
    _state.pending = False


def settle() -> None:
    """The command is done and the process is about to exit: ignore terminating signals from now
    on. (Python resets its own handlers to the default action while it finalises, so a late
    signal of a burst would otherwise still kill the process with -signo; SIG_IGN survives.)"""
    if not (_state.previous and _main_thread()):
        return
    for sig in _state.previous:
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (OSError, ValueError):  # pragma: no cover
            pass


def installed() -> bool:
    return bool(_state.previous)


def stop_event() -> threading.Event:
    """Set by the first terminating signal (after :func:`install`)."""
    return _state.event


def stop_requested() -> bool:
    return _state.signum is not None


def first_signal() -> int | None:
    return _state.signum


def exit_code(default: int = 130) -> int:
    """``128 + signo`` of the first terminating signal; ``default`` (130, Ctrl-C) if none came
    (a KeyboardInterrupt raised by other means)."""
    return default if _state.signum is None else 128 + _state.signum


@contextlib.contextmanager
def cooperative(*callbacks: Callable[[], None]) -> Iterator[threading.Event]:
    """Inside the block a terminating signal calls ``callbacks`` and sets the yielded event
    instead of raising; the caller's loop polls it (or is woken by a callback) and stops the
    robot itself. The callbacks and the event run on a relay thread a moment after the signal
    (the handler itself takes no lock); :func:`stop_requested` is true at once. A signal that came before the block calls the callbacks at once. Without
    :func:`install` (or off the main thread) the block only yields the (never set) event."""
    if not (_state.previous and _main_thread()):
        yield _state.event
        return
    cbs = list(callbacks)
    _state.callbacks.append(cbs)
    try:
        if _state.signum is not None:  # came before the block: we are the main thread, not a handler
            for cb in cbs:
                cb()
        yield _state.event
    finally:
        _state.callbacks.remove(cbs)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold a terminating signal's raise until the block is done (a bag write, a close), then
    raise it. Without :func:`install`, holds off SIGINT if Python's default handler is in place."""
    if not _main_thread():
        yield
        return
    if _state.previous:
        _state.deferring += 1
        try:
            yield
        finally:
            _state.deferring -= 1
        if _state.pending and not _state.deferring and not _state.callbacks:
            _state.pending = False
            raise Interrupted(_state.signum or signal.SIGINT)
        return
    try:
        previous = signal.getsignal(signal.SIGINT)
    except (ValueError, OSError):  # pragma: no cover - no signal support
        yield
        return
    if previous is not signal.default_int_handler:
        yield
        return
    pending: list = []
    signal.signal(signal.SIGINT, lambda signum, frame: pending.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pending:
        raise KeyboardInterrupt
