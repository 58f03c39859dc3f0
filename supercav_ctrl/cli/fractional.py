"""``supercav-ctrl fractional``: Bode figure and accuracy table of Oustaloup filters.

Writes ``DIR/bode.png`` (magnitude, phase and their errors against the ideal
(j omega)^alpha), ``DIR/accuracy.csv`` (one row per alpha, method and order;
columns documented in :func:`supercav_ctrl.fractional.oustaloup_accuracy`) and
``DIR/metadata.json`` (inputs, versions, git revision).
"""

from __future__ import annotations

import datetime
import math
import shlex
from pathlib import Path

import numpy as np

from ..fractional import (
    FORMS,
    METHODS,
    OustaloupSettings,
    oustaloup,
    oustaloup_accuracy,
)
from ..fractional.oustaloup import BAND_LIMITS, MAX_BAND_RATIO, MAX_ORDER
from ..model.errors import InputError
from ..report.analysis_plots import plot_bode_vs_ideal
from ..runs.columns import file_entry
from ..runs.files import OPTIONAL_COLUMNS, metadata, write_json, write_rows
from .common import integer, number, prepare_out
from .main import HelpFormatter, UsageError, add_common

#: Columns of the summary printed on stdout (a Markdown table).
SUMMARY = (
    ("alpha", "alpha", "{:g}"),
    ("method", "method", "{}"),
    ("N", "N", "{}"),
    ("n_states", "states", "{}"),
    ("max_mag_err_db_centre", "centre dB", "{:.2g}"),
    ("max_phase_err_deg_centre", "centre deg", "{:.2g}"),
    ("max_mag_err_db_inner", "inner dB", "{:.2g}"),
    ("max_phase_err_deg_inner", "inner deg", "{:.2g}"),
    ("step_rel_err", "step rel", "{:.2g}"),
    ("ramp_rel_err", "ramp rel", "{:.2g}"),
    ("realization_rel_err", "ss vs zpk", "{:.1e}"),
    ("hf_gain", "HF gain", "{:.4g}"),
    ("slowest_pole", "slowest pole", "{:.2g}"),
    ("fastest_pole", "fastest pole", "{:.3g}"),
)
#: Extra summary columns when ``--signal-band`` is given.
SUMMARY_SIGNAL = (
    ("max_mag_err_db_signal", "signal dB", "{:.2g}"),
    ("max_phase_err_deg_signal", "signal deg", "{:.2g}"),
)


def register(sub) -> None:
    p = sub.add_parser(
        "fractional",
        help="Bode figure and accuracy table of Oustaloup approximations of s^alpha",
        description="Build Oustaloup (or refined Oustaloup) filters approximating s^alpha "
        "on [WB, WH] rad/s, compare them with the ideal (j omega)^alpha and with the exact "
        "zero-pole-gain product, and write DIR/bode.png, DIR/accuracy.csv and "
        "DIR/metadata.json.  Several orders, methods and alphas give one row each.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--alpha", type=float, nargs="+", required=True, metavar="A",
                   help="fractional order(s), -1 < A < 1 (negative: fractional integral)")
    p.add_argument("--band", type=number(), nargs=2, default=[1e-3, 1e3], metavar=("WB", "WH"),
                   help=f"approximation band [rad/s], {BAND_LIMITS[0]:g} <= WB < WH <= "
                   f"{BAND_LIMITS[1]:g}, at most {MAX_BAND_RATIO:.0e} wide")
    p.add_argument("--order", type=integer(1, MAX_ORDER), nargs="+", default=[5], metavar="N",
                   help=f"order(s) N, 1 ... {MAX_ORDER}: 2N+1 zeros and poles")
    p.add_argument("--method", nargs="+", default=["oustaloup"], choices=METHODS, metavar="M",
                   help=f"approximation method(s): {', '.join(METHODS)}")
    p.add_argument("--form", default="cascade", choices=FORMS,
                   help="state-space realization")
    p.add_argument("--b", type=float, default=10.0, help="refined filter constant b [-]")
    p.add_argument("--d", type=float, default=9.0, help="refined filter constant d [-]")
    p.add_argument("--signal-band", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="extra band [rad/s] to report errors over (e.g. the signals' bandwidth)")
    p.add_argument("--window", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                   help="time window [s] of the step/ramp checks; if omitted, "
                   "[0.1, 1]/sqrt(WB WH)")
    p.add_argument("--points-per-decade", type=integer(10, 10_000), default=200, metavar="P",
                   help="density of the frequency and time grids")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_common(p)
    p.set_defaults(func=run)


def summary_table(rows: list[dict]) -> str:
    """Markdown table of the main accuracy columns (what ``docs/fractional.md`` quotes)."""
    cols = SUMMARY
    if rows and "max_mag_err_db_signal" in rows[0]:
        cols = SUMMARY[:8] + SUMMARY_SIGNAL + SUMMARY[8:]
    head = "| " + " | ".join(title for _, title, _ in cols) + " |"
    rule = "|" + "|".join("---" for _ in cols) + "|"
    lines = [head, rule]
    for row in rows:
        cells = []
        for key, _, fmt in cols:
            value = row[key]
            cells.append("nan" if isinstance(value, float) and math.isnan(value)
                         else fmt.format(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def command_line(args) -> str:
    """The command that reproduces this run (recorded in ``metadata.json``)."""
    parts = ["supercav-ctrl", "fractional", "--alpha", *map(repr, args.alpha),
             "--band", *map(repr, args.band), "--order", *map(str, args.order),
             "--method", *args.method, "--form", args.form]
    if "refined" in args.method:
        parts += ["--b", repr(args.b), "--d", repr(args.d)]
    if args.signal_band is not None:
        parts += ["--signal-band", *map(repr, args.signal_band)]
    if args.window is not None:
        parts += ["--window", *map(repr, args.window)]
    parts += ["--points-per-decade", str(args.points_per_decade), "--out", str(args.out)]
    return shlex.join(parts)


def write_figure(path: Path, args, filters) -> None:
    """Bode panels (columns: alphas) of every filter against the ideal."""
    from matplotlib.figure import Figure  # no pyplot: no display, Agg canvas on save

    ncol = len(args.alpha)
    wb, wh = args.band
    omega = np.logspace(math.log10(wb) - 2, math.log10(wh) + 2,
                        int(20 * (math.log10(wh / wb) + 4)) + 1)
    fig = Figure(figsize=(5.5 * ncol, 10), layout="constrained")
    axes = fig.subplots(4, ncol, sharex=True, squeeze=False)
    for col, alpha in enumerate(args.alpha):
        ax = axes[:, col]
        for i, (method, N, sys) in enumerate(filters[alpha]):
            last = i == len(filters[alpha]) - 1  # mark the band (and zoom) once, at the end
            plot_bode_vs_ideal(sys, alpha, omega, axes=ax, label=f"{method}, N={N}",
                               ideal=(i == 0), band=(wb, wh) if last else (),
                               color=f"C{i}", lw=1.2)
        ax[0].set_title(f"alpha = {alpha:g}, band [{args.band[0]:g}, {args.band[1]:g}] rad/s")
        ax[0].legend(fontsize="small")
    fig.savefig(path, dpi=120)


def run(args) -> int:
    wb, wh = args.band
    try:
        OustaloupSettings(wb=wb, wh=wh)
    except InputError as exc:
        raise UsageError(f"--band {wb:g} {wh:g}: {exc}") from None
    for method in args.method:  # every filter's settings, before any work
        for N in args.order:
            OustaloupSettings(wb=wb, wh=wh, N=N, method=method, b=args.b, d=args.d,
                              form=args.form)
    for a in args.alpha:
        if not -1 < a < 1:
            raise UsageError(f"--alpha {a:g} is invalid: the order alpha must be in (-1, 1)")
    for flag, pair, unit in (("--signal-band", args.signal_band, "rad/s"),
                             ("--window", args.window, "s")):
        if pair is not None and not (math.isfinite(pair[0]) and math.isfinite(pair[1])
                                     and 0 < pair[0] < pair[1]):
            name = flag[2:].replace("-", "_")
            raise UsageError(f"{flag} {pair[0]:g} {pair[1]:g}: {name} is invalid: need "
                             f"0 < LO < HI [{unit}]")
    out = prepare_out(args.out)
    # Build and measure everything before writing anything (bad input: no partial output).
    rows, filters = [], {}
    for alpha in args.alpha:
        filters[alpha] = []
        for method in args.method:
            for N in args.order:
                rows.append(oustaloup_accuracy(
                    alpha, wb, wh, N, method=method, b=args.b, d=args.d, form=args.form,
                    signal_band=args.signal_band, window=args.window,
                    points_per_decade=args.points_per_decade))
                filters[alpha].append((method, N, oustaloup(
                    alpha, wb, wh, N, method=method, b=args.b, d=args.d, form=args.form)))

    # b and d belong to the refined method: nan on the classical rows, left out if none
    rows = [{**r, **{k: math.nan for k in ("b", "d") if r.get(k) is None}} for r in rows]
    columns = write_rows(out / "accuracy.csv", rows, list(rows[0]),
                         optional=("b", "d", *OPTIONAL_COLUMNS))
    write_figure(out / "bode.png", args, filters)
    write_json(out / "metadata.json", metadata(
        command="fractional", command_line=command_line(args),
        inputs={
            "alpha": args.alpha, "band": [wb, wh], "order": args.order, "method": args.method,
            "form": args.form, "b": args.b, "d": args.d, "signal_band": args.signal_band,
            "window": args.window, "points_per_decade": args.points_per_decade,
        },
        numerics={
            "inner_band": "[10 wb, wh/10]",
            "centre_band": "[wc/10, 10 wc], wc = sqrt(wb wh)",
            "default_window": "[0.1/wc, 1/wc] s",
            "frequency_response": "exact zpk product vs. control.StateSpace evaluated at j w",
        },
        outputs=["accuracy.csv", "bode.png", "metadata.json"],
        created_utc=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        files={"accuracy.csv": file_entry("fractional", "accuracy.csv", columns)}))
    if not args.quiet:
        print(summary_table(rows))
        print(f"\nwrote {out / 'bode.png'}, {out / 'accuracy.csv'}, {out / 'metadata.json'}")
    return 0
