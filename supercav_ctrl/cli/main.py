"""Entry point of ``supercav-ctrl``: subcommands, common flags, error handling.

Exit codes: 0 success, 1 a run that failed (for example a diverged
simulation), 2 bad usage or bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__

#: Subcommand modules, in the order ``--help`` lists them.  Each module defines
#: ``register(subparsers)``, which adds its parser and sets ``func(args) -> int``.
SUBCOMMANDS = ("model", "fractional", "simulate", "reproduce", "bifurcation", "sweep", "tune",
               "export")


class UsageError(Exception):
    """Bad command-line input; reported as one line with exit code 2."""


class RunFailed(Exception):
    """A run that could not produce its result (exit code 1)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="supercav-ctrl",
        description="Control design toolbox for a high-speed supercavitating vehicle "
        "(dive plane): model, fractional operators, AFOSMC/STWSMC experiments, sweeps.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"supercav-ctrl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f".{name}", __package__).register(sub)
    return parser


def add_common(parser: argparse.ArgumentParser) -> None:
    """Flags every subcommand takes."""
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (tests call this directly)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (UsageError, ValueError, TypeError) as exc:
        print(f"supercav-ctrl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"supercav-ctrl {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"supercav-ctrl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
