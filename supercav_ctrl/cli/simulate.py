"""``supercav-ctrl simulate``: one controller on one scenario, with every metric."""

from __future__ import annotations

from pathlib import Path

from ..controllers.common import SWITCHING
from ..controllers.registry import CONTROLLERS
from ..runs.metrics import METRIC_UNITS
from .common import (
    MAX_SAMPLE_TIME,
    add_controller_option,
    add_engine_option,
    add_hardware_options,
    add_scenario_options,
    add_settings_option,
    loop_from,
    number,
    prepare_out,
    scenario_from,
    settings_from,
)
from .main import RunFailed, UsageError


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one controller on one scenario and write response, metrics, figure",
        description="Simulate a controller -- built-in, or your own python-control system "
        "(--controller FILE.py:FACTORY) -- on one of the paper's scenarios (planing on, "
        "actuator limits on) and write DIR/response.csv, DIR/metrics.json and "
        "DIR/response.png; print the metrics. A diverged run exits with code 1.",
    )
    add_controller_option(p)
    p.add_argument("--beta", type=float, default=None,
                   help="AFOSMC fractional order beta, 0 < beta < 1 (default: the paper's 0.05)")
    add_engine_option(p)
    p.add_argument("--sample-time", type=number(0.0, MAX_SAMPLE_TIME, open_lo=True), default=None,
                   metavar="TS", help="digital controller with this sample time [s], at most "
                   f"{MAX_SAMPLE_TIME:g} s (default: continuous)")
    p.add_argument("--switching", choices=SWITCHING, default=None,
                   help="switching function of a sliding-mode controller (default 'sat')")
    p.add_argument("--delta-max", type=float, default=None, metavar="RAD",
                   help="deflection limit of both surfaces [rad] (default: the controller's, "
                   "0.35)")
    add_settings_option(p)
    p.add_argument("--fallback", type=number(0.0, MAX_SAMPLE_TIME, open_lo=True), default=None,
                   metavar="TS",
                   help="if the variable-step solver gives up with the state inside the "
                   "model's domain, simulate the sampled-data loop at TS [s] instead "
                   "(recorded in metadata.json); default: report the failure")
    add_scenario_options(p)
    add_hardware_options(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write response.csv, metrics.json, metadata.json and response.png "
                   "here (created; default: print the metrics only)")
    p.set_defaults(func=run_command)


#: The flags that set a built-in controller's setting: the controllers each applies to (and
#: their description in the error), or None for any.
SETTING_FLAGS = {"beta": (("afosmc",), "the afosmc controller"),
                 "switching": (("afosmc", "stwsmc"), "the sliding-mode controllers"),
                 "delta_max": None, "sample_time": None}


def controller_options(args) -> dict:
    opts = settings_from(args)
    for name, applies in SETTING_FLAGS.items():
        if (value := getattr(args, name)) is not None:
            if applies is not None and args.controller not in applies[0]:
                raise UsageError(f"--{name} applies to {applies[1]} only")
            opts[name] = value
    return opts


def run_command(args) -> int:
    from ..runs.simulation import run

    scenario = scenario_from(args)
    for flag, ts in (("--sample-time", args.sample_time), ("--fallback", args.fallback)):
        if ts is not None and ts > scenario.duration / 10:
            raise UsageError(f"{flag} {ts:g} s is invalid: at most a tenth of --duration "
                             f"{scenario.duration:g} s")
    opts = controller_options(args)
    delta_max = opts.pop("delta_max", None) if args.controller not in CONTROLLERS else None
    loop, name, sample_time = loop_from(args, opts, delta_max)
    if args.out is not None:
        prepare_out(args.out)
    result = run(loop, scenario, engine=args.engine, fallback=args.fallback)
    written = []
    if args.out is not None:
        from ..report.simulate import write_run

        written = write_run(args.out, result, settings={**opts, "sample_time": sample_time},
                            command_line=args.command_line)
    if result.status != "ok":
        raise RunFailed(f"{name} on {args.scenario}: {result.message}")
    if not args.quiet:
        print(f"{name} on {args.scenario} ({args.engine}):")
        for k, v in result.metrics.items():
            print(f"  {k:<24} {v:12.6g}  {METRIC_UNITS[k]}")
        if written:
            print(f"wrote in {args.out}: " + ", ".join(written))
    return 0
