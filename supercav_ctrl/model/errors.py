"""The toolbox's input errors, told apart from its bugs.

Every check of what a user gives -- a parameter outside its allowed range, an
unknown name, a malformed grid, an unwritable output path -- raises
:class:`InputError`, whose message names the parameter, its value and what is
allowed.  It is a ``ValueError``, so Python code catches it as one; the command
line reports it as one line with exit code 2, and lets any other exception
(a bug) keep its traceback.
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input: the message names the parameter and what is allowed."""
