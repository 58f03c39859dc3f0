"""``supercav-ctrl model``: parameters, derived quantities, trim and open-loop eigenvalues."""

from __future__ import annotations

import math

import numpy as np

from ..model.params import VehicleParams
from ..model.vehicle import VARIANTS, linearize
from .common import number


def register(sub) -> None:
    p = sub.add_parser(
        "model",
        help="print the vehicle parameters, trim and open-loop eigenvalues",
        description="Print the parameter and derived-quantity table (with units), the "
        "level-flight trim inputs and the open-loop eigenvalues at the trim.",
    )
    p.add_argument("--variant", choices=VARIANTS, default="dk",
                   help="model variant ('appendix-a' is the paper's appendix as printed)")
    p.add_argument("--mass-change", default=0.0, metavar="KG",
                   type=number(-VehicleParams().mass, open_lo=True,
                               what=" kg: the mass must stay > 0"),
                   help="payload change added to the nominal mass [kg] (the mass must stay > 0)")
    p.set_defaults(func=run)


def format_report(vehicle: VehicleParams, variant: str, mass_change: float) -> str:
    lin = linearize(vehicle, variant=variant, mass_change=mass_change)
    tr = lin.trim
    lines = [f"supercav_ctrl vehicle model, variant {variant!r}", ""]
    lines.append(f"{'quantity':<22}{'value':>14}  {'unit':<8}meaning")
    for name, value, unit, meaning in vehicle.table():
        lines.append(f"{name:<22}{value:>14.6g}  {unit:<8}{meaning}")
    lines += [
        "",
        f"level-flight trim (theta = w = q = 0), mass {tr.mass:.6g} kg "
        f"(mass change {mass_change:+.6g} kg):",
        f"  delta_e = {tr.delta_e:+.6f} rad ({math.degrees(tr.delta_e):+.4f} deg)",
        f"  delta_c = {tr.delta_c:+.6f} rad ({math.degrees(tr.delta_c):+.4f} deg)",
        "",
        "open-loop eigenvalues at the trim [1/s] (transom inside the cavity):",
    ]
    eig = np.linalg.eigvals(lin.A)
    for lam in sorted(eig, key=lambda v: (v.real, v.imag)):
        lines.append(f"  {lam.real:+.6f} {lam.imag:+.6f}j")
    unstable = any(lam.real > 1e-9 for lam in eig)
    lines.append(f"  -> the free vehicle is {'unstable' if unstable else 'not unstable'}")
    return "\n".join(lines)


def run(args) -> int:
    text = format_report(VehicleParams(), args.variant, args.mass_change)
    if not args.quiet:
        print(text)
    return 0
