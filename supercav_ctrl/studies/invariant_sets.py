"""Invariant sets of an autonomous ODE: equilibria, periodic orbits, the edge of a basin.

Built on the flows and trajectories of :mod:`.dynamics` (the bifurcation study,
:mod:`.bifurcation`, uses both):

* :func:`find_equilibrium` -- a root of the right-hand side and the
  eigenvalues of its Jacobian there (:class:`Equilibrium`);
* :func:`periodic_orbit` -- a periodic orbit by single shooting, with its
  Floquet multipliers (:class:`PeriodicOrbit`); :func:`try_periodic_orbit` -- the
  same, None where the shooting fails;
* :func:`track_edge` -- bisection of a family of initial states onto the edge
  of a basin of attraction; :func:`orbit_from_edge` -- the periodic orbit an
  edge run lingers in;
* :func:`orbit_samples` -- an orbit sampled over one period.

They are tested on systems with known answers (a damped oscillator, the Van
der Pol oscillator and its time reversal).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..model.errors import InputError, check_number
from .dynamics import Flow, Trajectory, local_extrema, simulate_flow

__all__ = ["Equilibrium", "PeriodicOrbit", "find_equilibrium", "periodic_orbit",
           "try_periodic_orbit", "track_edge", "orbit_from_edge", "orbit_samples"]


@dataclasses.dataclass(frozen=True)
class Equilibrium:
    """A root of ``f(x; p) = 0`` and the eigenvalues of ``df/dx`` there."""

    state: np.ndarray
    eigenvalues: np.ndarray
    """Sorted by decreasing real part."""
    jacobian: np.ndarray
    residual: float
    """max |f(x)| at the solution."""
    converged: bool

    @property
    def max_real(self) -> float:
        """Largest real part of the eigenvalues [1/s]."""
        return float(self.eigenvalues.real.max())

    @property
    def stable(self) -> bool:
        return self.converged and self.max_real < 0


def find_equilibrium(flow: Flow, x_guess, p=None, *, tol: float = 1e-10) -> Equilibrium:
    """Root of the right-hand side near ``x_guess`` and its eigenvalues.

    The root solve is MINPACK's hybrid method (``scipy.optimize.root``) with
    the casadi Jacobian; the eigenvalues are those of that Jacobian at the
    root.  At a kink of ``rhs`` (e.g. the planing onset) the Jacobian is
    one-sided: the caller should say how far the root is from it.
    """
    from scipy.optimize import root

    pl = flow._p(p)
    sol = root(lambda x: flow(x, pl), np.asarray(x_guess, float),
               jac=lambda x: flow.jacobian(x, pl), method="hybr", tol=tol)
    x = np.asarray(sol.x, float)
    res = float(np.max(np.abs(flow(x, pl))))
    J = flow.jacobian(x, pl)
    eig = np.linalg.eigvals(J)
    eig = eig[np.lexsort((-eig.imag, -eig.real))]
    # Judged by the residual, not by MINPACK's flag (which reports "no progress"
    # when started on the root, as the mass continuation often does).
    scale = max(1.0, float(np.max(np.abs(J))) * max(1.0, float(np.max(np.abs(x)))))
    return Equilibrium(state=x, eigenvalues=eig, jacobian=J, residual=res,
                       converged=bool(res <= 1e-9 * scale))


@dataclasses.dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit located by shooting, with its Floquet multipliers."""

    state: np.ndarray
    """A point of the orbit (on the phase plane through the initial guess)."""
    period: float
    """Period [s]."""
    monodromy: np.ndarray
    """dx(T)/dx(0) over one period at :attr:`state`."""
    multipliers: np.ndarray
    """Eigenvalues of the monodromy matrix, sorted by decreasing modulus."""
    residual: float
    """max |x(T) - x(0)| at the solution."""
    iterations: int
    converged: bool

    @property
    def trivial_index(self) -> int:
        """Index of the multiplier closest to 1 (the direction along the orbit)."""
        return int(np.argmin(np.abs(self.multipliers - 1.0)))

    @property
    def nontrivial(self) -> np.ndarray:
        """Multipliers other than the trivial one."""
        return np.delete(self.multipliers, self.trivial_index)

    @property
    def max_nontrivial_modulus(self) -> float:
        return float(np.abs(self.nontrivial).max(initial=0.0))  # 0 without a nontrivial one

    @property
    def stable(self) -> bool:
        """Converged, with every nontrivial multiplier inside the unit circle."""
        return self.converged and self.max_nontrivial_modulus < 1.0


def periodic_orbit(flow: Flow, x0, period: float, p=None, *, tol: float = 1e-8,
                   max_iter: int = 30, integrator_tol: float = 1e-11) -> PeriodicOrbit:
    """Locate a periodic orbit by single shooting on the periodicity condition.

    Unknowns ``(x0, T)``; equations ``phi_T(x0) - x0 = 0`` and the phase
    condition ``f(x_g) . (x0 - x_g) = 0`` (the orbit point lies on the plane
    through the guess ``x_g`` normal to the flow).  Newton steps use the
    monodromy matrix from cvodes' sensitivities (:meth:`Flow.flow_map`) and
    ``dphi/dT = f(phi)``, solved in the least-squares sense and halved until the
    residual decreases.

    Parameters
    ----------
    x0 : array
        A point near the orbit (e.g. the last sampled extremum of a simulation).
    period : float
        Period guess [s] (e.g. from :func:`classify_motion`).
    tol : float
        Convergence: ``max |phi_T(x0) - x0| <= tol * max(1, |x0|)``.  It cannot
        be below the integration error amplified over one period (about
        3e-9 for the vehicle's tail-slap orbit with ``integrator_tol = 1e-11``).

    Returns
    -------
    PeriodicOrbit
        ``converged`` is False if Newton did not converge or the period
        collapsed (an equilibrium is not a periodic orbit).

    Notes
    -----
    The Floquet multipliers are the eigenvalues of the monodromy matrix; one
    is 1 (the phase direction) up to the integration error, which is a check
    on the result.  For a right-hand side with kinks (no jumps), the monodromy
    matrix is still the product of the variational flows, provided the orbit
    crosses the kinks transversally.
    """
    check_number("periodic_orbit: period", period, 0, open_low=True, unit="s")
    pl = flow._p(p)
    xg = np.asarray(x0, float).copy()
    fg = flow(xg, pl)
    if not np.any(fg):
        raise InputError("periodic_orbit: the guess is an equilibrium (f(x0) = 0)")
    n = flow.n_states
    x, T = xg.copy(), float(period)

    def residual(x, T):
        xf, M = flow.flow_map(x, T, pl, tol=integrator_tol)
        r = np.concatenate([xf - x, [fg @ (x - xg)]])
        return r, xf, M

    def small(r, x):
        return float(np.max(np.abs(r[:n]))) <= tol * max(1.0, float(np.max(np.abs(x))))

    r, xf, M = residual(x, T)
    it = 0
    converged = small(r, x)
    while not converged and it < max_iter:
        it += 1
        J = np.block([[M - np.eye(n), flow(xf, pl)[:, None]],  # d(residual)/d(x0, T)
                      [fg[None, :], np.zeros((1, 1))]])
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        norm0 = float(np.linalg.norm(r))
        for lam in (0.5 ** k for k in range(8)):  # halve the step until the residual decreases
            x_new, T_new = x + lam * step[:n], T + lam * step[n]
            if T_new > 0:
                try:
                    trial = residual(x_new, T_new)
                except RuntimeError:  # the integrator failed on a wild step
                    trial = None
                if trial is not None and np.all(np.isfinite(trial[0])) and \
                        np.linalg.norm(trial[0]) < norm0:
                    x, T, r, xf, M = x_new, T_new, *trial
                    break
        else:  # no step decreased it
            break
        converged = small(r, x)
    if converged and (not T > 1e-6 * period
                      or np.max(np.abs(flow(x, pl))) <= 1e-8 * np.max(np.abs(fg))):
        converged = False  # collapsed onto an equilibrium (a "cycle" of any period)
    mult = np.linalg.eigvals(M)
    mult = mult[np.argsort(-np.abs(mult), kind="stable")]
    return PeriodicOrbit(state=x, period=T, monodromy=M, multipliers=mult,
                         residual=float(np.max(np.abs(r[:n]))), iterations=it,
                         converged=converged)


def try_periodic_orbit(flow: Flow, x0, period: float, p=None, **options) -> PeriodicOrbit | None:
    """:func:`periodic_orbit`, or None where the shooting fails (its integrator gives up on a
    step, or the guess is an equilibrium): for guesses taken from simulations."""
    try:
        return periodic_orbit(flow, x0, period, p, **options)
    except (RuntimeError, ValueError):
        return None


def track_edge(flow: Flow, x_of, lo: float, hi: float, p=None, *, stop: Callable,
               horizon: float, bisections: int = 44, **simulate_options):
    """Bisect a one-parameter family of initial states on the edge of a basin of attraction.

    ``x_of(a)`` is the initial state for parameter ``a``; a run from it either
    reaches ``horizon`` (recovers) or is ended by the ``stop`` event
    (diverges).  The runs from ``lo`` must recover and from ``hi`` diverge.

    Returns
    -------
    (a_edge, Trajectory) or None
        The last recovering ``a`` and its run, which follows the edge state
        (the saddle separating the outcomes) for a while before it recovers;
        None if ``lo`` diverges or ``hi`` recovers (no edge in between).
    """
    def run(a):
        return simulate_flow(flow, x_of(a), horizon, p, stop=stop, **simulate_options)

    best = run(lo)
    if not best.completed or run(hi).completed:
        return None
    for _ in range(int(bisections)):
        mid = 0.5 * (lo + hi)
        traj = run(mid)
        if traj.completed:
            lo, best = mid, traj
        else:
            hi = mid
    return lo, best


def orbit_from_edge(flow: Flow, traj: Trajectory, p=None, *, signal: int = 1,
                    tries: int = 3, max_iter: int = 15,
                    **shooting_options) -> PeriodicOrbit | None:
    """Shoot from the oscillation an edge run lingers in (see :func:`track_edge`).

    The pairs of consecutive maxima of ``x[signal]`` that repeat best (value
    and time) give the guesses; the first converged orbit is returned.
    """
    y = traj.x[signal]
    tmax, ymax = local_extrema(traj.t, y, "max")
    if ymax.size < 3:
        return None
    dT = np.diff(tmax)
    # Swing of each cycle (max minus the lowest value before the next max): the edge
    # state is the large oscillation the run lingers in, not the decay that follows.
    idx = np.searchsorted(traj.t, tmax)
    swing = np.array([ymax[i] - y[idx[i]:idx[i + 1] + 1].min() for i in range(dT.size)])
    mismatch = np.abs(np.diff(ymax)) / (np.ptp(y) + 1e-300) + \
        np.abs(np.diff(dT, prepend=dT[0])) / dT
    mismatch[swing < 0.5 * swing.max()] = np.inf
    for i in np.argsort(mismatch)[:tries]:
        if not np.isfinite(mismatch[i]):
            break
        j = int(np.argmin(np.abs(traj.t - tmax[i])))
        orbit = try_periodic_orbit(flow, traj.x[:, j], float(dT[i]), p, max_iter=max_iter,
                                   **shooting_options)
        if orbit is not None and orbit.converged:
            return orbit
    return None


def orbit_samples(flow: Flow, orbit: PeriodicOrbit, p=None, *,
                  samples: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """The orbit over one period, sampled ``samples + 1`` times: ``(t, x)``."""
    traj = simulate_flow(flow, orbit.state, orbit.period, p, output_dt=orbit.period / samples,
                         rtol=1e-11, atol=1e-13)
    return traj.t, traj.x
