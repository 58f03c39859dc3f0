"""``supercav-ctrl tune``: gains that minimize IAE/ISE/ITAE under metric constraints.

Searches on the compiled casadi loop (differential evolution over the cores,
or Ipopt), then simulates the starting (paper) gains and the optimum with both
engines on the report scenarios.  Writes ``DIR/tune.json``, ``DIR/report.csv``
(one row per scenario, gains and engine), ``DIR/history.csv`` (every
evaluation), ``DIR/metadata.json`` and ``DIR/response.png``.  See
:func:`supercav_ctrl.tune.tune`.
"""

from __future__ import annotations

from ..loop.scenarios import SCENARIOS
from .common import (
    add_jobs_option,
    add_out_option,
    add_settings_option,
    add_study_options,
    integer,
    prepare_out,
    scenario_from,
    study_from,
)
from .main import RunFailed, UsageError


def register(sub) -> None:
    from ..runs.metrics import METRIC_UNITS
    from ..studies.tune import OBJECTIVES, SEARCHES

    p = sub.add_parser(
        "tune",
        help="find gains that minimize IAE/ISE/ITAE subject to metric constraints",
        description="Tune the --free settings of CONTROLLER to minimize --objective on "
        "SCENARIO with the compiled casadi engine, subject to --constraint METRIC<=VALUE "
        "or METRIC>=VALUE (any metric: overshoot [%], settling_time [s], "
        "disturbance_attenuation [%], ...), then re-verify the optimum and the starting "
        "(paper) gains with the python-control path on the report scenarios.",
    )
    add_study_options(p)
    p.add_argument("--objective", default="iae", choices=OBJECTIVES,
                   help=f"cost to minimize ({', '.join(METRIC_UNITS[o] for o in OBJECTIVES)})")
    p.add_argument("--free", required=True, metavar="NAME,NAME,...",
                   help="names to tune, e.g. beta,lambda1,lambda2: a controller's python-control "
                   "parameters or numeric settings, nominal.FIELD (the names of sweep --grid)")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                   help="search interval of a free parameter, in its unit (default: a table, "
                   "else a factor 4 around the default)")
    p.add_argument("--constraint", action="append", default=[], metavar="METRIC<=VALUE",
                   help="a constraint on a metric, METRIC<=VALUE or METRIC>=VALUE, VALUE in the "
                   "metric's unit (overshoot<=1: 1 %%, settling_time<=2: 2 s); repeat for more")
    p.add_argument("--search", "--method", default="de", choices=SEARCHES,
                   help="differential evolution + Nelder-Mead, or Ipopt through cvodes "
                   "sensitivities (smooth loops only)")
    p.add_argument("--maxiter", type=integer(1, 10_000), default=30,
                   help="differential evolution generations (Ipopt: iterations)")
    p.add_argument("--popsize", type=integer(2, 1000), default=10,
                   help="population per free parameter (evaluated in parallel)")
    add_settings_option(p)
    add_jobs_option(p, "threads")
    p.add_argument("--report", default="step,mass_change,disturbance", metavar="S,S,...",
                   help="scenarios the start and the optimum are reported on")
    p.add_argument("--no-verify", action="store_true",
                   help="skip the python-control re-verification")
    add_out_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..report.tune import write_result
    from ..runs.files import markdown_table, number
    from ..studies.tune import parse_bounds, tune, tuning_problem

    free = [n.strip() for n in args.free.split(",") if n.strip()]
    bounds = dict(parse_bounds(b) for b in args.bounds)
    report = [s.strip() for s in args.report.split(",") if s.strip()]
    if bad := [s for s in report if s not in SCENARIOS]:
        raise UsageError(f"--report: unknown scenario {bad[0]!r}")
    # The report scenarios share the shaping and duration flags of the tuning scenario.
    report = [scenario_from(args, name=s) for s in report]
    controller, fixed, scenario = study_from(args)
    problem = dict(objective=args.objective, free=free, bounds=bounds,
                   constraints=args.constraint, search=args.search, seed=args.seed,
                   maxiter=args.maxiter, popsize=args.popsize, settings=fixed)
    # Every name, bound and constraint is checked before the output directory is made.
    tuning_problem(controller, scenario, **problem)
    prepare_out(args.out, "--out")
    result = tune(controller, scenario, **problem, jobs=args.jobs,
                  verify=not args.no_verify, report_scenarios=report, progress=not args.quiet)
    write_result(result, args.out, command_line=args.command_line)
    if not args.quiet:
        obj = args.objective
        print(f"{result.message}; {result.evaluations} evaluations in "
              f"{result.wall_time:.1f} s")
        print("tuned: " + ", ".join(f"{k} = {v:.5g}" for k, v in result.best.items())
              + "  (start: " + ", ".join(f"{k} = {v:.5g}" for k, v in result.start.items())
              + ")")
        ver = result.verified
        print(f"{obj}: {number(result.metrics[obj])} (casadi), "
              + (f"{number(ver[obj])} (python-control)" if ver else "not re-verified")
              + ("" if result.feasible else "; constraints NOT met"))
        for name, side in result.active_bounds.items():
            lo, hi = result.bounds[name]
            print(f"{name} = {result.best[name]:.5g} sits on its {side} bound ({lo:g}, "
                  f"{hi:g}): the optimum may lie beyond; widen it (--bounds {name}=LO:HI)")
        metrics = ("iae", "ise", "overshoot", "settling_time")
        print(markdown_table(["scenario", "gains", "engine", "IAE", "ISE", "overshoot %",
                              "settling s"],
                             [[r["scenario"], r["gains"], r["engine"],
                               *(number(r[m]) for m in metrics)] for r in result.report]))
        print(f"wrote {args.out}/tune.json, report.csv, history.csv, metadata.json, response.png")
    if not result.feasible:
        raise RunFailed(f"the constraints are not met at the best point found "
                        f"({', '.join(args.constraint)}); results written to {args.out}")
    return 0
