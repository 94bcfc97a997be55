"""hil: hardware-free operation — emulated ARCOS controller, worlds, synthetic depth, lockstep runs.

Importing the package registers the in-process emulator URL scheme (``emu://``) with pyserial.
The names below are the package's public surface; they load on first use (``hil.ArcosEmulator``).
"""

from cpsnav._exports import lazy_exports

# Register the in-process emulator scheme (emu://) with pyserial's URL dispatcher.
try:
    import serial as _serial
except ImportError:  # pragma: no cover - pyserial is a dependency
    _serial = None
else:
    if "hil.urlhandler" not in _serial.protocol_handler_packages:
        _serial.protocol_handler_packages.append("hil.urlhandler")


__all__ = [
    "ArcosEmulator", "Truth", "World", "SimDepthCamera", "FaultConfig", "FaultModel",
    "TcpEmulatorServer", "PtyEmulator",
]

_LAZY = {
    "ArcosEmulator": "hil.emulator", "Truth": "hil.emulator", "World": "hil.world",
    "SimDepthCamera": "hil.depthcam", "FaultConfig": "hil.faults", "FaultModel": "hil.faults",
    "TcpEmulatorServer": "hil.link", "PtyEmulator": "hil.link",
}

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)

# Register the synthetic camera as the depth URL scheme sim: (cpsnav.depth knows nothing of hil).
from cpsnav.depth import register_scheme as _register_scheme  # noqa: E402

_register_scheme("sim", "hil.depthcam:open_url")
