"""``supercav-ctrl sweep``: a controller over a Cartesian grid of its parameters (casadi engine).

Writes ``DIR/sweep.csv`` (one row per point: the parameters, every metric, a
status and the error text of a diverged or failed point), ``DIR/metadata.json``
and figures (``sweep_NAME.png`` for one axis, ``heatmap_METRIC.png`` for two or
more).  See :func:`supercav_ctrl.sweep`.
"""

from __future__ import annotations

from ..studies.sweep import MAX_POINTS
from .common import (
    add_batch_options,
    add_settings_option,
    add_study_options,
    batch_from,
    integer,
    study_from,
)


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="evaluate a controller over a grid of gains, beta, bands, limits, vehicles, payloads",
        description="Simulate CONTROLLER on SCENARIO for every point of the Cartesian product "
        "of the --grid axes with the compiled casadi engine, and write DIR/sweep.csv, "
        "DIR/metadata.json and figures.  Axis names: a python-control parameter of the "
        "controller (the built-in gains lambda1, eta2, k1, phi1, ki2, ..., or your own), a "
        "numeric setting of a built-in controller (beta, z_scale, the Oustaloup band wb, wh "
        "[rad/s] and order N), vehicle.FIELD (a VehicleParams field of the vehicle flown: "
        "vehicle.V [m/s], vehicle.sigma, ...; the controller keeps its design model), "
        "nominal.FIELD (the controller's design model), the deflection limit (delta_max "
        "[rad], or delta_e_max, delta_c_max), a constant payload change (mass_change [kg]), "
        "a disturbance force (disturbance [N], from t = 3 s) and the depth command "
        "(depth [m]).",
    )
    add_study_options(p)
    p.add_argument("--grid", action="append", required=True, metavar="NAME=SPEC",
                   help="an axis: NAME=LO:HI:N (N values, LO to HI inclusive) or NAME=a,b,c; "
                   "repeat for more axes (the last varies fastest)")
    add_settings_option(p)
    p.add_argument("--max-points", type=integer(1, 100_000_000), default=MAX_POINTS,
                   metavar="N", help="largest grid accepted (a guard against a typo)")
    add_batch_options(p, points="points", table="sweep.csv")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..studies.design import DesignSpace
    from ..studies.sweep import check_grid, sweep

    controller, fixed, scenario = study_from(args)
    space = DesignSpace(controller, scenario, settings=fixed, seed=args.seed)
    grid = check_grid(args.grid, space, args.max_points)
    for name, values in grid.items():  # every value where it lands, before any work
        for v in dict.fromkeys(values):
            space.check({name: v})
    table = sweep(controller, scenario, grid, seed=args.seed, settings=fixed,
                  max_points=args.max_points, **batch_from(args))
    from ..report.study_figures import sweep_figures

    sweep_figures(table, args.out)
    if not args.quiet:
        meta = table.metadata
        rate = meta.get("rate")
        print(f"{len(table)} points: {table.counts_text()}; {meta.get('simulated', 0)} simulated "
              f"in {meta.get('wall_time', 0):.1f} s"
              + (f" ({rate:.1f} per second)" if rate else ""))
        try:
            best = table.best("iae")
            where = ", ".join(f"{a} = {best[a]:g}" for a in table.axes)
            print(f"lowest IAE {best['iae']:.4g} m s at {where}")
        except ValueError:
            print("no point finished")
        print(f"wrote {args.out}/sweep.csv, metadata.json and figures")
    return 0
