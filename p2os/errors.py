"""The p2os exception tree, rooted at P2OSError."""

from __future__ import annotations

__all__ = [
    "P2OSError", "ProtocolError", "DecodeError", "EncodeError", "ConnectError", "ConnectTimeout",
    "ConnectionLostError", "MotorsNotEnabled", "EStopActive", "UnknownRobot", "PortError",
]


class P2OSError(Exception):
    """Root of every error p2os raises."""


class ProtocolError(P2OSError):
    """Bytes that violate the P2OS framing or command rules."""


class DecodeError(ProtocolError):
    """A packet could not be decoded (too short, wrong type, implausible values)."""


class EncodeError(ProtocolError, ValueError):
    """A command or argument cannot be encoded (e.g. -32768, a string over 199 bytes)."""


class ConnectError(P2OSError):
    """Connecting to the robot failed."""


class ConnectTimeout(ConnectError, TimeoutError):
    """The robot did not answer the handshake within the timeout (also a builtin TimeoutError)."""


class UnknownRobot(ConnectError):
    """The SYNC2 subtype names no known robot model."""


class PortError(ConnectError):
    """The serial port / URL could not be opened (no such device, permission, refused)."""


class ConnectionLostError(P2OSError):
    """An operation needs the link, but it is lost (no SIP within the lost-link timeout).

    Not to be confused with :class:`p2os.connection.ConnectionLost`, the *event* the connection
    core emits when the link goes down."""


class MotorsNotEnabled(P2OSError):
    """A motion command was given while the motors are not enabled."""


class EStopActive(P2OSError):
    """The robot reports its emergency stop."""
