"""cpsnav.signals: the one stop path for INT/TERM/HUP/QUIT, in-process."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest
from _poll import wait_until

from cpsnav import signals


@pytest.fixture
def installed():
    before = {s: signal.getsignal(s) for s in signals.TERMINATING}
    assert signals.install()
    try:
        yield
    finally:
        signals.uninstall()
        assert {s: signal.getsignal(s) for s in signals.TERMINATING} == before


def _deliver(sig: int) -> None:
    """Send ``sig`` to this process and give the main thread bytecodes to run its handler on."""
    signal.pthread_kill(threading.main_thread().ident, sig)
    deadline = time.monotonic() + 2.0
    while signals.first_signal() is None and time.monotonic() < deadline:
        pass


@pytest.mark.parametrize("sig", signals.TERMINATING, ids=lambda s: signal.Signals(s).name)
def test_first_signal_raises_interrupted_later_ones_are_ignored(installed, sig):
    with pytest.raises(KeyboardInterrupt) as ei:
        _deliver(sig)
    assert isinstance(ei.value, signals.Interrupted) and ei.value.signum == sig
    assert signals.exit_code() == 128 + sig == ei.value.exit_code
    for _ in range(4):  # a burst: nothing more is raised
        signal.pthread_kill(threading.main_thread().ident, sig)
        assert wait_until(lambda: True, 2.0)
    wait_until(lambda: signals._state.count >= 2, 2.0)
    assert signals.first_signal() == sig and signals.stop_event().wait(2.0)


def test_cooperative_block_calls_back_and_never_raises(installed):
    woke = threading.Event()
    with signals.cooperative(woke.set) as stop:
        for _ in range(5):
            signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        assert woke.wait(2.0) and stop.wait(2.0)  # set by the relay thread, not the handler
        assert signals.stop_requested() and signals.exit_code() == 143
    assert signals.first_signal() == signal.SIGTERM


def test_a_signal_before_the_cooperative_block_calls_back_at_once(installed):
    with signals.deferred():
        _deliver(signal.SIGHUP)
        assert signals.stop_requested()
        called = []
        with signals.cooperative(lambda: called.append(1)):
            assert called == [1]
        signals._state.pending = False  # handed to the cooperative block: nothing left to raise


def test_deferred_block_holds_the_raise_until_it_ends(installed):
    done = []
    with pytest.raises(signals.Interrupted) as ei:
        with signals.deferred():
            _deliver(signal.SIGQUIT)
            done.append("write finished")  # the signal did not land inside the "write"
    assert done == ["write finished"] and ei.value.signum == signal.SIGQUIT


def test_without_install_deferred_holds_python_sigint_only():
    assert not signals.installed()
    with pytest.raises(KeyboardInterrupt):
        with signals.deferred():
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                pass  # bytecodes for the (holding) handler to run on
    with signals.cooperative() as ev:  # a no-op without install
        assert not ev.is_set()


def test_main_in_process_restores_the_handlers(capsys, tmp_path):
    from cpsnav.cli import main

    before = {s: signal.getsignal(s) for s in signals.TERMINATING}
    assert main(["record", "--depth", "sim:", "--out", str(tmp_path / "one.bag"), "--frames", "1"]) == 0
    assert {s: signal.getsignal(s) for s in signals.TERMINATING} == before and not signals.installed()


def test_settle_ignores_signals_at_the_c_level(installed):
    signals.settle()
    assert all(signal.getsignal(s) == signal.SIG_IGN for s in signals.TERMINATING)
    os.kill(os.getpid(), signal.SIGTERM)  # ignored by the kernel: the test process lives on
