"""Dynamics of any autonomous ODE: flows, trajectories and the class of a motion.

The generic tools of the bifurcation study (:mod:`.bifurcation`), usable on
any right-hand side written once over a math namespace or compiled by the
engine:

* :class:`Flow` -- ``x' = f(x; p)`` with its casadi Jacobian, compiled cvodes
  integrators and flow map with sensitivities;
* :func:`simulate_flow` -- cvodes (or a ``solve_ivp`` method) on a sampling
  grid, stopped at the edge of a domain;
* :func:`classify_motion` -- equilibrium, periodic (period-k) or other, from a
  sampled signal after the transient (with :func:`local_extrema` and
  :func:`cluster`).

The invariant sets of a :class:`Flow` -- equilibria, periodic orbits by
shooting, the edge of a basin of attraction -- are :mod:`.invariant_sets`'s.

They are tested on systems with known answers (a damped oscillator, the Van
der Pol oscillator and its time reversal).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence

import numpy as np

from ..engine.failures import quiet_stderr
from ..model.deprecation import renamed
from ..model.errors import InputError, check_choice, check_number
from ..model.ops import SCALAR, casadi_ops

__all__ = ["MOTION_KINDS", "Flow", "Trajectory", "Motion", "FLOW_INTEGRATORS",
           "simulate_flow", "classify_motion", "local_extrema", "cluster"]

#: Classes of the motion after the transient; a run that leaves the domain is recorded as
#: ``"diverged"`` (with its time) instead.
MOTION_KINDS = ("equilibrium", "periodic", "other")

_QUIET = {"disable_internal_warnings": True, "show_eval_warnings": False}  # cvodes' options


class Flow:
    """An autonomous ODE ``x' = f(x; p)`` written once over a math namespace.

    Parameters
    ----------
    rhs : callable ``rhs(x, p, ops) -> sequence of n``
        The right-hand side as plain arithmetic over ``ops``; ``x`` and ``p``
        are sequences (floats, or casadi symbols).
    n_states : int
    n_params : int
        Length of ``p`` (0 for none).
    state_names : sequence of str, optional

    Notes
    -----
    scipy's integrators evaluate ``rhs`` with :data:`~supercav_ctrl.model.ops.SCALAR`;
    the cvodes integrators, the Jacobian and the flow map with its
    sensitivities (for the shooting) come from the same ``rhs`` evaluated on
    casadi symbols, built once per :class:`Flow` and re-used with new ``p``.
    Where ``rhs`` has a kink (``fmax``, ``fabs``), casadi's derivative is the
    one-sided derivative of the branch it evaluates.

    Examples
    --------
    >>> vdp = Flow(lambda x, p, ops: (x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0]), 2, 1)
    >>> vdp([2.0, 0.0], [1.0]).tolist()
    [0.0, -2.0]
    """

    def __init__(self, rhs: Callable, n_states: int, n_params: int = 0, *,
                 state_names: Sequence[str] | None = None):
        self.rhs = rhs
        self.n_states = check_number("Flow: n_states", n_states, 1, integer=True)
        self.n_params = check_number("Flow: n_params", n_params, 0, integer=True)
        self.state_names = tuple(state_names) if state_names is not None else tuple(
            f"x{i}" for i in range(self.n_states))
        if len(self.state_names) != self.n_states:
            raise InputError("Flow: state_names must have n_states entries")
        self._casadi = None
        self._flow_maps = {}
        self._grids = {}

    @classmethod
    def from_casadi(cls, fn, *, state_names: Sequence[str] | None = None) -> Flow:
        """A flow from a casadi ``Function`` ``fn(x, p) -> xdot`` (e.g. a compiled loop).

        Both back ends evaluate ``fn``: on casadi symbols it inlines, on floats
        it is called numerically.
        """
        import casadi as ca

        n, m = fn.size1_in(0), fn.size1_in(1)

        def rhs(x, p, ops):
            if ops.name == "casadi":
                out = fn(ca.vertcat(*x), ca.vertcat(*p))  # no p: an empty column
                return [out[i] for i in range(n)]
            return np.array(fn(np.asarray(x, float), np.asarray(p, float)),
                            dtype=float).ravel().tolist()

        return cls(rhs, n, m, state_names=state_names)

    # ---------------------------------------------------------------- numpy side
    def _p(self, p) -> list:
        p = [] if p is None else [float(v) for v in np.atleast_1d(np.asarray(p, float))]
        if len(p) != self.n_params:
            raise InputError(f"Flow: p must have {self.n_params} element(s), got {len(p)}")
        return p

    def __call__(self, x, p=None) -> np.ndarray:
        """``f(x; p)`` as a float array (SCALAR back end)."""
        return np.array(self.rhs([float(v) for v in x], self._p(p), SCALAR), dtype=float)

    # ---------------------------------------------------------------- casadi side
    def _symbols(self):
        if self._casadi is None:
            import casadi as ca

            ops = casadi_ops()
            x = ca.SX.sym("x", self.n_states)
            p = ca.SX.sym("p", self.n_params)
            f = ca.vertcat(*self.rhs([x[i] for i in range(self.n_states)],
                                     [p[i] for i in range(self.n_params)], ops))
            if f.shape != (self.n_states, 1):
                raise InputError(f"Flow: rhs returned {f.shape[0]} values for "
                                 f"{self.n_states} states")
            jac = ca.Function("flow_jacobian", [x, p], [f, ca.jacobian(f, x)])
            self._casadi = (x, p, f, jac)
        return self._casadi

    def jacobian(self, x, p=None) -> np.ndarray:
        """``df/dx`` at ``(x, p)`` by casadi's automatic differentiation of ``rhs``."""
        _, _, _, jac = self._symbols()
        return np.array(jac(np.asarray(x, float), self._p(p))[1], dtype=float)

    def grid_integrator(self, samples: int, dt: float, rtol: float, atol: float):
        """Compiled cvodes integrator returning the state at ``dt, 2 dt, ..., samples dt``."""
        import casadi as ca

        key = (int(samples), float(dt), float(rtol), float(atol))
        if key not in self._grids:
            xs, ps, f, _ = self._symbols()
            grid = [float(dt) * (i + 1) for i in range(int(samples))]
            self._grids[key] = ca.integrator(
                "simulate", "cvodes", {"x": xs, "p": ps, "ode": f}, 0.0, grid,
                {"abstol": atol, "reltol": rtol, "max_num_steps": 100000, **_QUIET})
        return self._grids[key]

    def flow_map(self, x0, period: float, p=None, *, tol: float = 1e-10):
        """``(x(T), dx(T)/dx0)``: the flow over ``period`` and its sensitivity (cvodes).

        The time is scaled to [0, 1] with ``T`` a parameter, so one compiled
        integrator serves every period; the sensitivity (the monodromy matrix
        at a periodic orbit) comes from cvodes' forward sensitivities.
        """
        import casadi as ca

        key = float(tol)
        if key not in self._flow_maps:
            xs, ps, f, _ = self._symbols()
            T = ca.SX.sym("T")
            integ = ca.integrator("flow", "cvodes",
                                  {"x": xs, "p": ca.vertcat(ps, T), "ode": T * f}, 0.0, 1.0,
                                  {"abstol": tol, "reltol": tol, "max_num_steps": 200000,
                                   **_QUIET})
            X0 = ca.MX.sym("x0", self.n_states)
            P = ca.MX.sym("p", self.n_params)
            TT = ca.MX.sym("T")
            xf = integ(x0=X0, p=ca.vertcat(P, TT))["xf"]
            self._flow_maps[key] = ca.Function("flow_map", [X0, P, TT],
                                               [xf, ca.jacobian(xf, X0)])
        with quiet_stderr():
            xf, M = self._flow_maps[key](np.asarray(x0, float), self._p(p), float(period))
        return np.array(xf, dtype=float).ravel(), np.array(M, dtype=float)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A simulated run: samples ``t`` [s] and states ``x`` (n_states x len(t))."""

    t: np.ndarray
    x: np.ndarray
    completed: bool
    """False if the run was stopped by the ``stop`` event (divergence)."""
    t_stop: float
    """Time the run ended [s] (the duration if ``completed``)."""


#: Integrators of :func:`simulate_flow`: casadi's cvodes (compiled, the default) and
#: scipy's ``solve_ivp`` methods.
FLOW_INTEGRATORS = ("cvodes", "LSODA", "BDF", "Radau", "RK45", "DOP853")

_CHUNK = 250  # samples per cvodes call: the stop condition is checked between calls


def _solve_ivp(flow, pl, x0, t_eval, method, rtol, atol, stop=None):
    """scipy's ``solve_ivp`` from ``x0`` over ``[0, t_eval[-1]]`` at parameters ``pl``, given
    the casadi Jacobian if ``method`` is implicit; ``stop`` is a terminal event."""
    from scipy.integrate import solve_ivp

    kw = {}
    if method in ("LSODA", "BDF", "Radau"):
        kw["jac"] = lambda t, x: flow.jacobian(x, pl)
    if stop is not None:
        event = functools.partial(stop)  # a copy of stop that carries solve_ivp's flag
        event.terminal = True
        kw["events"] = event
    return solve_ivp(lambda t, x: np.array(flow.rhs(x.tolist(), pl, SCALAR), dtype=float),
                     (0.0, t_eval[-1]), x0, method=method, t_eval=t_eval, rtol=rtol,
                     atol=atol, **kw)


@renamed(method="integrator")
def simulate_flow(flow: Flow, x0, duration: float, p=None, *, output_dt: float = 1e-3,
                  integrator: str = "cvodes", rtol: float = 1e-8, atol: float = 1e-10,
                  stop: Callable | None = None) -> Trajectory:
    """Integrate ``flow`` from ``x0`` over ``[0, duration]``, sampled every ``output_dt``.

    Parameters
    ----------
    integrator : str
        ``"cvodes"`` (default): casadi's variable-order BDF on the compiled
        right-hand side, called on chunks of samples; a chunk cvodes fails on
        is redone by scipy's LSODA.  Otherwise a ``solve_ivp`` method, given
        the casadi Jacobian if it is implicit.
    stop : callable ``stop(t, x)``, optional
        Positive inside the domain of validity, vectorized: ``x`` one state
        (``t`` a float) or states as columns (``t`` their times), one value
        per column.  With a ``solve_ivp`` method it is a terminal event (the
        crossing is located); with cvodes it is checked on each chunk of
        samples (the run ends at the first sample outside, so the time is
        known to ``output_dt``; a state that is not finite ends it too).

    Returns
    -------
    Trajectory
        ``completed`` is False if ``stop`` ended the run.
    """
    check_number("simulate_flow: duration", duration, 0, open_low=True, unit="s")
    check_number("simulate_flow: output_dt", output_dt, 0, open_low=True, unit="s")
    check_choice("simulate_flow: integrator", integrator, FLOW_INTEGRATORS)
    pl = flow._p(p)
    n = int(round(duration / output_dt))
    t_eval = np.linspace(0.0, n * output_dt, n + 1)
    x0 = np.asarray(x0, float)
    if integrator != "cvodes":
        sol = _solve_ivp(flow, pl, x0, t_eval, integrator, rtol, atol, stop)
        if sol.status == -1:
            raise RuntimeError(f"simulate_flow: the solver failed at t = {sol.t[-1]:.4g} s: "
                               f"{sol.message}")
        stopped = stop is not None and sol.status == 1
        t_stop = float(sol.t_events[0][0]) if stopped else float(t_eval[-1])
        return Trajectory(t=sol.t, x=sol.y, completed=not stopped, t_stop=t_stop)
    cols, k, x = [x0[:, None]], 0, x0
    completed, t_stop = True, float(t_eval[-1])
    if stop is not None and stop(0.0, x0) < 0:
        n, completed, t_stop = 0, False, 0.0
    while k < n:
        m = min(_CHUNK, n - k)
        integ = flow.grid_integrator(m, output_dt, rtol, atol)
        try:
            with quiet_stderr():
                out = integ(x0=x, p=pl)["xf"]
            X = np.array(out, dtype=float).reshape(flow.n_states, m)
        except RuntimeError:  # e.g. too much work at a kink: redo the chunk with LSODA
            sol = _solve_ivp(flow, pl, x, np.arange(1, m + 1) * output_dt, "LSODA", rtol, atol)
            if sol.status != 0 or sol.y.shape[1] != m:
                raise RuntimeError(f"simulate_flow: cvodes and LSODA failed after "
                                   f"t = {t_eval[k]:.4g} s: {sol.message}") from None
            X = sol.y
        finite = np.all(np.isfinite(X), axis=0)
        bad = ~finite if stop is None else ~finite | (stop(t_eval[k + 1:k + m + 1], X) < 0)
        if bad.any():  # the first sample outside ends the run (and is kept, if finite)
            j = int(np.argmax(bad))
            if stop is None:
                raise RuntimeError(f"simulate_flow: the state is not finite at "
                                   f"t = {t_eval[k + j + 1]:.4g} s")
            cols.append(X[:, :j + 1 if finite[j] else j])
            completed, t_stop = False, float(t_eval[k + j + 1])
            break
        cols.append(X)
        x, k = X[:, -1], k + m
    x_all = np.hstack(cols)
    return Trajectory(t=t_eval[:x_all.shape[1]], x=x_all, completed=completed, t_stop=t_stop)


@dataclasses.dataclass(frozen=True)
class Motion:
    """Classification of a sampled signal after the transient (:func:`classify_motion`)."""

    kind: str
    """``"equilibrium"``, ``"periodic"`` or ``"other"`` (quasi-periodic, chaotic, unsettled)."""
    extrema: np.ndarray
    """Distinct values of the local extrema (sorted); the final value for an equilibrium."""
    period: float
    """Period [s] of a periodic motion (NaN otherwise)."""
    maxima_per_period: int
    """Local maxima in one period (1: a simple cycle, k: period-k); 0 if not periodic."""
    amplitude: float
    """Peak-to-peak value over the window."""
    trend: str
    """``"steady"`` (below the tolerance), ``"decaying"``, ``"repeating"``, ``"growing"``
    or ``"irregular"``."""
    n_maxima: int
    """Local maxima found in the window."""

    @property
    def n_extrema(self) -> int:
        """Number of distinct extremum values."""
        return int(self.extrema.size)


def local_extrema(t, y, kind):
    """Times and values of the local maxima (``kind="max"``) or minima, parabola-refined."""
    s = 1.0 if kind == "max" else -1.0
    d = np.diff(s * y)
    idx = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0] + 1
    y0, y1, y2 = s * y[idx - 1], s * y[idx], s * y[idx + 1]
    h = t[idx + 1] - t[idx]
    den = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den != 0, 0.5 * (y0 - y2) / den, 0.0)
    off = np.clip(off, -1.0, 1.0)
    tv = t[idx] + off * h
    yv = y1 - 0.25 * (y0 - y2) * off
    return tv, s * yv


def cluster(values, tol):
    """Distinct values: sorted, merged where consecutive gaps are <= tol (cluster means)."""
    v = np.sort(np.asarray(values, float))
    if v.size == 0:
        return v
    groups = np.split(v, np.nonzero(np.diff(v) > tol)[0] + 1)
    return np.array([g.mean() for g in groups])


def classify_motion(t, y, *, eq_tol: float = 1e-5, rel_tol: float = 1e-3,
                    max_maxima_per_period: int = 16, min_repeats: int = 3,
                    decay_tol: float = 0.05, max_recorded: int = 200) -> Motion:
    """Classify a sampled signal (after the transient) as equilibrium, periodic or other.

    Parameters
    ----------
    t, y : arrays
        Uniformly sampled times [s] and the signal (e.g. ``w`` [m/s]).
    eq_tol : float
        Absolute tolerance in the signal's unit: a peak-to-peak value below it
        is an equilibrium, and it is added to the repetition tolerance.
    rel_tol : float
        Relative tolerance of the repetition test (of the amplitude, for the
        extrema; of the period, for their times).
    max_maxima_per_period : int
        Largest k of a period-k motion looked for.
    min_repeats : int
        Periods the repetition must hold over (the window must contain them).
    decay_tol : float
        Peak-to-peak of the second half of the window below ``1 - decay_tol``
        times that of the first half counts as a decaying transient (an
        equilibrium being approached); above ``1 + decay_tol``, growing.
    max_recorded : int
        Cap on the extrema recorded for an ``"other"`` motion.

    Returns
    -------
    Motion

    Notes
    -----
    The order of the tests matters: (1) peak-to-peak below ``eq_tol`` ->
    equilibrium; (2) the maxima and minima repeat, value and time, with some
    k <= ``max_maxima_per_period`` over at least ``min_repeats`` periods ->
    periodic; (3) decaying envelope or monotone approach -> equilibrium;
    otherwise other.  A very slowly decaying oscillation (less than
    ``rel_tol`` of amplitude lost per period) passes (2): the shooting and
    Floquet multipliers of :func:`~.invariant_sets.periodic_orbit` tell the two
    apart.
    Extrema are located on the samples and refined by a parabola through three
    samples (error of order (dt/period)^2 of the amplitude).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 5:
        raise InputError("classify_motion: t and y must be 1-D arrays of the same length >= 5")
    if not np.all(np.isfinite(y)):
        raise InputError("classify_motion: y is not finite")
    amp = float(np.ptp(y))
    if amp <= eq_tol:
        return Motion("equilibrium", np.array([y[-1]]), math.nan, 0, amp, "steady", 0)
    dt = float(np.median(np.diff(t)))
    tmax, ymax = local_extrema(t, y, "max")
    tmin, ymin = local_extrema(t, y, "min")
    ytol = rel_tol * amp + eq_tol
    for k in range(1, max_maxima_per_period + 1):
        if min(ymax.size, ymin.size) < min_repeats * k + 1:
            break
        dT = tmax[k:] - tmax[:-k]
        period = float(np.median(dT))
        ttol = rel_tol * period + 2.0 * dt
        if (np.all(np.abs(ymax[k:] - ymax[:-k]) <= ytol)
                and np.all(np.abs(ymin[k:] - ymin[:-k]) <= ytol)
                and np.all(np.abs(dT - period) <= ttol)
                and np.all(np.abs(tmin[k:] - tmin[:-k] - period) <= ttol)):
            ext = cluster(np.concatenate([ymax[-k:], ymin[-k:]]), ytol)
            return Motion("periodic", ext, period, k, amp, "repeating", int(ymax.size))
    half = y.size // 2
    a1, a2 = float(np.ptp(y[:half])), float(np.ptp(y[half:]))
    if a2 < (1.0 - decay_tol) * a1:
        return Motion("equilibrium", np.array([y[-1]]), math.nan, 0, amp, "decaying",
                      int(ymax.size))
    trend = "growing" if a2 > (1.0 + decay_tol) * a1 else "irregular"
    ext = cluster(np.concatenate([ymax, ymin]), ytol)
    if ext.size > max_recorded:
        ext = ext[np.linspace(0, ext.size - 1, max_recorded).round().astype(int)]
    return Motion("other", ext, math.nan, 0, amp, trend, int(ymax.size))
