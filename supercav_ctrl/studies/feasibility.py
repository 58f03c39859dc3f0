"""What the actuators allow: fastest depth changes by optimal control (casadi + Ipopt).

The paper asks for a 3 m depth change settled within 0.4 s.  Whether any
controller can do that under given deflection limits is a question about the
vehicle, not about a controller: :func:`minimum_time_manoeuvre` finds the
deflection history that moves the vehicle by ``depth`` from level flight to
rest at the new depth in the least time, subject to |delta| <= delta_max and
optionally |theta| <= theta_max, with the plant's own equations
(:func:`~supercav_ctrl.vehicle.vehicle_rhs` on casadi symbols, planing on).

The problem is non-convex and the planing force is not smooth, so Ipopt finds a
*local* optimum: its time is an upper bound on the true minimum, and a
manoeuvre it returns is a proof that the time is achievable.  The result is
cross-checked by integrating every interval of the returned deflections
through the plant with scipy's LSODA from the optimizer's state: the largest
mismatch at the interval ends is ``verify_error``.  The state is kept in the
model's domain of validity (|theta| <= 0.5 rad, |w| <= 25 m/s).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.deprecation import renamed
from ..model.discretize import rk4
from ..model.errors import InputError, check_number
from ..model.ops import SCALAR, casadi_ops
from ..model.params import VehicleParams
from ..model.vehicle import check_variant, planing_velocity, trim, vehicle_rhs

__all__ = ["Manoeuvre", "minimum_time_manoeuvre"]


@dataclasses.dataclass
class Manoeuvre:
    """A time-optimal depth change (local optimum) and its independent check."""

    duration: float  #: time to reach rest at the new depth [s]
    time: np.ndarray  #: grid [s], N + 1 points
    states: np.ndarray  #: (4, N + 1): z, w, theta, q
    inputs: np.ndarray  #: (2, N): delta_e, delta_c held on each interval [rad]
    verify_error: float  #: max defect of the optimizer's intervals against scipy's integration
    status: str  #: Ipopt's return status
    settings: dict  #: depth, delta_max, theta_max, N, substeps, planing, variant
    vehicle: VehicleParams  #: the vehicle

    @property
    def max_theta(self) -> float:
        return float(np.max(np.abs(self.states[2])))

    @property
    def max_immersion_speed(self) -> float:
        """max |w_c| along the manoeuvre [m/s] (the transom's immersion speed)."""
        w_c = planing_velocity(self.states[1], self.states[3], self.vehicle.coefficients,
                               self.settings["variant"])
        return float(np.max(np.abs(w_c)))


@renamed(params="vehicle")
def minimum_time_manoeuvre(depth: float = 3.0, *, delta_max: float = 0.35,
                           theta_max: float | None = None, vehicle: VehicleParams | None = None,
                           variant: str = "dk", planing: bool = True, N: int = 60,
                           substeps: int = 4, guess: float = 1.0,
                           max_iter: int = 3000) -> Manoeuvre:
    """Fastest move by ``depth`` [m] from level flight to rest, under the deflection limits.

    Parameters
    ----------
    delta_max : float
        Deflection limit of both surfaces [rad].
    theta_max : float, optional
        Pitch limit [rad] (None: free; the paper's theta_d = 0 corresponds to a small one).
    N, substeps : int
        Control intervals (deflections constant on each) and RK4 steps per interval.
    guess : float
        Initial guess of the duration [s].

    Raises
    ------
    ValueError
        On invalid arguments.
    RuntimeError
        If Ipopt does not converge (the message has its status and last duration).
    """
    import casadi as ca
    from scipy.integrate import solve_ivp

    check_number("delta_max", delta_max, 0, open_low=True, unit="rad")
    if theta_max is not None and not theta_max > 0:
        raise InputError(f"theta_max = {theta_max!r} rad is invalid: must be > 0 or None")
    if not (isinstance(N, int) and N >= 4 and isinstance(substeps, int) and substeps >= 1):
        raise InputError(f"N = {N!r} must be an integer >= 4 and substeps = {substeps!r} >= 1")
    if not 0 < abs(depth) < 100:
        raise InputError(f"depth = {depth!r} m is invalid: 0 < |depth| < 100 m")
    vehicle = vehicle or VehicleParams()
    check_variant(variant)
    c = vehicle.coefficients
    ops = casadi_ops()
    xs, us = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
    f = ca.Function("vehicle", [xs, us], [ca.vertcat(*vehicle_rhs(
        [xs[i] for i in range(4)], [us[0], us[1], 0.0, 0.0, 0.0], c, ops, variant=variant,
        planing=planing))])

    opti = ca.Opti()
    X = opti.variable(4, N + 1)
    U = opti.variable(2, N)
    T = opti.variable()
    h = T / (N * substeps)
    for k in range(N):
        x = rk4(lambda _t, x, k=k: f(x, U[:, k]), 0.0, X[:, k], h, substeps, vector=True)
        opti.subject_to(X[:, k + 1] == x)
    target = np.array([depth, 0.0, 0.0, 0.0])
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(X[:, N] == target)
    opti.subject_to(opti.bounded(-delta_max, U, delta_max))
    opti.subject_to(opti.bounded(-(theta_max or 0.5), X[2, :], theta_max or 0.5))
    opti.subject_to(opti.bounded(-25.0, X[1, :], 25.0))
    opti.subject_to(opti.bounded(0.02, T, 20.0))
    opti.minimize(T)
    tr = trim(vehicle, variant=variant)
    opti.set_initial(T, guess)
    opti.set_initial(X[0, :], np.linspace(0.0, depth, N + 1))
    opti.set_initial(U[0, :], float(np.clip(tr.delta_e, -delta_max, delta_max)))
    opti.set_initial(U[1, :], float(np.clip(tr.delta_c, -delta_max, delta_max)))
    opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0,
                          "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8})
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise RuntimeError(f"Ipopt did not converge ({opti.return_status()}); last duration "
                           f"{float(opti.debug.value(T)):.4g} s") from exc
    Tv = float(sol.value(T))
    Xv = np.asarray(sol.value(X), dtype=float)
    Uv = np.asarray(sol.value(U), dtype=float).reshape(2, N)

    # Independent check: scipy's adaptive integrator over every interval, from the
    # optimizer's state at its start, must land on the optimizer's state at its end.
    # (Replaying the inputs open loop from t = 0 would not do: the vehicle is unstable
    # and any rounding grows with it.)
    edges = np.linspace(0.0, Tv, N + 1)
    defect = 0.0
    for k in range(N):
        uk = (Uv[0, k], Uv[1, k], 0.0, 0.0, 0.0)
        res = solve_ivp(lambda t, y, uk=uk: vehicle_rhs(y.tolist(), uk, c, SCALAR,
                                                        variant=variant, planing=planing),
                        (edges[k], edges[k + 1]), Xv[:, k], method="LSODA", rtol=1e-10,
                        atol=1e-12)
        defect = max(defect, float(np.max(np.abs(res.y[:, -1] - Xv[:, k + 1]))))
    return Manoeuvre(duration=Tv, time=edges, states=Xv, inputs=Uv, verify_error=defect,
                     status=str(opti.stats()["return_status"]),
                     settings={"depth": depth, "delta_max": delta_max, "theta_max": theta_max,
                               "N": N, "substeps": substeps, "planing": planing,
                               "variant": variant}, vehicle=vehicle)
