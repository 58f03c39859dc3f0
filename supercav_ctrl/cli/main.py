"""Entry point of ``supercav-ctrl``: subcommands, common flags, error handling.

Exit codes: 0 success, 1 a run that failed (for example a diverged
simulation, or a tuning whose constraints are not met) or results that could not be
written (a full disk: the line names the file, what was kept and ``--resume``), 2 bad
usage or bad input (one line on stderr, no traceback, before any work).  Any other error is
a bug in the toolbox and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys

from .._version import __version__
from ..model.errors import InputError, OutputError

#: Subcommand modules, in the order ``--help`` lists them.  Each module defines
#: ``register(subparsers)``, which adds its parser and sets ``func(args) -> int``.
SUBCOMMANDS = ("model", "fractional", "simulate", "reproduce", "bifurcation", "sweep", "tune",
               "robust", "margins", "chattering", "export")


class UsageError(InputError):
    """Bad command-line input; reported as one line with exit code 2."""


class RunFailed(Exception):
    """A run that could not produce its result (exit code 1)."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown once, as they would be typed (``0.001 1000.0``, not a Python list).

    Not shown for a flag without one (None, False, an empty list) or whose help states
    its own (the word "default" in it).  The checks are by identity, so that a default of
    0 or 0.0 (which equal False) is shown.
    """

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (default is None or default is False or default is argparse.SUPPRESS
                or (isinstance(default, (list, tuple)) and not default)
                or "default" in text):
            return text
        shown = (" ".join(map(str, default)) if isinstance(default, (list, tuple))
                 else str(default))
        return f"{text} (default: {shown.replace('%', '%%')})"


class Parser(argparse.ArgumentParser):
    """argparse, with a bad flag reported as one line (``supercav-ctrl CMD: error: ...``)
    and the defaults shown by :class:`HelpFormatter` (the subcommands' parsers are of this
    class too)."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def error(self, message):
        print(f"{self.prog}: error: {' '.join(message.split())}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="supercav-ctrl",
        description="Control design toolbox for a high-speed supercavitating vehicle "
        "(dive plane): model, fractional operators, AFOSMC/STWSMC experiments, sweeps.",
    )
    parser.add_argument("--version", action="version", version=f"supercav-ctrl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f".{name}", __package__).register(sub)
    for p in sub.choices.values():  # the flag every subcommand takes, last in each --help
        p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (tests call this directly).

    The command line as typed is ``args.command_line``: every command records it in its
    ``metadata.json``.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a flag argparse refused (one line)
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    args.command_line = shlex.join(["supercav-ctrl", *argv])
    try:
        return int(args.func(args) or 0)
    except InputError as exc:  # bad input only: anything else is a bug and keeps its traceback
        message = " ".join(str(exc).split())
        print(f"supercav-ctrl {args.command}: error: {message}", file=sys.stderr)
        return 2
    except (RunFailed, OutputError) as exc:  # a run that failed, or results not written
        print(f"supercav-ctrl {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"supercav-ctrl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover -- python -m supercav_ctrl.cli.main
    from supercav_ctrl.cli.main import main as _main  # the package's module, not a copy

    sys.exit(_main())
