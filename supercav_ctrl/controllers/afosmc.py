"""Adaptive fractional-order sliding-mode controller (AFOSMC), paper Sec. 3.2, Eq. 12-24.

Tracking errors e = (z - z_ref, theta - theta_ref); fractional sliding variables

    s_i = e_i' + lambda_i D^-beta e_i,     so that   s_i' = e_i'' + lambda_i D^(1-beta) e_i;

reaching law (Eq. 22)

    u_w,i = -eta_i D^-beta s_i - k_i sw(s_i);

and an equivalent control from the nominal model (:class:`~.common.NominalModel`)
with adaptive correction factors alpha_i (Eq. 19-21, 23, 24).  Two placements
of the correction factors are offered (``adaptation``):

* ``"lyapunov"`` (default): the correction scales the *demanded* acceleration,
  B_s delta = diag(alpha) (u_w - psi) - phi(x), where psi = gravity - r'' +
  lambda D^(1-beta) e.  With a true mass M' = alpha* M (both channels, the
  body's density being uniform) the sliding dynamics become
  s' = u_w + (M/M') (alpha - alpha*) (u_w - psi), and the update
  alpha_i' = -gamma_i s_i (phi + B_s delta)_i of Eq. 24 -- whose regressor is
  the nominal mass-dependent acceleration, (phi + B_s delta) = alpha (u_w - psi)
  -- gives V = s^2/2 + (alpha/alpha* - 1 - ln(alpha/alpha*)) / gamma the
  derivative V' = s u_w along the reaching law (the quadratic
  (M/M') (alpha - alpha*)^2 / (2 gamma alpha) stated here before leaves a cross
  term; docs/controllers.md derives both and states the assumptions).  alpha
  estimates M'/M.
* ``"paper"``: Eq. 19 as printed, delta = diag(alpha) B_s^-1 (-A_s + u_w),
  which multiplies each *surface* deflection by the correction of one
  *channel*; kept for comparison (docs/controllers.md shows what it does).

The adaptation is projected onto [alpha_min, alpha_max].  D^(1-beta) and
D^-beta are Oustaloup filters (:mod:`supercav_ctrl.fractional`) in one
``StateSpace`` bank wired to the controller core with ``ct.interconnect``.
"""

from __future__ import annotations

from types import SimpleNamespace

import control as ct
import numpy as np

from ..fractional import CONTROLLER_OUSTALOUP, OustaloupSettings
from ..model.deprecation import renamed
from ..model.errors import InputError, check_number
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from .common import (
    ALLOCATIONS,
    CONTROLLER_INPUTS,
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

__all__ = ["AFOSMCSettings", "afosmc", "afosmc_law", "fractional_bank", "ADAPTATIONS",
           "DERIVATIVES", "AFOSMC_FRACTIONAL_SIGNALS", "AFOSMC_GAINS", "AFOSMC_OUTPUTS"]

ADAPTATIONS = ("lyapunov", "paper")

#: How D^(1-beta) e is obtained: ``"oustaloup"`` (its own Oustaloup filter, as in
#: the paper) or ``"consistent"`` (the exact time derivative of the D^-beta e filter).
DERIVATIVES = ("oustaloup", "consistent")

#: Signals from the Oustaloup bank to the core: the strictly proper parts of the
#: filters (the core adds each filter's feedthrough, so the interconnection has
#: no algebraic loop).
AFOSMC_FRACTIONAL_SIGNALS = ("De1_sp", "De2_sp", "Ie1_sp", "Ie2_sp", "Is1_sp", "Is2_sp")


def fractional_bank(settings: AFOSMCSettings, name: str):
    """The bank block and the direct terms the core adds.

    Returns ``(bank, direct)`` with ``direct = (d_e, d_edot, d_I)``:
    D^(1-beta) e_i = De_sp_i + d_e e_i + d_edot e_i', D^-beta v = v_sp + d_I v.
    """
    beta = settings.beta
    specs = [("e1", "Ie1_sp", -beta), ("e2", "Ie2_sp", -beta),
             ("s1", "Is1_sp", -beta), ("s2", "Is2_sp", -beta)]
    if settings.derivative == "oustaloup":
        specs = [("e1", "De1_sp", 1.0 - beta), ("e2", "De2_sp", 1.0 - beta), *specs]
    bank = settings.oustaloup.bank(specs, name=name)
    A, B, C, D = bank.A, bank.B, bank.C, bank.D
    # What each output approximates, for the frequency analysis's exact operator
    # (studies/frequency.py): output = s^m (O_alpha(s) - its D) input, alpha and m per output.
    fractional = {(out, inp): (alpha, 0) for inp, out, alpha in specs}
    if settings.derivative == "oustaloup":
        direct = (float(D[0, 0]), 0.0, float(D[2, 0]))
    else:
        # d/dt (C x + D e) = C A x + C B e + D e': two more output rows, C A.
        C = np.vstack([C[0] @ A, C[1] @ A, C])
        D = np.vstack([np.zeros((2, D.shape[1])), D])
        direct = (float(C[2] @ B[:, 0]), float(D[2, 0]), float(D[2, 0]))
        fractional.update({(f"De{i}_sp", f"e{i}"): (-beta, 1) for i in (1, 2)})
    # Strictly proper: the feedthrough D moves into the core.
    bank = ct.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), inputs=bank.input_labels,
                 outputs=list(AFOSMC_FRACTIONAL_SIGNALS), states=bank.state_labels, name=name)
    bank.fractional_specs = fractional
    bank.oustaloup_settings = settings.oustaloup  # as oustaloup_bank's blocks record it
    return bank, direct


@settings_class
class AFOSMCSettings(SettingsMixin):
    """Gains and numerics of the AFOSMC (defaults: the paper's gains; docs/controllers.md).

    Every field is validated at construction (the error names it, its value and the
    allowed range); :meth:`replace` gives a variant, and :func:`afosmc` takes the fields
    as keyword arguments too.  The surfaces and the reaching law are

        s_i = e_i' + lambda_i D^-beta e_i,      u_w,i = -eta_i D^-beta s_i - k_i sw(s_i),

    with e_1 = z - z_ref [m] and e_2 = theta - theta_ref [rad], so that s_1 is in m/s and
    s_2 in rad/s; the correction factors alpha_i [-] follow alpha_i' = -gamma_i s_i a_i,
    a_i the design model's mass-dependent acceleration of channel i [m/s^2, rad/s^2].

    Examples
    --------
    >>> s = AFOSMCSettings(beta=0.1)
    >>> s.replace(lambda1=20.0).lambda1
    20.0
    """

    beta: float = 0.05
    """Fractional order beta [-], 0 < beta < 1 (paper: 0.05)."""
    lambda1: float = 16.0
    """Depth sliding-surface gain lambda_1 [1/s^(1+beta)] (paper: 16)."""
    lambda2: float = 20.0
    """Pitch sliding-surface gain lambda_2 [1/s^(1+beta)] (paper: 20)."""
    eta1: float = 12.0
    """Depth reaching-law gain eta_1 [1/s^(1+beta)] (paper: 12)."""
    eta2: float = 10.0
    """Pitch reaching-law gain eta_2 [1/s^(1+beta)] (paper: 10)."""
    gamma1: float = 0.01
    """Depth adaptation gain gamma_1 [s^2/m^2] (paper: 0.01; 0 holds alpha_1 at 1)."""
    gamma2: float = 0.005
    """Pitch adaptation gain gamma_2 [s^2/rad^2] (paper: 0.005; 0 holds alpha_2 at 1)."""
    k1: float = 100.0
    """Depth switching gain k_1 [m/s^2] (not in the paper; bounds the planing acceleration)."""
    k2: float = 400.0
    """Pitch switching gain k_2 [rad/s^2] (not in the paper)."""
    switching: str = "sat"
    """Switching function sw: ``"sign"`` (ideal), ``"sat"`` or ``"tanh"`` (boundary layer)."""
    phi1: float = 0.2
    """Boundary-layer width of the depth surface s1 for ``"sat"``/``"tanh"`` [m/s]."""
    phi2: float = 0.8
    """Boundary-layer width of the pitch surface s2 for ``"sat"``/``"tanh"`` [rad/s]."""
    adaptation: str = "lyapunov"
    """Placement of the correction factors: ``"lyapunov"`` or ``"paper"`` (Eq. 19 as printed)."""
    alpha_min: float = 0.5
    """Lower projection bound of the correction factors alpha_i [-] (0 < alpha_min <= 1)."""
    alpha_max: float = 2.0
    """Upper projection bound of the correction factors alpha_i [-] (>= 1)."""
    delta_max: ActuatorLimits = ActuatorLimits()
    """Deflection limits the allocation respects [rad] (+-0.35 rad on both surfaces); a
    number (both surfaces), a pair or None (unlimited) is converted."""
    allocation: str = "pitch-priority"
    """What to give up when a limit is reached: ``"pitch-priority"``, ``"depth-priority"``
    or ``"clip"`` (:func:`~supercav_ctrl.controllers.common.allocate`)."""
    oustaloup: OustaloupSettings = CONTROLLER_OUSTALOUP
    """Band [rad/s], order and method of the Oustaloup filters (default: [1e-3, 1e3] rad/s,
    N = 5, modal form; docs/fractional.md)."""
    derivative: str = "oustaloup"
    """D^(1-beta) e by its own Oustaloup filter (``"oustaloup"``, the paper's) or as the
    exact derivative of the D^-beta e filter (``"consistent"``: s' obeys the reaching law
    exactly, and there is no wh^(1-beta) feedthrough of a raw step)."""

    _label = "AFOSMC"

    def __post_init__(self):
        check_number("AFOSMC beta", self.beta, 0, 1, open_low=True, open_high=True)
        self._check(positive=("lambda1", "lambda2", "phi1", "phi2"),
                    nonnegative=("eta1", "eta2", "gamma1", "gamma2", "k1", "k2"),
                    choices={"switching": SWITCHING, "adaptation": ADAPTATIONS,
                             "allocation": ALLOCATIONS, "derivative": DERIVATIVES})
        if not 0 < self.alpha_min <= 1 <= self.alpha_max:
            raise InputError(f"AFOSMC alpha bounds [{self.alpha_min!r}, {self.alpha_max!r}] "
                             f"are invalid: need 0 < alpha_min <= 1 <= alpha_max")
        if not isinstance(self.oustaloup, OustaloupSettings):
            raise TypeError("AFOSMC oustaloup must be an OustaloupSettings")


def afosmc_law(x, ref, frac_sp, alpha_hat, g, model: NominalModel, direct, ops=NUMPY, *,
               switching="sat", adaptation="lyapunov", allocation="pitch-priority", limits=None):
    """One evaluation of the AFOSMC (numpy values or casadi symbols).

    Parameters
    ----------
    x : (z, w, theta, q)
    ref : (z_ref, z_ref_dot, z_ref_ddot, theta_ref, theta_ref_dot, theta_ref_ddot)
    frac_sp : strictly proper filter outputs (De1, De2, Ie1, Ie2, Is1, Is2)
    alpha_hat : (alpha1, alpha2)
    g : object with the gains ``lambda1, lambda2, eta1, eta2, gamma1, gamma2, k1, k2,
        phi1, phi2, alpha_min, alpha_max`` (floats or symbols)
    model : NominalModel
    direct : (d_e, d_edot, d_I): D^(1-beta) e = De_sp + d_e e + d_edot e' and
        D^-beta v = v_sp + d_I v (the filters' direct terms, see :func:`fractional_bank`)
    limits : ActuatorLimits, pair or None
        The allocation's limits (:func:`~supercav_ctrl.controllers.common.allocate`;
        None: unlimited).

    Returns
    -------
    delta, s, e, alpha_rate : pairs
        Deflections (within ``limits``), sliding variables, tracking errors
        and the adaptation rates.
    """
    lam = (g.lambda1, g.lambda2)
    eta = (g.eta1, g.eta2)
    k = (g.k1, g.k2)
    gam = (g.gamma1, g.gamma2)
    d_e, d_edot, d_I = direct
    e, e_dot = tracking_errors(x, ref, model.c, ops)
    De = tuple(frac_sp[i] + d_e * e[i] + d_edot * e_dot[i] for i in range(2))
    Ie = (frac_sp[2] + d_I * e[0], frac_sp[3] + d_I * e[1])
    s = (e_dot[0] + lam[0] * Ie[0], e_dot[1] + lam[1] * Ie[1])
    Is = (frac_sp[4] + d_I * s[0], frac_sp[5] + d_I * s[1])
    uw = tuple(-eta[i] * Is[i] - k[i] * switch(s[i], switching, (g.phi1, g.phi2)[i], ops)
               for i in range(2))
    phi = model.mass_accel(x, 0.0, 0.0, ops)
    psi = tuple(model.gravity[i] - ref[2 + 3 * i] + lam[i] * De[i] for i in range(2))
    B, Binv = model.B, model.Binv
    if adaptation == "lyapunov":
        demand = tuple(alpha_hat[i] * (uw[i] - psi[i]) - phi[i] for i in range(2))
    else:  # Eq. 19 as printed: delta = diag(alpha) B^-1 (-A_s + u_w)
        r = tuple(-(phi[i] + psi[i]) + uw[i] for i in range(2))
        u = tuple(alpha_hat[i] * (Binv[i, 0] * r[0] + Binv[i, 1] * r[1]) for i in range(2))
        demand = tuple(B[i, 0] * u[0] + B[i, 1] * u[1] for i in range(2))
    delta = allocate(demand, B, Binv, limits, ops, allocation)
    rates = []
    for i in range(2):
        regressor = phi[i] + B[i, 0] * delta[0] + B[i, 1] * delta[1]
        rate = -gam[i] * s[i] * regressor
        blocked = ops.if_else(alpha_hat[i] <= g.alpha_min, rate < 0, 0.0) \
            + ops.if_else(alpha_hat[i] >= g.alpha_max, rate > 0, 0.0)
        rates.append(ops.if_else(blocked > 0, 0.0, rate))
    return delta, s, e, tuple(rates)


#: Numeric settings of the AFOSMC that are python-control parameters of its core (a sweep
#: or ``simulate(..., params=...)`` changes them without rebuilding the controller).
AFOSMC_GAINS = ("lambda1", "lambda2", "eta1", "eta2", "gamma1", "gamma2", "k1", "k2", "phi1",
                "phi2", "alpha_min", "alpha_max")

#: Outputs of :func:`afosmc`.
AFOSMC_OUTPUTS = ("delta_e", "delta_c", "s1", "s2", "e1", "e2", "alpha1", "alpha2")


@renamed(params="vehicle", limits="delta_max")
def afosmc(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    settings: AFOSMCSettings | None = None,
    sample_time: float | None = None,
    name: str = "afosmc",
    **gains,
) -> ct.InterconnectedSystem:
    """AFOSMC as one python-control IO system (core + Oustaloup bank, interconnected).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle the nominal (design) model is built from (default parameters).
    variant : {"dk", "appendix-a"}
        Model variant of the nominal model (use the plant's).
    settings : AFOSMCSettings, optional
        All gains and numerics (default: ``AFOSMCSettings()``, the paper's gains);
        keyword arguments override its fields.
    sample_time : float, optional
        If given, a digital controller: the core and the filters are discrete
        time with this period [s] (filters by zero-order hold, adaptation by
        forward Euler; :func:`~supercav_ctrl.model.discretize.discretize`).
    name : str
        System name; the blocks are ``{name}_core`` and ``{name}_fractional``.
        The states are named without a block prefix (``dalpha1``,
        ``De1_sp[0]``, ...); in a loop they read ``{name}_dalpha1``, ...
    **gains
        Override fields of ``settings`` (:class:`AFOSMCSettings`: ``beta``,
        ``lambda1``, ``k2``, ``switching``, ``delta_max``, ...; 0.2's ``limits``
        is ``delta_max``, with a warning).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``z, w, theta, q, z_ref, z_ref_dot, z_ref_ddot, theta_ref,
        theta_ref_dot, theta_ref_ddot``; outputs ``delta_e, delta_c`` [rad]
        and ``s1, s2, e1, e2, alpha1, alpha2``; states ``dalpha1, dalpha2``
        (the correction factors minus 1, so that the controller is at rest at
        the zero state, python-control's default initial state) and the filter
        states.  The core's python-control parameters are the gains
        (:data:`AFOSMC_GAINS`) and the allocation limits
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
    >>> ctrl = afosmc(beta=0.1)
    >>> ctrl.settings.beta, ctrl.output_labels[:2]
    (0.1, ['delta_e', 'delta_c'])
    """
    d = Design(settings, AFOSMCSettings, gains, "afosmc", vehicle, variant)
    bank, direct = fractional_bank(d.settings, f"{name}_fractional")
    kw = dict(switching=d.settings.switching, adaptation=d.settings.adaptation,
              allocation=d.settings.allocation)

    def feedthrough(params):  # the filters' direct terms: numbers of this beta and band
        return {"direct": direct}

    def law(t, x, u, p, ops):
        alpha_hat = (1.0 + x[0], 1.0 + x[1])
        delta, s, e, rates = afosmc_law(u[0:4], u[4:10], u[10:16], alpha_hat,
                                        SimpleNamespace(**p), d.model, p["direct"], ops,
                                        limits=d.limits(p), **kw)
        return rates, (*delta, *s, *e, *alpha_hat)

    core = d.law_system(law, ("afosmc-core", tuple(kw.values())), AFOSMC_GAINS,
                        numbers=feedthrough,
                        inputs=[*CONTROLLER_INPUTS, *AFOSMC_FRACTIONAL_SIGNALS],
                        outputs=AFOSMC_OUTPUTS, states=["dalpha1", "dalpha2"],
                        name=f"{name}_core")
    # The controller's states are named as its own (python-control would prefix the block
    # names, ``afosmc_core_dalpha1``, and a loop or an enclosing interconnection the
    # controller's name again): a loop names them ``{name}_dalpha1``, ``{name}_De1_sp[0]``.
    sys = ct.interconnect([core, bank], name=name, inputs=list(CONTROLLER_INPUTS),
                          outputs=list(AFOSMC_OUTPUTS),
                          states=[*core.state_labels, *bank.state_labels])
    return d.finish(sys, sample_time)
