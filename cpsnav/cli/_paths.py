"""Output-path checks shared by the sub-commands, done before any work is spent.

A plot path that names a directory, lacks an image suffix (matplotlib then silently appends
``.png``) or lies in a missing directory is refused up front with one line, instead of failing
after a 60-second simulation or writing a file other than the one named.
"""

from __future__ import annotations

from pathlib import Path

from cpsnav.cli import CliError

__all__ = ["PLOT_SUFFIXES", "check_output_file"]

PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")


def check_output_file(path: str | Path, option: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """Validate a file the command will write: not a directory, its directory exists and is a
    directory, and (if given) its suffix is one of ``suffixes``. Raises CliError (exit 2)."""
    p = Path(path).expanduser()
    if str(path) == "":
        raise CliError(f"{option}: empty path")
    if p.is_dir():
        raise CliError(f"{option} {path}: is a directory, expected a file name")
    parent = p.parent
    if not parent.is_dir():
        raise CliError(f"{option} {path}: directory {parent} does not exist")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise CliError(f"{option} {path}: expected a file name ending in {', '.join(suffixes)}")
    return p
