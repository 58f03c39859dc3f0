"""Linear state feedback at the level-flight trim: the "existing controller" baseline.

    delta = delta_trim - K (x - x_ref),
    x_ref = (z_ref, z_ref' + V theta_ref, theta_ref, theta_ref'),

with K the LQR gain of the linearization at the nominal trim (planing inside
the cavity), from Bryson's rule: each state and deflection weighted by the
inverse square of its acceptable excursion (:class:`StateFeedbackSettings`).
x_ref is the state that flies the reference exactly at zero pitch rate error,
so the feedback acts on the deviation from the manoeuvre, not from level
flight.  The trim feedforward is that of the *nominal* mass: a payload change
leaves a steady error (there is no integral action), which is what the
bifurcation study (:mod:`supercav_ctrl.bifurcation`) examines.  A command
beyond the deflection limits is brought inside them by the same pitch-priority
allocation as the sliding-mode controllers (plain clipping diverges on the raw
3 m step).
"""

from __future__ import annotations

import control as ct
import numpy as np

from ..model.deprecation import renamed
from ..model.errors import InputError
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from ..model.vehicle import linearize, trim
from .common import (
    ALLOCATIONS,
    ActuatorLimits,
    Design,
    NominalModel,
    SettingsMixin,
    allocate,
    settings_class,
)

__all__ = ["StateFeedbackSettings", "state_feedback", "state_feedback_law", "lqr_gain",
           "STATE_FEEDBACK_GAIN_SETS"]


@settings_class
class StateFeedbackSettings(SettingsMixin):
    """Bryson's-rule LQR weights (acceptable excursions) and the deflection limits.

    The LQR weights are Q = diag(1/z_scale^2, 1/w_scale^2, 1/theta_scale^2, 1/q_scale^2)
    and R = I/delta_scale^2, on the vehicle linearized at the level-flight trim without
    planing (:func:`lqr_gain`).
    """

    z_scale: float = 0.1
    """Acceptable depth excursion [m]."""
    w_scale: float = 0.5
    """Acceptable heave velocity excursion [m/s]."""
    theta_scale: float = 0.02
    """Acceptable pitch excursion [rad]."""
    q_scale: float = 0.5
    """Acceptable pitch-rate excursion [rad/s]."""
    delta_scale: float = 0.1
    """Acceptable deflection from trim, both surfaces [rad]."""
    delta_max: ActuatorLimits = ActuatorLimits()
    """Deflection limits [rad] (+-0.35 rad on both surfaces); a number (both surfaces), a
    pair or None (unlimited) is converted."""
    allocation: str = "pitch-priority"
    """How a command beyond the limits is brought inside them: ``"pitch-priority"``,
    ``"depth-priority"`` or ``"clip"`` (:func:`~supercav_ctrl.controllers.common.allocate`)."""

    _label = "state feedback"

    def __post_init__(self):
        self._check(positive=("z_scale", "w_scale", "theta_scale", "q_scale", "delta_scale"),
                    choices={"allocation": ALLOCATIONS})


#: Two documented gain sets for the bifurcation study: ``"default"`` (the
#: baseline's weights) and ``"soft"`` (a slower design with ten times the
#: acceptable depth and heave excursions).
STATE_FEEDBACK_GAIN_SETS = {
    "default": StateFeedbackSettings(),
    "soft": StateFeedbackSettings(z_scale=1.0, w_scale=5.0),
}


@renamed(params="vehicle")
def lqr_gain(vehicle: VehicleParams | None = None, settings: StateFeedbackSettings | None = None,
             *, variant: str = "dk") -> np.ndarray:
    """LQR gain K (2 x 4, deflections from z, w, theta, q) at the nominal trim."""
    s = settings or StateFeedbackSettings()
    lin = linearize(vehicle, variant=variant, planing=False)
    A = lin.A
    B = lin.B[:, :2]
    Q = np.diag([1 / s.z_scale**2, 1 / s.w_scale**2, 1 / s.theta_scale**2, 1 / s.q_scale**2])
    R = np.eye(2) / s.delta_scale**2
    K, _, _ = ct.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float)


def state_feedback_law(x, ref, K, delta_trim, V, limits, model: NominalModel, ops=NUMPY,
                       allocation="pitch-priority"):
    """Deflections of the state feedback, brought inside ``limits`` by ``allocation``."""
    x_ref = (ref[0], ref[1] + V * ref[3], ref[3], ref[4])
    dx = tuple(x[i] - x_ref[i] for i in range(4))
    d = [delta_trim[j] - sum(K[j, i] * dx[i] for i in range(4)) for j in range(2)]
    B = model.B
    demand = (B[0, 0] * d[0] + B[0, 1] * d[1], B[1, 0] * d[0] + B[1, 1] * d[1])
    return allocate(demand, B, model.Binv, limits, ops, allocation)


def _finite(value, what: str, shape=(2, 4)) -> np.ndarray:
    """``value`` as a float array of ``shape``, else ``ValueError`` naming it (``what``)."""
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be finite, of shape {shape}, got shape {a.shape}")
    return a


@renamed(params="vehicle", limits="delta_max")
def state_feedback(
    vehicle: VehicleParams | None = None,
    *,
    variant: str = "dk",
    settings: StateFeedbackSettings | None = None,
    gain=None,
    sample_time: float | None = None,
    name: str = "state_feedback",
    **weights,
) -> ct.NonlinearIOSystem:
    """Linear state feedback at trim as a static python-control IO system.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Vehicle the gain and the trim are designed for (default parameters).
    variant : {"dk", "appendix-a"}
        Model variant the gain and the trim are designed on (use the plant's).
    settings : StateFeedbackSettings, optional
        LQR weights, limits and allocation (default: ``StateFeedbackSettings()``).
    gain : array_like (2, 4), optional
        Use this K instead of the LQR gain of ``settings``: (delta_e, delta_c) [rad] from
        (z [m], w [m/s], theta [rad], q [rad/s]).
    sample_time : float, optional
        A digital controller at this sample time [s] (static: the same law, held).
    name : str
        System name.
    **weights
        Override :class:`StateFeedbackSettings` fields (``z_scale``, ``delta_max``, ...; 0.2's
        ``limits`` is ``delta_max``, with a warning).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs as the sliding-mode controllers; outputs ``delta_e, delta_c``,
        ``e1, e2``; no states.  python-control parameters ``gain`` (K, 2 x 4),
        ``delta_trim`` (2) [rad] and the allocation limits
        ``allocation_delta_e_max``, ``allocation_delta_c_max``.
        Attributes, for the record: ``gain``, ``trim``, ``settings``, ``nominal``.

    Raises
    ------
    TypeError
        For an unknown keyword argument.
    ValueError
        For an invalid setting, or a ``gain`` that is not a finite 2 x 4 matrix.
    """
    d = Design(settings, StateFeedbackSettings, weights, "state_feedback", vehicle, variant)
    model = d.model
    vehicle = model.vehicle  # the default vehicle, if none was given, made once
    K = lqr_gain(vehicle, d.settings, variant=variant) if gain is None else _finite(gain, "gain")
    tr = trim(vehicle, variant=variant)
    allocation = d.settings.allocation

    def numbers(params):  # validated after the allocation limits
        K = _finite(params.get("gain"), "state feedback parameter gain")
        trim_d = _finite(params.get("delta_trim"), "state feedback parameter delta_trim", (2,))
        return {"gain": K, "delta_trim": trim_d}

    def law(t, x, u, p, ops):
        xp, ref = u[0:4], u[4:10]
        delta = state_feedback_law(xp, ref, p["gain"], p["delta_trim"], model.c.V,
                                   d.limits(p), model, ops, allocation)
        return (), (*delta, xp[0] - ref[0], xp[2] - ref[3])

    sys = d.law_system(law, ("state-feedback", allocation), numbers=numbers,
                       params={"gain": K.copy(), "delta_trim": np.array([tr.delta_e, tr.delta_c])},
                       outputs=["delta_e", "delta_c", "e1", "e2"], name=name)
    sys = d.finish(sys, sample_time)
    sys.gain = K
    sys.trim = tr
    return sys
