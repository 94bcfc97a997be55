"""cpsnav: the paper's vision guidance and sliding-mode controller around a P3-DX driver."""

from cpsnav.errors import CpsnavError, ConfigError, SourceError

__all__ = ["CpsnavError", "ConfigError", "SourceError", "__version__"]
__version__ = "0.1.0"
