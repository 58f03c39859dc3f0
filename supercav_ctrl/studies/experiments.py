"""The paper's experiments: the runs of ``reproduce``, Table 1 and the five requirements.

:func:`paper_jobs` lists the runs of ``supercav-ctrl reproduce`` and
:func:`run_jobs` executes them (in parallel processes, with a progress bar;
each is :func:`~supercav_ctrl.studies.runs.run`); :func:`table1` and
:func:`spec_table` turn the results into the paper's Table 1 and its five
design requirements, measured on our model.
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from ..loop import scenarios as scen
from .runs import RunResult, run

__all__ = ["PAPER_TABLE1", "REQUIREMENTS", "Job", "paper_jobs", "run_jobs", "table1",
           "spec_table"]

#: The paper's Table 1 (IAE, ISE) by (scenario, controller).
PAPER_TABLE1 = {
    ("step", "afosmc"): (0.4794, 0.9475), ("step", "stwsmc"): (1.1846, 2.4946),
    ("mass_change", "afosmc"): (0.5161, 0.9480), ("mass_change", "stwsmc"): (1.3415, 2.6109),
    ("disturbance", "afosmc"): (0.5144, 0.9492), ("disturbance", "stwsmc"): (1.5867, 2.6713),
}


@dataclasses.dataclass(frozen=True)
class Job:
    """What :func:`run_jobs` runs: a controller (by name and options) on a scenario."""

    label: str
    controller: str
    scenario: scen.Scenario
    options: tuple = ()  #: controller keyword arguments as ((name, value), ...)
    engine: str = "python-control"
    planing: bool = True


def _run_job(job: Job) -> RunResult:
    return run(job.controller, job.scenario, engine=job.engine, planing=job.planing,
               label=job.label, **dict(job.options))


def run_jobs(jobs, *, n_jobs: int | None = None, progress: bool = True, desc: str = "runs"):
    """Run jobs in ``n_jobs`` processes (default: all cores); results in job order."""
    jobs = list(jobs)
    n_jobs = n_jobs or os.cpu_count() or 1
    results = [None] * len(jobs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=desc, unit="run")
    try:
        if n_jobs == 1:
            for i, job in enumerate(jobs):
                results[i] = _run_job(job)
                if bar:
                    bar.update()
        else:
            with ProcessPoolExecutor(max_workers=n_jobs) as pool:
                futures = {pool.submit(_run_job, job): i for i, job in enumerate(jobs)}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    if bar:
                        bar.update()
    finally:
        if bar:
            bar.close()
    return results


def paper_jobs(*, seed: int = 0, disturbance: float = 200.0, betas=(0.01, 0.05, 0.1, 0.2, 0.3),
               engine: str = "python-control", designed: bool = True) -> list[Job]:
    """The runs of ``reproduce``: Table 1 (both controllers, three scenarios), the
    beta sweep of Fig. 5, the state-feedback baseline, and the same experiments
    with the designed reference (septic 1 s, flight-path pitch) if ``designed``."""
    base = {"step": scen.step(), "mass_change": scen.mass_change(seed),
            "disturbance": scen.disturbance(disturbance)}
    jobs = [Job(f"{c}/{name}", c, s, engine=engine)
            for name, s in base.items() for c in ("afosmc", "stwsmc", "state-feedback")]
    sweep = scen.beta_sweep(betas)
    jobs += [Job(f"afosmc/beta={b:g}", "afosmc", sweep.scenario, (("beta", b),), engine)
             for b in sweep.betas]
    jobs.append(Job("afosmc/mass_change/no-adaptation", "afosmc", base["mass_change"],
                    (("gamma1", 0.0), ("gamma2", 0.0)), engine))
    if designed:
        kw = dict(shape="septic", time=1.0, pitch="flight-path")
        shaped = {"step": scen.step(**kw), "mass_change": scen.mass_change(seed, **kw),
                  "disturbance": scen.disturbance(disturbance, **kw)}
        jobs += [Job(f"{c}/{name}/designed", c, s.replace(name=name), engine=engine)
                 for name, s in shaped.items() for c in ("afosmc", "stwsmc")]
    return jobs


# ----------------------------------------------------------------------------- tables
def table1(results, *, suffix: str = "") -> list[dict]:
    """One row per scenario x controller: every metric, status, and the paper's IAE/ISE."""
    rows = []
    for r in results:
        parts = r.label.split("/")
        if len(parts) < 2 or parts[1].startswith("beta") or "/".join(parts[2:]) != suffix:
            continue
        paper = PAPER_TABLE1.get((parts[1], parts[0]), (math.nan, math.nan))
        row = {"scenario": parts[1], "controller": parts[0], "status": r.status}
        row.update(r.metrics)
        row["paper_iae"], row["paper_ise"] = paper
        row["message"] = r.message
        rows.append(row)
    return rows


#: The paper's five design requirements: (key, text, scenario, metric, test, threshold).
REQUIREMENTS = (
    ("settling", "settling time < 0.4 s for a 3 m step", "step", "settling_time", "<", 0.4),
    ("overshoot", "no overshoot (<= 0.1 %, numerical tolerance)", "step", "overshoot", "<=", 0.1),
    ("mass_error", "steady-state error < 5 % under mass change", "mass_change",
     "steady_state_error", "<", 5.0),
    ("chattering", "low or no chattering in steady state (< 0.1 rad/s total variation)", "step",
     "chattering", "<", 0.1),
    ("attenuation", "disturbance attenuation >= 70 %", "disturbance", "disturbance_attenuation",
     ">=", 0.7),
)


def spec_table(results, controllers=("afosmc", "stwsmc"), *, suffix: str = "") -> list[dict]:
    """Each requirement with the measured value and pass/fail per controller."""
    by = {tuple(r.label.split("/")[:2]): r for r in results
          if "/".join(r.label.split("/")[2:]) == suffix}
    rows = []
    for key, text, scenario, metric, op, thr in REQUIREMENTS:
        row = {"requirement": key, "description": text, "scenario": scenario, "metric": metric,
               "threshold": f"{op} {thr:g}"}
        for c in controllers:
            r = by.get((c, scenario))
            v = r.metrics[metric] if r is not None and r.status == "ok" else math.nan
            ok = (v < thr if op == "<" else v <= thr if op == "<=" else v >= thr) \
                if np.isfinite(v) else False
            row[f"{c}_value"] = v
            row[f"{c}_pass"] = bool(ok)
        rows.append(row)
    return rows
