"""Gain tuning on the compiled closed loop, re-verified on the python-control path.

:func:`tune` finds the values of ``free`` names -- a controller's gains,
beta, boundary layers, Oustaloup band, any python-control parameter of a
user's controller, the design model's ``nominal.FIELD`` (the names of
:class:`~supercav_ctrl.studies.design.DesignSpace`) -- that minimize a cost
of :mod:`supercav_ctrl.runs.metrics`
(``iae``, ``ise``, ``itae``) on a scenario, subject to constraints on any
metric (``"overshoot<=0"``, ``"settling_time<=2"``,
``"disturbance_attenuation>=70"``), then simulates the optimum -- and the
starting (paper) gains -- with both engines on every report scenario.

Two searches (``search=``):

* ``"de"`` (default): differential evolution (``scipy.optimize``) whose whole
  population is simulated at once by the compiled loop mapped over the cores,
  then a bounded Nelder-Mead polish.  Constraints enter as a penalty, diverged
  or failed points as a large cost.  Derivative-free, because the loop
  switches (actuator saturation, pitch-priority allocation, projection of the
  adaptation, planing onset): ``docs/engine.md`` shows the sensitivities
  cvodes gives through those switches are 10 % off finite differences and
  cost 100 times a simulation, and that the costs are nearly flat in most
  gains once the actuators saturate.
* ``"ipopt"``: casadi ``nlpsol`` with the cvodes simulation inside (exact
  forward sensitivities of the trajectory, a smooth |e| ~ sqrt(e^2 + eps^2)
  in the cost); only the overshoot constraint, imposed at every recorded
  sample.  For smooth loops (``switching="tanh"``, no saturation) where
  gradients mean something.

The files of a tuning (``tune.json``, ``report.csv``, ``history.csv``, the figure) are
written by :func:`supercav_ctrl.report.tune.write_result`; the two tables are declared
here (:data:`REPORT`, :data:`HISTORY`), beside the result whose rows they hold.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import time as _time
from collections.abc import Mapping, Sequence

import numpy as np

from ..engine.cache import c_compiler
from ..loop.scenarios import Scenario, make_scenario
from ..model.deprecation import renamed
from ..model.errors import InputError, check_choice, check_number, parse_number
from ..model.fielddoc import document_fields
from ..runs.columns import Table, table
from ..runs.metrics import METRIC_KEYS
from ..runs.points import JIT_POINTS, controller_label, evaluate
from ..runs.simulation import run
from .design import DesignSpace

__all__ = ["tune", "TuneResult", "parse_constraint", "parse_bounds", "OBJECTIVES", "SEARCHES",
           "default_bounds", "tuning_problem", "TuningProblem", "MAX_EVALUATIONS", "REPORT",
           "HISTORY"]

#: Costs :func:`tune` minimizes.
OBJECTIVES = ("iae", "ise", "itae")
#: Searches :func:`tune` runs: differential evolution, or Ipopt through cvodes' sensitivities.
SEARCHES = ("de", "ipopt")

#: Default search box of the parameters whose range is not "a factor 4 around the default".
_BOUNDS = {"beta": (0.01, 0.6), "gamma1": (0.0, 0.1), "gamma2": (0.0, 0.05),
           "alpha_min": (0.2, 1.0), "alpha_max": (1.0, 5.0), "wb": (1e-4, 1e-1),
           "wh": (1e2, 1e4)}
_PENALTY = 1e3  # cost per unit (relative) constraint violation
_FAILED = 1e6  # cost of a diverged or failed point


def default_bounds(space: DesignSpace, name: str) -> tuple[float, float]:
    """Search interval of ``name``: a table for a few, else a factor 4 around the base value."""
    if name in _BOUNDS:
        return _BOUNDS[name]
    v = space.value(name)
    return (v / 4.0, v * 4.0) if v > 0 else (0.0, 1.0)


_CONSTRAINT = re.compile(r"^\s*([A-Za-z_]+)\s*(<=|>=)\s*([-+0-9.eEinf]+)\s*$")


def parse_constraint(text: str) -> tuple[str, str, float]:
    """``"METRIC<=VALUE"`` or ``"METRIC>=VALUE"`` -> (metric, op, value); ``ValueError`` else."""
    m = _CONSTRAINT.match(text)
    if not m:
        raise InputError(f"constraint {text!r} must be METRIC<=VALUE or METRIC>=VALUE")
    name, op, value = m.group(1), m.group(2), m.group(3)
    if name not in METRIC_KEYS:
        raise InputError(f"constraint {text!r}: unknown metric {name!r}; valid: "
                         + ", ".join(METRIC_KEYS))
    return name, op, parse_number(value, f"constraint {text!r}")


def parse_bounds(text: str) -> tuple[str, tuple[float, float]]:
    """``"NAME=LO:HI"`` -> (name, (lo, hi))."""
    name, sep, body = text.partition("=")
    parts = body.split(":")
    if not sep or len(parts) != 2:
        raise InputError(f"bounds {text!r} must be NAME=LO:HI")
    lo, hi = (parse_number(p, f"bounds {text!r}") for p in parts)
    check_number(f"bounds {text!r}: LO", lo)
    check_number(f"bounds {text!r}: HI", hi, lo, open_low=True)
    return name.strip(), (lo, hi)


#: ``report.csv``: the start and the optimum on every report scenario (:attr:`TuneResult.report`).
REPORT = Table("tune", "report.csv", "one report scenario x gains x engine",
               ["scenario", "gains", "engine", "status", "<every metric>", "wall_time", "error"],
               {"gains": ("text", "start (the paper's gains) or tuned (the optimum)"),
                "wall_time": ("s", "wall-clock time of the run")})


#: ``history.csv``: every point the search evaluated (:attr:`TuneResult.history`).
@table("tune", "history.csv", "one evaluation of the search, in order")
class HISTORY:
    free: float = "<each free name>"
    """[each name's] the value of each --free name"""
    objective: float = "<the objective>"
    """[the objective's] the objective (iae, ise or itae) at the point"""
    cost: float
    """[unit of the objective] penalized cost the search minimizes: the objective plus 1000
    per unit relative constraint violation; 1e6 for a point that did not finish"""
    status: str


@document_fields(section="Attributes")
@dataclasses.dataclass
class TuneResult:
    """What :func:`tune` found and how it was verified."""

    controller: str
    """The controller's label: its name, ``FILE.py:FACTORY`` or the system's name."""
    scenario: Scenario
    """The tuning scenario."""
    objective: str
    """The criterion minimized: ``"iae"`` [m s], ``"ise"`` [m^2 s] or ``"itae"`` [m s^2]."""
    free: tuple
    """The names tuned."""
    bounds: dict
    """The search box, name -> (lo, hi), in each name's unit."""
    constraints: tuple
    """The constraints, as ``"METRIC<=VALUE"`` / ``"METRIC>=VALUE"`` in the metric's unit."""
    search: str
    """``"de"`` (differential evolution, then Nelder-Mead) or ``"ipopt"``."""
    start: dict  #: the free names' starting values
    best: dict  #: the tuned values
    settings: object  #: the tuned settings dataclass (built-in controllers; else None)
    start_settings: object  #: the settings the search started from (or None)
    params: dict  #: the python-control parameter overrides at the optimum
    cost: float
    """Penalized objective at the optimum (casadi engine): the objective, plus 1e3 per unit
    of relative constraint violation; 1e6 for a point that diverged or failed."""
    feasible: bool  #: all constraints hold at the optimum (casadi engine)
    metrics: dict  #: tuned, casadi engine, tuning scenario
    verified: dict | None  #: tuned, python-control path, tuning scenario (None: not run)
    report: list  #: rows: scenario, gains ("start"/"tuned"), engine, status, metrics
    evaluations: int
    """Number of points the search evaluated."""
    history: list  #: (values, objective, cost, status) of every evaluation
    wall_time: float
    """Time the tuning took [s]."""
    message: str = ""
    """What the optimizer reported (why it stopped, generations or iterations)."""
    traces: dict = dataclasses.field(default_factory=dict)
    """Signals of the start and the optimum on the tuning scenario (casadi engine), by label."""

    @property
    def active_bounds(self) -> dict:
        """The tuned names that sit on a side of the search box (within 0.1 % of its width):
        ``{name: "lower" or "upper"}``.  The optimum may lie beyond: widen those bounds."""
        out = {}
        for name, (lo, hi) in self.bounds.items():
            for side, edge in (("lower", lo), ("upper", hi)):
                if abs(self.best[name] - edge) <= 1e-3 * (hi - lo):
                    out[name] = side
        return out

    def as_dict(self) -> dict:
        """What ``tune.json`` holds: the fields in order (without the history, the traces and
        the start's settings), the active bounds, then the scenario, the tuned settings and
        parameters as plain data."""
        plain = ("scenario", "settings", "start_settings", "params", "history", "traces")
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in plain}
        d["active_bounds"] = self.active_bounds
        d["scenario"] = self.scenario.as_dict()
        d["settings"] = self.settings.as_dict() if self.settings is not None else None
        d["params"] = {k: v for k, v in self.params.items() if k != "vehicle"}
        return d

    def to_pandas(self, table: str = "history"):
        """A ``pandas.DataFrame`` of ``"history"`` (every evaluation, the columns of
        ``history.csv``) or ``"report"`` (the rows of ``report.csv``); needs pandas
        (the ``analysis`` extra: ``pip install "supercav_ctrl[analysis]"``)."""
        from ..runs.files import require_pandas

        pd = require_pandas()
        if check_choice("table", table, ("history", "report")) == "report":
            return pd.DataFrame(self.report)
        return pd.DataFrame([[*values, *rest] for values, *rest in self.history],
                            columns=HISTORY.names(self.free, [self.objective]))


@dataclasses.dataclass
class _Evaluator:
    """Cost of many candidate points of a tuning problem at once on the compiled loop."""

    problem: TuningProblem
    objective: str
    jobs: int
    engine_options: dict
    history: list = dataclasses.field(default_factory=list)

    def values(self, x) -> dict:
        return dict(zip(self.problem.free, map(float, x), strict=True))

    def metrics(self, X) -> list[dict]:
        return evaluate(self.problem.space, [self.values(x) for x in X], jobs=self.jobs,
                        engine_options=self.engine_options)

    def cost(self, res) -> float:
        if res["status"] != "ok" or not math.isfinite(res[self.objective]):
            return _FAILED
        viol = 0.0
        for name, op, v in self.problem.constraints:
            m = res[name]
            if not math.isfinite(m):
                viol += 1.0
                continue
            excess = m - v if op == "<=" else v - m
            viol += max(0.0, excess) / (1.0 + abs(v))
        return res[self.objective] + _PENALTY * viol

    def feasible(self, res) -> bool:
        return res["status"] == "ok" and all(
            (res[n] <= v + 1e-12) if op == "<=" else (res[n] >= v - 1e-12)
            for n, op, v in self.problem.constraints)

    def __call__(self, X) -> np.ndarray:
        X = np.atleast_2d(X)
        costs = []
        for x, res in zip(X, self.metrics(X), strict=True):
            costs.append(self.cost(res))
            self.history.append((tuple(map(float, x)), res[self.objective], costs[-1],
                                 res["status"]))
        return np.array(costs)


#: Most evaluations a differential-evolution tuning takes (maxiter x popsize x free).
MAX_EVALUATIONS = 1_000_000


@dataclasses.dataclass
class TuningProblem:
    """A validated tuning problem (what :func:`tune` searches)."""

    space: DesignSpace
    free: tuple
    box: dict
    constraints: tuple
    start: dict
    x_start: np.ndarray


@renamed(method="search")
def tuning_problem(controller="afosmc", scenario="step", *, objective: str = "iae",
                   free: Sequence[str] = ("beta", "lambda1", "lambda2"),
                   bounds: Mapping | None = None, constraints: Sequence[str] = (),
                   search: str = "de", seed: int = 0, maxiter: int = 30, popsize: int = 10,
                   settings: Mapping | None = None, vehicle=None) -> TuningProblem:
    """Check a tuning problem before any work (names, box, constraints, sizes): the
    arguments of :func:`tune`; ``InputError`` naming what is wrong."""
    check_number("maxiter", maxiter, 1, integer=True)
    check_number("popsize", popsize, 2, integer=True)
    n_eval = int(maxiter) * int(popsize) * max(1, len(tuple(free)))
    if search == "de" and n_eval > MAX_EVALUATIONS:
        raise InputError(f"maxiter x popsize x free = {maxiter} x {popsize} x {len(tuple(free))}"
                         f" = {n_eval} evaluations, more than {MAX_EVALUATIONS}: lower "
                         f"--maxiter or --popsize")
    check_choice("objective", objective, OBJECTIVES)
    check_choice("search", search, SEARCHES)
    space = DesignSpace(controller, scenario, settings=settings, seed=seed, vehicle=vehicle)
    tunable = [n for n in space.axis_names() if space.kind(n) != "scenario"]
    free = tuple(free)
    if not free:
        raise InputError("free: name at least one parameter to tune")
    if len(set(free)) != len(free):
        raise InputError("free: a parameter is named twice")
    box = {}
    for name in free:
        if name not in tunable:
            raise InputError(f"free: {name!r} is not a tunable parameter of "
                             f"{space.controller_name}; valid: " + ", ".join(tunable))
        box[name] = tuple(map(float, (bounds or {}).get(name) or default_bounds(space, name)))
        check_number(f"bounds {name}: LO", box[name][0])
        check_number(f"bounds {name}: HI", box[name][1], box[name][0], open_low=True)
    for name in (bounds or {}):
        if name not in free:
            raise InputError(f"bounds: {name!r} is not a free parameter")
    cons = tuple(parse_constraint(c) if isinstance(c, str) else tuple(c) for c in constraints)
    if search == "ipopt":
        for name, op, _v in cons:
            if name != "overshoot" or op != "<=":
                raise InputError(f"search 'ipopt' takes only overshoot<=VALUE constraints, "
                                 f"not {name}{op}; use search 'de'")
        for n in free:
            if space.kind(n) != "param":
                raise InputError(f"search 'ipopt' cannot differentiate with respect to {n!r} "
                                 f"(not a python-control parameter of the controller); use "
                                 f"search 'de'")
    start = {n: space.value(n) for n in free}
    x_start = np.array([np.clip(start[n], *box[n]) for n in free])
    # Validate the box corners once (a bound outside a setting's range is a usage error).
    for corner in np.array([box[n] for n in free]).T:
        values = dict(zip(free, map(float, corner), strict=True))
        try:
            space.check(values)
            space.settings_of(values)
        except ValueError as exc:
            raise InputError(f"bounds: {exc}") from None
    return TuningProblem(space, free, box, cons, start, x_start)


@renamed(method="search")
def tune(controller="afosmc", scenario="step", *, objective: str = "iae",
         free: Sequence[str] = ("beta", "lambda1", "lambda2"), bounds: Mapping | None = None,
         constraints: Sequence[str] = (), search: str = "de", seed: int = 0,
         maxiter: int = 30, popsize: int = 10, polish: bool = True, jobs: int | None = None,
         settings: Mapping | None = None, vehicle=None, verify: bool = True,
         report_scenarios: Sequence = ("step", "mass_change", "disturbance"),
         progress: bool = True, **engine_options) -> TuneResult:
    """Tune ``free`` names of ``controller`` to minimize ``objective`` on ``scenario``.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in name, ``"FILE.py:FACTORY"``, a factory or a system (as :func:`sweep`).
    scenario : str or Scenario
        Tuning scenario (``"mass_change"`` is drawn with ``seed``).
    objective : {"iae", "ise", "itae"}
        Criterion to minimize [m s, m^2 s, m s^2] (:mod:`supercav_ctrl.metrics`).
    free : sequence of str
        Names to tune (:class:`~supercav_ctrl.studies.design.DesignSpace`:
        ``beta``, ``lambda1``, ``k2``, ``phi1``, ``wb``, a user's ``gain``,
        ``nominal.V``, ...); the others keep their base values.
    bounds : mapping name -> (lo, hi), optional
        Search box (default :func:`default_bounds`).
    constraints : sequence of str
        ``"METRIC<=VALUE"`` / ``"METRIC>=VALUE"`` on any metric.
    search : {"de", "ipopt"}
        Differential evolution (then Nelder-Mead, ``polish``), or Ipopt through cvodes
        sensitivities (smooth loops only).
    seed : int
        Seed of differential evolution and of the mass-change scenario.
    maxiter, popsize : int
        Differential evolution generations (Ipopt: iterations) and population size
        per free parameter.
    polish : bool
        Finish with a bounded Nelder-Mead from the best point (``"de"``).
    jobs : int, optional
        Threads for the population (default all cores).
    settings : mapping, optional
        Fixed built-in controller settings (e.g. ``{"switching": "tanh"}``).
    vehicle : VehicleParams, optional
        The vehicle flown and designed for.
    verify : bool
        Re-simulate the start and the optimum with the python-control path.
    report_scenarios : sequence of str or Scenario
        Where the start and the optimum are reported (both engines).
    progress : bool
        Show a progress bar (generations, the best objective meeting the constraints and
        the penalized cost; differential evolution only).
    **engine_options
        Options of the compiled casadi engine for every evaluation (``jit``, ``hold``
        [s], ``substeps``, ...; ``jit`` defaults to compiling to C for a search of at
        least :data:`~supercav_ctrl.runs.points.JIT_POINTS` points when a C compiler
        is found).

    Returns
    -------
    TuneResult
        The tuned values and settings, the penalized cost, whether the constraints hold,
        the metrics on both engines and every evaluation.

    Raises
    ------
    ValueError
        For a bad objective, search, free name, bound, constraint or setting, or a
        search too large (the message names it), before any simulation.
    """
    import os

    t_start = _time.perf_counter()
    problem = tuning_problem(controller, scenario, objective=objective, free=free,
                             bounds=bounds, constraints=constraints, search=search, seed=seed,
                             maxiter=maxiter, popsize=popsize, settings=settings,
                             vehicle=vehicle)
    space, free, box, cons = problem.space, problem.free, problem.box, problem.constraints
    scen, start = space.scenario, problem.start
    jobs = int(jobs) if jobs else (os.cpu_count() or 1)
    if "jit" not in engine_options:  # hundreds of evaluations: compile when a compiler exists
        engine_options["jit"] = (search == "de" and maxiter * popsize * len(free) >= JIT_POINTS
                                 and c_compiler() is not None)
    ev = _Evaluator(problem, objective, jobs, engine_options)
    if search == "de":
        x_best, message = _differential_evolution(ev, seed, maxiter, popsize, polish, progress)
    else:
        x_best, message = _ipopt(ev, maxiter)
    res = ev.metrics([x_best])[0]
    best = ev.values(x_best)
    start_pt, best_pt = space.point({}), space.point(best)
    opts = {k: v for k, v in engine_options.items() if k != "jit"}  # one run per loop: no C

    @functools.cache
    def fly(rs, label, engine):
        """The run of the start or the optimum on ``rs`` with ``engine`` (each flown once),
        and its wall time [s]."""
        pt = start_pt if label == "start" else best_pt
        t0 = _time.perf_counter()
        r = run(pt.loop, rs, engine=engine, params=pt.params,
                **(opts if engine == "casadi" else {}))
        return r, _time.perf_counter() - t0

    report = []
    for rs in [(make_scenario(s, seed=seed, vehicle=space.vehicle) if isinstance(s, str) else s)
               for s in report_scenarios]:
        for label in ("start", "tuned"):
            for engine in ("casadi", "python-control") if verify else ("casadi",):
                r, wall = fly(rs, label, engine)
                report.append({"scenario": rs.name, "gains": label, "engine": engine,
                               "status": r.status, **r.metrics, "error": r.message,
                               "wall_time": wall})
    # the tuning scenario's signals and re-verification (flown here if not reported)
    traces = {label: fly(scen, label, "casadi")[0].signals for label in ("start", "tuned")}
    verified = dict(fly(scen, "tuned", "python-control")[0].metrics) if verify else None
    return TuneResult(
        controller=controller_label(controller), scenario=scen, objective=objective,
        free=free, bounds=box, constraints=tuple(f"{n}{op}{v:g}" for n, op, v in cons),
        search=search, start=start, best=best, settings=space.settings_of(best),
        start_settings=space.base_settings, params=best_pt.params, cost=ev.cost(res),
        feasible=ev.feasible(res), metrics={k: res[k] for k in METRIC_KEYS},
        verified=verified, report=report, evaluations=len(ev.history), history=ev.history,
        wall_time=_time.perf_counter() - t_start, message=message, traces=traces)


def evolve(cost, bounds, *, maxiter: int, desc: str, progress: bool, postfix=None,
           polish=None, **options):
    """scipy's differential evolution of ``cost`` (an array of points, one a row -> their
    costs) over ``bounds``: the whole population at once, no polish of scipy's, ``options``
    passed on; with ``progress``, a bar of the generations (``postfix()``: the fields it
    shows).  With ``polish=(maxfev, fatol)``, then a bounded Nelder-Mead from the best point
    in the box scaled to [0, 1]: ``result.polish`` is its result (None without)."""
    from scipy.optimize import differential_evolution, minimize
    from tqdm.auto import tqdm

    bar = tqdm(total=maxiter, unit="gen", desc=desc, disable=not progress)

    def step(*_args, **_kw):  # returns None: a true value would stop the search
        bar.update(1)
        if postfix is not None and progress:
            bar.set_postfix(postfix())

    try:  # scipy passes the population as (names, S)
        result = differential_evolution(lambda X: cost(np.asarray(X).T), bounds,
                                        maxiter=maxiter, vectorized=True, updating="deferred",
                                        polish=False, callback=step, **options)
    finally:
        bar.close()
    lo, hi = np.array(bounds, dtype=float).T

    def scaled(u):  # the cost of one point of the unit box
        return float(cost((lo + u * (hi - lo))[None, :])[0])

    result.polish = None if polish is None else minimize(
        scaled, (result.x - lo) / (hi - lo), method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(lo),
        options={"maxfev": polish[0], "xatol": 1e-4, "fatol": polish[1]})
    return result


def _differential_evolution(ev, seed, maxiter, popsize, polish, progress):
    lo, hi = np.array([ev.problem.box[n] for n in ev.problem.free]).T

    def postfix():
        # The search minimizes the penalized cost; the objective shown is that of the
        # best point meeting every constraint (its cost carries no penalty).
        met = [h[1] for h in ev.history if h[3] == "ok" and h[2] == h[1]]
        return {f"best {ev.objective} (constraints met)":
                f"{min(met):.4g}" if met else "none yet",
                "penalized cost": f"{min(h[2] for h in ev.history):.4g}"}

    result = evolve(ev, list(zip(lo, hi, strict=True)), maxiter=maxiter,
                    desc=f"tune {ev.objective}", progress=progress, postfix=postfix, seed=seed,
                    popsize=popsize, tol=1e-4, x0=ev.problem.x_start, init="latinhypercube",
                    polish=(40 * len(lo), 1e-6) if polish else None)
    x, local = result.x, result.polish
    message = f"differential evolution: {result.message} ({result.nit} generations)"
    if local is not None:
        if local.fun < result.fun:
            x = lo + local.x * (hi - lo)
        message += f"; Nelder-Mead polish: {local.nfev} evaluations"
    return x, message


def _ipopt(ev, maxiter):
    """nlpsol/Ipopt with the cvodes simulation inside (smooth loops)."""
    import casadi as ca

    from ..engine.simulator import get_simulator
    from ..runs.backends import BACKENDS

    space, names, box = ev.problem.space, ev.problem.free, ev.problem.box
    cons, x_start = ev.problem.constraints, ev.problem.x_start
    if ev.engine_options.get("integrator") not in (None, "cvodes"):
        raise InputError("search 'ipopt' differentiates through cvodes: integrator = "
                         f"{ev.engine_options['integrator']!r} has no gradients; use search 'de'")
    pt = space.point(ev.values(x_start))
    options, _chosen = BACKENDS["casadi"].engine_options(pt.loop,
                                                         {**ev.engine_options, "jit": False})
    if options["integrator"] == "ndf":  # the gradients are cvodes' sensitivities
        options["integrator"] = "cvodes"
    sim = get_simulator(pt.loop, pt.scenario, pt.params, **options)
    if sim.fixed_step:
        raise InputError("search 'ipopt' needs a continuous loop with a boundary layer "
                         "(cvodes); use search 'de'")
    u = ca.MX.sym("u", len(names))  # scaled to [0, 1]
    lo, hi = np.array([box[n] for n in names]).T
    x = lo + u * (hi - lo)
    P = ca.MX(ca.DM(sim.pack(pt.loop, pt.params)))
    for i, n in enumerate(names):
        for k in sim.compiled.positions(n):
            P[k] = x[i]
    S = sim.inputs(pt.scenario)[0]
    X = ca.horzcat(*[Xk for Xk, _t, _P in sim.chain(ca.DM(pt.loop.initial_state()), P,
                                                    ca.DM(S))])
    z = X[pt.loop.plant_states.start, :]
    T = sim.time
    depth = pt.scenario.reference.depth
    e = z - depth
    w = np.diff(T)
    eps = 1e-4 * abs(depth)
    absf = ca.sqrt(e**2 + eps**2)
    vals = {"iae": absf, "ise": e**2, "itae": absf * ca.DM(T[None, :])}[ev.objective]
    J = ca.sum2(0.5 * (vals[:, :-1] + vals[:, 1:]) * ca.DM(w[None, :]))
    over = ca.transpose(e * np.sign(depth) / abs(depth) * 100.0)  # overshoot [%], each sample
    nlp = {"x": u, "f": J, "g": ca.vertcat(*[over] * len(cons)) if cons else ca.MX(0, 1)}
    solver = ca.nlpsol("tune", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False,
                                              "ipopt.sb": "yes", "ipopt.max_iter": int(maxiter),
                                              "ipopt.hessian_approximation": "limited-memory"})
    sol = solver(x0=(x_start - lo) / (hi - lo), lbx=0.0, ubx=1.0, lbg=-np.inf,
                 ubg=np.repeat([v for *_, v in cons], T.size))
    stats = solver.stats()
    x_best = lo + np.array(sol["x"]).ravel() * (hi - lo)
    ev(x_best[None, :])
    return x_best, f"ipopt: {stats.get('return_status')} ({stats.get('iter_count')} iterations)"
