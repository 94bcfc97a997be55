"""pyserial URL handlers provided by hil (``emu://``); registered by ``import hil``."""
