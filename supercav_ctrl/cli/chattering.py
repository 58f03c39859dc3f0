"""``supercav-ctrl chattering``: the limit cycle of the ideal sign behind servos, predicted by
describing functions and simulated, over servo bandwidths."""

from __future__ import annotations

from .common import (
    add_hardware_options,
    add_out_option,
    add_scenario_options,
    add_settings_option,
    hardware_from,
    integer,
    number,
    prepare_out,
    scenario_from,
    settings_from,
)
from .main import UsageError


def register(sub) -> None:
    p = sub.add_parser(
        "chattering",
        help="describing-function prediction of the sign's limit cycle against simulation",
        description="For each sliding-mode controller and servo bandwidth: the linear part "
        "the switching term of one channel sees (the loop linearized inside two boundary "
        "layers, the rank-one difference), the harmonic balance with the relay's (AFOSMC) or "
        "the super-twisting (STWSMC) describing function, and the same controller flown with "
        "switching=sign (digital at 1e-4 s) behind the same hardware: frequency and "
        "amplitudes of s and the fin, predicted and simulated, in DIR/chattering.csv "
        "(docs/frequency.md).",
    )
    p.add_argument("--controllers", default="afosmc,stwsmc", metavar="NAME,...",
                   help="built-in sliding-mode controllers (afosmc, stwsmc)")
    p.add_argument("--bandwidths", default="10,20,30,50", metavar="HZ,...",
                   help="servo bandwidths [Hz], each in (0, 1000]")
    p.add_argument("--channel", type=integer(1, 2), default=1,
                   help="the channel predicted: 1 depth (s1), 2 pitch (s2)")
    p.add_argument("--window", type=number(0.0, 10.0, open_lo=True), default=1.0, metavar="S",
                   help="end of the run the oscillation is measured over [s]")
    add_settings_option(p)
    add_scenario_options(p)
    add_hardware_options(p)
    add_out_option(p)
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    from ..report.frequency import write_chattering
    from ..studies.chattering import chattering_table

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    bad = [c for c in names if c not in ("afosmc", "stwsmc")]
    if bad or not names:
        raise UsageError(f"--controllers {args.controllers!r}: valid: afosmc, stwsmc")
    try:
        bandwidths = [number(0.0, 1000.0, open_lo=True)(b) for b in args.bandwidths.split(",")]
    except Exception as exc:
        raise UsageError(f"--bandwidths: {exc}") from None
    scenario = scenario_from(args)
    if args.window >= scenario.duration:
        raise UsageError(f"--window {args.window:g} s must be shorter than --duration")
    settings = settings_from(args)
    base = hardware_from(args, None)
    prepare_out(args.out)
    rows = chattering_table(names, bandwidths, channel=args.channel, hardware=base,
                            scenario=scenario, window=args.window,
                            settings=dict.fromkeys(names, settings))
    written = write_chattering(args.out, rows, command_line=args.command_line,
                               inputs={"controllers": names, "bandwidths": bandwidths,
                                       "settings": settings, "channel": args.channel})
    if not args.quiet:
        print(f"{'controller':<8} {'Hz':>5} {'status':<9} {'w pred':>8} {'w sim':>8} "
              f"{'a pred':>8} {'a sim':>8} {'fin pred':>9} {'fin sim':>8}")
        for r in rows:
            print(f"{r['controller']:<8} {r['bandwidth']:5g} {r['status']:<9} "
                  f"{r['predicted_frequency_rad_s']:8.4g} {r['simulated_frequency_rad_s']:8.4g} "
                  f"{r['predicted_s_amplitude']:8.3g} {r['simulated_s_amplitude']:8.3g} "
                  f"{r['predicted_fin_amplitude']:9.3g} {r['simulated_fin_amplitude']:8.3g}")
        print(f"wrote in {args.out}: " + ", ".join(written))
    return 0
