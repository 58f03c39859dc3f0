"""Where the model holds: its domain of validity, and what leaving it is called.

The equations are linearized in the angles: beyond |theta| = 0.5 rad (29 deg)
or |w| = 25 m/s (19 deg of angle of attack) they no longer describe the
vehicle, and a depth error of 30 m on a 3 m manoeuvre is a lost vehicle.
:class:`DivergenceBounds` states these bounds; :meth:`DivergenceBounds.verdict`
is the one place a recorded trajectory is judged against them, for every
engine and study.  A simulation that leaves the domain raises
:class:`SimulationDiverged` (with the time and the physical reason); one the
solver gives up on raises :class:`SimulationFailed`.
"""

from __future__ import annotations

import numpy as np

from .errors import check_number
from .ops import NUMPY, SCALAR

__all__ = ["DivergenceBounds", "SimulationError", "SimulationDiverged", "SimulationFailed"]


class SimulationError(RuntimeError):
    """A simulation that gave no result: the loop left the model's domain, or the solver
    stopped.  ``time`` is where it ended [s].  The one family of errors of every engine."""

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time


class SimulationDiverged(SimulationError):
    """The closed loop left the model's domain of validity.

    Parameters
    ----------
    time : float
        When the state left the domain [s].
    reason : str
        Which bound it crossed, in physical terms (e.g. ``"|q| = 21.3 rad/s (bound 20
        rad/s)"``: :meth:`DivergenceBounds.reason`).
    response : control.TimeResponseData, optional
        The trajectory up to ``time``, where there is one.

    Attributes
    ----------
    time, reason, response
        As given.
    """

    def __init__(self, time: float, reason: str, response=None):
        super().__init__(f"diverged at t = {time:.4f} s: {reason}", time)
        self.reason = reason
        self.response = response


class SimulationFailed(SimulationError):
    """The integrator stopped before the end (message, time reached).

    Parameters
    ----------
    time : float
        Time the integrator reached [s].
    message : str
        What the solver reported, and where.
    inside_domain : bool
        The state was inside the model's domain when it stopped (a non-smooth
        right-hand side the solver could not step across: ``simulate(...,
        fallback=TS)`` applies).

    Attributes
    ----------
    time, message, inside_domain
        As given.
    """

    def __init__(self, time: float, message: str, inside_domain: bool = False):
        super().__init__(f"the solver stopped at t = {time:.4f} s: {message}", time)
        self.message = message
        self.inside_domain = inside_domain


class DivergenceBounds:
    """Domain of validity of the model; leaving it counts as divergence.

    Parameters
    ----------
    theta : float
        Largest |theta| [rad] (default 0.5).
    w : float
        Largest |w| [m/s] (default 25).
    q : float
        Largest |q| [rad/s] (default 20).
    depth_error : float
        Largest |z - z_cmd| [m] (default 30).
    """

    def __init__(self, theta=0.5, w=25.0, q=20.0, depth_error=30.0):
        for name, v in (("theta", theta), ("w", w), ("q", q), ("depth_error", depth_error)):
            check_number(f"DivergenceBounds {name}", v, 0, open_low=True, finite=False)
        self.theta, self.w, self.q, self.depth_error = theta, w, q, depth_error

    def as_dict(self):
        return {"theta": self.theta, "w": self.w, "q": self.q, "depth_error": self.depth_error}

    def __eq__(self, other):
        return isinstance(other, DivergenceBounds) and self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(tuple(self.as_dict().values()))

    def reason(self, x, z_cmd) -> str:
        """The signal of the plant state ``x`` = (z, w, theta, q) closest to (or furthest
        beyond) its bound, in the one wording of every engine: ``"|q| = 21.4 rad/s (bound
        20 rad/s)"``, or ``"the state is not finite"``."""
        if not np.all(np.isfinite(x)):
            return "the state is not finite"
        z, w, theta, q = x
        sizes = {"|theta|": (abs(theta), self.theta, "rad"), "|w|": (abs(w), self.w, "m/s"),
                 "|q|": (abs(q), self.q, "rad/s"),
                 "depth error": (abs(z - z_cmd), self.depth_error, "m")}
        name, (v, b, unit) = max(sizes.items(), key=lambda kv: kv[1][0] / kv[1][1])
        return f"{name} = {v:.3g} {unit} (bound {b:g} {unit})"

    def violation(self, x, z_cmd) -> str | None:
        """Why the plant state ``x`` = (z, w, theta, q) is outside (:meth:`reason`), or None."""
        if np.all(np.isfinite(x)) and self.ratio(list(x), z_cmd) <= 1.0:
            return None
        return self.reason(x, z_cmd)

    def ratio(self, x, z_cmd, ops=SCALAR):
        """Largest of |theta|, |w|, |q|, |z - z_cmd| relative to its bound (> 1: outside).

        Element-wise over ``ops`` (floats, arrays with ``NUMPY``, casadi symbols).
        """
        z, w, theta, q = x[0], x[1], x[2], x[3]
        return ops.fmax(ops.fmax(ops.fabs(theta) / self.theta, ops.fabs(w) / self.w),
                        ops.fmax(ops.fabs(q) / self.q, ops.fabs(z - z_cmd) / self.depth_error))

    def margin(self, x, z_cmd) -> float:
        """Positive inside the domain, negative outside (an event function)."""
        return 1.0 - self.ratio(x, z_cmd)

    def first_violation(self, X, z_cmd) -> int | None:
        """Index of the first column of ``X`` (rows z, w, theta, q) outside the domain."""
        X = np.asarray(X, dtype=float)
        with np.errstate(invalid="ignore"):
            bad = ~np.all(np.isfinite(X), axis=0) | (self.ratio(X, z_cmd, NUMPY) > 1.0)
        return int(np.argmax(bad)) if bad.any() else None

    def verdict(self, time, X, z_cmd, *, complete: bool = True):
        """Judge a recorded trajectory: None if it stayed inside, else ``(index, time, reason)``.

        ``X`` holds the plant states (rows z, w, theta, q) at ``time``; ``z_cmd``
        is the depth command (a number or one value per sample).  A run that
        stopped early (``complete=False``) inside the bounds is judged at its
        last sample, by the bound it came closest to.
        """
        X = np.asarray(X, dtype=float)
        z_cmd = np.broadcast_to(np.asarray(z_cmd, dtype=float), (X.shape[1],))
        bad = self.first_violation(X, z_cmd)
        if bad is None and complete:
            return None
        k = X.shape[1] - 1 if bad is None else bad
        xk = X[:, k]
        return k, float(np.asarray(time)[k]), self.reason(xk, z_cmd[k])

    def judge(self, time, X, z_cmd, *, complete: bool = True, response=None) -> None:
        """Raise :class:`SimulationDiverged` if the recorded trajectory left the domain (or
        stopped early, ``complete=False``): the one verdict of every engine.  ``response``
        (the run's, if any) is kept with the error up to the time it gives."""
        bad = self.verdict(time, X, z_cmd, complete=complete)
        if bad is not None:
            raise SimulationDiverged(bad[1], bad[2], response)

    def failure(self, t: float, message: str, time=(), X=None, z_cmd=0.0) -> SimulationError:
        """A solver that stopped at ``t`` told apart: the recorded states ``X`` at ``time``
        (plant rows z, w, theta, q; the last column: the state where it stopped) had left
        the domain -- :class:`SimulationDiverged` with the physical reason -- or not: the
        integrator could not step across a non-smooth right-hand side
        (:class:`SimulationFailed` saying so)."""
        if len(time):
            bad = self.verdict(time, X, z_cmd)
            if bad is not None:
                return SimulationDiverged(bad[1], bad[2])
            x = np.asarray(X, dtype=float)[:, -1]
            message = (f"{message.strip()} with the state inside the model's domain at t = "
                       f"{float(np.asarray(time)[-1]):.4f} s (largest |signal|/bound "
                       f"{float(self.ratio(list(x), z_cmd)):.2f}: {self.reason(x, z_cmd)})")
        return SimulationFailed(t, f"{message}: the integrator could not step across a "
                                   f"non-smooth right-hand side (a switching surface); "
                                   f"simulate(..., fallback=TS) runs the sampled-data loop "
                                   f"instead", inside_domain=bool(len(time)))
