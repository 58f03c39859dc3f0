"""``supercav-ctrl fractional``: Bode figure and accuracy table of Oustaloup filters.

Writes ``DIR/bode.png`` (magnitude, phase and their errors against the ideal
(j omega)^alpha), ``DIR/accuracy.csv`` (one row per alpha, method and order: the
columns of :func:`supercav_ctrl.fractional.oustaloup_accuracy`, declared in
:mod:`supercav_ctrl.report.fractional`) and ``DIR/metadata.json`` (inputs, versions,
git revision, the command line).
"""

from __future__ import annotations

from ..fractional import (
    FORMS,
    METHODS,
    OustaloupSettings,
    oustaloup,
    oustaloup_accuracy,
)
from ..fractional.oustaloup import BAND_LIMITS, MAX_BAND_RATIO, MAX_ORDER
from ..report.fractional import summary_table, write_accuracy
from .common import add_out_option, checked, integer, number, prepare_out
from .main import UsageError


def register(sub) -> None:
    p = sub.add_parser(
        "fractional",
        help="Bode figure and accuracy table of Oustaloup approximations of s^alpha",
        description="Build Oustaloup (or refined Oustaloup) filters approximating s^alpha "
        "on [WB, WH] rad/s, compare them with the ideal (j omega)^alpha and with the exact "
        "zero-pole-gain product, and write DIR/bode.png, DIR/accuracy.csv and "
        "DIR/metadata.json.  Several orders, methods and alphas give one row each.",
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
    p.add_argument("--signal-band", type=number(0.0, open_lo=True), nargs=2, metavar=("LO", "HI"),
                   help="extra band [rad/s] to report errors over (e.g. the signals' bandwidth)")
    p.add_argument("--window", type=number(0.0, open_lo=True), nargs=2, metavar=("T0", "T1"),
                   help="time window [s] of the step/ramp checks; if omitted, "
                   "[0.1, 1]/sqrt(WB WH)")
    p.add_argument("--points-per-decade", type=integer(10, 10_000), default=200, metavar="P",
                   help="density of the frequency and time grids")
    add_out_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    wb, wh = args.band
    checked(f"--band {wb:g} {wh:g}", OustaloupSettings, wb=wb, wh=wh)
    for a in args.alpha:
        if not -1 < a < 1:
            raise UsageError(f"--alpha {a:g} is invalid: the order alpha must be in (-1, 1)")
    for flag, pair, unit in (("--signal-band", args.signal_band, "rad/s"),
                             ("--window", args.window, "s")):
        if pair is not None and not pair[0] < pair[1]:
            raise UsageError(f"{flag} {pair[0]:g} {pair[1]:g}: {flag[2:].replace('-', '_')} is "
                             f"invalid: need 0 < LO < HI [{unit}]")
    shape = dict(b=args.b, d=args.d, form=args.form)
    # Every filter first (its settings checked before any output), then its accuracy; nothing
    # is written before everything is measured (bad input: no partial output).
    filters = {a: [(m, N, oustaloup(a, wb, wh, N, method=m, **shape))
                   for m in args.method for N in args.order] for a in args.alpha}
    out = prepare_out(args.out)
    rows = [oustaloup_accuracy(a, wb, wh, N, method=m, **shape, signal_band=args.signal_band,
                               window=args.window, points_per_decade=args.points_per_decade,
                               sys=sys)
            for a in args.alpha for m, N, sys in filters[a]]

    inputs = {k: getattr(args, k) for k in ("alpha", "band", "order", "method", "form", "b",
                                            "d", "signal_band", "window", "points_per_decade")}
    outputs = write_accuracy(out, rows, filters, inputs=inputs, command_line=args.command_line)
    if not args.quiet:
        print(summary_table(rows))
        print("\nwrote " + ", ".join(str(out / name) for name in outputs))
    return 0
