"""What the controllers share: the nominal model, tracking errors, switching, allocation.

Every function here is plain arithmetic over a math namespace ``ops``, so the
python-control blocks and the casadi engine evaluate the same control laws.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model.deprecation import renamed
from ..model.discretize import discretize
from ..model.errors import InputError, check_choice, check_number
from ..model.fielddoc import Replaceable, document_fields
from ..model.lawsys import LawSystem
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from ..model.vehicle import check_variant, check_vehicle, depth_rate, vehicle_rhs

__all__ = [
    "SWITCHING",
    "ALLOCATIONS",
    "DEFAULT_DELTA_MAX",
    "ActuatorLimits",
    "NominalModel",
    "switch",
    "tracking_errors",
    "allocate",
    "saturate",
    "law_params",
    "limits_from",
    "CONTROLLER_INPUTS",
]

#: Switching functions: the ideal ``"sign"`` of the paper and two boundary layers.
SWITCHING = ("sign", "sat", "tanh")

#: Control allocations when a deflection limit is reached (see :func:`allocate`).
ALLOCATIONS = ("pitch-priority", "depth-priority", "clip")

#: Default deflection limit of both surfaces [rad] (docs/controllers.md).
DEFAULT_DELTA_MAX = 0.35

#: Inputs every controller takes: the plant states and the reference signals.
CONTROLLER_INPUTS = ("z", "w", "theta", "q", "z_ref", "z_ref_dot", "z_ref_ddot",
                     "theta_ref", "theta_ref_dot", "theta_ref_ddot")


@document_fields
@dataclasses.dataclass(frozen=True)
class ActuatorLimits:
    """Deflection limits of the fin and the cavitator [rad] (``inf``: unlimited)."""

    delta_e_max: float = DEFAULT_DELTA_MAX
    """Fin deflection limit |delta_e| <= delta_e_max [rad]."""
    delta_c_max: float = DEFAULT_DELTA_MAX
    """Cavitator deflection limit |delta_c| <= delta_c_max [rad]."""

    def __post_init__(self):
        for name in ("delta_e_max", "delta_c_max"):
            check_number(f"ActuatorLimits.{name}", getattr(self, name), 0, open_low=True,
                         unit="rad (inf: no limit)", finite=False)

    @classmethod
    def coerce(cls, value) -> ActuatorLimits:
        """From an ``ActuatorLimits``, one number (both surfaces), a pair, or None (unlimited)."""
        if isinstance(value, ActuatorLimits):
            return value
        if value is None:
            return cls(math.inf, math.inf)
        de, dc = (value, value) if np.ndim(value) == 0 else value
        return cls(float(de), float(dc))

    @property
    def limited(self) -> bool:
        return math.isfinite(self.delta_e_max) or math.isfinite(self.delta_c_max)

    def as_tuple(self) -> tuple[float, float]:
        return (self.delta_e_max, self.delta_c_max)


class NominalModel:
    """The vehicle as the sliding-mode controllers know it.

    Nominal mass, no planing, no disturbance -- evaluated with the plant's own
    :func:`~supercav_ctrl.vehicle.vehicle_rhs`, so the controllers work on any
    model variant.  Along the outputs (z, theta) the dynamics read

        [z'', theta''] = phi(x) + B delta + gravity,

    where ``phi(x) + B delta`` are the accelerations that scale with 1/mass
    (forces and moments over mass and inertia) and ``gravity`` those that do
    not; z'' = depth_rate(w', q) because z' = depth_rate(w, theta) is linear.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        The design vehicle (default: ``VehicleParams()``).
    variant : {"dk", "appendix-a"}
        Model variant (:func:`~supercav_ctrl.supercav_plant`).

    Attributes
    ----------
    vehicle, variant
        As given.
    c : Coefficients
        ``vehicle.coefficients``.
    B : numpy.ndarray
        B_s, 2 x 2: (z'' [m/s^2], theta'' [rad/s^2]) per rad of (delta_e, delta_c).
    Binv : numpy.ndarray
        Its inverse.
    gravity : numpy.ndarray
        (z'', theta'') that do not scale with 1/mass [m/s^2, rad/s^2].

    Raises
    ------
    TypeError
        If ``vehicle`` is not a :class:`VehicleParams` (the plant's check of its parameter,
        :func:`~supercav_ctrl.model.vehicle.check_vehicle`).
    ValueError
        If B_s is singular (both surfaces must act on depth and pitch independently).
    """

    def __init__(self, vehicle: VehicleParams | None = None, variant: str = "dk"):
        self.vehicle = vehicle or VehicleParams()
        self.c = check_vehicle(self.vehicle).coefficients
        self.variant = check_variant(variant)
        self._c_mass = self.c._replace(g=0.0)  # the part that scales with 1/mass
        x0 = np.zeros(4)  # level flight: the mass-scaled accelerations are zero there
        self.B = np.column_stack([self.mass_accel(x0, 1.0, 0.0), self.mass_accel(x0, 0.0, 1.0)])
        if not abs(np.linalg.det(self.B)) > 0:
            raise InputError("the nominal input matrix B_s is singular: the controllers need "
                             "both surfaces to act on depth and pitch independently")
        self.Binv = np.linalg.inv(self.B)
        d = vehicle_rhs(x0, (0.0, 0.0, 0.0, 0.0, 0.0), self.c, NUMPY, variant=variant,
                        planing=False)
        self.gravity = np.array([depth_rate(d[1], d[2], self.c), d[3]], dtype=float)

    def mass_accel(self, x, delta_e, delta_c, ops=NUMPY):
        """(z'', theta'') that scale with 1/mass, at state x and deflections, nominal model."""
        d = vehicle_rhs(x, (delta_e, delta_c, 0.0, 0.0, 0.0), self._c_mass, ops,
                        variant=self.variant, planing=False)
        return depth_rate(d[1], d[2], self._c_mass), d[3]


def settings_class(cls):
    """Class decorator of a controller's settings: a frozen dataclass whose fields' docstrings
    ``help()`` shows (:func:`~supercav_ctrl.model.fielddoc.document_fields`) and that still
    takes 0.2's ``limits=`` (now ``delta_max=``), with a warning."""
    cls = document_fields(dataclasses.dataclass(frozen=True)(cls))
    cls.__init__ = renamed(limits="delta_max")(cls.__init__)
    return cls


class SettingsMixin(Replaceable):
    """``replace``, ``as_dict`` and validation helpers shared by the controllers' settings."""

    _label = "controller"

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["delta_max"] = list(self.delta_max.as_tuple())
        return d

    def _check(self, *, positive=(), nonnegative=(), choices=None):
        """Raise ``ValueError`` naming the field, its value and the allowed range."""
        for name in (*positive, *nonnegative):
            check_number(f"{self._label} {name}", getattr(self, name), 0,
                         open_low=name in positive)
        for name, valid in (choices or {}).items():
            check_choice(f"{self._label} {name}", getattr(self, name), valid)
        object.__setattr__(self, "delta_max", ActuatorLimits.coerce(self.delta_max))


def with_overrides(settings, settings_cls, overrides: dict, factory: str):
    """``settings`` (default ``settings_cls()``) with keyword overrides; unknown names are a
    ``TypeError``, as in python-control."""
    settings = settings or settings_cls()
    unknown = set(overrides) - {f.name for f in dataclasses.fields(settings_cls)}
    if unknown:
        raise TypeError(f"{factory}() got unknown keyword argument(s): "
                        + ", ".join(sorted(unknown)))
    return settings.replace(**overrides) if overrides else settings


class Design:
    """What a controller factory builds on, and builds with.

    ``settings`` (:func:`with_overrides`), ``model`` (the :class:`NominalModel`) and
    ``limited`` (whether any allocation limit is finite, which selects the law's code path);
    :meth:`law_system` makes a law a python-control system of them and :meth:`finish`
    gives the factory's system.  The prioritized allocations need both surfaces to act on
    the priority row (the name ``allocation`` is validated by the settings).
    """

    def __init__(self, settings, settings_cls, overrides: dict, factory: str, vehicle,
                 variant):
        self.settings = with_overrides(settings, settings_cls, overrides, factory)
        self.model = NominalModel(vehicle, variant)
        allocation = self.settings.allocation
        if allocation != "clip":
            row = self.model.B[1 if allocation == "pitch-priority" else 0]
            if row[0] == 0 or row[1] == 0:
                raise InputError(f"allocation = {allocation!r} needs both surfaces to act "
                                 f"on the priority channel; use allocation='clip'")
        self.limited = self.settings.delta_max.limited

    def limits(self, p):
        """The allocation limits a law reads from its numbers ``p`` (:func:`limits_from`)."""
        return limits_from(p, self.limited)

    def law_system(self, law, structure: tuple, gains=(), *, numbers=None, params=None,
                   inputs=CONTROLLER_INPUTS, **options) -> LawSystem:
        """The law system of a controller law over ``inputs`` (default
        :data:`CONTROLLER_INPUTS`).

        Its python-control parameters are ``params`` and those of :func:`law_params` (the
        numeric settings ``gains`` and the allocation limits); the law reads the latter,
        validated, and ``numbers(params)`` (the law's other numbers, which it may check);
        its structure is ``structure`` followed by ``limited`` and the design model.
        ``options`` are :class:`~supercav_ctrl.model.lawsys.LawSystem`'s (``outputs``,
        ``states``, ``name``).
        """
        def numeric(values):
            checked = law_params(self.settings, gains, values)
            return {**checked, **numbers(values)} if numbers else checked

        params = {**(params or {}), **law_params(self.settings, gains)}
        structure = (*structure, self.limited, self.model.vehicle, self.model.variant)
        return LawSystem(law, inputs=inputs, params=params, numeric=numeric,
                         structure=structure, **options)

    def finish(self, sys, sample_time):
        """The factory's system, discretized at ``sample_time`` if given, with the
        ``settings`` and ``nominal`` model attached for the record."""
        if sample_time is not None:
            sys = discretize(sys, sample_time)
        sys.settings = self.settings
        sys.nominal = self.model
        return sys


#: The python-control parameters of a controller's allocation limits [rad] (qualified: the
#: loop's actuator has its own, ``actuator_delta_e_max``, ``actuator_delta_c_max``).
ALLOCATION_PARAMS = ("allocation_delta_e_max", "allocation_delta_c_max")


def law_params(settings, names, params=None) -> dict:
    """python-control parameters of a controller law: the numeric settings ``names`` and the
    allocation limits (:data:`ALLOCATION_PARAMS`), as floats.

    Given ``params`` (the law's python-control parameters), the same numbers read back from
    them, validated by ``settings`` (a bad value raises the settings' ``ValueError`` naming
    it): what a law's ``numeric`` returns.
    """
    if params is not None:
        missing = [n for n in (*names, *ALLOCATION_PARAMS) if n not in params]
        if missing:
            raise InputError(f"{settings._label}: parameter(s) {', '.join(missing)} missing")
        changes = {n: params[n] for n in names}
        changes["delta_max"] = ActuatorLimits(*(params[k] for k in ALLOCATION_PARAMS))
        settings = settings.replace(**changes)
    limits = settings.delta_max.as_tuple()
    return {**{n: float(getattr(settings, n)) for n in names},
            **{k: float(v) for k, v in zip(ALLOCATION_PARAMS, limits, strict=True)}}


def limits_from(p, limited: bool):
    """Allocation limits for :func:`allocate` read from a law's numbers ``p`` (keys
    :data:`ALLOCATION_PARAMS`): the pair (numbers or casadi symbols), or None (unlimited)
    if no limit was finite when the controller was built -- ``limited`` selects the code
    path, which is part of the law's structure."""
    return tuple(p[k] for k in ALLOCATION_PARAMS) if limited else None


# ----------------------------------------------------------------------------- laws
def switch(s, kind: str, width, ops=NUMPY):
    """Switching function: ``sign(s)``, ``sat(s/width)`` or ``tanh(s/width)``."""
    if kind == "sign":
        return ops.sign(s)
    if kind == "sat":
        return ops.fmax(-1.0, ops.fmin(1.0, s / width))
    return ops.tanh(s / width)


def tracking_errors(x, ref, c, ops=NUMPY):
    """Errors e = (z - z_ref, theta - theta_ref) and their rates (paper Eq. 12).

    ``x`` = (z, w, theta, q); ``ref`` = (z_ref, z_ref_dot, z_ref_ddot, theta_ref,
    theta_ref_dot, theta_ref_ddot).  The depth rate uses the model's kinematics.
    """
    e1 = x[0] - ref[0]
    e2 = x[2] - ref[3]
    e1_dot = depth_rate(x[1], x[2], c) - ref[1]
    e2_dot = x[3] - ref[4]
    return (e1, e2), (e1_dot, e2_dot)


def allocate(a, B, Binv, limits, ops=NUMPY, allocation: str = "pitch-priority"):
    """Deflections (delta_e, delta_c) that produce the accelerations ``a`` = B delta.

    ``limits`` is an :class:`ActuatorLimits`, the pair of limits (numbers or casadi symbols,
    :func:`limits_from`) or None (unlimited).  Without limits (or when B^-1 a is within them)
    this is B^-1 a.  Otherwise:

    * ``"pitch-priority"``: keep the pitch row exact, b_2 . delta = a_2, and
      choose, on that line inside the box, the point closest to the depth
      demand; if the pitch demand itself is out of reach, the box corner that
      comes closest to it.  The pitch loop stabilizes the unstable
      pitch/heave mode, so it is served first.
    * ``"depth-priority"``: the same with the rows exchanged.
    * ``"clip"``: B^-1 a clipped surface by surface (what a bare saturation
      does; it changes the direction of the demand and can invert one channel).

    The result is continuous in ``a`` and lies in the box.
    """
    d0 = Binv[0, 0] * a[0] + Binv[0, 1] * a[1]
    d1 = Binv[1, 0] * a[0] + Binv[1, 1] * a[1]
    if isinstance(limits, ActuatorLimits):
        limits = limits.as_tuple() if limits.limited else None
    if limits is None:
        return d0, d1
    if allocation == "clip":
        return saturate((d0, d1), limits, ops)
    p = 1 if allocation == "pitch-priority" else 0
    o = 1 - p
    bp, bo = B[p], B[o]
    n = (bp[1], -bp[0])  # direction of the line b_p . delta = a_p
    nn = bp[0] ** 2 + bp[1] ** 2
    base = (bp[0] * a[p] / nn, bp[1] * a[p] / nn)
    lo, hi = -math.inf, math.inf
    for i in range(2):
        t1 = (-limits[i] - base[i]) / n[i]
        t2 = (limits[i] - base[i]) / n[i]
        lo = ops.fmax(lo, ops.fmin(t1, t2))
        hi = ops.fmin(hi, ops.fmax(t1, t2))
    t_star = (a[o] - bo[0] * base[0] - bo[1] * base[1]) / (bo[0] * n[0] + bo[1] * n[1])
    t = ops.fmax(lo, ops.fmin(hi, t_star))
    feasible = lo <= hi
    sgn = ops.sign(a[p])
    corner = (limits[0] * np.sign(bp[0]) * sgn, limits[1] * np.sign(bp[1]) * sgn)
    return (ops.if_else(feasible, base[0] + t * n[0], corner[0]),
            ops.if_else(feasible, base[1] + t * n[1], corner[1]))


def saturate(delta, limits, ops=NUMPY):
    """Deflections clipped surface by surface at the actuator limits (the actuator block).

    ``limits`` is an :class:`ActuatorLimits` or a pair of limits (numbers or symbols).
    """
    lim = limits.as_tuple() if hasattr(limits, "as_tuple") else tuple(limits)
    return tuple(ops.fmax(-lim[i], ops.fmin(lim[i], delta[i])) for i in range(2))
