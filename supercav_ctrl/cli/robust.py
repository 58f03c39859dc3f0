"""``supercav-ctrl robust``: a controller over an uncertain vehicle -- probabilities, worst case.

Draws ``--samples`` points of the ``--uncertain`` box (seeded scrambled Sobol or
Latin hypercube), flies the controller at each on the compiled casadi engine,
and writes ``DIR/samples.csv`` (the drawn values, every metric, pass/fail per
requirement, status), ``DIR/summary.json`` (per requirement of the paper: the
probability of meeting it with a 95 % interval and n; the worst case of
``--worst``, re-verified with python-control), ``DIR/metadata.json`` and
figures.  See :func:`supercav_ctrl.robust`.
"""

from __future__ import annotations

from .common import (
    add_batch_options,
    add_settings_option,
    add_study_options,
    batch_from,
    integer,
    study_from,
)


def register(sub) -> None:
    from ..runs.metrics import METRIC_KEYS
    from ..studies.robust import MAX_SAMPLES
    from ..studies.uncertainty import INTERVALS, NORMAL_TRUNCATION, SAMPLERS

    p = sub.add_parser(
        "robust",
        help="probability of meeting each requirement and the worst case over an uncertain "
        "vehicle (Monte Carlo on the compiled engine)",
        description="Fly CONTROLLER on SCENARIO at --samples points of the --uncertain box "
        "(seeded quasi-Monte Carlo) with the compiled casadi engine: the probability of "
        "meeting each of the paper's five requirements, with a 95 % interval, judged on "
        "SCENARIO, and with --worst METRIC the worst case found by optimization over the box "
        "and re-verified with python-control.  Uncertain names are those of sweep --grid: "
        "vehicle.FIELD (the vehicle flown: vehicle.V [m/s], vehicle.sigma, vehicle.m, ...; "
        "the controller keeps its design model), mass_change [kg], disturbance [N], depth "
        "[m], delta_max [rad], a controller's gains and numeric settings.  A sample that "
        "diverged or that the solver gave up on fails every requirement.",
    )
    add_study_options(p)
    p.add_argument("--uncertain", action="append", required=True, metavar="NAME=LO:HI",
                   help="an uncertain name: NAME=LO:HI (uniform) or NAME=normal:MEAN:SD "
                   f"(normal truncated at +-{NORMAL_TRUNCATION:g} SD); repeat for more")
    p.add_argument("--samples", type=integer(1, MAX_SAMPLES), default=256, metavar="N",
                   help=f"number of samples, 1 to {MAX_SAMPLES:,} (a power of 2 keeps Sobol "
                   "balanced)")
    p.add_argument("--sampler", "--method", default="sobol", choices=SAMPLERS,
                   help="scrambled Sobol sequence or Latin hypercube (scipy.stats.qmc)")
    p.add_argument("--interval", default="clopper-pearson", choices=INTERVALS,
                   help="95 %% interval of each probability")
    p.add_argument("--worst", default=None, metavar="METRIC", choices=METRIC_KEYS,
                   help="find the worst case of this metric over the box (iae, ise, "
                   "settling_time, overshoot, ...; the lowest for disturbance_attenuation)")
    p.add_argument("--worst-maxiter", type=integer(1, 10_000), default=15, metavar="G",
                   help="generations of the worst-case differential evolution")
    p.add_argument("--no-verify", action="store_true",
                   help="do not fly the worst case again with python-control")
    add_settings_option(p)
    add_batch_options(p, points="samples", table="samples.csv")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..runs.files import markdown_table, number
    from ..studies.design import DesignSpace
    from ..studies.robust import robust
    from ..studies.uncertainty import check_uncertain

    controller, fixed, scenario = study_from(args)
    space = DesignSpace(controller, scenario, settings=fixed, seed=args.seed)
    uncertain = check_uncertain(args.uncertain, space)  # names and box, before any output
    result = robust(controller, scenario, uncertain, samples=args.samples, seed=args.seed,
                    worst=args.worst, sampler=args.sampler, interval=args.interval,
                    settings=fixed, verify=not args.no_verify, worst_maxiter=args.worst_maxiter,
                    **batch_from(args))
    from ..report.study_figures import robust_figures

    robust_figures(result, args.out)
    if not args.quiet:
        s = result.summary
        print(f"{len(result)} samples of {result.controller} on {s['scenario']}: "
              f"{result.counts_text()}; {s['simulated']} simulated in {s['sample_time']:.1f} s")
        print(markdown_table([f"requirement (judged on {s['scenario']})", "P(pass)",
                              "95 % interval", "n"],
                             [[r["description"], number(r["probability"], 3, "n/a"),
                               ("[{:.3g}, {:.3g}]".format(*r["interval"]) if r["interval"]
                                else "n/a"), r["n"]]
                              for r in [*result.requirements, s["all"]]]))
        w = result.worst
        if w is not None:
            where = ", ".join(f"{n} = {w[n]:.5g}" for n in result.names)
            ver = w.get("verified") or {}
            print(f"worst {w['metric']} ({w['direction']}): {number(w[w['metric']], 5, 'n/a')} "
                  f"({w['status']}) at {where}; found by {w['found_by']}, "
                  f"{w['evaluations']} evaluations"
                  + (f"; python-control: {number(ver.get(w['metric']), 5, 'n/a')} ({ver['status']})"
                     if ver else ""))
        print(f"wrote {args.out}/samples.csv, summary.json, metadata.json and figures")
    return 0
