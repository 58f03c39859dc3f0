"""``supercav-ctrl reproduce``: the paper's experiments, Table 1, the five requirements, figures."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

from ..report.plotting import figure_paper
from ..report.study_figures import authority_figure
from ..runs.columns import file_entry
from ..runs.files import metadata, write_json, write_rows
from ..runs.metrics import METRIC_KEYS
from ..runs.simulation import ENGINES
from ..studies.experiments import (
    PAPER_TABLE1,
    RunStore,
    authority_crossover,
    authority_jobs,
    authority_reach,
    authority_table,
    beta_authority,
    paper_jobs,
    run_jobs,
    spec_table,
    table1,
)
from .common import integer, number, prepare_out
from .main import HelpFormatter, RunFailed, UsageError, add_common

BEGIN = "<!-- BEGIN GENERATED: supercav-ctrl reproduce -->"
END = "<!-- END GENERATED -->"


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run the paper's experiments and write Table 1, the requirements and figures",
        description="Run AFOSMC and STWSMC (and the state-feedback baseline) on the paper's "
        "three scenarios, the beta sweep of Fig. 5, and the same experiments with the "
        "designed reference; the same step against the deflection limit (0.35 to 6 rad, "
        "compiled engine, a few points re-run with python-control) and the beta trend "
        "against it; write DIR/table1.csv, DIR/spec.csv, DIR/authority.csv, "
        "DIR/authority_beta.csv, DIR/fig3.png ... DIR/fig11.png, DIR/authority.png, "
        "DIR/report.md and DIR/metadata.json, and print our Table 1 beside the paper's.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory (created): tables, figures, report.md, metadata.json, "
                   "and runs/ (each finished run, for --resume)")
    p.add_argument("--seed", type=integer(0), default=0, help="seed of the payload changes")
    p.add_argument("--disturbance", type=number(), default=200.0, metavar="SIZE",
                   help="disturbance force from t = 3 s [N]")
    p.add_argument("--jobs", type=integer(1, 256), default=None, metavar="J",
                   help="parallel processes (default: all cores)")
    p.add_argument("--engine", choices=ENGINES, default="python-control",
                   help="python-control's input_output_response (the reference), the loop "
                   "compiled into one python-control system, or the casadi engine")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in DIR: the runs it finished are kept")
    p.add_argument("--no-designed", action="store_true",
                   help="skip the experiments with the designed (shaped, flight-path) reference")
    p.add_argument("--update-doc", type=Path, default=None, metavar="MD",
                   help="replace the generated section of this Markdown file with the report")
    add_common(p)
    p.set_defaults(func=run_command)


def _fmt(v, nd=4):
    if isinstance(v, bool):
        return "pass" if v else "FAIL"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if math.isinf(v):
            return "not settled"
        return f"{v:.{nd}g}"
    return str(v)


def markdown_table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def table1_markdown(rows) -> str:
    header = ["scenario", "controller", "IAE (ours)", "IAE (paper)", "ISE (ours)",
              "ISE (paper)", "settling [s]", "overshoot [%]", "SSE [%]", "chattering [rad/s]",
              "saturated [s]", "peak Fp [N]", "attenuation [%]", "status"]
    body = [[r["scenario"], r["controller"], r["iae"], r["paper_iae"], r["ise"], r["paper_ise"],
             r["settling_time"], r["overshoot"], r["steady_state_error"], r["chattering"],
             r["time_saturated"], r["peak_planing_force"], r["disturbance_attenuation"],
             r["status"]] for r in rows]
    return markdown_table(header, body)


def spec_markdown(rows) -> str:
    header = ["requirement", "metric (scenario)", "threshold", "AFOSMC", "", "STWSMC", ""]
    body = [[r["description"], f"{r['metric']} ({r['scenario']})",
             f"{r['test']} {r['threshold']:g} {r['unit']}",
             r["afosmc_value"], r["afosmc_pass"], r["stwsmc_value"], r["stwsmc_pass"]]
            for r in rows]
    return markdown_table(header, body)


def authority_markdown(rows, reach, crossover, beta_rows) -> list[str]:
    """The authority section of the report: the table, where the paper's numbers would be
    reached, where the ranking flips, the python-control check and the beta trend."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    limits = sorted({r["delta_max"] for r in rows})
    by = {(r["controller"], r["delta_max"]): r for r in rows}
    short = {"afosmc": "AFOSMC", "stwsmc": "STWSMC", "state-feedback": "SF"}
    spec = (("iae", "IAE"), ("ise", "ISE"), ("settling_time", "settling [s]"),
            ("overshoot", "overshoot [%]"))
    header = ["±δmax [rad]"] + [f"{short.get(c, c)} {label}" for m, label in spec
                                for c in controllers]
    body = []
    for d in limits:
        line = [d]
        for m, _label in spec:
            for c in controllers:
                r = by.get((c, d))
                line.append(r[m] if r is not None and r["status"] == "ok"
                            else (r["status"] if r is not None else "—"))
        body.append(line)
    out = ["### Actuator authority — the raw 3 m step against the deflection limit",
           "",
           "Paper gains, planing on, both surfaces limited to ±δmax in the actuator and in the "
           "controllers' allocation; compiled engine (`authority.csv`, `authority.png`).",
           "", markdown_table(header, body), ""]
    for r in reach:
        where = (f"±{r['reached_at']:.3g} rad" if r["reached_at"] is not None
                 else f"not within ±{r['largest_limit']:g} rad")
        out.append(f"- {short.get(r['controller'], r['controller'])} reaches the paper's "
                   f"{r['metric'].upper()} {r['paper']:g} (ours {r['at_smallest_limit']:.4g} at "
                   f"±{r['smallest_limit']:g} rad) at {where}.")
    if crossover:
        out.append("- AFOSMC and STWSMC exchange places on IAE at ±"
                   + ", ±".join(f"{x:.3g}" for x in crossover) + " rad "
                   "(the AFOSMC has the lower IAE below, the STWSMC above).")
    checked = [r for r in rows if math.isfinite(r.get("iae_python_control", math.nan))]
    if checked:
        worst = max(abs(r["iae_python_control"] - r["iae"]) / r["iae"] for r in checked)
        out.append(f"- python-control re-runs {len(checked)} of these points ("
                   + ", ".join(f"{short.get(r['controller'])} ±{r['delta_max']:g}"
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
                                 r["overshoot_trend"], r["rise_trend"]] for r in beta_rows])]
    return out


def report_markdown(results, args, numerics_line: str, wall: float, authority=None) -> str:
    t1, t1d = table1(results), table1(results, suffix="designed")
    sp, spd = spec_table(results), spec_table(results, suffix="designed")
    beta_rows = [[r.label.split("=")[1], r.status, r.metrics["iae"], r.metrics["ise"],
                  r.metrics["settling_time"], r.metrics["overshoot"], r.metrics["rise_time"]]
                 for r in results if "/beta=" in r.label]
    parts = [
        BEGIN,
        f"Generated by `supercav-ctrl reproduce --out {args.out} --seed {args.seed} "
        f"--disturbance {args.disturbance:g}` ({args.engine} engine, {wall:.0f} s wall time).",
        "",
        f"Numerics: {numerics_line}.",
        "",
        "### Table 1 — the paper's experiments (raw 3 m step, θ_d = 0)",
        "",
        table1_markdown(t1),
        "",
        "### The five requirements (paper Sec. 4), measured",
        "",
        spec_markdown(sp),
        "",
        "### Fig. 5 — AFOSMC against the fractional order β (raw step)",
        "",
        markdown_table(["β", "status", "IAE", "ISE", "settling [s]", "overshoot [%]",
                        "rise [s]"], beta_rows),
    ]
    adapt = [[label, by.status, by.metrics["iae"], by.metrics["ise"],
              by.metrics["steady_state_error"], by.metrics["final_error"]]
             for label, by in (("paper gains γ = (0.01, 0.005)", _find(results,
                                                                     "afosmc/mass_change")),
                               ("no adaptation, γ = 0", _find(results,
                                                             "afosmc/mass_change/no-adaptation")))
             if by is not None]
    if adapt:
        parts += ["", "### Adaptation — AFOSMC on the payload scenario with and without it", "",
                  markdown_table(["AFOSMC", "status", "IAE", "ISE", "SSE [%]",
                                  "final error [m]"], adapt)]
    if authority is not None:
        parts += ["", *authority_markdown(*authority)]
    if t1d:
        parts += ["", "### The same experiments with the designed reference "
                      "(septic 1 s, flight-path pitch)", "", table1_markdown(t1d), "",
                  spec_markdown(spd)]
    parts += ["", END]
    return "\n".join(parts)


def _find(results, label):
    return next((r for r in results if r.label == label), None)


def update_doc(path: Path, report: str) -> None:
    text = path.read_text() if path.exists() else ""
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: report, text)
    else:
        text = text.rstrip() + "\n\n" + report + "\n"
    path.write_text(text)


def write_figures(out: Path, results) -> list[str]:
    by = {r.label: r for r in results}
    written = []

    def sig(*labels):
        return {lab.split("/")[0]: by[lab].signals for lab in labels
                if lab in by and by[lab].signals}

    def numerics(label):
        return by[label].numerics if label in by else {}

    def scenario(label):
        return by[label].scenario if label in by else None

    plan = [
        (3, sig("afosmc/step", "stwsmc/step"), "afosmc/step", None),
        (4, sig("afosmc/step", "stwsmc/step"), "afosmc/step", (0, 4)),
        (6, sig("afosmc/step", "stwsmc/step"), "afosmc/step", (0, 4)),
        (7, sig("afosmc/mass_change", "stwsmc/mass_change"), "afosmc/mass_change", None),
        (8, sig("afosmc/mass_change", "stwsmc/mass_change"), "afosmc/mass_change", None),
        (9, sig("afosmc/mass_change"), "afosmc/mass_change", None),
        (10, sig("afosmc/disturbance", "stwsmc/disturbance"), "afosmc/disturbance", None),
        (11, sig("afosmc/disturbance", "stwsmc/disturbance"), "afosmc/disturbance", (2, 6)),
    ]
    betas = {f"β = {r.label.split('=')[1]}": r.signals for r in results
             if "/beta=" in r.label and r.signals}
    plan.insert(2, (5, betas, "afosmc/step", None))
    for fig_no, runs, nlabel, window in plan:
        if runs:
            path = out / f"fig{fig_no}.png"
            figure_paper(fig_no, runs, numerics(nlabel), path, window=window,
                         scenario=scenario(nlabel))
            written.append(path.name)
    return written


def authority_study(results, jobs=None):
    """The authority rows (engine) with the python-control re-runs of ``results`` merged
    in (``iae_python_control``, ...), where the paper's values are reached, where the
    ranking flips, and the beta trend."""
    rows = authority_table(jobs=jobs)
    for r in results:
        parts = r.label.split("/")
        if len(parts) == 3 and parts[1] == "authority":
            d = float(parts[2].split("=")[1])
            for row in rows:
                if row["controller"] == parts[0] and row["delta_max"] == d:
                    for m in ("iae", "ise", "settling_time", "overshoot"):
                        row[f"{m}_python_control"] = r.metrics[m] if r.status == "ok" \
                            else math.nan
    for row in rows:
        for m in ("iae", "ise", "settling_time", "overshoot"):
            row.setdefault(f"{m}_python_control", math.nan)
    return rows, authority_reach(rows), authority_crossover(rows), beta_authority(jobs=jobs)


def run_command(args) -> int:
    jobs = paper_jobs(seed=args.seed, disturbance=args.disturbance, engine=args.engine,
                      designed=not args.no_designed) + authority_jobs()
    if args.update_doc is not None and not args.update_doc.is_file():
        raise UsageError(f"--update-doc {args.update_doc}: no such Markdown file")
    out = prepare_out(args.out)
    if (out / "runs").exists() and any((out / "runs").glob("*.pkl")) and not args.resume:
        raise UsageError(f"--out {out} holds the runs of an earlier reproduce: pass --resume "
                         f"to continue it, or choose another --out")
    t0 = time.perf_counter()
    results = run_jobs(jobs, n_jobs=args.jobs, progress=not args.quiet, desc="reproduce",
                       store=RunStore(out / "runs"))
    authority = authority_study(results, jobs=args.jobs)
    wall = time.perf_counter() - t0
    cols = ["scenario", "controller", "status", *METRIC_KEYS, "paper_iae", "paper_ise",
            "message"]
    files = {"table1.csv": write_rows(out / "table1.csv", table1(results), cols),
             "spec.csv": write_rows(out / "spec.csv", spec_table(results))}
    if not args.no_designed:
        files["table1_designed.csv"] = write_rows(out / "table1_designed.csv",
                                                  table1(results, suffix="designed"), cols)
        files["spec_designed.csv"] = write_rows(out / "spec_designed.csv",
                                                spec_table(results, suffix="designed"))
    auth_rows = authority[0]
    files["authority.csv"] = write_rows(out / "authority.csv", auth_rows)
    files["authority_beta.csv"] = write_rows(out / "authority_beta.csv", authority[3])
    tables = list(files)
    figures = write_figures(out, results)
    verified = {(r["controller"], r["delta_max"]): {m: r[f"{m}_python_control"] for m in
                                                     ("iae", "ise", "settling_time",
                                                      "overshoot")}
                for r in auth_rows if math.isfinite(r["iae_python_control"])}
    authority_figure(auth_rows, out / "authority.png", verified=verified)
    figures.append("authority.png")
    from ..report.plotting import numerics_caption

    ref = next((r for r in results if r.label == "afosmc/step"), results[0])
    numerics_line = numerics_caption(ref.numerics)
    report = report_markdown(results, args, numerics_line, wall, authority)
    (out / "report.md").write_text(report + "\n")
    write_json(out / "metadata.json", metadata(
        command={"seed": args.seed, "disturbance": args.disturbance, "engine": args.engine,
                 "designed": not args.no_designed},
        runs=[{"label": r.label, "status": r.status, "message": r.message,
               "scenario": r.scenario.as_dict(), "numerics": r.numerics} for r in results],
        authority={"reach": authority[1], "crossover_iae": authority[2],
                   "engine": "casadi", "verified_with": "python-control"},
        figures=figures, wall_time=wall,
        files={name: file_entry("reproduce", name, columns) for name, columns in files.items()}))
    if args.update_doc is not None:
        update_doc(args.update_doc, report)
    if not args.quiet:
        print("Table 1 (ours beside the paper's; raw 3 m step, theta_d = 0):")
        print(f"  {'scenario':<12}{'controller':<16}{'IAE':>9}{'paper':>9}{'ISE':>9}"
              f"{'paper':>9}  status")
        for r in table1(results):
            print(f"  {r['scenario']:<12}{r['controller']:<16}{r['iae']:9.4f}"
                  f"{r['paper_iae']:9.4f}{r['ise']:9.4f}{r['paper_ise']:9.4f}  {r['status']}")
        print("Requirements:")
        for r in spec_table(results):
            print(f"  {r['description']:<66} AFOSMC {_fmt(r['afosmc_value']):>10} "
                  f"{_fmt(r['afosmc_pass'])}   STWSMC {_fmt(r['stwsmc_value']):>10} "
                  f"{_fmt(r['stwsmc_pass'])}")
        for r in authority[1]:
            where = f"+-{r['reached_at']:.3g} rad" if r["reached_at"] is not None else "never"
            print(f"  {r['controller']} reaches the paper's {r['metric'].upper()} "
                  f"{r['paper']:g} at {where}")
        print(f"wrote in {out}: " + ", ".join([*tables, *figures, "report.md", "metadata.json",
                                                "runs/"]) + f" ({wall:.0f} s)")
    failed = [r.label for r in results if r.status != "ok" and r.controller != "state-feedback"
              and "/authority/" not in r.label]  # the authority check reports its own
    if failed:
        raise RunFailed("runs that did not finish: " + ", ".join(failed))
    return 0


__all__ = ["register", "run_command", "PAPER_TABLE1"]
