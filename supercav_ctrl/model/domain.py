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

from .errors import InputError
from .ops import NUMPY, SCALAR

__all__ = ["DivergenceBounds", "SimulationDiverged", "SimulationFailed"]


class SimulationDiverged(RuntimeError):
    """The closed loop left the model's domain of validity.

    Parameters
    ----------
    time : float
        When the state left the domain [s].
    reason : str
        Which bound it crossed, in physical terms (e.g. ``"|q| = 21.3 rad/s > 20.0
        rad/s"``).
    response : control.TimeResponseData, optional
        The trajectory up to ``time``, where there is one.

    Attributes
    ----------
    time, reason, response
        As given.
    """

    def __init__(self, time: float, reason: str, response=None):
        super().__init__(f"diverged at t = {time:.4f} s: {reason}")
        self.time = time
        self.reason = reason
        self.response = response


class SimulationFailed(RuntimeError):
    """The integrator stopped before the end (message, time reached).

    Parameters
    ----------
    time : float
        Time the integrator reached [s].
    message : str
        What the solver reported, and where.

    Attributes
    ----------
    time, message
        As given.
    """

    def __init__(self, time: float, message: str):
        super().__init__(f"the solver stopped at t = {time:.4f} s: {message}")
        self.time = time
        self.message = message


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
            if not v > 0:
                raise InputError(f"DivergenceBounds {name} = {v!r} is invalid: must be > 0")
        self.theta, self.w, self.q, self.depth_error = theta, w, q, depth_error

    def as_dict(self):
        return {"theta": self.theta, "w": self.w, "q": self.q, "depth_error": self.depth_error}

    def __eq__(self, other):
        return isinstance(other, DivergenceBounds) and self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(tuple(self.as_dict().values()))

    def violation(self, x, z_cmd) -> str | None:
        """Why the plant state ``x`` = (z, w, theta, q) is outside, or None."""
        z, w, theta, q = x
        if not np.all(np.isfinite(x)):
            return "the state is not finite"
        if abs(theta) > self.theta:
            return f"|theta| = {abs(theta):.3g} rad > {self.theta} rad"
        if abs(w) > self.w:
            return f"|w| = {abs(w):.3g} m/s > {self.w} m/s"
        if abs(q) > self.q:
            return f"|q| = {abs(q):.3g} rad/s > {self.q} rad/s"
        if abs(z - z_cmd) > self.depth_error:
            return f"depth error {abs(z - z_cmd):.3g} m > {self.depth_error} m"
        return None

    def closest(self, x, z_cmd) -> str:
        """Which bound the state is closest to (for a run stopped at the boundary)."""
        z, w, theta, q = x
        ratios = {"|theta|": (abs(theta), self.theta, "rad"), "|w|": (abs(w), self.w, "m/s"),
                  "|q|": (abs(q), self.q, "rad/s"),
                  "depth error": (abs(z - z_cmd), self.depth_error, "m")}
        name, (v, b, unit) = max(ratios.items(), key=lambda kv: kv[1][0] / kv[1][1])
        return f"{name} reached {v:.3g} {unit} (bound {b} {unit})"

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
        idx = np.flatnonzero(bad)
        return int(idx[0]) if idx.size else None

    def verdict(self, time, X, z_cmd, *, complete: bool = True):
        """Judge a recorded trajectory: None if it stayed inside, else ``(index, time, reason)``.

        ``X`` holds the plant states (rows z, w, theta, q) at ``time``; ``z_cmd``
        is the depth command (a number or one value per sample).  A run that
        stopped early (``complete=False``) inside the bounds is judged at its
        last sample, by the bound it came closest to.
        """
        X = np.asarray(X, dtype=float)
        z_cmd = np.broadcast_to(np.asarray(z_cmd, dtype=float), (X.shape[1],))
        bad = self.first_violation(X - np.vstack([z_cmd, np.zeros((3, X.shape[1]))]), 0.0)
        if bad is None and complete:
            return None
        k = X.shape[1] - 1 if bad is None else bad
        xk = X[:, k]
        reason = self.violation(xk, z_cmd[k]) or self.closest(xk, z_cmd[k])
        return k, float(np.asarray(time)[k]), reason
