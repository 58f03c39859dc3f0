"""How the engine reports a failed casadi call: quietly, in one line, and judged.

* :func:`quiet_stderr` / :func:`quiet_casadi` -- keep what casadi's C++ layer
  prints on a failed call off the terminal.  casadi prints a failed
  integration's inputs on the process's stderr (file descriptor 2) even with
  its warnings off; the failure itself still raises ``RuntimeError``;
* :func:`short_error` -- the informative line of casadi's error message;
* :func:`judged_failure` -- a solver failure told apart: the state had left
  the model's domain (:class:`~supercav_ctrl.model.domain.SimulationDiverged`)
  or the integrator gave up inside it
  (:class:`~supercav_ctrl.model.domain.SimulationFailed`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading

from ..model.domain import SimulationDiverged, SimulationFailed

__all__ = ["quiet_stderr", "quiet_casadi", "short_error", "judged_failure"]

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


def quiet_casadi():
    """Keep casadi's dump of a failed call (its inputs, printed by the C++ layer) off the
    terminal; the failure still raises ``RuntimeError``."""
    return quiet_stderr()


def judged_failure(loop, scenario, exc: SimulationFailed, T, X_plant):
    """A solver failure told apart: the state had left the model's domain before it
    (:class:`SimulationDiverged`, with the physical reason) or not (the integrator gave up
    on a non-smooth right-hand side: :class:`SimulationFailed` saying so)."""
    bad = loop.bounds.verdict(T, X_plant, scenario.reference.depth) if len(T) else None
    if bad is not None:
        return SimulationDiverged(bad[1], bad[2])
    where = ""
    if len(T):
        x = X_plant[:, -1]
        ratio = float(loop.bounds.ratio(list(x), scenario.reference.depth))
        where = (f" with the state inside the model's domain at t = {T[-1]:.4f} s (largest "
                 f"|signal|/bound {ratio:.2f}: {loop.bounds.closest(x, scenario.reference.depth)})")
    out = SimulationFailed(exc.time, f"{exc.message}{where}: the integrator could not step "
                                     f"across a non-smooth right-hand side (a switching "
                                     f"surface); simulate(..., fallback=TS) runs the "
                                     f"sampled-data loop instead")
    out.inside_domain = bool(len(T))
    return out
