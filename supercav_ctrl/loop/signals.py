"""The signals of the closed loop, once: unit, meaning, and how a figure shows each.

:data:`SIGNALS` is the one table.  The loop's own tables are read from it
(:data:`~supercav_ctrl.loop.assembly.SIGNAL_UNITS`), the columns of the files the
toolbox writes are described from it (:mod:`supercav_ctrl.runs.columns`), and the
figures take their axis labels, legend names and units from it
(:mod:`supercav_ctrl.report.plotting`).  Its order is the order of the columns of
``response.csv``.
"""

from __future__ import annotations

import dataclasses
import math

from ..model.fielddoc import document_fields

__all__ = ["Signal", "SIGNALS"]


@document_fields
@dataclasses.dataclass(frozen=True)
class Signal:
    """A signal of the loop: what it is, and how a figure shows it."""

    unit: str  #: SI unit of the recorded values
    meaning: str  #: what the signal is
    label: str  #: words of a figure's axis, with the symbol (the unit is added)
    symbol: str = ""  #: name in a legend (default: the signal's name)
    degrees: bool = False  #: an angle (or its rate) that figures show in degrees

    @property
    def scale(self) -> float:
        """Factor from the recorded (SI) value to the value a figure shows."""
        return 180.0 / math.pi if self.degrees else 1.0

    @property
    def axis(self) -> str:
        """A figure's axis label: the words and the unit shown (``pitch θ [deg]``)."""
        return f"{self.label} [{self.unit.replace('rad', 'deg') if self.degrees else self.unit}]"


#: Every signal, in the column order of ``response.csv``: the time, the plant's outputs
#: and deflections, the commands, the scenario's references and environment, and the
#: outputs of the built-in controllers.  A user's controller may have outputs not listed
#: here; their units are its author's.
SIGNALS = {
    "time": Signal("s", "time since the start of the run", "time"),
    "z": Signal("m", "depth of the CG (down positive)", "depth z"),
    "w": Signal("m/s", "body-z velocity of the CG", "heave velocity w"),
    "theta": Signal("rad", "pitch angle (nose up positive)", "pitch θ", "θ", True),
    "q": Signal("rad/s", "pitch rate", "pitch rate q", degrees=True),
    "delta_e": Signal("rad", "fin (elevator) deflection", "fin δe", "δe", True),
    "delta_c": Signal("rad", "cavitator deflection", "cavitator δc", "δc", True),
    "delta_e_cmd": Signal("rad", "fin deflection commanded (before the actuator limits)",
                          "fin command δe_cmd", "δe_cmd", True),
    "delta_c_cmd": Signal("rad", "cavitator deflection commanded (before the actuator limits)",
                          "cavitator command δc_cmd", "δc_cmd", True),
    "z_cmd": Signal("m", "depth command (the step the operator asked for)", "depth command z_cmd"),
    "z_ref": Signal("m", "depth reference to track", "depth reference z_ref"),
    "z_ref_dot": Signal("m/s", "rate of the depth reference", "depth reference rate"),
    "z_ref_ddot": Signal("m/s^2", "second derivative of the depth reference",
                         "depth reference acceleration"),
    "theta_ref": Signal("rad", "pitch reference", "pitch reference θ_ref", "θ_ref", True),
    "theta_ref_dot": Signal("rad/s", "rate of the pitch reference", "pitch reference rate",
                            degrees=True),
    "theta_ref_ddot": Signal("rad/s^2", "second derivative of the pitch reference",
                             "pitch reference acceleration", degrees=True),
    "s1": Signal("m/s", "depth sliding variable", "s1"),
    "s2": Signal("rad/s", "pitch sliding variable", "s2"),
    "e1": Signal("m", "depth tracking error z - z_ref", "depth tracking error e1"),
    "e2": Signal("rad", "pitch tracking error theta - theta_ref", "pitch tracking error e2",
                 degrees=True),
    "alpha1": Signal("-", "adaptive correction factor of the depth channel (estimates M'/M)",
                     "correction α̂1"),
    "alpha2": Signal("-", "adaptive correction factor of the pitch channel (estimates M'/M)",
                     "correction α̂2"),
    "planing_force": Signal("N", "planing force at the transom", "planing force Fp", "Fp"),
    "mass_change": Signal("kg", "payload change added to the nominal mass", "payload change", "Δm"),
    "dist_force": Signal("N", "external vertical force at the CG (down positive)",
                         "disturbance force", "F_dist"),
    "dist_moment": Signal("N m", "external pitch moment (nose up positive)", "disturbance moment",
                          "M_dist"),
}
# what a digital controller with sensor noise reads (loop/hardware.py's sensor block)
SIGNALS.update({f"{k}_measured": Signal(SIGNALS[k].unit, f"{SIGNALS[k].meaning}, as measured "
                                        f"(with the sensor noise)", f"{SIGNALS[k].label} measured",
                                        degrees=SIGNALS[k].degrees)
                for k in ("z", "w", "theta", "q")})
