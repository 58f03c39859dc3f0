"""``supercav-ctrl export``: a controller as a digital C99 controller, optionally verified."""

from __future__ import annotations

from .common import (
    add_controller_option,
    add_hardware_options,
    add_scenario_options,
    checked,
    controller_from,
    hardware_from,
    number_settings,
    scenario_from,
    settings_from,
)
from .main import RunFailed, UsageError

#: Agreement the verification asks for: outputs (open-loop replay) and closed-loop metrics.
OUTPUT_TOLERANCE = 1e-12
METRIC_RTOL, METRIC_ATOL = 1e-9, 1e-12


def register(sub) -> None:
    from ..export.codegen import MAX_SAMPLE_TIME

    p = sub.add_parser(
        "export",
        help="write a controller as a digital C99 controller (source, header, README)",
        description="Discretize a controller at the sample time TS (the toolbox's digital "
        "controller, the one a sampled-data loop simulates) and write it as C99 source and "
        "header -- casadi code generation of the compiled controller, a state struct, "
        "NAME_init and NAME_step(state, in, out), the parameters as a run-time struct; no "
        "heap, libm only -- with DIR/README.md naming every input and output with its unit, "
        "and DIR/metadata.json. With --verify, compile it (cc -std=c99 -Wall -Wextra -Werror) "
        "and check it against the Python digital controller on a scenario: outputs sample by "
        "sample and the closed-loop metrics (exit 1 if they disagree).",
    )
    add_controller_option(p)
    p.add_argument("--sample-time", metavar="TS",
                   help=f"sample time [s], 0 < TS <= {MAX_SAMPLE_TIME:g} (required)")
    p.add_argument("--out", metavar="DIR",
                   help="directory to write NAME.c, NAME.h, README.md, metadata.json into "
                   "(created; the export's files in it are replaced) (required)")
    p.add_argument("--name", metavar="NAME",
                   help="prefix of the C symbols (default: the controller's name)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="fixed",
                   help="a built-in controller setting (e.g. lambda1=20, switching=tanh)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", dest="params",
                   help="a python-control parameter of the controller (e.g. gain=1.5 of your "
                   "own): the default of its entry in the parameter struct")
    p.add_argument("--verify", action="store_true",
                   help="compile the export and compare it with the Python digital controller "
                   "on the scenario below (needs a C compiler; the Python and the C loop take "
                   "4-10 s each for 10 s)")
    add_scenario_options(p)
    add_hardware_options(p)
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    from ..export.codegen import check_c_name, check_export_sample_time, check_out_dir, export_c

    for flag, value in (("--sample-time TS [s]", args.sample_time), ("--out DIR", args.out)):
        if value is None:
            raise UsageError(f"{flag} is required")
    sample_time = checked("--sample-time", check_export_sample_time, args.sample_time)
    out = checked("--out", check_out_dir, args.out)
    if args.name is not None:
        checked("--name", check_c_name, args.name)
    controller = controller_from(args)
    settings = settings_from(args)
    params = number_settings(args.params, "--param")
    scenario = scenario_from(args)
    hardware = hardware_from(args, sample_time)  # the hardware --verify flies both loops on
    if args.verify:
        from ..engine.cache import c_compiler

        if c_compiler() is None:  # the compiler compile_library uses
            raise UsageError("--verify needs a C compiler: install gcc or clang, or set CC")
    command = {k: v for k, v in vars(args).items() if k != "func"}
    exported = export_c(controller, sample_time, out, name=args.name, settings=settings,
                        params=params or None, command=command)
    if not args.quiet:
        e = exported
        print(f"wrote {e.source}, {e.header.name}, {e.readme.name}, {e.metadata.name}: "
              f"{e.system.name!r} at TS = {e.sample_time:g} s, {e.nin} inputs, {e.nout} "
              f"outputs, {e.nx} states, {e.nparams} parameters")
    if not args.verify:
        return 0
    return _verify(exported, scenario, args.quiet, hardware)


def _verify(exported, scenario, quiet: bool, hardware=None) -> int:
    from ..export.harness import CController, CompileError, compile_library, verify
    from ..loop.assembly import closed_loop

    try:
        lib = compile_library(exported)
    except CompileError as exc:
        raise RunFailed(str(exc).splitlines()[0]) from None
    try:
        agreement = verify(CController(exported, lib), scenario,
                           loop=closed_loop(exported.system, hardware=hardware))
    except ValueError as exc:  # the Python digital loop itself did not complete
        hint = ("; a controller designed for a shaped reference flies it with "
                "--reference-shape septic --pitch flight-path (over --reference-time, "
                "default 1 s)" if scenario.reference.shape == "step" else "")
        raise RunFailed(f"{exc}{hint}") from None
    outputs_ok = agreement.max_output_error <= OUTPUT_TOLERANCE
    metrics_ok = agreement.metrics_agree(METRIC_RTOL, METRIC_ATOL)
    if not quiet:
        print(f"verified on {scenario.name} ({agreement.samples} samples): outputs within "
              f"{agreement.max_output_error:.1e} of the Python digital controller (relative to "
              f"max(1, |output|)); closed-loop metrics {metrics_summary(agreement)}; IAE "
              f"{agreement.c.metrics['iae']:.9g} m s (C), "
              f"{agreement.python.metrics['iae']:.9g} m s (Python)")
    if not (outputs_ok and metrics_ok):
        raise RunFailed(f"the C controller disagrees with the Python digital controller on "
                        f"{scenario.name}: outputs {agreement.max_output_error:.2e} (tolerance "
                        f"{OUTPUT_TOLERANCE:g}), metrics {metrics_summary(agreement)} "
                        f"(tolerance {METRIC_RTOL:g})")
    return 0


def metrics_summary(agreement) -> str:
    """``within E (relative, absolute floor A; largest: METRIC)``: the largest difference of
    the closed-loop metrics relative to max(|C|, |Python|) + A / R, the floor that
    :meth:`~supercav_ctrl.export.Agreement.metrics_agree` allows (R, A: the tolerances)."""
    errors = agreement.metric_errors(METRIC_RTOL, METRIC_ATOL)
    worst = max(errors, key=errors.get)
    which = f"; largest: {worst}" if errors[worst] > 0 else ""
    return (f"within {errors[worst]:.1e} (relative, absolute floor {METRIC_ATOL:g} in each "
            f"metric's unit{which})")
