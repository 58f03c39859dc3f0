"""Robust design: a controller over an uncertain vehicle -- probabilities and the worst case.

A controller is designed on a nominal model and flown on a vehicle whose speed,
cavitation number, mass and disturbances are not known exactly.  :func:`robust`
draws ``samples`` points of an uncertainty box (seeded quasi-Monte Carlo:
scrambled Sobol or Latin hypercube, :mod:`scipy.stats.qmc`), flies the
controller at each on the compiled engine, and answers two questions:

* **With what probability does the design meet each requirement?**  Every
  requirement of the paper (:data:`~supercav_ctrl.studies.experiments.REQUIREMENTS`,
  the five of ``spec.csv``) is judged on every sample, on the study's scenario;
  the proportion that passes is given with a 95 % interval (Clopper--Pearson by
  default, or Wilson) and its ``n``.  A sample that diverged or that the solver
  gave up on fails every requirement: it is counted, never dropped.
* **What is the worst case in the box?**  With ``worst=METRIC`` the metric is
  maximized over the box (minimized for a metric whose requirement is a lower
  bound, ``disturbance_attenuation``): differential evolution whose first
  population is the worst samples, then a bounded Nelder--Mead polish, on the
  compiled engine; the worst point is then flown again with python-control.
  A divergence anywhere is the worst case (no search is needed); a point the
  solver gave up on is listed, not ranked -- it is a stiff spot of the
  integration, not evidence about the loop (fly it with python-control, or as a
  digital controller, ``settings={"sample_time": 1e-3}``).

The uncertain names are those of sweeps
(:class:`~supercav_ctrl.studies.design.DesignSpace`): ``vehicle.FIELD`` (the
vehicle flown; the controller keeps its design model), ``mass_change`` [kg],
``disturbance`` [N], ``depth`` [m], the deflection limits, a controller's gains
and numeric settings.  Each is uniform on ``[LO, HI]`` (``"NAME=LO:HI"``) or
normal (``"NAME=normal:MEAN:SD"``) truncated at ``MEAN +- 3 SD``
(:data:`~.uncertainty.NORMAL_TRUNCATION`), which is also its side of the box
the worst case is searched in.  The box, its sampling and the interval of a
proportion are :mod:`.uncertainty`'s.

With ``out=DIR`` the study writes ``samples.csv`` (one row per sample: its
index, the drawn values, every metric, ``pass``/``fail``/``n/a`` per
requirement and for all of them, status, error; floats with ``repr``
precision; the same seed gives the same file, byte for byte, resumed or not),
``summary.json``, ``metadata.json`` and figures (each metric's distribution
with the requirement's threshold; each metric against each uncertain name).
Execution, resume and Dask are those of sweeps (:mod:`.batch`).

Notes
-----
The interval treats the samples as independent draws.  Scrambled Sobol points
are more even than independent ones (the error of a proportion falls faster
than ``1/sqrt(n)`` when the pass region is regular), so the interval is
conservative for them.  Drawn values depend on the seed and on scipy's
generators: the same seed gives the same samples with the same scipy version.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time as _time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..loop.scenarios import Scenario
from ..model.deprecation import renamed
from ..model.errors import InputError, check_choice, check_number
from ..model.fielddoc import document_fields
from ..runs.batch import executor_of
from ..runs.columns import table
from ..runs.metrics import METRIC_KEYS, METRIC_UNITS
from ..runs.points import controller_label, evaluate, study, study_signature
from ..runs.store import TableRows, format_cell
from .design import DesignSpace
from .experiments import REQUIREMENTS, requirement_met
from .tune import evolve
from .uncertainty import (
    INTERVALS,
    Uncertain,
    check_uncertain,
    draw,
    judge,
    proportion_interval,
)

__all__ = ["robust", "RobustResult", "MAX_SAMPLES", "TABLE"]

#: ``samples.csv``: what a row is and its columns.
@table("robust", "samples.csv", "one sample of the uncertainty box")
class TABLE:
    sample: int
    """[-] index of the sample in the seeded sequence (0, 1, ...)"""
    uncertain: float = "<each uncertain name>"
    """[each name's] the value of each --uncertain name drawn for the sample"""
    metrics: float = "<every metric>"
    passes: str = "pass_<requirement>"
    """[text] requirement <requirement>: pass, fail (a failed or diverged run fails) or n/a
    (metric undefined)"""
    pass_all: str
    """[text] all requirements: fail if any fails, else pass if any passes, else n/a"""
    status: str
    error: str


#: Largest number of samples a study takes.
MAX_SAMPLES = 1_000_000

#: Metrics whose worst case is their *smallest* value: those a requirement bounds from below.
LOWER_IS_WORSE = frozenset(m for _k, _t, _s, m, op, _v in REQUIREMENTS if op in (">", ">="))

_DIVERGED = 2e9  # badness of a sample that diverged: worse than any metric
_UNBOUNDED = 1e9  # badness of an infinite metric (a settling that never came)


# ----------------------------------------------------------------------------- result
@document_fields(section="Attributes")
@dataclasses.dataclass
class RobustResult(TableRows):
    """What :func:`robust` measured: the samples, the probabilities, the worst case."""

    table = TABLE  # the declaration of samples.csv: its text columns (not a field)
    controller: str
    """The controller's label: its name, ``FILE.py:FACTORY`` or the system's name."""
    scenario: Scenario
    """The scenario every sample flies, on which the requirements are judged."""
    uncertain: tuple  #: the :class:`~.uncertainty.Uncertain` names
    seed: int
    """Seed of the samples' draw."""
    sampler: str  #: ``"sobol"`` or ``"lhs"``
    columns: tuple  #: columns of ``samples.csv``
    rows: list  #: one dict per sample, in sample order (floats; text for pass/status/error)
    requirements: list  #: per requirement: probability, interval, n, counts (summary.json)
    worst: dict | None  #: the worst case (summary.json ``worst``), or None
    summary: dict  #: everything of ``summary.json``
    path: Path | None = None  #: the output directory
    metadata: dict = dataclasses.field(default_factory=dict)
    """What ``metadata.json`` holds, when the study wrote to a directory (else empty)."""

    @property
    def names(self) -> tuple[str, ...]:
        """The uncertain names."""
        return tuple(u.name for u in self.uncertain)

    def probability(self, requirement: str) -> tuple[float, float, float]:
        """``(p, low, high)`` of a requirement key (``"settling"``, ..., ``"all"``)."""
        for r in [*self.requirements, self.summary.get("all", {})]:
            if r.get("requirement") == requirement:
                if r["probability"] is None:
                    return (math.nan, math.nan, math.nan)
                return (r["probability"], *r["interval"])
        raise KeyError(f"no requirement {requirement!r}")

    def __repr__(self):
        probs = ", ".join(f"{r['requirement']} "
                          + ("n/a" if r["probability"] is None else f"{r['probability']:.3g}")
                          for r in self.requirements)
        return (f"RobustResult({self.controller} on {self.scenario.name}, {len(self.rows)} "
                f"samples over {', '.join(self.names)}; {self.counts_text()}; P(pass): {probs})")


# ----------------------------------------------------------------------------- summary
#: The summary's entry of all the requirements, as a requirement.
_ALL = ("all", "every requirement that applies", None, None, None, None)


def _summarize_requirements(rows, requirements, scenario, confidence, interval):
    finished = [r for r in rows if r["status"] == "ok"]
    out = []
    for key, text, paper_scenario, metric, test, threshold in (*requirements, _ALL):
        cells = [r[f"pass_{key}"] for r in rows]
        # not applicable: no sample judged it, or it is undefined on every finished one
        applicable = ("pass" in cells or "fail" in cells) and not (
            finished and all(r[f"pass_{key}"] == "n/a" for r in finished))
        passed, failed = (cells.count("pass"), cells.count("fail")) if applicable else (0, 0)
        entry = {"requirement": key, "description": text}
        if key != "all":
            entry.update(metric=metric, test=test, threshold=float(threshold),
                         unit=METRIC_UNITS[metric], measured_on=scenario.name,
                         paper_scenario=paper_scenario)
        entry.update(applicable=applicable, n=passed + failed, passed=passed, failed=failed,
                     not_finished=len(rows) - len(finished),
                     undefined=cells.count("n/a") if applicable else 0)
        if applicable:
            entry["probability"] = passed / (passed + failed)
            entry["interval"] = list(proportion_interval(passed, passed + failed, confidence,
                                                         interval))
        else:
            entry.update(probability=None, interval=None,
                         note=f"{metric} is not defined on this scenario ({scenario.name}) or "
                              f"on any of its finished samples; not counted")
        out.append(entry)
    return out[:-1], out[-1]


def _metric_summary(rows) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    out = {}
    for m in METRIC_KEYS:
        v = np.array([r[m] for r in ok], float)
        finite = v[np.isfinite(v)]
        entry = {"unit": METRIC_UNITS[m], "finite": int(finite.size),
                 "infinite": int(np.isinf(v).sum()), "undefined": int(np.isnan(v).sum())}
        if finite.size:
            entry.update(min=float(finite.min()), p05=float(np.percentile(finite, 5)),
                         median=float(np.median(finite)), mean=float(finite.mean()),
                         p95=float(np.percentile(finite, 95)), max=float(finite.max()))
        out[m] = entry
    return out


def _badness(result: Mapping, metric: str) -> float:
    """How bad a result is for ``metric``: larger is worse.  A run that diverged is worse
    than any value, an infinite value worse than any finite one; a run the solver gave
    up on is not ranked (the least bad: it says nothing about the loop)."""
    if result["status"] == "diverged":
        return _DIVERGED
    if result["status"] != "ok":
        return -_DIVERGED
    v = float(result[metric])
    if math.isnan(v):
        return -_UNBOUNDED  # undefined here: no evidence of anything bad
    v = -v if metric in LOWER_IS_WORSE else v
    return max(-_UNBOUNDED, min(_UNBOUNDED, v))


def _worst_sample(rows, names, metric: str) -> dict:
    """The sample of the worst ``metric`` (the first of equals): its index, values, ``metric``
    and status."""
    i = max(range(len(rows)), key=lambda j: _badness(rows[j], metric))
    return {"sample": i, **{n: rows[i][n] for n in names}, metric: rows[i][metric],
            "status": rows[i]["status"]}


# ----------------------------------------------------------------------------- worst case
def _worst_case(space, uncertain, rows, metric, *, jobs, engine_options, maxiter, popsize,
                polish, seed, verify, progress):
    """Search the box for the worst ``metric``, starting from the worst samples."""
    names = [u.name for u in uncertain]
    lo, hi = np.array([u.box for u in uncertain]).T
    scale = hi - lo
    direction = "lowest" if metric in LOWER_IS_WORSE else "highest"
    order = sorted(range(len(rows)), key=lambda i: -_badness(rows[i], metric))
    worst_sample = order[0]
    history = []  # (values, result)

    def values_of(u):
        return dict(zip(names, map(float, lo + np.clip(u, 0.0, 1.0) * scale), strict=True))

    def costs(U):
        pts = [values_of(u) for u in U]
        res = evaluate(space, pts, jobs=jobs, engine_options=engine_options)
        history.extend(zip(pts, res, strict=True))
        return np.array([-_badness(r, metric) for r in res])

    t0 = _time.perf_counter()
    if rows[worst_sample]["status"] == "diverged":
        search = f"skipped: sample {worst_sample} diverged, the worst outcome there is"
    else:
        d = len(names)
        size = max(5, popsize * d)
        init = [(np.array([rows[i][n] for n in names]) - lo) / scale for i in order[:size]]
        if len(init) < size:  # fewer samples than a population: fill with a Latin hypercube
            init += list(draw([Uncertain(n) for n in names], size - len(init), seed, "lhs"))
        de = evolve(costs, [(0.0, 1.0)] * d, maxiter=maxiter, desc=f"worst {metric}",
                    progress=progress, init=np.clip(np.array(init), 0.0, 1.0), seed=seed,
                    tol=1e-6, polish=(20 * d + 20, 1e-9) if polish else None)
        search = f"differential evolution: {de.nit} generations of {size} from the worst samples"
        if polish:
            search += f"; Nelder-Mead polish: {de.polish.nfev} evaluations"
    # the worst sample first: the worst case is at least as bad as every sample
    candidates = [({n: rows[worst_sample][n] for n in names}, rows[worst_sample], worst_sample)]
    candidates += [(v, r, None) for v, r in history]
    values, res, sample = max(candidates, key=lambda c: _badness(c[1], metric))
    worst = {**values, metric: float(res[metric]), "metric": metric, "direction": direction,
             "status": res["status"], "error": res["error"], "engine": "casadi",
             "found_by": f"sample {sample}" if sample is not None else "search",
             "sample": sample, "worst_sample": _worst_sample(rows, names, metric),
             "evaluations": len(history), "search": search,
             "solver_failures": {"samples": [i for i, r in enumerate(rows)
                                             if r["status"] == "failed"],
                                 "search": sum(r["status"] == "failed" for _v, r in history),
                                 "note": "points the solver gave up on are not ranked"},
             "box": {n: [float(a), float(b)] for n, a, b in zip(names, lo, hi, strict=True)},
             "metrics": {m: float(res[m]) for m in METRIC_KEYS},
             "search_time": _time.perf_counter() - t0, "verified": None}
    if verify:
        from ..runs.simulation import run

        pt = space.point(values)
        t1 = _time.perf_counter()
        r = run(pt.loop, pt.scenario, params=pt.params)
        v = float(r.metrics[metric])
        worst["verified"] = {"engine": "python-control", "status": r.status, metric: v,
                             "error": r.message, "wall_time": _time.perf_counter() - t1,
                             "relative_difference": abs(v - worst[metric]) / abs(v)
                             if math.isfinite(v) and v != 0 and math.isfinite(worst[metric])
                             else None,
                             "metrics": dict(r.metrics)}
    return worst


# ----------------------------------------------------------------------------- the study
@renamed(method="sampler")
def robust(controller="afosmc", scenario="step", uncertain=None, *, samples: int = 256,
           seed: int = 0, worst: str | None = None, sampler: str = "sobol",
           interval: str = "clopper-pearson", confidence: float = 0.95, requirements=None,
           settings: Mapping | None = None, vehicle=None, out=None, jobs: int | None = None,
           executor: str = "local", parallel: str = "auto", scheduler: str | None = None,
           resume: bool = False, progress: bool = True, jit: bool | None = None,
           chunk: int | None = None, callback=None, verify: bool = True,
           worst_maxiter: int = 15, worst_popsize: int = 5, polish: bool = True,
           metadata: Mapping | None = None, **engine_options) -> RobustResult:
    """Fly ``controller`` on ``scenario`` over an uncertainty box: probabilities, worst case.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in name, ``"FILE.py:FACTORY"`` / ``"module:FACTORY"``, a factory or a
        system (as :func:`~supercav_ctrl.sweep`).
    scenario : str or Scenario
        The study's scenario (``"mass_change"`` is drawn with ``seed``); every
        requirement is judged on it.
    uncertain : mapping or sequence
        ``{"vehicle.V": (70, 80), "mass_change": ("normal", 0, 1)}``, or
        ``["vehicle.V=70:80", "mass_change=normal:0:1"]``, or
        :class:`~.uncertainty.Uncertain`.
    samples : int
        Number of samples, 1 to :data:`MAX_SAMPLES` (a power of 2 keeps Sobol's
        balance).
    seed : int
        Seed (>= 0) of the design and of the worst-case search.
    worst : str, optional
        A metric (:data:`~supercav_ctrl.runs.metrics.METRIC_KEYS`) to find the
        worst case of over the box.
    sampler : {"sobol", "lhs"}
    interval : {"clopper-pearson", "wilson"}
    confidence : float
        Level of the intervals (default 0.95).
    requirements : sequence, optional
        ``(key, text, scenario, metric, test, threshold)`` tuples (default: the
        paper's five, :data:`~supercav_ctrl.studies.experiments.REQUIREMENTS`).
    settings, vehicle
        Fixed built-in controller settings; the vehicle flown and designed for.
    out : path, optional
        Directory for ``samples.csv``, ``summary.json``, ``metadata.json`` and figures.
    jobs, executor, parallel, scheduler, resume, progress, jit, chunk, callback
        As :func:`~supercav_ctrl.sweep` (the worst-case search runs in this process,
        on ``jobs`` threads).
    verify : bool
        Fly the worst case again with python-control.
    worst_maxiter, worst_popsize, polish
        Generations and population (per uncertain name) of the differential
        evolution, and its Nelder--Mead polish.
    metadata : mapping, optional
        Extra fields for ``metadata.json``.
    **engine_options
        Engine settings (``rtol``, ``atol``, ...).

    Returns
    -------
    RobustResult

    Raises
    ------
    ValueError
        For a bad name, range, sample count, seed, metric or option -- before any
        simulation and before anything is written.
    """
    t_start = _time.perf_counter()
    samples = check_number("samples", samples, 1, MAX_SAMPLES, integer=True, strict=True)
    seed = check_number("seed", seed, 0, integer=True, strict=True)
    check_choice("interval", interval, INTERVALS)
    check_number("confidence", confidence, 0, 1, open_low=True, open_high=True)
    if worst is not None and worst not in METRIC_KEYS:
        raise InputError(f"worst = {worst!r} is not a metric; valid: " + ", ".join(METRIC_KEYS))
    jobs = executor_of(executor, parallel, scheduler, jobs)
    worst_maxiter = check_number("worst_maxiter", worst_maxiter, 1, integer=True)
    worst_popsize = check_number("worst_popsize", worst_popsize, 1, integer=True)
    requirements = tuple(tuple(r) for r in (REQUIREMENTS if requirements is None
                                             else requirements))
    keys_seen = set()
    for req in requirements:
        if len(req) != 6 or req[3] not in METRIC_KEYS or req[0] in keys_seen | {"all"} \
                or not re.fullmatch(r"[A-Za-z0-9_]+", str(req[0])):
            raise InputError(f"requirement {req!r} must be (key, text, scenario, metric, test, "
                             f"threshold) with a metric of METRIC_KEYS and a new word as key")
        requirement_met(req[4], float(req[5]), 0.0)  # a bad test raises here
        keys_seen.add(req[0])
    space = DesignSpace(controller, scenario, settings=settings, seed=seed, vehicle=vehicle)
    unc = check_uncertain(uncertain, space)
    names = tuple(u.name for u in unc)
    drawn = draw(unc, samples, seed, sampler)
    values = [dict(zip(names, map(float, row), strict=True)) for row in drawn]
    columns = TABLE.names(names, [f"pass_{r[0]}" for r in requirements])
    keys = [(str(i), *(format_cell(v[n]) for n in names)) for i, v in enumerate(values)]
    signature = study_signature(controller, space, settings, engine_options,
                                uncertain=[u.spec for u in unc], samples=samples, seed=seed,
                                sampler=sampler, requirements=[list(r) for r in requirements])

    def row(index, res):  # the study keeps the columns, in their order
        cells = judge(res, requirements, space.point(values[index]).scenario)
        return {"sample": index, **values[index], **res,
                **{f"pass_{k}": v for k, v in cells.items()}}

    rows, meta, output = study(
        space, values, table=TABLE, names=("sample", *names), columns=columns, row=row,
        keys=keys, signature=signature, out=out, resume=resume, jobs=jobs, executor=executor,
        parallel=parallel, scheduler=scheduler, chunk=chunk, jit=jit, callback=callback,
        progress=f"robust {space.controller_name}/{space.scenario.name}" if progress else None,
        metadata={"uncertain": {u.name: u.as_dict() for u in unc}, "samples": samples,
                  "seed": seed, "sampler": sampler, **dict(metadata or {})},
        engine_options=engine_options)
    for i, r in enumerate(rows):
        r["sample"] = i
    engine_options["jit"] = meta["jit"]
    sample_time = _time.perf_counter() - t_start
    reqs, every = _summarize_requirements(rows, requirements, space.scenario, confidence,
                                          interval)
    worst_case = None
    if worst is not None:
        worst_case = _worst_case(space, unc, rows, worst, jobs=jobs,
                                 engine_options=engine_options, maxiter=worst_maxiter,
                                 popsize=worst_popsize, polish=polish, seed=seed, verify=verify,
                                 progress=progress)
    result = RobustResult(controller_label(controller), space.scenario, unc, seed, sampler,
                          tuple(columns), rows, reqs, worst_case, summary={})
    worst_samples = {m: _worst_sample(rows, names, m) for m in
                     dict.fromkeys([r[3] for r in requirements] + ([worst] if worst else []))}
    result.summary = summary = {
        "controller": space.controller_name, "scenario": space.scenario.name,
        "scenario_definition": space.scenario.as_dict(),
        "uncertain": {u.name: u.as_dict() for u in unc}, "samples": samples, "seed": seed,
        "sampler": sampler, "interval": interval, "confidence": confidence,
        "counts": result.counts(), "requirements": reqs, "all": every,
        "metrics": _metric_summary(rows), "worst_samples": worst_samples, "worst": worst_case,
        "sample_time": sample_time, "simulated": meta["simulated"],
        "note": "each requirement is judged on this study's scenario ('measured_on'); "
                "'paper_scenario' is the experiment of the paper it comes from; a sample that "
                "did not finish fails every requirement",
    }
    summary["wall_time"] = _time.perf_counter() - t_start
    if output is not None:
        from ..runs.files import write_json

        write_json(output.out / "summary.json", summary)
        result.path = output.out
        result.metadata = output.metadata(
            status="complete", counts=summary["counts"], wall_time=summary["wall_time"],
            sample_time=sample_time,
            rate=meta["simulated"] / sample_time if sample_time > 0 else None, **meta)
    return result
