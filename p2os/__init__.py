"""p2os: a native P2OS/ARCOS driver for the Pioneer 3-DX (usable on its own).

Layers: :mod:`p2os.tables` (protocol data), :mod:`p2os.codec` (pure encode/decode),
:mod:`p2os.parser` (incremental frame parser), :mod:`p2os.models` (robot models from YAML),
then the sans-I/O connection core and the threaded wrapper.
"""

from p2os.errors import (
    ConnectError, ConnectionLostError, ConnectTimeout, DecodeError, EncodeError, EStopActive,
    MotorsNotEnabled, P2OSError, PortError, ProtocolError, UnknownRobot,
)
from p2os.models import RobotModel, load_model
from p2os.parser import FrameParser
from p2os.odometry import Odometry
from p2os.connection import Connection, ConnectionConfig, State
from p2os.robot import Robot, connect

__all__ = [
    "P2OSError", "ProtocolError", "DecodeError", "EncodeError", "ConnectError", "ConnectTimeout",
    "ConnectionLostError", "MotorsNotEnabled", "EStopActive", "UnknownRobot", "PortError",
    "RobotModel", "load_model", "FrameParser",
    "Odometry", "Connection", "ConnectionConfig", "State", "Robot", "connect",
]
