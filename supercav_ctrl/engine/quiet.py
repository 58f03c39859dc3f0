"""Keep what casadi's C++ layer prints on a failed call off the terminal.

casadi prints a failed integration's inputs on the process's stderr (file
descriptor 2) even with its warnings off; the failure itself still raises
``RuntimeError``, which the engine turns into a clear message.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading

__all__ = ["quiet_stderr"]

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
