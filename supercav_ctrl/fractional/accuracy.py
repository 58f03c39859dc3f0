"""How close an Oustaloup filter is to s^alpha: the accuracy measures of ``supercav-ctrl
fractional``, the filter error of a sampled (held) filter, and the numbers of the figure
against the ideal operator (drawn by
:func:`supercav_ctrl.report.analysis_plots.plot_bode_vs_ideal`).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from ..model.errors import InputError
from .oustaloup import (
    CONTROLLER_OUSTALOUP,
    _real,
    _residues,
    oustaloup,
    zpk_frequency_response,
)

__all__ = ["oustaloup_accuracy", "sampled_filter_error", "ideal_comparison"]


def _siso_response(sys, omega) -> np.ndarray:
    if isinstance(sys, tuple):
        return zpk_frequency_response(*sys, omega)
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise InputError(
            f"sys has {sys.ninputs} inputs and {sys.noutputs} outputs; a SISO filter is needed"
        )
    return np.asarray(sys(1j * np.asarray(omega, dtype=float)), dtype=complex).reshape(-1)


def _errors(G, alpha, omega):
    ratio = G / (1j * omega) ** alpha
    return 20.0 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


def _logspace(lo, hi, per_decade):
    n = max(int(math.ceil(per_decade * math.log10(hi / lo))) + 1, 2)
    return np.logspace(math.log10(lo), math.log10(hi), n)


def _step_ramp(zeros, poles, gain, t):
    """Exact responses of the rational filter to 1 and to t (t >= 0), from its modal form."""
    r, D = _residues(zeros, poles, gain)
    p = poles
    x = p[np.newaxis, :] * t[:, np.newaxis]
    step = D + np.sum(r * np.expm1(x) / p, axis=1)
    ramp = D * t + np.sum(r * (np.expm1(x) - x) / p**2, axis=1)
    return step, ramp


def sampled_filter_error(alpha: float, sample_time: float, settings=None, *,
                         band=(0.1, 10.0), method: str = "zoh", points: int = 400) -> dict:
    """How far the discrete filter of order ``alpha`` at ``sample_time`` [s] is from the
    continuous one (the exact zpk product), over ``band`` [rad/s] (clipped at pi/Ts).

    ``method`` is ``ct.sample_system``'s (``"zoh"``: what
    :func:`~supercav_ctrl.discretize` does to a filter; ``"bilinear"``: Tustin), applied to
    the whole filter, its direct term included; ``settings`` default
    :data:`CONTROLLER_OUSTALOUP`.  Returns the largest relative error
    ``|G_d(e^{jw Ts}) / G(jw) - 1|``, magnitude error [dB] and phase error [deg], and the band
    used.

    Notes
    -----
    A zero-order hold delays the filter's dynamics by about half a sample but not its
    direct term D; where |G(jw)| << |D| -- the low frequencies of a differentiator -- the
    two nearly cancel, and the held filter is about G(s) + (D Ts / 2) s: for D^0.95 on
    [1e-3, 1e3] (D = 708) 36-46 % off over [0.1, 10] rad/s at 1 ms (``docs/export.md``).
    """
    settings = settings if settings is not None else CONTROLLER_OUSTALOUP
    Ts = float(sample_time)
    lo, hi = float(band[0]), min(float(band[1]), math.pi / Ts)
    w = np.logspace(math.log10(lo), math.log10(hi), int(points))
    exact = zpk_frequency_response(*settings.zpk(alpha), w)
    d = ct.sample_system(settings.filter(alpha), Ts, method=method)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (d.A, d.B, d.C, d.D))
    eye = np.eye(A.shape[0])
    held = np.array([(C @ np.linalg.solve(np.exp(1j * wi * Ts) * eye - A, B) + D)[0, 0]
                     for wi in w]) if A.size else np.full(w.shape, D[0, 0], dtype=complex)
    ratio = held / exact
    return {"alpha": float(alpha), "sample_time": Ts, "method": method, "band": (lo, hi),
            "relative": float(np.max(np.abs(ratio - 1))),
            "dB": float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
            "deg": float(np.max(np.abs(np.degrees(np.angle(ratio)))))}


def oustaloup_accuracy(
    alpha: float,
    wb: float = 1e-3,
    wh: float = 1e3,
    N: int = 5,
    *,
    method: str = "oustaloup",
    b: float = 10.0,
    d: float = 9.0,
    form: str = "cascade",
    signal_band: tuple[float, float] | None = None,
    window: tuple[float, float] | None = None,
    points_per_decade: int = 200,
    sys=None,
) -> dict:
    """Accuracy of a filter against the ideal operator, in frequency and in time.

    Parameters
    ----------
    alpha, wb, wh, N, method, b, d, form
        As in :func:`oustaloup_zpk` and :func:`oustaloup`.
    signal_band : (lo, hi), optional
        An extra frequency band [rad/s] to report errors over (for example the
        bandwidth of the signals the operator acts on).
    window : (t0, t1), optional
        Time window [s] of the step and ramp checks, 0 < t0 < t1; default
        [0.1 / wc, 1 / wc] with wc = sqrt(wb wh) (= [0.1, 1] s for the default
        band).
    points_per_decade : int
        Density of the logarithmic frequency and time grids.
    sys : control.StateSpace, optional
        The filter :func:`oustaloup` builds from these arguments, already built (not
        built again).

    Returns
    -------
    dict
        One row of ``accuracy.csv``:

        * ``max_mag_err_db_inner``, ``max_phase_err_deg_inner``: largest
          |magnitude error| [dB] and |phase error| [deg] against (j omega)^alpha
          over the inner band [10 wb, wh / 10] (NaN if empty);
        * ``..._centre``: the same over the centre two decades [wc / 10, 10 wc]
          (= [0.1, 10] rad/s for the default band);
        * ``signal_lo``, ``signal_hi``, ``..._signal``: the same over
          ``signal_band`` (only if given);
        * ``centre_mag_err_db``, ``centre_slope_db_per_decade``,
          ``centre_phase_deg``: at wc (ideal: 0, 20 alpha, 90 alpha);
        * ``window_t0``, ``window_t1``, ``step_rel_err``, ``ramp_rel_err``:
          largest relative error of the filter's exact responses to 1 and to t
          against t^-alpha / Gamma(1 - alpha) and t^(1-alpha) / Gamma(2 - alpha)
          over the window;
        * ``realization_rel_err``: max |G_ss - G_zpk| / |G_zpk| over [wb, wh]
          between the StateSpace block (``sys(1j w)``) and the zpk product;
        * ``n_states``, ``hf_gain`` (|G(j inf)|), ``dc_gain`` (|G(0)|),
          ``slowest_pole``, ``fastest_pole`` [rad/s].
    """
    from scipy.special import gamma

    if sys is None:
        sys = oustaloup(alpha, wb, wh, N, method=method, b=b, d=d, form=form)
    zeros, poles, gain = sys.zpk  # what built the block
    wc = math.sqrt(wb * wh)
    refined = method == "refined"
    row = dict(alpha=float(alpha), method=method, N=int(N), wb=float(wb), wh=float(wh),
               b=float(b) if refined else "", d=float(d) if refined else "", form=form,
               n_states=int(sys.nstates))
    bands = [("inner", 10.0 * wb, wh / 10.0), ("centre", wc / 10.0, wc * 10.0)]
    if signal_band is not None:
        lo = _real("signal_band lo", signal_band[0], 0, open_low=True, unit="rad/s")
        hi = _real("signal_band hi", signal_band[1], lo, open_low=True, unit="rad/s")
        row["signal_lo"], row["signal_hi"] = lo, hi
        bands.append(("signal", lo, hi))
    for tag, lo, hi in bands:  # an empty band (lo >= hi): NaN
        om = _logspace(lo, hi, points_per_decade) if lo < hi else np.zeros(0)
        errs = _errors(zpk_frequency_response(zeros, poles, gain, om), alpha, om)
        for key, err in zip(("max_mag_err_db", "max_phase_err_deg"), errs, strict=True):
            row[f"{key}_{tag}"] = float(np.max(np.abs(err))) if err.size else math.nan
    Gc = zpk_frequency_response(zeros, poles, gain, np.array([wc]))[0]
    s = 1j * wc
    slope = np.sum(s / (s - zeros)) - np.sum(s / (s - poles))  # d ln G / d ln s
    row["centre_mag_err_db"] = float(20.0 * np.log10(abs(Gc) / wc**alpha))
    row["centre_slope_db_per_decade"] = float(20.0 * slope.real)
    row["centre_phase_deg"] = float(np.degrees(np.angle(Gc)))

    t0, t1 = (0.1 / wc, 1.0 / wc) if window is None else window
    t0 = _real("window t0", t0, 0, open_low=True, unit="s")
    t1 = _real("window t1", t1, t0, open_low=True, unit="s")
    t = _logspace(t0, t1, points_per_decade)
    step, ramp = _step_ramp(zeros, poles, gain, t)
    row["window_t0"], row["window_t1"] = t0, t1
    row["step_rel_err"] = float(np.max(np.abs(step * gamma(1.0 - alpha) * t**alpha - 1.0)))
    row["ramp_rel_err"] = float(np.max(np.abs(ramp * gamma(2.0 - alpha) * t**(alpha - 1.0)
                                              - 1.0)))

    om = _logspace(wb, wh, points_per_decade)
    exact = zpk_frequency_response(zeros, poles, gain, om)
    row["realization_rel_err"] = float(np.max(np.abs(_siso_response(sys, om) - exact)
                                              / np.abs(exact)))
    row["hf_gain"] = float(abs(sys.D[0, 0]))
    row["dc_gain"] = float(abs(zpk_frequency_response(zeros, poles, gain, np.array([0.0]))[0]))
    row["slowest_pole"] = float(np.min(np.abs(poles))) if poles.size else math.nan
    row["fastest_pole"] = float(np.max(np.abs(poles))) if poles.size else math.nan
    return row


# ----------------------------------------------------------------------------- against the ideal
def ideal_comparison(sys, alpha: float, omega=None, *, band=None) -> dict:
    """The frequency response of a filter beside the ideal (j omega)^alpha.

    What :func:`~supercav_ctrl.report.analysis_plots.plot_bode_vs_ideal` draws.

    Parameters
    ----------
    sys : control.LTI or (zeros, poles, gain)
        SISO filter (for example from :func:`oustaloup`) or its zpk triple.
    alpha : float
        Order of the ideal operator.
    omega : array_like, optional
        Frequencies [rad/s]; default: two decades beyond ``band`` (100 points
        a decade), else 1e-4..1e4.
    band : (wb, wh) or (), optional
        The filter's band [rad/s] (default: ``sys.oustaloup_settings``'s);
        ``()``: none.

    Returns
    -------
    dict
        ``omega`` [rad/s], ``response`` (complex G(j omega)),
        ``magnitude_error`` [dB] and ``phase_error`` [deg] of G / (j omega)^alpha,
        ``band`` (a pair, or None).
    """
    settings = getattr(sys, "oustaloup_settings", None)
    if band is None and settings is not None:
        band = (settings.wb, settings.wh)
    band = tuple(band) if band else None
    if omega is None:
        lo, hi = (band[0] / 100.0, band[1] * 100.0) if band else (1e-4, 1e4)
        omega = _logspace(lo, hi, 100)
    omega = np.asarray(omega, dtype=float)
    G = _siso_response(sys, omega)
    mag_err, ph_err = _errors(G, alpha, omega)
    return {"omega": omega, "response": G, "magnitude_error": mag_err, "phase_error": ph_err,
            "band": band}

