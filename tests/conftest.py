"""Shared pytest configuration.

Property tests draw random examples; in CI (``CI`` set) hypothesis runs derandomized so that a
run is reproducible and a red CI can be re-run locally with the same examples.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
