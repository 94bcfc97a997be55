"""hil: hardware-free operation — emulated ARCOS controller, worlds, synthetic depth, lockstep runs."""

# Register the in-process emulator scheme (emu://) with pyserial's URL dispatcher.
try:
    import serial as _serial
except ImportError:  # pragma: no cover - pyserial is a dependency
    _serial = None
else:
    if "hil.urlhandler" not in _serial.protocol_handler_packages:
        _serial.protocol_handler_packages.append("hil.urlhandler")
