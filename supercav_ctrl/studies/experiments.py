"""The paper's experiments: the runs of ``reproduce``, Table 1 and the five requirements.

:func:`paper_jobs` lists the runs of ``supercav-ctrl reproduce`` and
:func:`run_jobs` executes them (the batch driver, on worker processes, with a
progress bar; each is :func:`~supercav_ctrl.runs.simulation.run`); :func:`table1` and
:func:`spec_table` turn the results into the paper's Table 1 and its five
design requirements, measured on our model.  :func:`authority_table` flies the
controllers on the same step against the deflection limit (the compiled engine),
:func:`authority_reach` and :func:`authority_crossover` read where the paper's
numbers and its ranking would be reached, and :func:`beta_authority` repeats the
beta trend of Fig. 5 at several limits, with and without planing, on the raw
and the designed reference.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os

import numpy as np

from ..loop import scenarios as scen
from ..model.errors import check_choice
from ..runs.batch import run_batch
from ..runs.metrics import METRIC_KEYS, METRIC_UNITS
from ..runs.simulation import RunResult, run
from ..runs.store import RunStore
from .design import DesignSpace
from .sweep import sweep

__all__ = ["RunStore", "PAPER_TABLE1", "REQUIREMENTS", "REQUIREMENT_TESTS", "requirement_met",
           "Job", "paper_jobs", "run_jobs", "table1", "spec_table", "AUTHORITY_LIMITS",
           "AUTHORITY_CONTROLLERS", "AUTHORITY_VERIFY", "authority_table", "authority_jobs",
           "authority_reach", "authority_crossover", "beta_authority", "BETA_AUTHORITY_LIMITS",
           "authority_study", "VERIFIED_METRICS", "AUTHORITY_METRICS", "hardware_jobs"]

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
    hardware: object = None  #: the servos and delay it flies behind (a Hardware; None: ideal)


def _run_job(job: Job) -> RunResult:
    """The job's run, on the loop a study wires for its controller, plant and hardware."""
    space = DesignSpace(job.controller, job.scenario, planing=job.planing,
                        settings={**dict(job.options), "hardware": job.hardware})
    return run(space.loop, job.scenario, engine=job.engine, label=job.label)


def _run_jobs(_shared, items, _threads) -> list:
    """The batch's work: each ``(index, job)`` run, kept with its job."""
    return [(i, (job, _run_job(job))) for i, job in items]


def _lost_job(jobs, i, reason):
    """What job ``i`` gives when the batch lost its run (``reason``): a failed run."""
    job = jobs[i]
    return job, RunResult(job.label, job.controller, job.scenario, "failed",
                          dict.fromkeys(METRIC_KEYS, math.nan), {}, {}, reason)


def run_jobs(jobs, *, n_jobs: int | None = None, progress: bool = True, desc: str = "runs",
             store: RunStore | None = None) -> list[RunResult]:
    """Run jobs in ``n_jobs`` worker processes (default: all cores) with the batch driver
    (:func:`~supercav_ctrl.runs.batch.run_batch`); results in job order.

    With ``store``, each finished run is kept on disk as it finishes, and the runs
    the store already holds for the same jobs are not run again (resume).
    """
    jobs = list(jobs)
    n_jobs = n_jobs or os.cpu_count() or 1
    kept = {i: r for i, job in enumerate(jobs)
            if store is not None and (r := store.load(i, job)) is not None}
    todo = [[(i, job)] for i, job in enumerate(jobs) if i not in kept]
    done = run_batch(todo, _run_jobs, parallel="processes" if n_jobs > 1 else "threads",
                     jobs=n_jobs, store=store, lost=functools.partial(_lost_job, jobs),
                     progress=desc if progress else None, finished=len(kept), total=len(jobs))
    return [kept[i] if i in kept else done[i][1] for i in range(len(jobs))]


#: The designed reference of the paper's experiments: septic 1 s, flight-path pitch.
_DESIGNED = dict(shape="septic", time=1.0, pitch="flight-path")


def _table1_scenarios(seed, disturbance, **reference) -> dict:
    """Table 1's three scenarios (``reference``: the reference's shape and pitch)."""
    return {"step": scen.step(**reference), "mass_change": scen.mass_change(seed, **reference),
            "disturbance": scen.disturbance(disturbance, **reference)}


def paper_jobs(*, seed: int = 0, disturbance: float = 200.0, betas=(0.01, 0.05, 0.1, 0.2, 0.3),
               engine: str = "python-control", designed: bool = True) -> list[Job]:
    """The runs of ``reproduce``: Table 1 (both controllers, three scenarios), the
    beta sweep of Fig. 5, the state-feedback baseline, and the same experiments
    with the designed reference (septic 1 s, flight-path pitch) if ``designed``."""
    base = _table1_scenarios(seed, disturbance)
    jobs = [Job(f"{c}/{name}", c, s, engine=engine)
            for name, s in base.items() for c in ("afosmc", "stwsmc", "state-feedback")]
    sweep = scen.beta_sweep(betas)
    jobs += [Job(f"afosmc/beta={b:g}", "afosmc", sweep.scenario, (("beta", b),), engine)
             for b in sweep.betas]
    jobs.append(Job("afosmc/mass_change/no-adaptation", "afosmc", base["mass_change"],
                    (("gamma1", 0.0), ("gamma2", 0.0)), engine))
    if designed:
        jobs += [Job(f"{c}/{name}/designed", c, s.replace(name=name), engine=engine)
                 for name, s in _table1_scenarios(seed, disturbance, **_DESIGNED).items()
                 for c in ("afosmc", "stwsmc")]
    return jobs


def hardware_jobs(hardware, *, seed: int = 0, disturbance: float = 200.0,
                  engine: str = "python-control") -> list[Job]:
    """Table 1's runs (AFOSMC and STWSMC, the three scenarios, raw and designed reference)
    behind ``hardware`` (a :class:`~supercav_ctrl.loop.hardware.Hardware`), labelled
    ``CONTROLLER/SCENARIO/hardware`` and ``.../hardware-designed``."""
    return [Job(f"{c}/{name}/{suffix}", c, s.replace(name=name), engine=engine,
                hardware=hardware)
            for suffix, ref in (("hardware", {}), ("hardware-designed", _DESIGNED))
            for name, s in _table1_scenarios(seed, disturbance, **ref).items()
            for c in ("afosmc", "stwsmc")]


# ----------------------------------------------------------------------------- tables
def table1(results, *, suffix: str = "") -> list[dict]:
    """One row per scenario x controller: every metric, status, and the paper's IAE/ISE."""
    rows = []
    for r in results:
        parts = r.label.split("/")
        if len(parts) < 2 or parts[1].startswith("beta") or "/".join(parts[2:]) != suffix:
            continue
        paper = PAPER_TABLE1.get((parts[1], parts[0]), (math.nan, math.nan))
        rows.append({"scenario": parts[1], "controller": parts[0], "status": r.status,
                     **r.metrics, "paper_iae": paper[0], "paper_ise": paper[1],
                     "message": r.message})
    return rows


#: The paper's five design requirements: (key, text, scenario, metric, test, threshold).
#: ``scenario`` is the experiment of the paper the requirement is judged on
#: (:func:`spec_table`); a robustness study judges each on its own scenario.
REQUIREMENTS = (
    ("settling", "settling time < 0.4 s for a 3 m step", "step", "settling_time", "<", 0.4),
    ("overshoot", "no overshoot (<= 0.1 %, numerical tolerance)", "step", "overshoot", "<=", 0.1),
    ("mass_error", "steady-state error < 5 % under mass change", "mass_change",
     "steady_state_error", "<", 5.0),
    ("chattering", "low or no chattering in steady state (< 0.1 rad/s total variation)", "step",
     "chattering", "<", 0.1),
    ("attenuation", "disturbance attenuation >= 70 %", "disturbance", "disturbance_attenuation",
     ">=", 70.0),
)


#: Comparisons a requirement may make.
REQUIREMENT_TESTS = ("<", "<=", ">", ">=")


def requirement_met(test: str, threshold: float, value: float) -> bool | None:
    """Whether ``value`` passes ``test threshold`` (``"<"``, ``"<="``, ``">"``, ``">="``).

    ``inf`` is a value (a settling time that never came fails ``< 0.4``); NaN --
    a metric undefined on the run (no disturbance to attenuate, no steady-state
    window) -- gives None.
    """
    check_choice("requirement test", test, tuple(REQUIREMENT_TESTS))
    if math.isnan(value):
        return None
    return bool(value < threshold if test == "<" else value <= threshold if test == "<="
                else value > threshold if test == ">" else value >= threshold)


def spec_table(results, controllers=("afosmc", "stwsmc"), *, suffix: str = "") -> list[dict]:
    """Each requirement -- its test and threshold, the metric's unit -- with the measured
    value and ``pass``/``fail``/``n/a`` per controller (a run that did not finish fails;
    ``n/a``: the metric is undefined on the run), from the runs' :func:`table1` rows."""
    by = {(r["controller"], r["scenario"]): r for r in table1(results, suffix=suffix)}
    rows = []
    for key, text, scenario, metric, op, thr in REQUIREMENTS:
        row = {"requirement": key, "description": text, "scenario": scenario, "metric": metric,
               "test": op, "threshold": float(thr), "unit": METRIC_UNITS[metric]}
        for c in controllers:
            r = by.get((c, scenario))
            ok = r is not None and r["status"] == "ok"
            v = r[metric] if ok else math.nan
            met = requirement_met(op, thr, v) if ok else False
            row[f"{c}_value"] = v
            row[f"{c}_pass"] = "n/a" if met is None else "pass" if met else "fail"
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------- authority
#: Deflection limits of the authority study [rad]: from the default 0.35 to 6.
AUTHORITY_LIMITS = (0.35, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)
#: The controllers of the authority study (paper gains; the baseline's LQR).
AUTHORITY_CONTROLLERS = ("afosmc", "stwsmc", "state-feedback")
#: Limits at which the authority rows are re-simulated with python-control [rad].
AUTHORITY_VERIFY = (1.0, 5.0)
#: Limits of the beta trend against authority [rad].
BETA_AUTHORITY_LIMITS = (0.35, 1.0, 2.0, 5.0)

#: The metrics of the authority rows: the paper's comparison and a few that explain it.
AUTHORITY_METRICS = ("iae", "ise", "settling_time", "overshoot", "rise_time", "time_saturated",
                     "max_deflection", "peak_planing_force")


def authority_table(limits=AUTHORITY_LIMITS, controllers=AUTHORITY_CONTROLLERS, *,
                    scenario=None, jobs: int | None = None, progress: bool = False) -> list[dict]:
    """Each controller on the raw 3 m step (planing on) against the deflection limit.

    ``delta_max`` sets both surfaces' limit, in the actuator and in the
    controller's allocation (:class:`~supercav_ctrl.studies.design.DesignSpace`);
    the gains are the paper's.  One sweep per controller on the compiled engine.
    Rows: ``controller``, ``delta_max`` [rad], ``status``, the metrics of the
    paper's comparison and a few that explain them (:data:`AUTHORITY_METRICS`), the
    paper's Table 1 IAE and ISE of the step, and the error of a point that did not
    finish.
    """
    scenario = scenario if scenario is not None else scen.step()
    rows = []
    for c in controllers:
        table = sweep(c, scenario, {"delta_max": [float(d) for d in limits]}, jobs=jobs,
                      progress=progress)
        paper = PAPER_TABLE1.get((scenario.name, c), (math.nan, math.nan))
        for r in table:
            rows.append({"controller": c, "delta_max": r["delta_max"], "status": r["status"],
                         **{m: r[m] for m in AUTHORITY_METRICS},
                         "paper_iae": paper[0], "paper_ise": paper[1], "error": r["error"]})
    return rows


def authority_jobs(limits=AUTHORITY_VERIFY, controllers=("afosmc", "stwsmc"), *,
                   engine: str = "python-control") -> list[Job]:
    """python-control runs of a few rows of :func:`authority_table` (labels
    ``CONTROLLER/authority/delta_max=D``), to check the engine there."""
    return [Job(f"{c}/authority/delta_max={d:g}", c, scen.step(), (("delta_max", float(d)),),
                engine) for c in controllers for d in limits]


def _curve(rows, controller, metric):
    pts = sorted((r["delta_max"], r[metric]) for r in rows
                 if r["controller"] == controller and r["status"] == "ok"
                 and math.isfinite(r[metric]))
    return [p[0] for p in pts], [p[1] for p in pts]


def authority_reach(rows, metrics=("iae", "ise")) -> list[dict]:
    """Where the paper's Table 1 values would be reached: for each controller with a
    paper value and each metric, the smallest deflection limit at which the metric
    comes down to it (linear interpolation between finished grid points; None if not
    within the grid)."""
    out = []
    for c in dict.fromkeys(r["controller"] for r in rows):
        for metric in metrics:
            paper = next((r[f"paper_{metric}"] for r in rows if r["controller"] == c), math.nan)
            if not math.isfinite(paper):
                continue
            x, y = _curve(rows, c, metric)
            i = next((i for i, v in enumerate(y) if v <= paper), None)
            reached = x[0] if i == 0 else None if i is None else \
                x[i - 1] + (y[i - 1] - paper) / (y[i - 1] - y[i]) * (x[i] - x[i - 1])
            out.append({"controller": c, "metric": metric, "paper": paper,
                        "smallest_limit": x[0] if x else math.nan,
                        "at_smallest_limit": y[0] if x else math.nan, "reached_at": reached,
                        "largest_limit": x[-1] if x else math.nan})
    return out


def authority_crossover(rows, first="afosmc", second="stwsmc", metric="iae") -> list[float]:
    """Deflection limits at which ``first`` and ``second`` exchange places on ``metric``
    (linear interpolation of the difference between the limits both finished)."""
    xa, ya = _curve(rows, first, metric)
    xb, yb = _curve(rows, second, metric)
    common = sorted(set(xa) & set(xb))
    d = [ya[xa.index(x)] - yb[xb.index(x)] for x in common]
    out = []
    for i in range(1, len(common)):
        if d[i - 1] == 0.0:
            out.append(common[i - 1])
        elif d[i - 1] * d[i] < 0:
            f = d[i - 1] / (d[i - 1] - d[i])
            out.append(common[i - 1] + f * (common[i] - common[i - 1]))
    return out


def _trend(values, tol: float) -> str:
    v = [x for x in values if math.isfinite(x)]
    if len(v) < len(values) or len(v) < 2:
        return "incomplete"
    if max(v) - min(v) <= tol:
        return "flat"
    signs = tuple(set(np.sign(np.diff(v)).tolist()))  # one sign throughout: monotone
    return {(1.0,): "grows", (-1.0,): "falls"}.get(signs, "mixed")


def beta_authority(limits=BETA_AUTHORITY_LIMITS, betas=(0.01, 0.05, 0.1, 0.2, 0.3), *,
                   jobs: int | None = None) -> list[dict]:
    """The beta trend of Fig. 5 (AFOSMC, paper gains) at several deflection limits,
    with planing on and off, on the raw step and on the designed reference (septic
    1 s, flight-path pitch): one row per configuration with the overshoot [%], rise
    time [s], settling time [s] and IAE at each beta, and the trend of overshoot and
    rise time with beta (``grows``, ``falls``, ``flat`` within 0.01 % / 1 ms,
    ``mixed``).  The paper's claim is that overshoot falls and rise time grows with
    the order."""
    betas = [float(b) for b in betas]
    references = {"raw step": scen.step(),
                  "designed": scen.step(**_DESIGNED)}
    rows = []
    for planing in (True, False):
        for ref, scenario in references.items():
            table = sweep("afosmc", scenario, {"delta_max": [float(d) for d in limits],
                                               "beta": betas}, planing=planing, jobs=jobs,
                          progress=False)
            for d in limits:
                sel = [r for r in table if r["delta_max"] == float(d)]
                vals = {m: [r[m] if r["status"] == "ok" else math.nan for r in sel]
                        for m in ("overshoot", "rise_time", "settling_time", "iae")}
                rows.append({"planing": planing, "reference": ref, "delta_max": float(d),
                             **{f"{m}_beta={b:g}": v for m, vs in vals.items()
                                for b, v in zip(betas, vs, strict=True)},
                             "overshoot_trend": _trend(vals["overshoot"], 0.01),
                             "rise_trend": _trend(vals["rise_time"], 1e-3)})
    return rows


#: The metrics of the authority rows re-simulated with python-control (``authority_jobs``).
VERIFIED_METRICS = ("iae", "ise", "settling_time", "overshoot")


def authority_study(results, jobs: int | None = None):
    """The authority rows (engine) with the python-control re-runs of ``results`` merged
    in (``iae_python_control``, ...), where the paper's values are reached, where the
    ranking flips, and the beta trend."""
    rows = authority_table(jobs=jobs)
    verified = {(p[0], float(p[2].split("=")[1])): r for r in results
                if len(p := r.label.split("/")) == 3 and p[1] == "authority"}
    for row in rows:
        r = verified.get((row["controller"], row["delta_max"]))
        for m in VERIFIED_METRICS:
            row[f"{m}_python_control"] = r.metrics[m] if r is not None and r.status == "ok" \
                else math.nan
    return rows, authority_reach(rows), authority_crossover(rows), beta_authority(jobs=jobs)
