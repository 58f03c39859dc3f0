"""``supercav-ctrl reproduce``: the paper's experiments, Table 1, the five requirements, figures."""

from __future__ import annotations

import time
from pathlib import Path

from ..report.reproduce import summary, update_doc, write_reproduction
from ..studies.experiments import (
    PAPER_TABLE1,
    RunStore,
    authority_jobs,
    authority_study,
    hardware_jobs,
    paper_jobs,
    run_jobs,
)
from .common import (
    add_engine_option,
    add_hardware_options,
    add_jobs_option,
    hardware_from,
    integer,
    number,
    prepare_out,
)
from .main import RunFailed, UsageError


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
        "DIR/report.md and DIR/metadata.json, and print our Table 1 beside the paper's. With "
        "--actuator-bandwidth/-rate/-delay, Table 1 again behind that hardware "
        "(DIR/table1_hardware.csv, DIR/spec_hardware.csv).",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory (created): tables, figures, report.md, metadata.json, "
                   "and runs/ (each finished run, for --resume)")
    p.add_argument("--seed", type=integer(0), default=0, help="seed of the payload changes")
    p.add_argument("--disturbance", type=number(), default=200.0, metavar="SIZE",
                   help="disturbance force from t = 3 s [N]")
    add_jobs_option(p, "parallel processes")
    add_engine_option(p)
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in DIR: the runs it finished are kept")
    p.add_argument("--no-designed", action="store_true",
                   help="skip the experiments with the designed (shaped, flight-path) reference")
    p.add_argument("--update-doc", type=Path, default=None, metavar="MD",
                   help="replace the generated section of this Markdown file with the report")
    add_hardware_options(p)
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    # what the experiments are run with (again behind the hardware), recorded as the inputs
    given = {"seed": args.seed, "disturbance": args.disturbance, "engine": args.engine}
    jobs = paper_jobs(**given, designed=not args.no_designed) + authority_jobs()
    hardware = hardware_from(args)
    if hardware is not None:  # Table 1 again behind the servos and delay
        jobs += hardware_jobs(hardware, **given)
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
    report, written = write_reproduction(
        out, results, authority, wall=wall, command_line=args.command_line,
        inputs={**given, "designed": not args.no_designed, "hardware": hardware})
    if args.update_doc is not None:
        update_doc(args.update_doc, report)
    if not args.quiet:
        print(summary(results, authority[1]))
        print(f"wrote in {out}: " + ", ".join([*written, "runs/"]) + f" ({wall:.0f} s)")
    failed = [r.label for r in results if r.status != "ok" and r.controller != "state-feedback"
              and "/authority/" not in r.label  # the authority check reports its own
              and "/hardware" not in r.label]  # behind hardware, a lost run is a finding
    if failed:
        raise RunFailed("runs that did not finish: " + ", ".join(failed))
    return 0


__all__ = ["register", "run_command", "PAPER_TABLE1"]
