"""Every subcommand's ``--help``: each option explained, each default shown once, truly.

Cheap: builds the parser and formats the help texts, runs nothing.
"""

from __future__ import annotations

import argparse
import re

import pytest

from supercav_ctrl.cli.main import SUBCOMMANDS, build_parser, main


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action.choices


def _options(sub):
    return [a for a in sub._actions if a.option_strings and a.help is not argparse.SUPPRESS]


def _has_default(action) -> bool:
    """A default worth showing: not None, False or an empty list (nor --help's SUPPRESS)."""
    d = action.default
    return not (d is None or d is False or d is argparse.SUPPRESS
                or (isinstance(d, (list, tuple)) and not d))


def test_every_subcommand_is_registered():
    _, subs = _subparsers()
    assert list(subs) == list(SUBCOMMANDS)


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_every_option_has_help_text(command):
    _, subs = _subparsers()
    missing = [a.option_strings[0] for a in _options(subs[command])
               if not (a.help or "").strip()]
    assert not missing, f"{command}: options without help: {missing}"


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_defaults_are_shown_once_and_never_as_none(command, capsys):
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    flat = " ".join(text.split())  # argparse wraps lines anywhere
    assert "(default: None)" not in flat
    assert "(default: [])" not in flat
    assert "%%" not in flat  # a literal per cent sign of a description or help text
    _, subs = _subparsers()
    for action in _options(subs[command]):
        entry = _help_entry(subs[command], action)
        assert entry.count("(default:") <= 1, f"{command} {action.option_strings[0]}: {entry}"
        if _has_default(action):
            assert "default" in entry, (f"{command} {action.option_strings[0]}: the default "
                                        f"{action.default!r} is not stated: {entry}")


def _help_entry(parser, action) -> str:
    """The formatted help of one option, on one line."""
    formatter = parser._get_formatter()
    formatter.add_argument(action)
    return " ".join(formatter.format_help().split())


def test_default_zero_and_lists_are_shown_as_typed(capsys):
    main(["model", "--help"])
    assert "(default: 0.0)" in " ".join(capsys.readouterr().out.split())  # --mass-change
    main(["fractional", "--help"])
    flat = " ".join(capsys.readouterr().out.split())
    assert "(default: 0.001 1000.0)" in flat  # --band
    assert "[0.001" not in flat


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_physical_values_state_their_unit(command):
    """An option whose value is a physical quantity names its unit in its help."""
    _, subs = _subparsers()
    units = re.compile(r"\[(m|s|N|kg|rad|rad/s|m/s|Hz|-)[],]|\b(rad|kg|m/s|\d s)\b|unit")
    physical = {"--duration", "--reference-time", "--disturbance", "--sample-time",
                "--fallback", "--delta-max", "--mass-change", "--mass", "--band",
                "--signal-band", "--window", "--transient", "--output-dt", "--ic-box",
                "--edge-w0-max", "--atol", "--actuator-bandwidth", "--actuator-rate",
                "--actuator-delay", "--bandwidths"}
    for action in _options(subs[command]):
        if action.option_strings[0] in physical:
            assert units.search(action.help), f"{command} {action.option_strings[0]}"
