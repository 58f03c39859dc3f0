"""``supercav-ctrl simulate``: one controller on one scenario, with every metric."""

from __future__ import annotations

from pathlib import Path

from ..controllers.registry import CONTROLLERS
from ..runs.files import metadata, write_json, write_rows
from ..runs.metrics import METRIC_UNITS
from ..runs.simulation import ENGINES
from .common import (
    MAX_SAMPLE_TIME,
    add_controller_option,
    add_scenario_options,
    controller_from,
    number,
    prepare_out,
    scenario_from,
    settings_from,
)
from .main import HelpFormatter, RunFailed, UsageError, add_common

#: Columns of response.csv, in order (those a run has).
RESPONSE_COLUMNS = ("time", "z", "w", "theta", "q", "delta_e", "delta_c", "delta_e_cmd",
                    "delta_c_cmd", "z_cmd", "z_ref", "z_ref_dot", "z_ref_ddot", "theta_ref",
                    "theta_ref_dot", "theta_ref_ddot", "s1", "s2", "e1", "e2", "alpha1",
                    "alpha2", "planing_force", "mass_change", "dist_force", "dist_moment")


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one controller on one scenario and write response, metrics, figure",
        description="Simulate a controller -- built-in, or your own python-control system "
        "(--controller FILE.py:FACTORY) -- on one of the paper's scenarios (planing on, "
        "actuator limits on) and write DIR/response.csv, DIR/metrics.json and "
        "DIR/response.png; print the metrics. A diverged run exits with code 1.",
        formatter_class=HelpFormatter,
    )
    add_controller_option(p)
    p.add_argument("--beta", type=float, default=None,
                   help="AFOSMC fractional order beta, 0 < beta < 1 (default: the paper's 0.05)")
    p.add_argument("--engine", choices=ENGINES, default="python-control",
                   help="python-control's input_output_response (the reference) or the "
                   "compiled casadi engine")
    p.add_argument("--sample-time", type=number(0.0, MAX_SAMPLE_TIME, open_lo=True), default=None,
                   metavar="TS", help="digital controller with this sample time [s], at most "
                   f"{MAX_SAMPLE_TIME:g} s (default: continuous)")
    p.add_argument("--switching", choices=["sign", "sat", "tanh"], default=None,
                   help="switching function of a sliding-mode controller (default 'sat')")
    p.add_argument("--delta-max", type=float, default=None, metavar="RAD",
                   help="deflection limit of both surfaces [rad] (default: the controller's, "
                   "0.35)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="fixed",
                   help="a built-in controller setting (e.g. lambda1=20, allocation=clip)")
    p.add_argument("--fallback", type=number(0.0, MAX_SAMPLE_TIME, open_lo=True), default=None,
                   metavar="TS",
                   help="if the variable-step solver gives up with the state inside the "
                   "model's domain, simulate the sampled-data loop at TS [s] instead "
                   "(recorded in metadata.json); default: report the failure")
    add_scenario_options(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write response.csv, metrics.json, metadata.json and response.png "
                   "here (created; default: print the metrics only)")
    add_common(p)
    p.set_defaults(func=run_command)


def controller_options(args) -> dict:
    opts = settings_from(args)
    if args.beta is not None:
        if args.controller != "afosmc":
            raise UsageError("--beta applies to the afosmc controller only")
        opts["beta"] = args.beta
    if args.switching is not None:
        if args.controller not in ("afosmc", "stwsmc"):
            raise UsageError("--switching applies to the sliding-mode controllers only")
        opts["switching"] = args.switching
    if args.delta_max is not None:
        opts["delta_max"] = args.delta_max
    if args.sample_time is not None:
        opts["sample_time"] = args.sample_time
    return opts


def run_command(args) -> int:
    from ..controllers.registry import resolve_controller
    from ..loop.assembly import closed_loop
    from ..runs.simulation import run

    scenario = scenario_from(args)
    for flag, ts in (("--sample-time", args.sample_time), ("--fallback", args.fallback)):
        if ts is not None and ts > scenario.duration / 10:
            raise UsageError(f"{flag} {ts:g} s is invalid: at most a tenth of --duration "
                             f"{scenario.duration:g} s")
    opts = controller_options(args)
    controller = controller_from(args)
    sample_time = opts.pop("sample_time", None)
    delta_max = opts.pop("delta_max", None) if controller not in CONTROLLERS else None
    ctrl, spec, _ = resolve_controller(controller, sample_time=sample_time, settings=opts)
    loop = closed_loop(ctrl, delta_max=delta_max)
    name = spec.name if spec is not None else ctrl.name
    if args.out is not None:
        prepare_out(args.out)
    result = run(loop, scenario, engine=args.engine, fallback=args.fallback)
    if args.out is not None:
        write_outputs(args.out, result, args, {**opts, "sample_time": sample_time})
    if result.status != "ok":
        raise RunFailed(f"{name} on {args.scenario}: {result.message}")
    if not args.quiet:
        print(f"{name} on {args.scenario} ({args.engine}):")
        for k, v in result.metrics.items():
            print(f"  {k:<24} {v:12.6g}  {METRIC_UNITS[k]}")
        if args.out is not None:
            print(f"wrote {args.out}/response.csv, metrics.json, response.png")
    return 0


def write_outputs(out: Path, result, args, opts) -> None:
    from ..runs.columns import file_entry

    sig = result.signals
    files = {}
    if sig:
        cols = [c for c in RESPONSE_COLUMNS if c in sig] + [c for c in sig
                                                            if c not in RESPONSE_COLUMNS]
        rows = [dict(zip(cols, vals, strict=True)) for vals in zip(*(sig[c] for c in cols),
                                                                    strict=True)]
        cols = write_rows(out / "response.csv", rows, cols)
        files["response.csv"] = file_entry("simulate", "response.csv", cols)
    write_json(out / "metrics.json", {
        "status": result.status, "message": result.message, "time_reached": result.time_reached,
        **result.metrics, "units": METRIC_UNITS,
    })
    write_json(out / "metadata.json", metadata(
        command=vars_for_json(args), controller=result.controller, controller_options=opts,
        scenario=result.scenario.as_dict(), numerics=result.numerics, files=files))
    if sig:
        import matplotlib.pyplot as plt

        from ..report.plotting import numerics_caption, plot_signals

        fig = plot_signals({result.controller: sig},
                           ["z", "w", "theta", "q", "delta_e", "delta_c"],
                           title=f"{result.controller} — {result.scenario.name} "
                                 f"({result.status})",
                           caption=numerics_caption(result.numerics))
        fig.savefig(out / "response.png", dpi=110)
        plt.close(fig)


def vars_for_json(args) -> dict:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()
            if k != "func"}
