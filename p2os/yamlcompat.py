"""YAML loading shared by every config reader of the project.

PyYAML implements YAML 1.1, where ``1e-3`` (no dot) is a *string*, not a float; every config
file in this project expects YAML 1.2 numbers, so a user writing ``ber: 1e-3`` gets a number.
"""

from __future__ import annotations

import re

import yaml

__all__ = ["Loader", "load"]


class Loader(yaml.SafeLoader):
    """SafeLoader that also resolves YAML 1.2 floats such as ``1e-3`` and ``5E+2``."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"""),
    list("-+0123456789"),
)


def load(text: str):
    """Parse YAML text safely with YAML 1.2 number rules."""
    return yaml.load(text, Loader=Loader)
