"""The p2os exception tree, rooted at P2OSError."""

from __future__ import annotations

__all__ = [
    "P2OSError", "ProtocolError", "DecodeError", "EncodeError", "ConnectionError_", "ConnectTimeout",
    "ConnectionLost", "MotorsNotEnabled", "EStopActive", "UnknownRobot", "PortError",
]


class P2OSError(Exception):
    """Root of every error p2os raises."""


class ProtocolError(P2OSError):
    """Bytes that violate the P2OS framing or command rules."""


class DecodeError(ProtocolError):
    """A packet could not be decoded (too short, wrong type, implausible values)."""


class EncodeError(ProtocolError, ValueError):
    """A command or argument cannot be encoded (e.g. -32768, a string over 199 bytes)."""


class ConnectionError_(P2OSError):
    """Connecting to the robot failed."""


class ConnectTimeout(ConnectionError_):
    """The robot did not answer the handshake within the timeout."""


class UnknownRobot(ConnectionError_):
    """The SYNC2 subtype names no known robot model."""


class PortError(ConnectionError_):
    """The serial port / URL could not be opened (no such device, permission, refused)."""


class ConnectionLost(P2OSError):
    """No SIP arrived within the lost-link timeout."""


class MotorsNotEnabled(P2OSError):
    """A motion command was given while the motors are not enabled."""


class EStopActive(P2OSError):
    """The robot reports its emergency stop."""
