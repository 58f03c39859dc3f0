"""The files of ``supercav-ctrl bifurcation``: its four tables, ``bifurcation.png``,
``metadata.json``, and the summary it prints.

The tables are declared beside the code that makes their rows
(:data:`~supercav_ctrl.studies.bifurcation.RUNS_TABLE`, ``EXTREMA_TABLE``,
``EQUILIBRIA_TABLE``, ``ORBITS_TABLE``); each row here gains the ``gain_set`` it
belongs to.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from ..runs.files import markdown_table, metadata, write_json
from ..studies.bifurcation import EQUILIBRIA_TABLE, EXTREMA_TABLE, ORBITS_TABLE, RUNS_TABLE
from .study_figures import file_figure

__all__ = ["write_bifurcation", "summary_table", "NUMERICS"]

#: How the study computes what it reports (``metadata.json`` ``numerics``, beside the
#: settings).
NUMERICS = {
    "integrator": "casadi cvodes on 250-sample chunks (bounds checked at the samples; a "
                  "failed chunk redone by LSODA), or scipy solve_ivp with the casadi Jacobian",
    "equilibrium": "scipy.optimize.root (hybr) with the casadi Jacobian, continued in mass; "
                   "eigenvalues of the casadi Jacobian (one-sided at a kink)",
    "shooting": "single shooting, Newton with halving on (x0, T), phase plane through the "
                "guess; monodromy by cvodes forward sensitivities (abstol = reltol = 1e-11)",
    "edge_tracking": "bisection of w0 (level flight, z = theta = q = 0) between recovery "
                     "within edge_horizon and divergence; shooting from the oscillation the "
                     "last recovering run lingers in, or continued from the previous mass",
    "classifier": "classify_motion(eq_tol, rel_tol, max 16 maxima per period, 3 repeats, "
                  "decay_tol 0.05)",
}


def write_figure(path, results: dict) -> None:
    """One column per gain set: w extrema, eigenvalues/Floquet, outcome counts."""
    fig, axes = file_figure((5.5 * len(results), 9.5), 3, len(results), sharex=True,
                            squeeze=False, height_ratios=[3, 2, 1.4])
    for col, (name, res) in enumerate(results.items()):
        K = res.gain
        lim = res.delta_max.as_tuple()
        lim_text = "no limits" if math.isinf(lim[0]) else f"limits +-{lim[0]:g} rad"
        res.plot(axes[:, col], label=f"gain set '{name}' ({lim_text})\n"
                 f"K(delta_e) = [{', '.join(f'{v:.3g}' for v in K[0])}]\n"
                 f"K(delta_c) = [{', '.join(f'{v:.3g}' for v in K[1])}]")
    fig.savefig(path, dpi=120)


def _outcome(mass) -> tuple:
    """What the summary merges consecutive masses on: the counts of ``(summary row,
    equilibrium row)``, the equilibrium's stability and its tail."""
    row, eq = mass
    return (row["n_equilibrium"], row["n_periodic"], row["n_other"], row["n_diverged"],
            eq["stable"], eq["tail_in_cavity"])


def summary_table(results: dict) -> str:
    """Markdown table: consecutive masses with the same outcome merged into one row."""
    head = ["gain set", "masses [kg]", "equilibrium", "periodic", "other", "diverged",
            "w_eq [m/s]", "max Re(eig) [1/s]", "tail in cavity"]
    rows = []
    for name, res in results.items():
        for key, group in itertools.groupby(zip(res.summary(), res.equilibria, strict=True),
                                            _outcome):
            members = list(group)
            m = [r["mass_kg"] for r, _ in members]
            w = [e["w_eq"] for _, e in members]
            re = [e["max_real_eig"] for _, e in members]
            n = res.numerics.seeds
            span = f"{m[0]:.4g}" if len(m) == 1 else f"{m[0]:.4g}-{m[-1]:.4g}"
            rows.append([name, span, *(f"{k}/{n}" for k in key[:4]),
                         f"{min(w):+.4f} .. {max(w):+.4f}", f"{min(re):+.3g} .. {max(re):+.3g}",
                         "yes" if key[5] else "no"])
    return markdown_table(head, rows)


def write_bifurcation(out, results: dict, *, inputs: dict, command_line: str | None = None
                      ) -> list[str]:
    """Write the study of each gain set (``{name: BifurcationResult}``) to ``out``: the
    tables, ``bifurcation.png`` and ``metadata.json`` (``inputs``: what the command was
    given).  ``orbits.csv`` only with edge tracking.  Returns the names written."""
    out = Path(out)
    files = {}
    for kind, tab in (("runs", RUNS_TABLE), ("extrema", EXTREMA_TABLE),
                      ("equilibria", EQUILIBRIA_TABLE), ("orbits", ORBITS_TABLE)):
        rows = [{"gain_set": n, **row} for n, r in results.items() for row in getattr(r, kind)]
        if rows or kind != "orbits":  # no orbits without edge tracking
            files[tab.name] = tab.write(out, rows)
    write_figure(out / "bifurcation.png", results)
    outputs = [*files, "bifurcation.png", "metadata.json"]
    numerics = next(iter(results.values())).numerics
    write_json(out / "metadata.json", metadata(
        command="bifurcation", command_line=command_line, inputs=inputs,
        gain_sets={n: r.metadata() for n, r in results.items()},
        numerics={**numerics.as_dict(), **NUMERICS}, outputs=outputs, files=files))
    return outputs
