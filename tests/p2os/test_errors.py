"""The p2os exception tree: distinct names for the lost-link event and exception, timeouts that
are builtin TimeoutErrors, and a public surface that resolves."""

from __future__ import annotations

import p2os
from p2os import connection, errors


def test_lost_link_event_and_exception_are_different_names():
    assert issubclass(errors.ConnectionLostError, errors.P2OSError)
    assert issubclass(connection.ConnectionLost, connection.Event)
    assert not issubclass(connection.ConnectionLost, BaseException)
    assert not hasattr(p2os, "ConnectionLost") and p2os.ConnectionLostError is errors.ConnectionLostError


def test_connect_errors_share_a_base_and_timeouts_are_timeout_errors():
    for cls in (errors.ConnectTimeout, errors.UnknownRobot, errors.PortError):
        assert issubclass(cls, errors.ConnectError) and issubclass(cls, errors.P2OSError)
    assert issubclass(errors.ConnectTimeout, TimeoutError)
    assert not issubclass(errors.PortError, TimeoutError)
    try:
        raise errors.ConnectTimeout("no answer within 1 s")
    except TimeoutError as exc:  # a caller that knows only the builtin still catches it
        assert str(exc) == "no answer within 1 s"
    assert not hasattr(errors, "ConnectionError_")


def test_public_names_resolve():
    for name in p2os.__all__:
        assert getattr(p2os, name) is not None, name
    for name in errors.__all__:
        assert getattr(errors, name) is getattr(p2os, name, getattr(errors, name))
