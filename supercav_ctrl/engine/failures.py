"""How the engine reports a failed casadi call: quietly, in one line, and judged.

* :func:`quiet_stderr` / :func:`quiet_casadi` -- keep what casadi's C++ layer
  prints on a failed call off the terminal.  casadi prints a failed
  integration's inputs on the process's stderr (file descriptor 2) even with
  its warnings off; the failure itself still raises ``RuntimeError``;
* :func:`short_error` -- the informative line of casadi's error message.

Whether a failure was a divergence is the domain's verdict
(:meth:`~supercav_ctrl.model.domain.DivergenceBounds.failure`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading

__all__ = ["quiet_stderr", "quiet_casadi", "short_error"]

_LOCK = threading.RLock()
_DEPTH = [0]
_SAVED = [None]


@contextlib.contextmanager
def quiet_stderr():
    """Redirect file descriptor 2 to the null device while active (re-entrant, thread-safe;
    process-wide, so only casadi calls belong inside)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr: nothing to silence
        yield
        return
    with _LOCK:
        if _DEPTH[0] == 0:
            sys.stderr.flush()
            _SAVED[0] = os.dup(fd)
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), fd)
        _DEPTH[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                os.dup2(_SAVED[0], fd)
                os.close(_SAVED[0])
                _SAVED[0] = None


def short_error(exc: Exception) -> str:
    """The informative line of a casadi error message."""
    import re

    code = re.search(r'CVode returned "(\w+)"', str(exc))
    if code:
        return f"cvodes returned {code.group(1)}"
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    for ln in reversed(lines):
        if "CV_" in ln or "IDA_" in ln or "failed" in ln.lower():
            return ln[:300]
    return (lines[-1] if lines else type(exc).__name__)[:300]


#: Keep casadi's dump of a failed call (its inputs, printed by the C++ layer) off the
#: terminal; the failure still raises ``RuntimeError`` (:func:`quiet_stderr`).
quiet_casadi = quiet_stderr
