"""Vehicle parameters (paper Table 2 with L corrected) and derived quantities.

See ``docs/model.md`` for the derivation of every derived quantity and the
places where the defaults depart from the printed paper.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property
from typing import NamedTuple

from .errors import InputError, check_number
from .fielddoc import Replaceable, document_fields

__all__ = ["VehicleParams", "Coefficients"]


@document_fields(section="Attributes")
class Coefficients(NamedTuple):
    """Plain floats used by the equations of motion (built once per parameter set).

    The equations take this tuple instead of :class:`VehicleParams` so that a
    right-hand side called thousands of times never recomputes derived
    quantities, and so that the casadi back end can receive the same fields.
    """

    V: float  #: forward speed [m/s]
    g: float  #: gravity [m/s^2]
    L: float  #: body length [m]
    R: float  #: body radius [m]
    M: float  #: nominal mass [kg]
    Iyy: float  #: pitch inertia about the CG [kg m^2]
    Iyy_printed: float  #: pitch inertia with the paper's printed 1933/45360 [kg m^2]
    Lc: float  #: CG to cavitator [m]
    Le: float  #: CG to fins and transom [m]
    C1: float  #: cavitator lift slope [N/rad]
    C2: float  #: fin lift slope [N/rad]
    Cp: float  #: planing force scale pi rho R^2 [kg/m]
    R_prime: float  #: (Rc - R)/R, cavity clearance at the transom relative to R [-]
    Rc_dot: float  #: cavity contraction rate at the transom [m/s]


#: ``{field: (unit, meaning)}`` of every parameter, in field order, as
#: :meth:`VehicleParams.table` lists them (their docstrings say more); the construction
#: checks each field of this table and tells a value out of range in its unit.
_FIELDS = {
    "Cx0": ("-", "cavitator drag coefficient at sigma = 0"),
    "g": ("m/s^2", "gravity"),
    "L": ("m", "body length"),
    "m": ("-", "relative density of the body to water"),
    "n": ("-", "fin effectiveness relative to the cavitator"),
    "Rn": ("m", "cavitator radius"),
    "R": ("m", "body radius"),
    "V": ("m/s", "forward speed"),
    "sigma": ("-", "cavitation number"),
    "rho": ("kg/m^3", "water density"),
}

#: ``{name: (unit, meaning)}`` of the derived quantities :meth:`VehicleParams.table` lists
#: (``Iyy_printed``, of the ``appendix-a`` variant only, is not one).
_DERIVED = {
    "mass": ("kg", "nominal mass M"),
    "Iyy": ("kg m^2", "pitch inertia about the CG"),
    "Lc": ("m", "CG to cavitator"),
    "Le": ("m", "CG to fins and transom"),
    "Cx": ("-", "cavitator drag coefficient"),
    "C1": ("N/rad", "cavitator lift slope"),
    "C2": ("N/rad", "fin lift slope"),
    "Cp": ("kg/m", "planing force scale"),
    "K1": ("-", "cavity shape factor"),
    "K2": ("-", "cavity shape factor"),
    "Rc": ("m", "cavity radius at the transom"),
    "Rc_dot": ("m/s", "cavity contraction rate at the transom"),
    "planing_onset_speed": ("m/s", "|w_c| above which the tail planes"),
}


@document_fields
@dataclasses.dataclass(frozen=True)
class VehicleParams(Replaceable):
    """Parameters of the dive-plane supercavitating vehicle.

    Defaults are the paper's Table 2 with the body length corrected to the
    Dzielski--Kurdila value L = 1.8 m (the printed 1.18 m gives 14.9 kg instead
    of the "about 23 kg" of the text).  Instances are immutable; use
    :meth:`replace` for variants.  Every field is validated at construction.

    Derived quantities (``mass``, ``Iyy``, ``Lc``, ``Le``, ``C1``, ``C2``,
    ``Cp``, ``K1``, ``K2``, ``Rc``, ``Rc_dot``, ``planing_onset_speed``) are
    properties.

    Examples
    --------
    >>> p = VehicleParams()
    >>> round(p.mass, 4)
    22.7005
    >>> heavy = p.replace(m=2.2)
    """

    Cx0: float = 0.82
    """Cavitator drag coefficient at zero cavitation number [-]."""
    g: float = 9.81
    """Gravitational acceleration [m/s^2] (0 switches gravity off)."""
    L: float = 1.8
    """Body length [m] (paper Table 2 prints 1.18, a typo)."""
    m: float = 2.0
    """Relative density of the body to water [-]."""
    n: float = 0.5
    """Fin effectiveness relative to the cavitator [-]."""
    Rn: float = 0.0191
    """Cavitator radius [m]."""
    R: float = 0.0508
    """Body radius [m]."""
    V: float = 75.0
    """Forward speed [m/s]."""
    sigma: float = 0.03
    """Cavitation number [-]."""
    rho: float = 1000.0
    """Water density [kg/m^3] (not printed in the paper)."""

    # ------------------------------------------------------------------ validation
    def __post_init__(self):
        for name in (f.name for f in dataclasses.fields(self)):  # a field without a row: KeyError
            unit, value = _FIELDS[name][0], getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"VehicleParams.{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"VehicleParams.{name} = {value!r} is not finite")
            check_number(f"VehicleParams.{name}", value, 0, open_low=name != "g", unit=unit)
        # Cavity formulas (paper A6-A10): 1 - 4.5 sigma/(1 + sigma) > 0.
        sigma_max = 1.0 / 3.5
        if not self.sigma < sigma_max:
            raise InputError(
                f"VehicleParams.sigma = {self.sigma!r} is invalid: the cavity formulas "
                f"need 0 < sigma < {sigma_max:.6g} (1 - 4.5 sigma/(1 + sigma) > 0)"
            )
        if not self.R > self.Rn:
            raise InputError(
                f"VehicleParams.R = {self.R!r} is invalid: the body radius must exceed "
                f"the cavitator radius Rn = {self.Rn!r} m"
            )
        # K1 > 0: the transom lies beyond the point the cavity formula is referenced to.
        l_min = self.Rn * (1.92 / self.sigma - 3.0)
        if not self.L > l_min:
            raise InputError(
                f"VehicleParams.L = {self.L!r} is invalid: the cavity formulas need "
                f"L > Rn (1.92/sigma - 3) = {l_min:.6g} m (K1 > 0)"
            )
        arg = 1.0 - (1.0 - 4.5 * self.sigma / (1.0 + self.sigma)) * self.K1 ** (40.0 / 17.0)
        if not arg > 0:
            raise InputError(
                f"VehicleParams.L = {self.L!r} is invalid with sigma = {self.sigma!r} and "
                f"Rn = {self.Rn!r}: the cavity has closed before the transom "
                f"(K2^2 = {arg:.6g} must be > 0)"
            )
        if not self.Rc > self.R:
            raise InputError(
                f"VehicleParams.R = {self.R!r} is invalid: the cavity radius at the transom "
                f"Rc = {self.Rc:.6g} m must exceed the body radius (otherwise the body "
                f"is always planing); reduce R or sigma"
            )

    # ------------------------------------------------------------------ derived
    @property
    def mass(self) -> float:
        """Nominal mass M = 7/9 m rho pi R^2 L [kg]."""
        return 7.0 / 9.0 * self.m * self.rho * math.pi * self.R**2 * self.L

    @property
    def Iyy(self) -> float:
        """Pitch inertia about the CG, m rho pi (11/60 R^4 L + 1891/45360 R^2 L^3) [kg m^2]."""
        return self.m * self.rho * math.pi * (
            11.0 / 60.0 * self.R**4 * self.L + 1891.0 / 45360.0 * self.R**2 * self.L**3
        )

    @property
    def Iyy_printed(self) -> float:
        """Pitch inertia with the paper's printed coefficient 1933/45360 [kg m^2].

        Used only by the ``appendix-a`` model variant.
        """
        return self.m * self.rho * math.pi * (
            11.0 / 60.0 * self.R**4 * self.L + 1933.0 / 45360.0 * self.R**2 * self.L**3
        )

    @property
    def Lc(self) -> float:
        """Distance from the CG to the cavitator, 17 L/28 [m]."""
        return 17.0 * self.L / 28.0

    @property
    def Le(self) -> float:
        """Distance from the CG to the fins and transom, 11 L/28 [m]."""
        return 11.0 * self.L / 28.0

    @property
    def Cx(self) -> float:
        """Cavitator drag coefficient Cx0 (1 + sigma) [-]."""
        return self.Cx0 * (1.0 + self.sigma)

    @property
    def C1(self) -> float:
        """Cavitator lift slope 1/2 pi rho Rn^2 V^2 Cx [N/rad]."""
        return 0.5 * math.pi * self.rho * self.Rn**2 * self.V**2 * self.Cx

    @property
    def C2(self) -> float:
        """Fin lift slope n C1 [N/rad]."""
        return self.n * self.C1

    @property
    def Cp(self) -> float:
        """Planing force scale pi rho R^2 [kg/m] (multiplies F'p, which carries V^2)."""
        return math.pi * self.rho * self.R**2

    @property
    def K1(self) -> float:
        """Cavity shape factor L/(Rn (1.92/sigma - 3)) - 1 [-]."""
        return self.L / (self.Rn * (1.92 / self.sigma - 3.0)) - 1.0

    @property
    def K2(self) -> float:
        """Cavity shape factor sqrt(1 - (1 - 4.5 sigma/(1+sigma)) K1^(40/17)) [-]."""
        return math.sqrt(
            1.0 - (1.0 - 4.5 * self.sigma / (1.0 + self.sigma)) * self.K1 ** (40.0 / 17.0)
        )

    @property
    def Rc(self) -> float:
        """Cavity radius at the transom, Rn sqrt(0.82 (1+sigma)/sigma) K2 [m]."""
        return self.Rn * math.sqrt(0.82 * (1.0 + self.sigma) / self.sigma) * self.K2

    @property
    def Rc_dot(self) -> float:
        """Cavity contraction rate at the transom [m/s] (negative: the cavity closes)."""
        s = self.sigma
        return (
            -(20.0 / 17.0)
            * math.sqrt(0.82 * (1.0 + s) / s)
            * self.V
            * (1.0 - 4.5 * s / (1.0 + s))
            * self.K1 ** (23.0 / 17.0)
            / (self.K2 * (1.92 / s - 3.0))
        )

    @property
    def planing_onset_speed(self) -> float:
        """|w_c| above which the transom touches the cavity wall, V (Rc - R)/L [m/s]."""
        return self.V * (self.Rc - self.R) / self.L

    @cached_property
    def coefficients(self) -> Coefficients:
        """All derived constants the equations need, as a :class:`Coefficients` tuple: each
        field the parameter or derived quantity of its name, but ``M`` (:attr:`mass`) and
        ``R_prime`` ((Rc - R)/R)."""
        own = {"M": self.mass, "R_prime": (self.Rc - self.R) / self.R}  # the rest: same name
        return Coefficients(*(own[name] if name in own else getattr(self, name)
                              for name in Coefficients._fields))

    def table(self) -> list[tuple[str, float, str, str]]:
        """Rows ``(name, value, unit, meaning)`` of every parameter (:data:`_FIELDS`) and
        derived quantity (:data:`_DERIVED`)."""
        return [(name, getattr(self, name), unit, meaning)
                for name, (unit, meaning) in {**_FIELDS, **_DERIVED}.items()]
