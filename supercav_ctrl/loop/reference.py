"""Reference trajectories for the depth manoeuvres (written once, numpy and casadi).

A depth command of ``depth`` metres at t = 0 is turned into the reference the
controllers track, ``z_ref(t)`` with its first two derivatives, and a pitch
reference ``theta_ref(t)`` with its first two derivatives:

* ``shape="step"`` (default, the paper's experiment): the raw step (z_ref =
  depth for t >= 0; derivatives 0);
* ``shape="septic"``: the smoothstep of degree 7 over ``time`` s,
  depth (35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7), tau = t/time, whose first
  three derivatives vanish at both ends (so that a flight-path pitch reference,
  which needs the third derivative, is continuous);
* ``shape="min-jerk"``: the quintic minimum-jerk profile
  depth (10 tau^3 - 15 tau^4 + 6 tau^5).

Pitch: ``pitch="level"`` (default) holds theta_ref = 0 throughout (the paper's
theta_d = 0); ``pitch="flight-path"`` points the body along the
reference flight path during the manoeuvre, theta_ref = -zdot_ref / V, so
that the descent is flown at zero angle of attack (w = zdot + V theta = 0) and
the tail stays inside the cavity; theta_ref is 0 before and after it, so the
commanded attitude is still the paper's theta_d = 0.
"""

from __future__ import annotations

import dataclasses

from ..model.errors import InputError, check_choice
from ..model.fielddoc import Replaceable, document_fields
from ..model.ops import NUMPY

__all__ = ["REFERENCE_SHAPES", "PITCH_MODES", "ReferenceSpec", "reference_signals",
           "REFERENCE_SIGNALS"]

REFERENCE_SHAPES = ("septic", "min-jerk", "step")
PITCH_MODES = ("flight-path", "level")

#: Output names of the reference generator, in order.
REFERENCE_SIGNALS = ("z_cmd", "z_ref", "z_ref_dot", "z_ref_ddot",
                     "theta_ref", "theta_ref_dot", "theta_ref_ddot")

# Polynomial coefficients in tau (lowest power first), scaled by the depth.
_POLY = {
    "septic": (0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0),
    "min-jerk": (0.0, 0.0, 0.0, 10.0, -15.0, 6.0),
}


@document_fields
@dataclasses.dataclass(frozen=True)
class ReferenceSpec(Replaceable):
    """How a depth command becomes the trajectory the controllers track."""

    depth: float = 3.0
    """Commanded depth change [m] (down positive), applied at t = 0."""
    shape: str = "step"
    """``"step"`` (the raw step, the paper's), ``"septic"`` or ``"min-jerk"``."""
    time: float = 1.0
    """Duration of the shaped transition [s] (ignored by ``"step"``)."""
    pitch: str = "level"
    """``"level"`` (theta_ref = 0, the paper's) or ``"flight-path"`` (theta_ref = -zdot_ref/V)."""

    def __post_init__(self):
        for name, valid in (("shape", REFERENCE_SHAPES), ("pitch", PITCH_MODES)):
            check_choice(f"reference {name}", getattr(self, name), valid)
        if self.shape != "step" and not self.time > 0:
            raise InputError(f"reference time = {self.time!r} s is invalid: must be > 0 s "
                             f"for a shaped reference (use shape='step' for the raw step)")
        if not abs(self.depth) < 1e3:
            raise InputError(f"reference depth = {self.depth!r} m is invalid: |depth| < 1000 m")


def _poly(coeffs, tau, order):
    """d^order/dtau^order of sum c_k tau^k, by Horner's rule."""
    c = list(coeffs)
    for _ in range(order):
        c = [k * c[k] for k in range(1, len(c))]
    acc = 0.0 * tau
    for ck in reversed(c):
        acc = acc * tau + ck
    return acc


def reference_signals(t, spec: ReferenceSpec, V: float, ops=NUMPY):
    """Values of :data:`REFERENCE_SIGNALS` at time ``t`` (float, array or casadi symbol).

    ``V`` is the forward speed [m/s] (for the flight-path pitch reference).
    """
    on = ops.if_else(t >= 0.0, 1.0, 0.0)
    z_cmd = spec.depth * on
    if spec.shape == "step":
        zero = 0.0 * on
        return z_cmd, z_cmd, zero, zero, zero, zero, zero
    T = spec.time
    tau = ops.fmin(1.0, ops.fmax(0.0, t / T))  # derivatives vanish at both clamps
    c = _POLY[spec.shape]
    z, zd, zdd = (spec.depth * _poly(c, tau, k) / T**k for k in range(3))
    if spec.pitch == "level":
        zero = 0.0 * tau
        return z_cmd, z, zd, zdd, zero, zero, zero
    # The third derivative of the min-jerk profile does not vanish at the ends: clip it.
    inside = ops.if_else(t > 0.0, 1.0, 0.0) * ops.if_else(t < T, 1.0, 0.0)
    zddd = inside * spec.depth * _poly(c, tau, 3) / T**3
    return z_cmd, z, zd, zdd, -zd / V, -zdd / V, -zddd / V
