"""The files of ``supercav-ctrl fractional``: ``accuracy.csv``, ``bode.png`` and
``metadata.json`` of Oustaloup filters against s^alpha, and the summary it prints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..runs.columns import table
from ..runs.files import markdown_table, metadata, write_json
from .analysis_plots import plot_bode_vs_ideal
from .study_figures import file_figure

__all__ = ["ACCURACY", "summary_table", "write_accuracy"]


@table("fractional", "accuracy.csv", "one order x method x N")
class ACCURACY:
    """:func:`~supercav_ctrl.fractional.oustaloup_accuracy` of each filter."""

    alpha: float
    """[-] fractional order of s^alpha"""
    method: str
    """[text] Oustaloup recursion: oustaloup (classical) or refined"""
    N: int
    wb: float
    wh: float
    b: float | None
    """[-] refined method's parameter b (nan for the classical method; the column is left
    out when no row is refined)"""
    d: float | None
    """[-] refined method's parameter d (as b)"""
    form: str
    """[text] state-space realization of the filter (modal, zpk, ...)"""
    n_states: int
    """[-] states of the StateSpace block"""
    signal_lo: float | None
    """[rad/s] lower edge of --signal-band (this, signal_hi and the two signal errors only
    with --signal-band)"""
    signal_hi: float | None
    """[rad/s] upper edge of --signal-band"""
    max_mag_err_db_inner: float
    """[dB] largest |magnitude error| against (j omega)^alpha over the inner band
    [10 wb, wh/10] (nan if empty)"""
    max_phase_err_deg_inner: float
    """[deg] largest |phase error| over the inner band"""
    max_mag_err_db_centre: float
    """[dB] largest |magnitude error| over the centre two decades [wc/10, 10 wc],
    wc = sqrt(wb wh)"""
    max_phase_err_deg_centre: float
    """[deg] largest |phase error| over the centre two decades"""
    max_mag_err_db_signal: float | None
    """[dB] largest |magnitude error| over --signal-band"""
    max_phase_err_deg_signal: float | None
    """[deg] largest |phase error| over --signal-band"""
    centre_mag_err_db: float
    """[dB] magnitude error at wc (ideal 0)"""
    centre_slope_db_per_decade: float
    """[dB/decade] magnitude slope at wc (ideal 20 alpha)"""
    centre_phase_deg: float
    """[deg] phase at wc (ideal 90 alpha)"""
    window_t0: float
    """[s] start of the time window of the step and ramp checks"""
    window_t1: float
    """[s] end of the time window of the step and ramp checks"""
    step_rel_err: float
    """[-] largest relative error of the step response against t^-alpha / Gamma(1 - alpha)
    over the window"""
    ramp_rel_err: float
    """[-] largest relative error of the ramp response against t^(1-alpha) / Gamma(2 - alpha)
    over the window"""
    realization_rel_err: float
    """[-] max |G_ss - G_zpk| / |G_zpk| over [wb, wh]: StateSpace block against the zpk
    product"""
    hf_gain: float
    """[-] |G(j inf)| of the filter"""
    dc_gain: float
    """[-] |G(0)| of the filter"""
    slowest_pole: float
    """[rad/s] smallest pole magnitude"""
    fastest_pole: float
    """[rad/s] largest pole magnitude"""


#: Columns of the printed summary (a Markdown table): column, title, format; the largest
#: errors over each band are titled by the band and the unit (the column's), the signal
#: band's after the inner band's, shown when the rows have them.
SUMMARY = (
    ("alpha", "alpha", "{:g}"),
    ("method", "method", "{}"),
    ("N", "N", "{}"),
    ("n_states", "states", "{}"),
    *((f"max_{q}_err_{unit.lower()}_{band}", f"{band} {unit}", "{:.2g}")
      for band in ("centre", "inner", "signal") for q, unit in (("mag", "dB"), ("phase", "deg"))),
    ("step_rel_err", "step rel", "{:.2g}"),
    ("ramp_rel_err", "ramp rel", "{:.2g}"),
    ("realization_rel_err", "ss vs zpk", "{:.1e}"),
    ("hf_gain", "HF gain", "{:.4g}"),
    ("slowest_pole", "slowest pole", "{:.2g}"),
    ("fastest_pole", "fastest pole", "{:.3g}"),
)


def summary_table(rows: list[dict]) -> str:
    """Markdown table of the main accuracy columns (what ``docs/fractional.md`` quotes)."""
    cols = [c for c in SUMMARY if any(c[0] in r for r in rows)]
    # a nan cell is "nan" in every format
    return markdown_table([title for _, title, _ in cols],
                          [[fmt.format(row[key]) for key, _, fmt in cols] for row in rows])


def write_figure(path, filters: dict, band) -> None:
    """Bode panels (one column per alpha) of every filter against the ideal.

    ``filters``: ``{alpha: [(method, N, system), ...]}``; ``band``: ``(wb, wh)`` [rad/s].
    """
    wb, wh = band
    omega = np.logspace(math.log10(wb) - 2, math.log10(wh) + 2,
                        int(20 * (math.log10(wh / wb) + 4)) + 1)
    fig, axes = file_figure((5.5 * len(filters), 10), 4, len(filters), sharex=True, squeeze=False)
    for col, (alpha, systems) in enumerate(filters.items()):
        ax = axes[:, col]
        for i, (method, N, sys) in enumerate(systems):
            last = i == len(systems) - 1  # mark the band (and zoom) once, at the end
            plot_bode_vs_ideal(sys, alpha, omega, axes=ax, label=f"{method}, N={N}",
                               ideal=(i == 0), band=(wb, wh) if last else (),
                               color=f"C{i}", lw=1.2)
        ax[0].set_title(f"alpha = {alpha:g}, band [{wb:g}, {wh:g}] rad/s")
        ax[0].legend(fontsize="small")
    fig.savefig(path, dpi=120)


def write_accuracy(out, rows: list[dict], filters: dict, *, inputs: dict,
                   command_line: str | None = None) -> list[str]:
    """Write ``accuracy.csv`` (``rows``: one :func:`~supercav_ctrl.fractional.oustaloup_accuracy`
    per filter), ``bode.png`` (``filters`` as for :func:`write_figure`) and ``metadata.json``
    (``inputs``: what the command was given) to ``out``; returns their names."""
    out = Path(out)
    files = {ACCURACY.name: ACCURACY.write(out, rows)}
    write_figure(out / "bode.png", filters, inputs["band"])
    outputs = [*files, "bode.png", "metadata.json"]
    write_json(out / "metadata.json", metadata(
        command="fractional", command_line=command_line, inputs=inputs,
        numerics={
            "inner_band": "[10 wb, wh/10]",
            "centre_band": "[wc/10, 10 wc], wc = sqrt(wb wh)",
            "default_window": "[0.1/wc, 1/wc] s",
            "frequency_response": "exact zpk product vs. control.StateSpace evaluated at j w",
        },
        outputs=outputs, files=files))
    return outputs
