"""``supercav-ctrl bifurcation``: brute-force bifurcation diagram against the vehicle mass.

Writes, for one or more gain sets of the nominal state feedback:

* ``DIR/bifurcation.csv`` -- one row per (gain set, mass, initial condition):
  the classification of the motion after the transient, the distinct w
  extrema, the period, the shooting result and Floquet multipliers;
* ``DIR/extrema.csv`` -- the points of the diagram (gain set, mass, w);
* ``DIR/eigenvalues.csv`` -- one row per (gain set, mass): the closed-loop
  equilibrium, its distance to the planing onset and its eigenvalues;
* ``DIR/orbits.csv`` -- one row per (gain set, mass): the critical initial heave
  velocity (edge of the basin) and the periodic orbit on that edge (period, w
  extrema, tail-slap, saturation, Floquet multipliers);
* ``DIR/bifurcation.png`` -- w extrema against mass (paper Fig. 2), the
  eigenvalues (and Floquet multipliers) and the outcome counts, one column per
  gain set;
* ``DIR/metadata.json`` -- inputs, gains K, numerics, versions, git revision and
  the command line that reproduces the run.

Columns are documented in ``docs/bifurcation.md``.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import shlex
from pathlib import Path

from ..model.errors import InputError
from ..model.params import VehicleParams
from ..model.vehicle import VARIANTS
from ..runs.columns import file_entry
from ..runs.files import metadata, write_json, write_rows
from ..studies.bifurcation import (
    BIFURCATION_GAIN_SETS,
    MAX_SEEDS,
    BifurcationSettings,
    bifurcation,
    parse_mass_range,
)
from ..studies.dynamics import FLOW_INTEGRATORS
from .common import integer, prepare_out
from .main import HelpFormatter, UsageError, add_common

_DEFAULTS = BifurcationSettings()


def register(sub) -> None:
    p = sub.add_parser(
        "bifurcation",
        help="bifurcation diagram of the state-feedback loop against the vehicle mass",
        description="For each total vehicle mass, simulate the vehicle under the nominal "
        "state feedback (designed once at the nominal trim, not retuned; depth held at 0) "
        "from several seeded initial conditions, classify the motion after the transient "
        "(equilibrium, periodic, other, diverged), record the w extrema and period, locate "
        "periodic orbits by shooting (Floquet multipliers) and the equilibrium with its "
        "eigenvalues, and track the edge of the basin of attraction and the (unstable) "
        "periodic orbit on it.  Writes DIR/bifurcation.csv, DIR/extrema.csv, "
        "DIR/eigenvalues.csv, DIR/orbits.csv, DIR/bifurcation.png and DIR/metadata.json "
        "(docs/bifurcation.md).",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--mass", required=True, metavar="LO:HI:N",
                   help="total vehicle masses [kg]: N values from LO to HI inclusive "
                   "(nominal 22.70 kg)")
    p.add_argument("--controller", default="state-feedback", choices=["state-feedback"],
                   help="controller (the paper's study uses linear state feedback)")
    p.add_argument("--gain-set", nargs="+", default=["default"],
                   choices=list(BIFURCATION_GAIN_SETS), metavar="NAME",
                   help="gain set(s) of the state feedback: "
                   + ", ".join(map(repr, BIFURCATION_GAIN_SETS))
                   + " (LQR weights, docs/bifurcation.md); default: 'default'")
    p.add_argument("--delta-max", "--limits", default="default", metavar="default|none|RAD",
                   help="deflection limits: 'default' (the default: +-0.35 rad, "
                   "pitch-priority allocation), 'none' (unlimited) or RAD, one limit for both "
                   "surfaces [rad]")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="vehicle parameter override (VehicleParams field), repeatable; "
                   "the gains are designed at the changed nominal trim")
    p.add_argument("--variant", choices=VARIANTS, default="dk",
                   help="model variant ('appendix-a' is the paper's appendix as printed)")
    p.add_argument("--duration", type=float, default=_DEFAULTS.duration, metavar="S",
                   help="simulated time per run [s]")
    p.add_argument("--transient", type=float, default=_DEFAULTS.transient, metavar="S",
                   help="time discarded before classifying [s]")
    p.add_argument("--seeds", type=integer(1, MAX_SEEDS), default=_DEFAULTS.seeds, metavar="N",
                   help="initial conditions per mass (level flight, then N-1 random draws)")
    p.add_argument("--seed", type=integer(0), default=_DEFAULTS.seed,
                   help="seed of the random initial conditions")
    p.add_argument("--ic-box", type=float, nargs=4, default=list(_DEFAULTS.ic_box),
                   metavar=("Z", "W", "THETA", "Q"),
                   help="half-widths of the initial-condition draws [m, m/s, rad, rad/s]")
    p.add_argument("--integrator", "--method", default=_DEFAULTS.integrator,
                   choices=FLOW_INTEGRATORS,
                   help="integrator: casadi's cvodes, or a scipy solve_ivp method")
    p.add_argument("--rtol", type=float, default=_DEFAULTS.rtol,
                   help="relative tolerance of the integrator [-]")
    p.add_argument("--atol", type=float, default=_DEFAULTS.atol,
                   help="absolute tolerance of the integrator, in each state's unit (m, m/s, "
                   "rad, rad/s)")
    p.add_argument("--output-dt", type=float, default=_DEFAULTS.output_dt, metavar="S",
                   help="sampling of the response [s]")
    p.add_argument("--no-shooting", action="store_true",
                   help="skip the shooting/Floquet refinement of periodic motions")
    p.add_argument("--no-edge-tracking", action="store_true",
                   help="skip the search for the (unstable) periodic orbit on the edge of the "
                   "basin of attraction")
    p.add_argument("--edge-w0-max", type=float, default=_DEFAULTS.edge_w0_max, metavar="W",
                   help="largest initial heave velocity of the edge bisection [m/s]")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_common(p)
    p.set_defaults(func=run)


def _limits(text: str):
    if text == "default":
        return "default"
    if text == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--delta-max {text!r} is invalid: 'default', 'none' or a number "
                         "of rad") from None
    if not value > 0:
        raise UsageError(f"--delta-max {text!r} is invalid: a limit must be > 0 rad")
    return value


def _params(items: list[str]) -> VehicleParams:
    fields = {f.name for f in dataclasses.fields(VehicleParams)}
    changes = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in fields:
            raise UsageError(f"--param {item!r} is invalid: expected NAME=VALUE with NAME one "
                             "of " + ", ".join(sorted(fields)))
        try:
            changes[name] = float(value)
        except ValueError:
            raise UsageError(f"--param {item!r}: {value!r} is not a number") from None
    return VehicleParams(**changes)


def command_line(args) -> str:
    """The command that reproduces this run (recorded in ``metadata.json``)."""
    parts = ["supercav-ctrl", "bifurcation", "--mass", args.mass, "--controller",
             args.controller, "--gain-set", *args.gain_set, "--delta-max", args.delta_max]
    for item in args.param:
        parts += ["--param", item]
    parts += ["--variant", args.variant, "--duration", repr(args.duration), "--transient",
              repr(args.transient), "--seeds", str(args.seeds), "--seed", str(args.seed),
              "--ic-box", *map(repr, args.ic_box), "--integrator", args.integrator,
              "--rtol", repr(args.rtol), "--atol", repr(args.atol),
              "--output-dt", repr(args.output_dt)]
    parts += ["--edge-w0-max", repr(args.edge_w0_max)]
    if args.no_shooting:
        parts.append("--no-shooting")
    if args.no_edge_tracking:
        parts.append("--no-edge-tracking")
    parts += ["--out", str(args.out)]
    return shlex.join(parts)


def write_figure(path: Path, results: dict) -> None:
    """One column per gain set: w extrema, eigenvalues/Floquet, outcome counts."""
    from matplotlib.figure import Figure  # no pyplot: no display, Agg canvas on save

    ncol = len(results)
    fig = Figure(figsize=(5.5 * ncol, 9.5), layout="constrained")
    axes = fig.subplots(3, ncol, sharex=True, squeeze=False, height_ratios=[3, 2, 1.4])
    for col, (name, res) in enumerate(results.items()):
        K = res.gain
        lim = res.delta_max.as_tuple()
        lim_text = "no limits" if math.isinf(lim[0]) else f"limits +-{lim[0]:g} rad"
        res.plot(axes[:, col], label=f"gain set '{name}' ({lim_text})\n"
                 f"K(delta_e) = [{', '.join(f'{v:.3g}' for v in K[0])}]\n"
                 f"K(delta_c) = [{', '.join(f'{v:.3g}' for v in K[1])}]")
    fig.savefig(path, dpi=120)


def summary_table(results: dict) -> str:
    """Markdown table: consecutive masses with the same outcome merged into one row."""
    head = ("| gain set | masses [kg] | equilibrium | periodic | other | diverged | "
            "w_eq [m/s] | max Re(eig) [1/s] | tail in cavity |")
    lines = [head, "|" + "---|" * 9]
    for name, res in results.items():
        groups = []
        for row, eq in zip(res.summary(), res.equilibria, strict=True):
            key = (row["n_equilibrium"], row["n_periodic"], row["n_other"], row["n_diverged"],
                   eq["stable"], eq["tail_in_cavity"])
            if groups and groups[-1][0] == key:
                groups[-1][1].append((row, eq))
            else:
                groups.append((key, [(row, eq)]))
        for key, members in groups:
            m = [r["mass_kg"] for r, _ in members]
            w = [e["w_eq"] for _, e in members]
            re = [e["max_real_eig"] for _, e in members]
            n = res.numerics.seeds
            span = f"{m[0]:.4g}" if len(m) == 1 else f"{m[0]:.4g}-{m[-1]:.4g}"
            lines.append(
                f"| {name} | {span} | {key[0]}/{n} | {key[1]}/{n} | {key[2]}/{n} | "
                f"{key[3]}/{n} | {min(w):+.4f} .. {max(w):+.4f} | "
                f"{min(re):+.3g} .. {max(re):+.3g} | {'yes' if key[5] else 'no'} |")
    return "\n".join(lines)


def run(args) -> int:
    try:
        masses = parse_mass_range(args.mass)
    except InputError as exc:
        raise UsageError(f"--mass: {exc}") from None
    delta_max = _limits(args.delta_max)
    params = _params(args.param)
    numerics = BifurcationSettings(
        duration=args.duration, transient=args.transient, seeds=args.seeds, seed=args.seed,
        ic_box=tuple(args.ic_box), output_dt=args.output_dt, integrator=args.integrator,
        rtol=args.rtol, atol=args.atol, shooting=not args.no_shooting,
        edge_tracking=not args.no_edge_tracking, edge_w0_max=args.edge_w0_max)
    gain_sets = list(dict.fromkeys(args.gain_set))
    out = prepare_out(args.out)
    results = {name: bifurcation(masses, gain_set=name, delta_max=delta_max, vehicle=params,
                                 variant=args.variant, numerics=numerics,
                                 progress=not args.quiet)
               for name in gain_sets}
    files = {
        "bifurcation.csv": write_rows(out / "bifurcation.csv", [
            {"gain_set": n, **row} for n, r in results.items() for row in r.runs]),
        "extrema.csv": write_rows(out / "extrema.csv", [
            {"gain_set": n, **row} for n, r in results.items() for row in r.extrema],
            fieldnames=["gain_set", "mass_kg", "seed", "classification", "w"]),
        "eigenvalues.csv": write_rows(out / "eigenvalues.csv", [
            {"gain_set": n, **row} for n, r in results.items() for row in r.equilibria]),
    }
    outputs = ["bifurcation.csv", "extrema.csv", "eigenvalues.csv", "bifurcation.png",
               "metadata.json"]
    orbits = [{"gain_set": n, **row} for n, r in results.items() for row in r.orbits]
    if orbits:
        files["orbits.csv"] = write_rows(out / "orbits.csv", orbits)
        outputs.insert(3, "orbits.csv")
    write_figure(out / "bifurcation.png", results)
    meta = metadata(
        command="bifurcation",
        command_line=command_line(args),
        inputs={"mass": args.mass, "masses_kg": masses.tolist(),
                "controller": args.controller, "gain_sets": gain_sets,
                "delta_max": args.delta_max, "params": dict(p.split("=", 1) for p in args.param),
                "variant": args.variant, "reference": "hold depth 0, level pitch"},
        gain_sets={n: r.metadata() for n, r in results.items()},
        numerics={
            **numerics.as_dict(),
            "integrator": "casadi cvodes on 250-sample chunks (bounds checked at the "
                          "samples; a failed chunk redone by LSODA), or scipy solve_ivp "
                          "with the casadi Jacobian",
            "equilibrium": "scipy.optimize.root (hybr) with the casadi Jacobian, continued "
                           "in mass; eigenvalues of the casadi Jacobian (one-sided at a kink)",
            "shooting": "single shooting, Newton with halving on (x0, T), phase plane "
                        "through the guess; monodromy by cvodes forward sensitivities "
                        "(abstol = reltol = 1e-11)",
            "edge_tracking": "bisection of w0 (level flight, z = theta = q = 0) between "
                             "recovery within edge_horizon and divergence; shooting from the "
                             "oscillation the last recovering run lingers in, or continued "
                             "from the previous mass",
            "classifier": "classify_motion(eq_tol, rel_tol, max 16 maxima per period, "
                          "3 repeats, decay_tol 0.05)",
        },
        outputs=outputs,
        files={name: file_entry("bifurcation", name, columns)
               for name, columns in files.items()},
        created_utc=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    )
    write_json(out / "metadata.json", meta)
    if not args.quiet:
        print(summary_table(results))
        print("\nwrote " + ", ".join(str(out / f) for f in outputs))
    return 0
