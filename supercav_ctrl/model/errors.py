"""The toolbox's input errors, told apart from its bugs.

Every check of what a user gives -- a parameter outside its allowed range, an
unknown name, a malformed grid, an unwritable output path -- raises
:class:`InputError`, whose message names the parameter, its value and what is
allowed.  It is a ``ValueError``, so Python code catches it as one; the command
line reports it as one line with exit code 2, and lets any other exception
(a bug) keep its traceback.
"""

from __future__ import annotations

__all__ = ["InputError", "OutputError", "check_choice"]


class InputError(ValueError):
    """Bad input: the message names the parameter and what is allowed."""


class OutputError(OSError):
    """Results could not be written (a full disk, a file that went away): the message names
    the file, what was kept and how to go on.  The command line reports it as one line
    with exit code 1."""


def check_choice(name: str, value, valid):
    """``value`` if it is one of ``valid``, else :class:`InputError` naming ``name``, the
    value and the valid choices (the one wording of every choice check)."""
    if value not in valid:
        raise InputError(f"{name} = {value!r} is unknown; valid: " + ", ".join(map(repr, valid)))
    return value
