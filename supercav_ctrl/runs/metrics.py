"""Performance criteria of a depth manoeuvre (paper Sec. 4 and Table 1, made precise).

All criteria are computed from a recorded trajectory -- a ``TimeResponseData``
from :func:`~supercav_ctrl.simulate` on any engine, or a
mapping of arrays -- so both engines share one definition.  The depth error is
measured against the *command* (the step the operator asked for), not against
the shaped reference: reference shaping is part of the design and its lag is
paid for in the criteria, as in the paper.  ``tracking_iae`` measures against
the reference instead.

{METRIC_TABLE}

Disturbance attenuation (the paper asks for at least 70 % without defining
it): the reference is the *uncompensated* effect of the disturbance force F_d
on the vehicle, the depth a free body of mass M would drift in the window
T_w (default 1 s) after the force starts, F_d T_w^2 / (2 M); the controlled
effect is the largest depth deviation between the disturbed run and the same
loop without the disturbance over that window.  An attenuation of 100 % means the
depth does not move; 0 % means the vehicle drifts as if uncontrolled.  Like
``overshoot`` and ``steady_state_error`` it is a percentage.  The
measure needs the undisturbed run (``undisturbed=``) and a force disturbance.
"""

from __future__ import annotations

import numpy as np

from ..model.deprecation import renamed
from ..model.errors import InputError
from ..model.params import VehicleParams
from ..model.vehicle import check_variant, planing_velocity

__all__ = ["METRIC_KEYS", "METRIC_UNITS", "METRIC_DEFINITIONS", "METRIC_ROWS", "compute_metrics",
           "signals", "defined_on", "iae", "ise", "itae", "settling_time", "rise_time", "overshoot",
           "chattering_index", "disturbance_attenuation"]

#: Every criterion: key -> (unit, definition); the one list the tables, the CSV column
#: descriptions and ``docs/outputs.md`` are made from.
METRIC_DEFINITIONS = {
    "iae": ("m s", "integral of |z - z_cmd| over the run"),
    "ise": ("m^2 s", "integral of (z - z_cmd)^2"),
    "itae": ("m s^2", "integral of t |z - z_cmd|"),
    "tracking_iae": ("m s", "integral of |z - z_ref|"),
    "rise_time": ("s", "from 10 % to 90 % of the depth change (inf if never reached)"),
    "settling_time": ("s", "last time |z - z_cmd| > 2 % of |depth| (inf if still outside "
                           "at the end)"),
    "overshoot": ("%", "max(z - z_cmd)/depth, 0 if never beyond"),
    "steady_state_error": ("%", "max |z - z_cmd| over [t_ss, end], % of |depth| (t_ss = 4 s; "
                                "nan for a shorter run)"),
    "final_error": ("m", "|z - z_cmd| at the end"),
    "chattering": ("rad/s", "total variation of delta_e and delta_c over [t_ss, end] divided "
                            "by its length (nan for a shorter run)"),
    "time_saturated": ("s", "time with a commanded deflection at or beyond its limit"),
    "peak_planing_force": ("N", "max |F_p|"),
    "peak_immersion_speed": ("m/s", "max |w_c|, the transom's immersion speed"),
    "max_deflection": ("rad", "max |delta_e|, |delta_c| applied"),
    "disturbance_attenuation": ("%", "100 (1 - max |z - z_undisturbed| over [t_d, t_d + T_w] "
                                     "/ (F_d T_w^2 / (2 M))), nan without a disturbance force"),
}
METRIC_UNITS = {k: unit for k, (unit, _) in METRIC_DEFINITIONS.items()}
METRIC_KEYS = tuple(METRIC_UNITS)

#: The loop outputs :func:`compute_metrics` reads (what a study records per point).
METRIC_ROWS = ("z", "w", "theta", "q", "planing_force", "delta_e", "delta_c", "delta_e_cmd",
               "delta_c_cmd", "z_cmd", "z_ref")


if __doc__:  # the criteria listed from METRIC_DEFINITIONS: key [unit], then the definition
    _rows = (f"``{k}`` [{u}]\n    {meaning}" for k, (u, meaning) in METRIC_DEFINITIONS.items())
    __doc__ = __doc__.replace("{METRIC_TABLE}", "\n".join(_rows))


def signals(resp) -> dict:
    """Arrays by signal name (``time`` included) from a response or a mapping."""
    if isinstance(resp, dict):
        return {k: np.asarray(v, dtype=float) for k, v in resp.items()}
    outputs = dict(zip(resp.output_labels, resp.outputs, strict=True))
    return signals({"time": resp.time, **outputs})


def _grid_time(value: float) -> float:
    """A time read off the recorded grid, without the residue of the grid's arithmetic
    (``1.279``, not ``1.2790000000000001``): 12 significant digits, far finer than any
    grid step."""
    return float(f"{value:.12g}") if np.isfinite(value) else float(value)


def iae(t, e) -> float:
    """Integral of |e| dt (trapezoidal rule on the recorded grid)."""
    return float(np.trapezoid(np.abs(e), t))


def ise(t, e) -> float:
    """Integral of e^2 dt."""
    return float(np.trapezoid(np.square(e), t))


def itae(t, e) -> float:
    """Integral of t |e| dt."""
    return float(np.trapezoid(t * np.abs(e), t))


def settling_time(t, z, z_cmd, depth, band=0.02) -> float:
    """Last time the depth is outside +-band |depth| of the command (0 if never)."""
    outside = np.abs(z - z_cmd) > band * abs(depth)
    if not outside.any():
        return 0.0
    i = int(np.nonzero(outside)[0][-1])
    if i + 1 >= t.size:
        return float("inf")  # still outside at the end: not settled
    return _grid_time(t[i + 1])


def rise_time(t, z, depth, lo=0.1, hi=0.9) -> float:
    """Time from lo to hi of the depth change (first crossings); inf if never reached."""
    frac = z / depth
    above_lo = np.nonzero(frac >= lo)[0]
    above_hi = np.nonzero(frac >= hi)[0]
    if above_lo.size == 0 or above_hi.size == 0:
        return float("inf")
    return _grid_time(t[above_hi[0]] - t[above_lo[0]])


def overshoot(z, z_cmd_final, depth) -> float:
    """Largest excursion beyond the command, % of the depth change (>= 0)."""
    return max(0.0, float(np.max((z - z_cmd_final) * np.sign(depth))) / abs(depth) * 100.0)


def chattering_index(t, *deltas, start=0.0) -> float:
    """Total variation of the deflections over [start, end] per second [rad/s]."""
    m = t >= start
    if m.sum() < 2:
        return float("nan")
    tv = sum(float(np.sum(np.abs(np.diff(d[m])))) for d in deltas)
    return tv / float(t[m][-1] - t[m][0])


def disturbance_attenuation(t, z, z_undisturbed, force, start, mass, window=1.0) -> float:
    """Disturbance attenuation in percent: 100 (1 - largest depth deviation in the window
    / free-body drift F T_w^2/(2M)); NaN without a force or before it starts."""
    m = (t >= start) & (t <= start + window)
    if force == 0 or not m.any():  # no force, or the run ends before it starts
        return float("nan")
    deviation = float(np.max(np.abs(z[m] - z_undisturbed[m])))
    drift = abs(force) * window**2 / (2.0 * mass)
    return 100.0 * (1.0 - deviation / drift)


def defined_on(metric: str, scenario, steady_start: float = 4.0) -> bool:
    """Whether ``metric`` is defined on a run of ``scenario``, whatever the run does: the
    disturbance attenuation needs a disturbance force that starts before the end, the
    steady-state error and the chattering a run longer than ``steady_start`` [s]."""
    if metric == "disturbance_attenuation":
        return scenario.dist_force != 0 and scenario.dist_start < scenario.duration
    if metric in ("steady_state_error", "chattering"):
        return scenario.duration > steady_start
    return True


@renamed(params="vehicle", limits="delta_max")
def compute_metrics(resp, *, undisturbed=None, scenario=None, vehicle: VehicleParams | None = None,
                    variant: str | None = None, steady_start: float = 4.0,
                    attenuation_window: float = 1.0, delta_max=None) -> dict:
    """Every criterion of the module table, as a dict keyed by :data:`METRIC_KEYS`.

    Parameters
    ----------
    resp : TimeResponseData or mapping of arrays
        Needs ``time, z, w, q, z_cmd, z_ref, delta_e, delta_c, planing_force``;
        ``delta_e_cmd, delta_c_cmd`` for ``time_saturated``.
    undisturbed : same, optional
        The same loop without the disturbance (for ``disturbance_attenuation``).
    scenario : Scenario, optional
        Default ``resp.scenario``.
    params, variant : VehicleParams and model variant of the vehicle flown
        Default ``resp.vehicle_params`` and ``resp.variant`` (a response from
        :func:`~supercav_ctrl.simulate` carries both); required for a mapping.
    steady_start : float
        Start of the steady-state window t_ss [s] (default 4 s: after the
        default manoeuvres have settled, before the large payload changes at
        5 and 7 s of the mass-change scenario).
    delta_max : ActuatorLimits or pair, optional
        For ``time_saturated`` (default ``resp.numerics['actuator_delta_max']``).
    """
    sig = signals(resp)
    scenario = scenario if scenario is not None else getattr(resp, "scenario", None)
    vehicle = vehicle if vehicle is not None else getattr(resp, "vehicle_params", None)
    variant = check_variant(variant or getattr(resp, "variant", None) or "dk")
    if not isinstance(vehicle, VehicleParams):
        raise TypeError("compute_metrics: give vehicle=VehicleParams of the vehicle flown (a "
                        "response from supercav_ctrl.simulate carries its own)")
    t, z = sig["time"], sig["z"]
    z_cmd = sig["z_cmd"]
    depth = scenario.reference.depth if scenario is not None else float(z_cmd[-1])
    e = z - z_cmd
    out = {
        "iae": iae(t, e),
        "ise": ise(t, e),
        "itae": itae(t, e),
        "tracking_iae": iae(t, z - sig["z_ref"]),
        "rise_time": rise_time(t, z, depth),
        "settling_time": settling_time(t, z, z_cmd, depth),
        "overshoot": overshoot(z, depth, depth),
    }
    m = t >= steady_start
    out["steady_state_error"] = float(np.max(np.abs(e[m]))) / abs(depth) * 100.0 \
        if m.any() else float("nan")
    out["final_error"] = float(abs(e[-1]))
    out["chattering"] = chattering_index(t, sig["delta_e"], sig["delta_c"], start=steady_start)
    if delta_max is None and hasattr(resp, "numerics"):
        delta_max = resp.numerics.get("actuator_delta_max")
    out["time_saturated"] = float("nan")
    if delta_max is not None and "delta_e_cmd" in sig:
        lim = delta_max.as_tuple() if hasattr(delta_max, "as_tuple") else tuple(delta_max)
        at_limit = (np.abs(sig["delta_e_cmd"]) >= lim[0] * (1 - 1e-9)) | \
                   (np.abs(sig["delta_c_cmd"]) >= lim[1] * (1 - 1e-9))
        dt = np.diff(t, append=t[-1])
        out["time_saturated"] = _grid_time(np.sum(dt[at_limit]))
    out["peak_planing_force"] = float(np.max(np.abs(sig["planing_force"])))
    w_c = planing_velocity(sig["w"], sig["q"], vehicle.coefficients, variant)
    out["peak_immersion_speed"] = float(np.max(np.abs(w_c)))
    out["max_deflection"] = float(max(np.max(np.abs(sig["delta_e"])),
                                      np.max(np.abs(sig["delta_c"]))))
    out["disturbance_attenuation"] = float("nan")
    if undisturbed is not None and scenario is not None and scenario.dist_force != 0:
        und = signals(undisturbed)
        if und["time"].shape != t.shape or not np.allclose(und["time"], t):
            raise InputError("undisturbed response must be recorded on the same time grid")
        mass = vehicle.mass + scenario.initial_mass_change
        out["disturbance_attenuation"] = disturbance_attenuation(
            t, z, und["z"], scenario.dist_force, scenario.dist_start, mass,
            attenuation_window)
    return out  # built in the order of METRIC_KEYS

