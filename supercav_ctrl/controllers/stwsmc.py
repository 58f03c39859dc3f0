"""Super-twisting sliding-mode controller (STWSMC), the paper's integer-order comparison.

Integer-order sliding variables s_i = e_i' + lambda_i e_i and the super-twisting
algorithm on each channel,

    v_i = -k_i |s_i|^(1/2) sw(s_i) + nu_i,     nu_i' = -ki_i sw(s_i),

with the same equivalent control as the AFOSMC (nominal model, no adaptation):
B_s delta = v - psi - phi(x), psi = gravity - r'' + lambda e', so that the
nominal sliding dynamics are s' = v.  The paper gives no gains; the defaults
(docs/controllers.md) make k_i^2 > ki_i's usual sufficient condition hold with
margin against the planing acceleration the switching term must dominate.
"""

from __future__ import annotations

from types import SimpleNamespace

import control as ct

from ..model.deprecation import renamed
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from .common import (
    ALLOCATIONS,
    SWITCHING,
    ActuatorLimits,
    Design,
    NominalModel,
    SettingsMixin,
    allocate,
    settings_class,
    switch,
    tracking_errors,
)

__all__ = ["STWSMCSettings", "stwsmc", "stwsmc_law", "STWSMC_GAINS", "ANTI_WINDUP"]

#: Anti-windup schemes of the STWSMC (see :func:`stwsmc_law`).
ANTI_WINDUP = ("back-calculation", "conditional", "off")


@settings_class
class STWSMCSettings(SettingsMixin):
    """Gains and numerics of the STWSMC (the paper gives none; docs/controllers.md).

    Every field is validated at construction (the error names it, its value and the
    allowed range); :meth:`replace` gives a variant, and :func:`stwsmc` takes the fields
    as keyword arguments too.  On each channel i (1: depth, e_1 = z - z_ref [m]; 2: pitch,
    e_2 = theta - theta_ref [rad])

        s_i = e_i' + lambda_i e_i,   v_i = -k_i |s_i|^(1/2) sw(s_i) + nu_i,
        nu_i' = -ki_i sw(s_i)  (minus the anti-windup term),

    so that s_1 is in m/s and v_1 in m/s^2 (s_2 in rad/s, v_2 in rad/s^2).

    Examples
    --------
    >>> STWSMCSettings(k1=150.0).replace(ki1=2000.0).k1
    150.0
    """

    lambda1: float = 16.0
    """Depth sliding-surface gain lambda_1 [1/s] (the AFOSMC's)."""
    lambda2: float = 20.0
    """Pitch sliding-surface gain lambda_2 [1/s] (the AFOSMC's)."""
    k1: float = 100.0
    """Depth super-twisting gain on |s_1|^(1/2) [m^(1/2)/s^(3/2)]."""
    k2: float = 400.0
    """Pitch super-twisting gain on |s_2|^(1/2) [rad^(1/2)/s^(3/2)]."""
    ki1: float = 1000.0
    """Depth integral (twisting) gain [m/s^3]."""
    ki2: float = 4000.0
    """Pitch integral (twisting) gain [rad/s^3]."""
    switching: str = "sat"
    """Switching function sw: ``"sign"``, ``"sat"`` or ``"tanh"``."""
    phi1: float = 0.2
    """Boundary-layer width of the depth surface s1 for ``"sat"``/``"tanh"`` [m/s]."""
    phi2: float = 0.8
    """Boundary-layer width of the pitch surface s2 for ``"sat"``/``"tanh"`` [rad/s]."""
    delta_max: ActuatorLimits = ActuatorLimits()
    """Deflection limits the allocation respects [rad] (+-0.35 rad on both surfaces); a
    number (both surfaces), a pair or None (unlimited) is converted."""
    allocation: str = "pitch-priority"
    """What to give up when a limit is reached: ``"pitch-priority"``, ``"depth-priority"``
    or ``"clip"`` (:func:`~supercav_ctrl.controllers.common.allocate`)."""
    anti_windup: str = "back-calculation"
    """What keeps nu_i from winding up while channel i's demand is not met (actuators at
    their limits): ``"back-calculation"`` (default: nu_i' gains -kaw times the unmet
    acceleration, continuous in the state), ``"conditional"`` (nu_i held while integrating
    would ask for more -- a discontinuous right-hand side) or ``"off"``."""
    kaw: float = 10.0
    """Back-calculation gain [1/s]: the rate at which nu_i is pulled back to what the
    actuators can give (``anti_windup="back-calculation"``)."""

    _label = "STWSMC"

    def __post_init__(self):
        if isinstance(self.anti_windup, bool):  # the earlier on/off switch
            object.__setattr__(self, "anti_windup", "conditional" if self.anti_windup else "off")
        self._check(positive=("lambda1", "lambda2", "phi1", "phi2"),
                    nonnegative=("k1", "k2", "ki1", "ki2", "kaw"),
                    choices={"switching": SWITCHING, "allocation": ALLOCATIONS,
                             "anti_windup": ANTI_WINDUP})


def stwsmc_law(x, ref, nu, g, model: NominalModel, ops=NUMPY, *, switching="sat",
               allocation="pitch-priority", limits=None, anti_windup="back-calculation"):
    """One evaluation of the STWSMC: deflections, sliding variables, errors, nu rates.

    ``anti_windup``: with ``"back-calculation"``, nu_i' = -ki_i sw(s_i) - kaw u_i
    where u_i is channel i's unmet acceleration (demand minus what the
    allocated deflections give; zero inside the actuators' limits), so nu
    tracks what the actuators can deliver and the right-hand side stays
    continuous; with ``"conditional"``, nu_i is held while the demand is not
    met and integrating would ask for more (a discontinuous right-hand side:
    where the loop slides along that switch, variable-step solvers stall).
    """
    lam = (g.lambda1, g.lambda2)
    k = (g.k1, g.k2)
    ki = (g.ki1, g.ki2)
    e, e_dot = tracking_errors(x, ref, model.c, ops)
    s = (e_dot[0] + lam[0] * e[0], e_dot[1] + lam[1] * e[1])
    sw = tuple(switch(s[i], switching, (g.phi1, g.phi2)[i], ops) for i in range(2))
    v = tuple(-k[i] * ops.sqrt(ops.fabs(s[i])) * sw[i] + nu[i] for i in range(2))
    phi = model.mass_accel(x, 0.0, 0.0, ops)
    psi = tuple(model.gravity[i] - ref[2 + 3 * i] + lam[i] * e_dot[i] for i in range(2))
    demand = tuple(v[i] - psi[i] - phi[i] for i in range(2))
    delta = allocate(demand, model.B, model.Binv, limits, ops, allocation)
    rates = (-ki[0] * sw[0], -ki[1] * sw[1])
    if anti_windup != "off":
        B = model.B
        unmet = tuple(demand[i] - (B[i, 0] * delta[0] + B[i, 1] * delta[1]) for i in range(2))
        if anti_windup == "back-calculation":
            rates = tuple(rates[i] - g.kaw * unmet[i] for i in range(2))
        else:
            held = []
            for i in range(2):
                windup = ops.if_else(ops.fabs(unmet[i]) > 1e-9 * (1.0 + ops.fabs(demand[i])),
                                     unmet[i] * rates[i] > 0, 0.0)
                held.append(ops.if_else(windup > 0, 0.0, rates[i]))
            rates = tuple(held)
    return delta, s, e, rates


#: Numeric settings of the STWSMC that are python-control parameters of the system.
STWSMC_GAINS = ("lambda1", "lambda2", "k1", "k2", "ki1", "ki2", "phi1", "phi2", "kaw")


@renamed(params="vehicle", limits="delta_max")
def stwsmc(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    settings: STWSMCSettings | None = None,
    sample_time: float | None = None,
    name: str = "stwsmc",
    **gains,
) -> ct.NonlinearIOSystem:
    """STWSMC as a python-control IO system.

    The super-twisting controller on the integer-order surfaces s_i = e_i' +
    lambda_i e_i, with the AFOSMC's equivalent control from the nominal model and
    no adaptation (module docstring, ``docs/controllers.md``).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle the nominal (design) model is built from (default parameters).
    variant : {"dk", "appendix-a"}
        Model variant of the nominal model (use the plant's).
    settings : STWSMCSettings, optional
        All gains and numerics (default: ``STWSMCSettings()``).
    sample_time : float, optional
        If given, a digital controller at this period [s] (forward Euler of the law;
        :func:`~supercav_ctrl.model.discretize.discretize`).
    name : str
        System name.
    **gains
        Override fields of ``settings`` (``lambda1``, ``k1``, ``ki2``, ``switching``,
        ``delta_max``, ``anti_windup``, ...; 0.2's ``limits`` is ``delta_max``,
        with a warning).

    Returns
    -------
    LawSystem
        A ``NonlinearIOSystem`` with inputs ``z, w, theta, q, z_ref, z_ref_dot,
        z_ref_ddot, theta_ref, theta_ref_dot, theta_ref_ddot`` (as
        :func:`~supercav_ctrl.controllers.afosmc.afosmc`); outputs ``delta_e,
        delta_c`` [rad], ``s1`` [m/s], ``s2`` [rad/s], ``e1`` [m], ``e2`` [rad];
        states ``nu1`` [m/s^2], ``nu2`` [rad/s^2] (the super-twisting integrals, at
        rest at zero).  Its python-control parameters are the gains
        (:data:`STWSMC_GAINS`) and the allocation limits
        ``allocation_delta_e_max``, ``allocation_delta_c_max`` [rad].
        Attributes, for the record: ``settings``, ``nominal`` (the design model).

    Raises
    ------
    TypeError
        For an unknown keyword argument.
    ValueError
        For an invalid gain or setting (the message names it and its range).

    Examples
    --------
    >>> ctrl = stwsmc(k1=150.0)
    >>> ctrl.state_labels, ctrl.params["k1"]
    (['nu1', 'nu2'], 150.0)
    """
    d = Design(settings, STWSMCSettings, gains, "stwsmc", vehicle, variant)
    kw = dict(switching=d.settings.switching, allocation=d.settings.allocation,
              anti_windup=d.settings.anti_windup)

    def law(t, x, u, p, ops):
        delta, s, e, rates = stwsmc_law(u[0:4], u[4:10], x, SimpleNamespace(**p), d.model,
                                        ops, limits=d.limits(p), **kw)
        return rates, (*delta, *s, *e)

    sys = d.law_system(law, ("stwsmc", tuple(kw.values())), STWSMC_GAINS,
                       outputs=["delta_e", "delta_c", "s1", "s2", "e1", "e2"],
                       states=["nu1", "nu2"], name=name)
    return d.finish(sys, sample_time)
