"""The toolbox's input errors, told apart from its bugs.

Every check of what a user gives -- a parameter outside its allowed range, an
unknown name, a malformed grid, an unwritable output path -- raises
:class:`InputError`, whose message names the parameter, its value and what is
allowed.  It is a ``ValueError``, so Python code catches it as one; the command
line reports it as one line with exit code 2, and lets any other exception
(a bug) keep its traceback.
"""

from __future__ import annotations

import contextlib
import math
import numbers
from collections.abc import Mapping

__all__ = ["InputError", "OutputError", "check_choice", "check_number", "allowed",
           "parse_number", "at_point"]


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


def check_number(name: str, value, low=None, high=None, *, integer=False, strict=False,
                 open_low=False, open_high=False, unit="", finite=True):
    """``value`` if it is a finite real number (``integer``: a whole one, returned as an
    ``int``; ``strict``: of an integer type, 2.0 is refused; ``finite=False``: +-inf allowed
    too, NaN never) within ``low`` and ``high`` (each bound allowed unless ``open_low`` /
    ``open_high``; None: unbounded), else :class:`InputError` naming ``name``, the value and
    the allowed range in ``unit`` (the one wording of every range check)."""
    if isinstance(value, numbers.Integral if strict else numbers.Real) \
            and not isinstance(value, bool) \
            and (math.isfinite(value) if finite else not math.isnan(value)) \
            and (not integer or (math.isfinite(value) and value == int(value))) \
            and (low is None or (value > low if open_low else value >= low)) \
            and (high is None or (value < high if open_high else value <= high)):
        return int(value) if integer else value
    raise InputError(f"{name} = {value!r} is invalid: must be "
                     + allowed(low, high, integer=integer, open_low=open_low,
                               open_high=open_high, finite=finite) + (f" {unit}" if unit else ""))


def allowed(low=None, high=None, *, integer=False, open_low=False, open_high=False,
            finite=True) -> str:
    """What :func:`check_number` allows, in words: ``"finite and > 0"``, ``"an integer in
    [1, 12]"``, ``"> 0"`` (``finite=False``: infinity allowed) (an ``int`` bound with
    thousands separators, a float one as ``%g``)."""
    bound = [f"{b:,}" if isinstance(b, int) else f"{b:g}" for b in (low or 0, high or 0)]
    if high is None:
        rng = "" if low is None else f" {'>' if open_low else '>='} {bound[0]}"
    elif low is None:
        rng = f" {'<' if open_high else '<='} {bound[1]}"
    else:
        rng = f" in {'(' if open_low else '['}{bound[0]}, {bound[1]}{')' if open_high else ']'}"
    head = "an integer" if integer else ("finite" + (" and" if rng else "") if finite else "")
    return (head + rng).lstrip()


def parse_number(text: str, where: str) -> float:
    """``text`` as a float, else :class:`InputError` ``"WHERE: 'TEXT' is not a number"``
    (the one wording of a number the user typed that is none)."""
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{where}: {text.strip()!r} is not a number") from None


@contextlib.contextmanager
def at_point(values: Mapping, errors=ValueError):
    """Raise an ``errors`` raised inside as an ``InputError`` naming the point ``values``
    (``point NAME = VALUE, ...: MESSAGE``): the one wording of a bad point."""
    try:
        yield
    except errors as exc:
        where = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        raise InputError(f"point {where}: {exc}") from None
