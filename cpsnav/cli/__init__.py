"""The `cpsnav` command line. The only place that wires the packages together by name.

Each sub-command lives in its own module ``cpsnav/cli/<name>.py`` exposing
``register(subparsers)``; that function adds its parser and sets ``func`` to a callable taking
the parsed args and returning an exit code. Heavy imports happen inside ``func``, so
``cpsnav --help`` stays fast and a missing optional library only hurts the command that needs it.

Exit codes: 0 ok, 1 runtime failure (device, link, data), 2 bad usage or bad input,
128 + signo when stopped by a terminating signal (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP, 131 SIGQUIT).

Signals: :func:`main` routes SIGINT, SIGTERM, SIGHUP and SIGQUIT through :mod:`cpsnav.signals`
before the command runs, so every one of them takes the Ctrl-C path (robot to zero, ENABLE 0,
CLOSE, recordings closed) and repeated signals stay one clean stop.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

__all__ = ["main", "COMMAND_MODULES", "CliError"]

# Module names under cpsnav.cli; a module that is not there yet is skipped.
COMMAND_MODULES = [
    "emulate", "status", "drive", "dump",          # driver + emulator
    "analyze", "guide", "calibrate",               # paper guidance/control
    "frames", "record",                            # depth sources
    "run", "sim", "replay",                        # closed loop
    "ros",                                         # ROS 1 nodes (needs Debian's ROS 1)
    "worlds",                                      # world generator, reachability
    "sweep",                                       # many runs on Dask distributed
]


class CliError(Exception):
    """A usage error found after parsing: printed as one line, exit code 2."""


#: what argparse must take for a negative number, not an option: -1, -0.5, -.5, -1e-3, -2E+4, -inf
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse's own pattern misses exponents: `--w -1e-3` was "expected one argument"
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def format_help(self) -> str:  # module docstrings use reST ``literals``: show them plainly
        return super().format_help().replace("``", "`")

    def error(self, message: str) -> None:  # one line, exit 2, like every other error
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cpsnav", description=(
        "P3-DX + Kinect stack: P2OS driver, emulated ARCOS, depth sources, and the paper's "
        "vision guidance and sliding-mode controller. Run `cpsnav sim` for the default demo."))
    from cpsnav import __version__

    parser.add_argument("--version", action="version", version=f"cpsnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"cpsnav.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"cpsnav.cli.{name}":
                continue
            raise
        mod.register(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run one command. Called as the program (``argv`` None) the signal handlers stay in place
    until the process exits, so a signal during interpreter shutdown is ignored too; called with
    an ``argv`` (in-process use, tests) the previous handlers are restored on return."""
    from cpsnav import signals

    ours = not signals.installed() and signals.install()
    try:
        return _run(argv)
    finally:
        if ours and argv is None:
            signals.settle()
        elif ours:
            signals.uninstall()


def _run(argv: list[str] | None) -> int:
    from cpsnav import signals

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    # Import lazily: error classes from packages the command may not need.
    from cpsnav.errors import ConfigError, CpsnavError

    try:
        from p2os.errors import P2OSError
    except ImportError:  # pragma: no cover - p2os always ships with cpsnav
        P2OSError = ()  # type: ignore[assignment]
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        sig = signals.first_signal()
        print("cpsnav: interrupted" + (f" ({signals.signal_name(sig)})" if sig is not None else ""),
              file=sys.stderr)
        return signals.exit_code()
    except CliError as exc:
        print(f"cpsnav {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ConfigError as exc:
        print(f"cpsnav {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (CpsnavError, P2OSError) as exc:  # type: ignore[misc]
        print(f"cpsnav {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # pragma: no cover - `cpsnav dump | head`
        return 0
    except (OSError, ValueError) as exc:
        print(f"cpsnav {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
