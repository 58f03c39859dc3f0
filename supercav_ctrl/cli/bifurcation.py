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

Columns are declared in :mod:`supercav_ctrl.studies.bifurcation` (``docs/outputs.md``).
"""

from __future__ import annotations

from ..model.errors import check_choice, check_number, parse_number
from ..model.params import VehicleParams
from ..model.vehicle import VARIANTS
from ..report.bifurcation import summary_table, write_bifurcation
from ..runs.columns import field_docs
from ..studies.bifurcation import (
    BIFURCATION_GAIN_SETS,
    MAX_SEEDS,
    BifurcationSettings,
    bifurcation,
    parse_mass_range,
)
from ..studies.design import VEHICLE_FIELDS
from ..studies.dynamics import FLOW_INTEGRATORS
from .common import (
    add_jobs_option,
    add_out_option,
    checked,
    integer,
    number_settings,
    prepare_out,
)

_DEFAULTS = BifurcationSettings()

#: The :class:`BifurcationSettings` fields given on the command line, as ``--NAME`` (the
#: field's name, dashed), with their argparse type; the others keep their defaults.
_NUMERICS = {
    "duration": {"type": float, "metavar": "S"},
    "transient": {"type": float, "metavar": "S"},
    "seeds": {"type": integer(1, MAX_SEEDS), "metavar": "N"},
    "seed": {"type": integer(0)},
    "ic_box": {"type": float, "nargs": 4, "metavar": ("Z", "W", "THETA", "Q")},
    "integrator": {"choices": FLOW_INTEGRATORS},
    "rtol": {"type": float},
    "atol": {"type": float},
    "output_dt": {"type": float, "metavar": "S"},
    "edge_w0_max": {"type": float, "metavar": "W"},
}
#: Other spellings of an option (0.2's).
_ALIASES = {"integrator": ("--method",)}


def _help(doc: str) -> str:
    """A field's documentation as the help of its option (no literal markup)."""
    return doc[0].lower() + doc[1:].replace("``", "").rstrip(".")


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
    docs = field_docs(BifurcationSettings)
    for name, kind in _NUMERICS.items():  # explained by the field's documentation
        p.add_argument("--" + name.replace("_", "-"), *_ALIASES.get(name, ()),
                       default=getattr(_DEFAULTS, name), help=_help(docs[name]), **kind)
    p.add_argument("--no-shooting", action="store_true",
                   help="skip the shooting/Floquet refinement of periodic motions")
    p.add_argument("--no-edge-tracking", action="store_true",
                   help="skip the search for the (unstable) periodic orbit on the edge of the "
                   "basin of attraction")
    add_out_option(p)
    add_jobs_option(p, "processes for the grid of masses x initial conditions")
    p.set_defaults(func=run)


def _limits(text: str):
    """``--delta-max`` as ``closed_loop_flow`` takes it: "default", None (``none``) or RAD."""
    if text in ("default", "none"):
        return None if text == "none" else text
    value = parse_number(text, "--delta-max ('default', 'none' or a limit in rad)")
    return checked("--delta-max", check_number, "the limit", value, 0, open_low=True,
                   unit="rad", finite=False)


def _params(items: list[str]) -> VehicleParams:
    changes = number_settings(items, "--param")
    for name in changes:
        checked("--param", check_choice, "NAME", name, sorted(VEHICLE_FIELDS))
    return VehicleParams(**changes)


def run(args) -> int:
    masses = checked("--mass", parse_mass_range, args.mass)
    delta_max = _limits(args.delta_max)
    params = _params(args.param)
    given = {name: getattr(args, name) for name in _NUMERICS}
    numerics = BifurcationSettings(**given | {"ic_box": tuple(args.ic_box)},
                                   shooting=not args.no_shooting,
                                   edge_tracking=not args.no_edge_tracking)
    gain_sets = list(dict.fromkeys(args.gain_set))
    out = prepare_out(args.out)
    results = {name: bifurcation(masses, gain_set=name, delta_max=delta_max, vehicle=params,
                                 variant=args.variant, numerics=numerics,
                                 progress=not args.quiet, jobs=args.jobs)
               for name in gain_sets}
    inputs = {"mass": args.mass, "masses_kg": masses.tolist(), "controller": args.controller,
              "gain_sets": gain_sets, "delta_max": args.delta_max,
              "params": dict(p.split("=", 1) for p in args.param), "variant": args.variant,
              "reference": "hold depth 0, level pitch"}
    outputs = write_bifurcation(out, results, inputs=inputs, command_line=args.command_line)
    if not args.quiet:
        print(summary_table(results))
        print("\nwrote " + ", ".join(str(out / f) for f in outputs))
    return 0
