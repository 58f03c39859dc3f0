"""The files of ``supercav-ctrl reproduce``: the paper's Table 1, its five requirements and
the actuator-authority study as tables, the paper's figures, ``report.md`` (the Markdown
``docs/reproduction.md`` carries) and ``metadata.json``."""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..runs.columns import Table, table
from ..runs.files import markdown_table, metadata, write_json
from ..runs.metrics import METRIC_UNITS
from ..studies.experiments import AUTHORITY_METRICS, VERIFIED_METRICS, spec_table, table1
from .plotting import figure_paper, numerics_caption
from .study_figures import authority_figure

__all__ = ["TABLE1", "TABLE1_DESIGNED", "TABLE1_HARDWARE", "SPEC", "SPEC_DESIGNED",
           "SPEC_HARDWARE", "AUTHORITY", "AUTHORITY_BETA",
           "write_reproduction", "report_markdown", "summary", "update_doc", "BEGIN", "END"]

#: The markers of the generated section of a Markdown file (``--update-doc``).
BEGIN = "<!-- BEGIN GENERATED: supercav-ctrl reproduce -->"
END = "<!-- END GENERATED -->"

TABLE1 = Table("reproduce", "table1.csv",
               "one scenario x controller of the paper's experiments (raw step)",
               ["scenario", "controller", "status", "<every metric>", "paper_iae", "paper_ise",
                "message"],
               {"paper_iae": ("m s", "the paper's Table 1 IAE for this scenario and "
                                     "controller (nan: not in the paper)"),
                "paper_ise": ("m^2 s", "the paper's Table 1 ISE (nan: not in the paper)")})
TABLE1_DESIGNED = Table("reproduce", "table1_designed.csv",
                        "the same with the designed (shaped) reference", TABLE1.columns)
TABLE1_HARDWARE = Table("reproduce", "table1_hardware.csv", "the same behind the hardware of "
                        "--actuator-* (raw step; a scenario marked (designed): the designed "
                        "reference)", TABLE1.columns)


@table("reproduce", "spec.csv", "one design requirement of the paper")
class SPEC:
    requirement: str
    """[text] key of the paper's design requirement"""
    description: str
    """[text] the requirement in words"""
    scenario: str
    metric: str
    """[text] the metric the requirement bounds (a column of table1.csv)"""
    test: str
    """[text] comparison the metric must pass: <, <=, > or >="""
    threshold: float
    """[unit of the metric] the bound of the requirement"""
    unit: str
    """[text] unit of the metric and of the threshold"""
    afosmc_value: float
    """[unit of the metric] the metric measured for the AFOSMC (nan: the run did not
    finish)"""
    afosmc_pass: str
    """[text] the AFOSMC: pass, fail (a failed or diverged run fails) or n/a (metric
    undefined)"""
    stwsmc_value: float
    """[unit of the metric] the metric measured for the STWSMC (as afosmc_value)"""
    stwsmc_pass: str
    """[text] the STWSMC: as afosmc_pass"""


SPEC_DESIGNED = Table("reproduce", "spec_designed.csv", "the same with the designed reference",
                      SPEC.columns)
SPEC_HARDWARE = Table("reproduce", "spec_hardware.csv", "the same behind the hardware, raw step",
                      SPEC.columns)


#: ``authority.csv``: the rows of :func:`~supercav_ctrl.studies.experiments.authority_table`
#: with each python-control re-run metric (:data:`~.experiments.VERIFIED_METRICS`) beside them.
AUTHORITY = Table(
    "reproduce", "authority.csv", "one controller x deflection limit on the raw 3 m step",
    ["controller", "delta_max", "status", *AUTHORITY_METRICS, "paper_iae", "paper_ise", "error",
     *(f"{m}_python_control" for m in VERIFIED_METRICS)],
    {f"{m}_python_control": (METRIC_UNITS[m], f"{m} re-simulated with python-control (nan "
                                              "where not re-simulated)")
     for m in VERIFIED_METRICS})


@table("reproduce", "authority_beta.csv",
       "one planing x reference x deflection limit: the AFOSMC's beta trend")
class AUTHORITY_BETA:
    planing: bool
    """[bool] planing force on (True) or switched off (False)"""
    reference: str
    """[text] raw step, or the designed (shaped) reference"""
    delta_max: float
    by_beta: float = "<metric>_beta=<beta>"
    """[the metric's] <metric> of the AFOSMC with beta = <beta> (beta 0.01, 0.05, 0.1, 0.2,
    0.3; the metrics overshoot, rise_time, settling_time, iae)"""
    overshoot_trend: str
    """[text] how the overshoot changes as beta grows: grows, falls, flat or mixed"""
    rise_trend: str
    """[text] how the rise time changes as beta grows"""


# ----------------------------------------------------------------------------- Markdown
def _cell(v) -> str:
    """A cell of the report's tables: ``not settled`` for an infinite metric (the settling
    time), ``—`` for nan, a number to 4 digits, anything else as it is (a requirement's
    ``pass``/``fail``/``n/a`` is already a word)."""
    if isinstance(v, float) and not math.isfinite(v):
        return "—" if math.isnan(v) else "not settled"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def table1_markdown(rows) -> str:
    header = ["scenario", "controller", "IAE (ours)", "IAE (paper)", "ISE (ours)",
              "ISE (paper)", "settling [s]", "overshoot [%]", "SSE [%]", "chattering [rad/s]",
              "saturated [s]", "peak Fp [N]", "attenuation [%]", "status"]
    body = [[r["scenario"], r["controller"], r["iae"], r["paper_iae"], r["ise"], r["paper_ise"],
             r["settling_time"], r["overshoot"], r["steady_state_error"], r["chattering"],
             r["time_saturated"], r["peak_planing_force"], r["disturbance_attenuation"],
             r["status"]] for r in rows]
    return markdown_table(header, body, _cell)


def spec_markdown(rows) -> str:
    header = ["requirement", "metric (scenario)", "threshold", "AFOSMC", "", "STWSMC", ""]
    body = [[r["description"], f"{r['metric']} ({r['scenario']})",
             f"{r['test']} {r['threshold']:g} {r['unit']}",
             r["afosmc_value"], r["afosmc_pass"], r["stwsmc_value"], r["stwsmc_pass"]]
            for r in rows]
    return markdown_table(header, body, _cell)


_SHORT = {"afosmc": "AFOSMC", "stwsmc": "STWSMC", "state-feedback": "SF"}


def _authority_cell(row, metric):
    """A cell of the authority table: the metric, or why the run has none (its status, or
    ``—`` where there is no run)."""
    if row is None:
        return "—"
    return row[metric] if row["status"] == "ok" else row["status"]


def authority_markdown(rows, reach, crossover, beta_rows) -> list[str]:
    """The authority section of the report: the table, where the paper's numbers would be
    reached, where the ranking flips, the python-control check and the beta trend."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    limits = sorted({r["delta_max"] for r in rows})
    by = {(r["controller"], r["delta_max"]): r for r in rows}
    spec = (("iae", "IAE"), ("ise", "ISE"), ("settling_time", "settling [s]"),
            ("overshoot", "overshoot [%]"))
    header = ["±δmax [rad]"] + [f"{_SHORT.get(c, c)} {label}" for m, label in spec
                                for c in controllers]
    body = [[d, *(_authority_cell(by.get((c, d)), m) for m, _label in spec for c in controllers)]
            for d in limits]
    out = ["### Actuator authority — the raw 3 m step against the deflection limit",
           "",
           "Paper gains, planing on, both surfaces limited to ±δmax in the actuator and in the "
           "controllers' allocation; compiled engine (`authority.csv`, `authority.png`).",
           "", markdown_table(header, body, _cell), ""]
    out += _reach(reach)
    if crossover:
        out.append("- AFOSMC and STWSMC exchange places on IAE at ±"
                   + ", ±".join(f"{x:.3g}" for x in crossover) + " rad "
                   "(the AFOSMC has the lower IAE below, the STWSMC above).")
    checked = [r for r in rows if math.isfinite(r.get("iae_python_control", math.nan))]
    if checked:
        worst = max(abs(r["iae_python_control"] - r["iae"]) / r["iae"] for r in checked)
        out.append(f"- python-control re-runs {len(checked)} of these points ("
                   + ", ".join(f"{_SHORT.get(r['controller'])} ±{r['delta_max']:g}"
                               for r in checked)
                   + f"): IAE within {worst:.1e} relative of the engine.")
    if beta_rows:
        betas = sorted(float(k.split("=")[1]) for k in beta_rows[0]
                       if k.startswith("overshoot_beta="))
        out += ["", "Fig. 5's trend against authority (AFOSMC overshoot [%] for each β; the "
                "paper: lower β overshoots more, higher β is slower):", "",
                markdown_table(["planing", "reference", "±δmax [rad]",
                                *(f"β = {b:g}" for b in betas), "overshoot with β",
                                "rise time with β"],
                               [[("on" if r["planing"] else "off"), r["reference"],
                                 r["delta_max"], *(r[f"overshoot_beta={b:g}"] for b in betas),
                                 r["overshoot_trend"], r["rise_trend"]] for r in beta_rows],
                               _cell)]
    return out


#: The metrics of the report's β sweep and adaptation tables, in their columns' order.
_BETA_METRICS = ("iae", "ise", "settling_time", "overshoot", "rise_time")
_ADAPTATION_METRICS = ("iae", "ise", "steady_state_error", "final_error")


def _experiments(results, suffix: str = "") -> str:
    """Table 1 and the requirements of the runs of ``suffix`` (the raw step: ``""``)."""
    return "\n\n".join([table1_markdown(table1(results, suffix=suffix)),
                        spec_markdown(spec_table(results, suffix=suffix))])


def report_markdown(results, authority=None, *, engine: str, wall: float,
                    command_line: str | None = None, hardware=None) -> str:
    """The report (between :data:`BEGIN` and :data:`END`): Table 1 beside the paper's, the
    requirements, Fig. 5's beta sweep, the adaptation, the authority study (``authority``:
    rows, reach, crossover, beta rows) and the designed-reference experiments."""
    beta_rows = [[r.label.split("=")[1], r.status, *(r.metrics[m] for m in _BETA_METRICS)]
                 for r in results if "/beta=" in r.label]
    by = {r.label: r for r in results}
    ref = by.get("afosmc/step", results[0])
    parts = [
        BEGIN,
        f"Generated by `{command_line or 'supercav-ctrl reproduce'}` ({engine} engine, "
        f"{wall:.0f} s wall time).",
        "",
        f"Numerics: {numerics_caption(ref.numerics)}.",
        "",
        "### Table 1 — the paper's experiments (raw 3 m step, θ_d = 0)",
        "",
        table1_markdown(table1(results)),
        "",
        "### The five requirements (paper Sec. 4), measured",
        "",
        spec_markdown(spec_table(results)),
        "",
        "### Fig. 5 — AFOSMC against the fractional order β (raw step)",
        "",
        markdown_table(["β", "status", "IAE", "ISE", "settling [s]", "overshoot [%]",
                        "rise [s]"], beta_rows, _cell),
    ]
    adapt = [[text, by[label].status, *(by[label].metrics[m] for m in _ADAPTATION_METRICS)]
             for text, label in (("paper gains γ = (0.01, 0.005)", "afosmc/mass_change"),
                                 ("no adaptation, γ = 0", "afosmc/mass_change/no-adaptation"))
             if label in by]
    if adapt:
        parts += ["", "### Adaptation — AFOSMC on the payload scenario with and without it", "",
                  markdown_table(["AFOSMC", "status", "IAE", "ISE", "SSE [%]",
                                  "final error [m]"], adapt, _cell)]
    if authority is not None:
        parts += ["", *authority_markdown(*authority)]
    if table1(results, suffix="designed"):
        parts += ["", "### The same experiments with the designed reference "
                      "(septic 1 s, flight-path pitch)", "", _experiments(results, "designed")]
    if hardware is not None:
        hw = ", ".join(f"{k} {v}" for k, v in hardware.as_dict().items())
        parts += ["", f"### The same experiments behind the hardware ({hw})", "",
                  "Raw step:", "", _experiments(results, "hardware"), "",
                  "Designed reference:", "",
                  table1_markdown(table1(results, suffix="hardware-designed"))]
    parts += ["", END]
    return "\n".join(parts)


def update_doc(path, report: str) -> None:
    """Replace the generated section of the Markdown file ``path`` with ``report`` (or add
    it at the end)."""
    path = Path(path)
    text = path.read_text() if path.exists() else ""
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    text, found = pattern.subn(lambda _m: report, text)
    if not found:
        text = text.rstrip() + "\n\n" + report + "\n"
    path.write_text(text)


def _reach(reach) -> list[str]:
    """Where each controller reaches the paper's numbers
    (:func:`~supercav_ctrl.studies.experiments.authority_reach`), one item each."""
    out = []
    for r in reach:
        where = (f"±{r['reached_at']:.3g} rad" if r["reached_at"] is not None
                 else f"not within ±{r['largest_limit']:g} rad")
        out.append(f"- {_SHORT.get(r['controller'], r['controller'])} reaches the paper's "
                   f"{r['metric'].upper()} {r['paper']:g} (ours {r['at_smallest_limit']:.4g} at "
                   f"±{r['smallest_limit']:g} rad) at {where}.")
    return out


def summary(results, reach) -> str:
    """What the command prints: the report's Table 1 and requirements, and where the
    paper's numbers are reached (``reach``: :func:`~.experiments.authority_reach`)."""
    return "\n\n".join([_experiments(results), "\n".join(_reach(reach))])


# ----------------------------------------------------------------------------- figures
def write_figures(out: Path, results) -> list[str]:
    """The paper's Fig. 3 to 11 of the runs that have them; returns the names written.

    Each figure shows the AFOSMC and STWSMC runs of its scenario (Fig. 5 the β sweep on the
    step, Fig. 9 the AFOSMC alone), with the AFOSMC's numerics and scenario, within its
    window."""
    by = {r.label: r for r in results}
    betas = {f"β = {r.label.split('=')[1]}": r.signals for r in results
             if "/beta=" in r.label and r.signals}
    step, mass, dist = ((f"afosmc/{s}", f"stwsmc/{s}")
                        for s in ("step", "mass_change", "disturbance"))
    plan = [(3, step, None), (4, step, (0, 4)), (5, step, None), (6, step, (0, 4)),
            (7, mass, None), (8, mass, None), (9, mass[:1], None),
            (10, dist, None), (11, dist, (2, 6))]
    written = []
    for number, labels, window in plan:
        runs = betas if number == 5 else {lab.split("/")[0]: by[lab].signals for lab in labels
                                          if lab in by and by[lab].signals}
        ref = by.get(labels[0])
        if runs:
            path = out / f"fig{number}.png"
            figure_paper(number, runs, ref.numerics if ref else {}, path, window=window,
                         scenario=ref.scenario if ref else None)
            written.append(path.name)
    return written


# ----------------------------------------------------------------------------- all files
def write_reproduction(out, results, authority, *, inputs: dict, wall: float,
                       command_line: str | None = None) -> tuple[str, list[str]]:
    """Write the tables, the figures, ``report.md`` and ``metadata.json`` to ``out``.

    Parameters
    ----------
    out : path
        An existing directory.
    results : list of RunResult
        The paper's runs (:func:`~supercav_ctrl.studies.experiments.paper_jobs`).
    authority : tuple
        ``(rows, reach, crossover, beta_rows)`` of the authority study, the rows with
        their python-control re-runs (``iae_python_control``, ...).
    inputs : dict
        ``seed``, ``disturbance``, ``engine``, ``designed`` (the designed-reference
        experiments were run) and ``hardware`` (a Hardware: its experiments were run).
    wall : float
        Wall time of the runs [s].
    command_line : str, optional
        The command, as typed.

    Returns
    -------
    (str, list of str)
        The report's Markdown and the names of the files written.
    """
    out = Path(out)
    rows, reach, crossover, beta_rows = authority
    tables = [(TABLE1, table1(results)), (SPEC, spec_table(results))]
    if inputs["designed"]:
        tables += [(TABLE1_DESIGNED, table1(results, suffix="designed")),
                   (SPEC_DESIGNED, spec_table(results, suffix="designed"))]
    if inputs.get("hardware") is not None:
        hw_rows = table1(results, suffix="hardware") + [
            {**r, "scenario": f"{r['scenario']} (designed)"}
            for r in table1(results, suffix="hardware-designed")]
        tables += [(TABLE1_HARDWARE, hw_rows),
                   (SPEC_HARDWARE, spec_table(results, suffix="hardware"))]
    tables += [(AUTHORITY, rows), (AUTHORITY_BETA, beta_rows)]
    files = {t.name: t.write(out, t_rows) for t, t_rows in tables}
    figures = write_figures(out, results)
    verified = {(r["controller"], r["delta_max"]): {m: r[f"{m}_python_control"]
                                                     for m in VERIFIED_METRICS}
                for r in rows if math.isfinite(r["iae_python_control"])}
    authority_figure(rows, out / "authority.png", verified=verified)
    figures.append("authority.png")
    report = report_markdown(results, authority, engine=inputs["engine"], wall=wall,
                             command_line=command_line, hardware=inputs.get("hardware"))
    (out / "report.md").write_text(report + "\n")
    write_json(out / "metadata.json", metadata(
        command="reproduce", command_line=command_line, inputs=inputs,
        runs=[{"label": r.label, "status": r.status, "message": r.message,
               "scenario": r.scenario.as_dict(), "numerics": r.numerics} for r in results],
        authority={"reach": reach, "crossover_iae": crossover, "engine": "casadi",
                   "verified_with": "python-control"},
        figures=figures, wall_time=wall, files=files))
    return report, [*files, *figures, "report.md", "metadata.json"]
