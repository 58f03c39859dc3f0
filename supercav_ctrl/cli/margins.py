"""``supercav-ctrl margins``: the loop at its equilibrium in the frequency domain -- margins at
the plant inputs and the depth measurement, Bode and Nyquist figures, and (``--verify``) the
delay and gain margins of both surfaces checked in the nonlinear loop."""

from __future__ import annotations

import math

from .common import (
    add_controller_option,
    add_hardware_options,
    add_out_option,
    add_scenario_options,
    add_settings_option,
    loop_from,
    prepare_out,
    scenario_from,
    settings_from,
)
from .main import RunFailed


def register(sub) -> None:
    p = sub.add_parser(
        "margins",
        help="gain, phase, delay and disk margins of the loop at its equilibrium",
        description="Fly the loop to the end of the scenario on the compiled engine, find the "
        "equilibrium there (Newton on the compiled loop), linearize every block at its "
        "operating point and break the loop at the fin (delta_e), the cavitator (delta_c), "
        "both at once (all) and the depth measurement (z): write DIR/margins.csv (with the "
        "exact (jω)^α in place of each Oustaloup filter beside the realization), "
        "DIR/bode.png, DIR/nyquist.png and DIR/metadata.json. With --verify, find by "
        "bisection the delay and the gain on both commands at which the nonlinear loop is "
        "lost, beside the predicted ones (docs/frequency.md).",
    )
    add_controller_option(p)
    add_settings_option(p)
    add_scenario_options(p)
    add_hardware_options(p)
    p.add_argument("--verify", action="store_true",
                   help="check the uniform delay and gain margins in the nonlinear loop "
                   "(bisection on the compiled engine, about 20 runs)")
    add_out_option(p)
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    from ..model.domain import SimulationError
    from ..report.frequency import write_margins
    from ..studies.frequency import linearize_loop, loop_margins, simulated_margin

    scenario = scenario_from(args)
    settings = settings_from(args)
    loop, name, sample_time = loop_from(args, settings)
    prepare_out(args.out)
    try:
        lin = linearize_loop(loop, scenario)
    except SimulationError as exc:
        raise RunFailed(f"{name} on {scenario.name}: no equilibrium to linearize at: "
                        f"{exc}") from None
    rows = [{"controller": name, **r} for r in loop_margins(lin)]
    if args.verify:
        for row in rows:
            if row["loop"] == "all" and row["operator"] == "oustaloup":
                d = simulated_margin(loop, scenario, "delay", row["delay_margin_s"])
                g = simulated_margin(loop, scenario, "gain", 10 ** (row["gain_margin_db"] / 20))
                v = g["simulated"]
                row.update(simulated_delay_margin_s=d["simulated"], delay_ratio=d["ratio"],
                           simulated_gain_margin_db=20 * math.log10(v) if v > 0 else
                           -math.inf if v == 0 else math.nan, gain_ratio=g["ratio"])
    written = write_margins(args.out, rows, lin, command_line=args.command_line,
                            inputs={"controller": args.controller, "settings": settings,
                                    "sample_time": sample_time, "verify": args.verify})
    if not args.quiet:
        print(f"{name} at its equilibrium after {scenario.name} (t = {lin.time:g} s; largest "
              f"real part of the closed-loop poles {lin.max_real_pole:.3g} 1/s):")
        print(f"  {'loop':<8} {'operator':<9} {'GM [dB]':>9} {'PM [deg]':>9} "
              f"{'wc [rad/s]':>11} {'delay [ms]':>11} {'disk':>7}")
        for r in rows:
            print(f"  {r['loop']:<8} {r['operator']:<9} {r['gain_margin_db']:9.3g} "
                  f"{r['phase_margin_deg']:9.4g} {r['crossover_rad_s']:11.4g} "
                  f"{1e3 * r['delay_margin_s']:11.4g} {r['disk_margin']:7.3g}"
                  + (f"  simulated delay {1e3 * r['simulated_delay_margin_s']:.4g} ms "
                     f"(ratio {r['delay_ratio']:.3f})" if "delay_ratio" in r else ""))
        print(f"wrote in {args.out}: " + ", ".join(written))
    return 0
