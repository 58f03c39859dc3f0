"""The dive-plane vehicle: equations of motion, planing force, plant, trim, linearization.

The equations are written once, as arithmetic over a math namespace ``ops``
(:mod:`supercav_ctrl.model.ops`), and evaluated by python-control (numpy) and by
the casadi engine (symbols).  ``docs/model.md`` derives them.

States, inputs and outputs of :func:`supercav_plant`:

=================  ========  ==============================================
signal             unit      meaning
=================  ========  ==============================================
``z``              m         depth of the CG (down positive)
``w``              m/s       body-z velocity of the CG
``theta``          rad       pitch angle (nose up positive)
``q``              rad/s     pitch rate
``delta_e``        rad       fin (elevator) deflection, aft
``delta_c``        rad       cavitator deflection, nose
``dist_force``     N         external vertical force at the CG (down positive)
``dist_moment``    N m       external pitch moment (nose up positive)
``mass_change``    kg        payload change added to the nominal mass
``planing_force``  N         planing force at the transom (output only)
=================  ========  ==============================================
"""

from __future__ import annotations

from typing import NamedTuple

import control as ct
import numpy as np

from .deprecation import renamed
from .errors import InputError, check_choice
from .fielddoc import document_fields
from .lawsys import LawSystem
from .ops import NUMPY, casadi_ops
from .params import Coefficients, VehicleParams

__all__ = [
    "STATES",
    "INPUTS",
    "OUTPUTS",
    "VARIANTS",
    "depth_rate",
    "planing_force_prime",
    "planing_velocity",
    "planing_force",
    "vehicle_rhs",
    "vehicle_outputs",
    "supercav_plant",
    "VehiclePlant",
    "vehicle_coefficients",
    "check_vehicle",
    "Trim",
    "trim",
    "linearize",
    "check_variant",
    "mass_change_error",
]

STATES = ("z", "w", "theta", "q")
INPUTS = ("delta_e", "delta_c", "dist_force", "dist_moment", "mass_change")
OUTPUTS = (*STATES, "planing_force")

#: Model variants: ``"dk"`` (default, consistent rigid-body model of
#: ``docs/model.md``) and ``"appendix-a"`` (the paper's matrices as printed).
VARIANTS = ("dk", "appendix-a")


def check_variant(variant: str) -> str:
    """Return ``variant`` if it is a known model variant, else raise ``ValueError``."""
    return check_choice("variant", variant, VARIANTS)


# ----------------------------------------------------------------------------- equations
def depth_rate(w, theta, c: Coefficients):
    """Kinematics of depth, dz/dt = w - V theta (small angles) [m/s].

    Linear in the state, so applying it to a state *derivative* gives the depth
    acceleration: ``depth_rate(wdot, q, c)`` = d^2z/dt^2.
    """
    return w - c.V * theta


def planing_velocity(w, q, c: Coefficients, variant: str = "dk"):
    """Velocity that immerses the transom: w_c = w - Lc q (``dk``), or w (``appendix-a``)."""
    return w - c.Lc * q if variant == "dk" else w


def planing_force_prime(v, c: Coefficients, ops=NUMPY):
    """Normalized planing force F'p(v) [m^2/s^2] (paper A5, A7, A8); F_p = Cp F'p.

    Zero while the transom is inside the cavity (|v| <= V (Rc - R)/L); odd in v.
    """
    h = ops.fmax(0.0, c.L * ops.fabs(v) / (c.R * c.V) - c.R_prime)
    alpha_bar = ops.if_else(v > 0, (v - c.Rc_dot) / c.V, (v + c.Rc_dot) / c.V)
    ratio = c.R_prime / (h + c.R_prime)
    return -(c.V**2) * (1.0 - ratio * ratio) * (1.0 + h) / (1.0 + 2.0 * h) * alpha_bar


def vehicle_rhs(x, u, c: Coefficients, ops=NUMPY, *, variant: str = "dk", planing: bool = True):
    """State derivative ``(zdot, wdot, thetadot, qdot)`` of the vehicle.

    Parameters
    ----------
    x : sequence of 4
        ``z, w, theta, q`` (floats, arrays or casadi symbols).
    u : sequence of 5
        ``delta_e, delta_c, dist_force, dist_moment, mass_change``.
    c : Coefficients
        ``VehicleParams(...).coefficients``.
    ops : namespace
        :data:`supercav_ctrl.model.ops.NUMPY` or the casadi namespace.
    variant : {"dk", "appendix-a"}
        Model variant (checked by the caller).
    planing : bool
        Include the planing force.

    Returns
    -------
    tuple of 4 expressions.

    Notes
    -----
    A payload change ``dm`` scales the mass to M + dm and the inertia by
    (M + dm)/M (uniform density).  The caller must keep M + dm > 0.
    """
    w, theta, q = x[1], x[2], x[3]
    delta_e, delta_c, f_dist, m_dist, dm = u[0], u[1], u[2], u[3], u[4]
    mass = c.M + dm
    v_p = planing_velocity(w, q, c, variant)
    f_p = c.Cp * planing_force_prime(v_p, c, ops) if planing else 0.0
    if variant == "dk":
        inertia = c.Iyy * mass / c.M
        f_cav = c.C1 * ((w - c.Lc * q) / c.V + delta_c)  # cavitator force, with the cross-flow
        f_fin = -c.C2 * ((w + c.Le * q) / c.V + delta_e)  # fin force
        wdot = (f_cav + f_fin + f_p + f_dist) / mass + c.V * q + c.g
        qdot = (-c.Lc * f_cav + c.Le * f_fin + c.Le * f_p + m_dist) / inertia
    else:  # "appendix-a": the paper's printed matrices (A1-A4), L = 1.8 m, F_p scaled once
        inertia = c.Iyy_printed * mass / c.M
        C1, C2, Lc, Le, V = c.C1, c.C2, c.Lc, c.Le, c.V
        wdot = (
            (C1 - C2) / (mass * V) * w
            + (C1 * Lc - C2 * Le) / (mass * V) * q
            + C1 / mass * delta_e
            + C2 / mass * delta_c
            + c.g
            + (f_p + f_dist) / mass
        )
        qdot = (
            (-C1 * Lc + C2 * Le) / (inertia * V) * w
            + (C1 * Lc**2 - C2 * Le**2) / (inertia * V) * q
            - C1 * Lc / inertia * delta_e
            - C2 * Le / inertia * delta_c
            + (-f_p + m_dist) / inertia
        )
    return depth_rate(w, theta, c), wdot, q, qdot


def vehicle_outputs(x, c: Coefficients, ops=NUMPY, *, variant: str = "dk", planing: bool = True):
    """Outputs ``(z, w, theta, q, planing_force)``; the planing force in N."""
    v_p = planing_velocity(x[1], x[3], c, variant)
    f_p = c.Cp * planing_force_prime(v_p, c, ops) if planing else 0.0 * x[1]
    return x[0], x[1], x[2], x[3], f_p


@renamed(params="vehicle")
def planing_force(w_c, vehicle: VehicleParams | None = None):
    """Planing force F_p = Cp F'p(w_c) [N] at immersion velocity ``w_c`` [m/s].

    The force on the transom where it touches the cavity wall (paper A5, A7, A8;
    ``docs/model.md``): zero while the transom is inside the cavity, |w_c| <= V (Rc - R)/L
    (1.64 m/s for the default vehicle, ``VehicleParams.planing_onset_speed``), continuous
    at the onset, odd in ``w_c`` and opposing it past the onset.

    Parameters
    ----------
    w_c : float or array_like
        Velocity that immerses the transom [m/s] (:func:`planing_velocity`: w - Lc q
        in the default model, w in ``"appendix-a"``).
    vehicle : VehicleParams, optional
        Vehicle parameters (default: ``VehicleParams()``).

    Returns
    -------
    float or numpy.ndarray
        F_p [N] (down positive, as the plant's ``planing_force`` output): a float for a
        scalar ``w_c``, else an array of its shape.

    Examples
    --------
    >>> round(float(planing_force(2.0)), 2)
    -919.85
    >>> planing_force(1.0) == 0.0  # inside the cavity
    True
    """
    c = (vehicle or VehicleParams()).coefficients
    v = np.asarray(w_c, dtype=float)
    f = c.Cp * planing_force_prime(v, c, NUMPY)
    return float(f) if f.ndim == 0 else f


# ----------------------------------------------------------------------------- plant
def mass_change_error(dm, c: Coefficients) -> InputError:
    """The error for a payload change that leaves no mass (``c.M + dm <= 0``)."""
    return InputError(
        f"mass_change = {dm!r} kg makes the vehicle mass {c.M + dm:.6g} kg <= 0; "
        f"it must be > {-c.M:.6g} kg (minus the nominal mass)"
    )


class VehiclePlant(LawSystem):
    """The dive-plane vehicle as a python-control system (built by :func:`supercav_plant`).

    Its one parameter, ``"vehicle"``, is the :class:`VehicleParams` it flies
    with: ``simulate(..., params={"vehicle": p.replace(V=80.0)})`` flies
    another vehicle through the same loop (and, on the casadi engine, the same
    compiled function: the coefficients are run-time parameters).
    """

    @property
    def vehicle_params(self) -> VehicleParams:
        """The default :class:`VehicleParams` of the plant."""
        return self.params["vehicle"]

    @property
    def variant(self) -> str:
        """Model variant (``"dk"`` or ``"appendix-a"``)."""
        return self.structure[1]

    @property
    def planing(self) -> bool:
        """Whether the planing force is modelled."""
        return self.structure[2]


def check_vehicle(vehicle) -> VehicleParams:
    """``vehicle`` if it is a :class:`VehicleParams`, else the one ``TypeError`` saying so (the
    plant's parameter, the design model's vehicle, a study's)."""
    if not isinstance(vehicle, VehicleParams):
        raise TypeError(f"vehicle must be a VehicleParams, got {type(vehicle).__name__}")
    return vehicle


def vehicle_coefficients(params) -> dict:
    """``{"c": Coefficients}`` of the plant parameter ``params["vehicle"]`` (checked)."""
    return {"c": check_vehicle(params.get("vehicle")).coefficients}


@renamed(params="vehicle")
def supercav_plant(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    planing: bool = True,
    name: str = "vehicle",
) -> VehiclePlant:
    """Dive-plane vehicle as a python-control ``NonlinearIOSystem``.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle parameters (default: ``VehicleParams()``), the system's
        python-control parameter ``"vehicle"``.
    variant : {"dk", "appendix-a"}
        ``"dk"``: the consistent rigid-body model of ``docs/model.md``;
        ``"appendix-a"``: the paper's Appendix A matrices as printed (with
        L = 1.8 m and the planing term scaled once as a force).
    planing : bool
        Include the planing force (default True).
    name : str
        System name.

    Returns
    -------
    VehiclePlant
        A ``NonlinearIOSystem`` with states ``z, w, theta, q``; inputs
        ``delta_e, delta_c, dist_force, dist_moment, mass_change``; outputs
        ``z, w, theta, q, planing_force`` (see the module docstring for units);
        parameter ``"vehicle"``.

    Raises
    ------
    TypeError
        If ``vehicle`` is not a :class:`VehicleParams`.
    ValueError
        For an unknown variant.

    Notes
    -----
    The planing force is continuous but its slope jumps at onset (about
    3.7 kN per m/s just past it): use a stiff or tightly toleranced solver.
    A ``mass_change`` input that makes the mass non-positive raises
    ``ValueError`` instead of producing NaNs.

    Examples
    --------
    >>> import control as ct
    >>> plant = supercav_plant()
    >>> plant.state_labels
    ['z', 'w', 'theta', 'q']
    """
    vehicle = check_vehicle(vehicle or VehicleParams())
    check_variant(variant)

    def law(t, x, u, p, ops):
        c = p["c"]
        return (vehicle_rhs(x, u, c, ops, variant=variant, planing=planing),
                vehicle_outputs(x, c, ops, variant=variant, planing=planing))

    def guard(t, x, u, p):
        if len(x) != 4:
            raise InputError(f"state must have 4 elements (z, w, theta, q), got {len(x)}")
        if len(u) != 5:
            raise InputError(f"input must have 5 elements ({', '.join(INPUTS)}), got {len(u)}")
        c = p["c"]
        if not c.M + u[4] > 0:
            raise mass_change_error(float(u[4]), c)

    return VehiclePlant(law, inputs=INPUTS, outputs=OUTPUTS, states=STATES,
                        params={"vehicle": vehicle}, numeric=vehicle_coefficients,
                        structure=("supercav_plant", variant, bool(planing)), guard=guard,
                        name=name)


# ----------------------------------------------------------------------------- trim
@document_fields(section="Attributes")
class Trim(NamedTuple):
    """Level-flight trim: state and inputs that make the state derivative zero."""

    state: np.ndarray  #: ``[z, w, theta, q]`` (w = theta = q = 0)
    inputs: np.ndarray  #: ``[delta_e, delta_c, dist_force, dist_moment, mass_change]``
    mass: float  #: total mass at the trim [kg]

    @property
    def delta_e(self) -> float:
        """Trim fin deflection [rad]."""
        return float(self.inputs[0])

    @property
    def delta_c(self) -> float:
        """Trim cavitator deflection [rad]."""
        return float(self.inputs[1])


@renamed(params="vehicle")
def trim(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    mass_change: float = 0.0,
    depth: float = 0.0,
) -> Trim:
    """Trim inputs for level flight (theta = w = q = 0) at a given mass.

    The dynamics are affine in ``(delta_e, delta_c)`` and the planing force is
    zero at w = q = 0, so the trim solves a 2x2 linear system whose matrix
    and right-hand side are evaluated with :func:`vehicle_rhs` itself (no
    re-typed coefficients).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle parameters (default: ``VehicleParams()``).
    variant : {"dk", "appendix-a"}
        Model variant (:func:`supercav_plant`).
    mass_change : float
        Payload added to the nominal mass [kg] (default 0); the mass must stay > 0.
    depth : float
        Depth of the trim state [m] (default 0; the dynamics do not depend on it).

    Returns
    -------
    Trim
        ``state`` = [depth, 0, 0, 0], ``inputs`` = [delta_e, delta_c, 0, 0,
        mass_change] (deflections in rad), ``mass`` [kg]; ``delta_e`` and
        ``delta_c`` [rad] as properties.

    Raises
    ------
    ValueError
        For an unknown variant, or a ``mass_change`` that leaves no mass.

    Examples
    --------
    >>> tr = trim()
    >>> round(tr.delta_e, 6), round(tr.delta_c, 6)
    (0.099326, -0.032135)
    """
    vehicle = vehicle or VehicleParams()
    check_variant(variant)
    c = vehicle.coefficients
    if not c.M + mass_change > 0:
        raise mass_change_error(mass_change, c)
    x0 = np.array([depth, 0.0, 0.0, 0.0])

    def f(de, dc):
        d = vehicle_rhs(x0, (de, dc, 0.0, 0.0, mass_change), c, NUMPY, variant=variant)
        return np.array([d[1], d[3]], dtype=float)

    f0 = f(0.0, 0.0)
    B = np.column_stack([f(1.0, 0.0) - f0, f(0.0, 1.0) - f0])
    de, dc = np.linalg.solve(B, -f0)
    u0 = np.array([de, dc, 0.0, 0.0, mass_change])
    return Trim(state=x0, inputs=u0, mass=c.M + mass_change)


@renamed(params="vehicle")
def linearize(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    mass_change: float = 0.0,
    planing: bool = True,
    name: str = "vehicle_lin",
) -> ct.StateSpace:
    """Linearized vehicle at the level-flight :func:`trim`, as a named ``StateSpace``.

    The Jacobians are computed by casadi's automatic differentiation of
    :func:`vehicle_rhs` (the same equations the plant integrates): exact to
    rounding, with no finite-difference step to choose.  At the trim the
    transom is inside the cavity, so the planing force contributes nothing.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle parameters (default: ``VehicleParams()``).
    variant : {"dk", "appendix-a"}
        Model variant (:func:`supercav_plant`).
    mass_change : float
        Payload added to the nominal mass [kg] (default 0): the trim and the
        linearization are at that mass.
    planing : bool
        Include the planing force in the equations differentiated (default True; its
        Jacobian is zero at the trim).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        States ``z, w, theta, q``; all five plant inputs; outputs as the plant
        (units of the module table: m, m/s, rad, rad/s; rad, N, N m, kg).
        The trim is stored as ``sys.trim``.

    Raises
    ------
    ValueError
        For an unknown variant, or a ``mass_change`` that leaves no mass.

    Examples
    --------
    >>> lin = linearize()
    >>> lin.A.shape, lin.B.shape
    ((4, 4), (4, 5))
    """
    import casadi as ca

    vehicle = vehicle or VehicleParams()
    tr = trim(vehicle, variant=variant, mass_change=mass_change)  # checks the variant
    c = vehicle.coefficients
    ops = casadi_ops()
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 5)
    f = ca.vertcat(*vehicle_rhs(x, u, c, ops, variant=variant, planing=planing))
    y = ca.vertcat(*vehicle_outputs(x, c, ops, variant=variant, planing=planing))
    jac = ca.Function("vehicle_jacobians", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u),
                                       ca.jacobian(y, x), ca.jacobian(y, u)])
    A, B, C, D = (np.array(m, dtype=float) for m in jac(tr.state, tr.inputs))
    sys = ct.ss(A, B, C, D, states=list(STATES), inputs=list(INPUTS), outputs=list(OUTPUTS),
                name=name)
    sys.trim = tr
    return sys
