"""cpsnav: the paper's vision guidance and sliding-mode controller around a P3-DX driver.

The names below are the package's public surface. The exceptions are imported eagerly; the rest
load on first use (``cpsnav.Guidance``), so ``import cpsnav`` and ``cpsnav --help`` stay fast.
"""

from cpsnav._exports import lazy_exports
from cpsnav.errors import ConfigError, CpsnavError, FrameError, SourceError

__all__ = [
    "CpsnavError", "ConfigError", "SourceError", "FrameError",
    "load_config", "CpsnavConfig", "open_source", "DepthFrame",
    "Guidance", "GroundModel", "SlidingModeController", "GilbertElliott",
    "__version__",
]
__version__ = "0.1.0"

_LAZY = {
    "load_config": "cpsnav.config", "CpsnavConfig": "cpsnav.config",
    "open_source": "cpsnav.depth", "DepthFrame": "cpsnav.depth",
    "Guidance": "cpsnav.guidance", "GroundModel": "cpsnav.guidance",
    "SlidingModeController": "cpsnav.control", "GilbertElliott": "cpsnav.channel",
}

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)
