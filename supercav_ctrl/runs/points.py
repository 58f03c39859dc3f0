"""Points of a design space on the compiled engine: planned, flown, measured; a study's table.

A *space* is anything with ``point(values) -> Point`` (loop, parameter overrides,
scenario, limits, vehicle: :class:`~supercav_ctrl.studies.design.DesignSpace`), plus
``describe()``, ``controller_name`` and ``scenario`` for a study's metadata.

* :func:`plan` -- points grouped by compiled structure: one simulator per structure and
  grid (its options from the casadi back end, :class:`~.backends.Casadi`), chunks of
  ``(index, item)`` for :func:`~.batch.run_batch`;
* :func:`evaluate_chunk` -- the batch's work: a chunk through one compiled function,
  every metric per point (the undisturbed twin by :func:`~.simulation.measure`), the
  status and the error of a point that diverged or that the solver gave up on; never
  raises;
* :func:`evaluate` -- a handful of points here, results in order (a search's inner loop:
  tuning, a worst case);
* :func:`study` -- the table of a sweep or a robustness study: resume, the batch on
  threads, processes or Dask, ``metadata.json``.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Mapping

import numpy as np

from ..engine.cache import c_compiler
from ..engine.failures import quiet_stderr, short_error
from ..engine.simulator import get_simulator, time_key
from ..model.domain import SimulationDiverged, SimulationFailed
from ..model.errors import at_point
from .backends import BACKENDS
from .batch import local_mode, run_batch
from .metrics import METRIC_KEYS, METRIC_ROWS
from .simulation import measure
from .store import STATUSES, TableStore, format_cell, parse_cell, text_columns

__all__ = ["JIT_POINTS", "plan", "evaluate_chunk", "evaluate", "study", "numerics_of",
           "lost_point", "controller_label", "study_signature"]

#: From how many runs a study compiles its fixed-step simulator to C (``jit``: about
#: 2.4 s once, 0.4 s from the disk cache; it pays from about 170 runs on one core).  A
#: continuous loop runs compiled to C by the engine's own integrator anyway.
JIT_POINTS = 200


def plan(space, assignments, *, rows=METRIC_ROWS, chunk: int = 16,
         engine_options: Mapping | None = None):
    """Runners and chunks of the points ``assignments`` (``(index, {name: value})`` pairs).

    Points whose loops share a structure and whose scenarios share a grid run through
    one compiled simulator.  Returns ``(tasks, runners, sims)``: ``tasks`` are chunks of
    ``(index, item)`` for :func:`evaluate_chunk`, ``runners`` what it is shared.  A bad
    value raises ``InputError`` naming it -- before anything is simulated.
    """
    casadi = BACKENDS["casadi"]
    sims, groups = {}, {}  # by loop structure and grid; by simulator
    for index, values in assignments:
        pt = space.point(values)
        # what a simulator shares: the structure and the scenario's grid (with its breaks,
        # which a fixed-step simulator does not check: a finer grouping, never a wrong one)
        gkey = (id(pt.loop), tuple(sorted(pt.params)), *time_key(pt.scenario, True))
        if gkey not in sims:
            options, _chosen = casadi.engine_options(pt.loop, dict(engine_options or {}))
            sims[gkey] = get_simulator(pt.loop, pt.scenario, pt.params, **options)
        sim = sims[gkey]
        g = groups.setdefault(id(sim), {"sim": sim, "items": [], "id": len(groups)})
        sim.check_scenario(pt.scenario, pt.vehicle)
        with at_point(values):
            pvec = sim.pack(pt.loop, pt.params)
        g["items"].append((index, (g["id"], pt.loop.initial_state(), pvec, pt.scenario,
                                   pt.delta_max, pt.loop.bounds, pt.vehicle,
                                   pt.loop.plant.variant)))
    runners = {g["id"]: g["sim"].runner(rows) for g in groups.values()}
    tasks = [g["items"][i:i + chunk] for g in groups.values()
             for i in range(0, len(g["items"]), chunk)]
    return tasks, runners, [g["sim"] for g in groups.values()]


def _flights(runner, items, threads):
    """Outputs of every point's flights (the scenario, then its twin): one mapped call,
    the failures isolated point by point; ``[[(Y or None, error), ...] per item]``."""
    flights = []  # (item position, scenario)
    for k, (_index, (_g, _x0, _p, scen, *_rest)) in enumerate(items):
        flights += [(k, s) for s in (scen, scen.undisturbed()) if s is not None]
    x0s = np.array([items[k][1][1] for k, _s in flights])
    ps = np.array([items[k][1][2] for k, _s in flights])
    inputs = [runner.inputs(s) for _k, s in flights]
    outputs = [(None, None)] * len(flights)
    # casadi reports a failed point on stderr as well (with a dump of the function's
    # inputs); the row's error column keeps the message, so the terminal is spared.
    with contextlib.redirect_stderr(io.StringIO()), quiet_stderr():
        try:
            (Y,) = runner.run(x0s, ps, inputs, threads=threads)
            outputs = [(y, None) for y in Y]
        except RuntimeError:  # isolate the point(s) the solver failed on
            for j in range(len(flights)):
                try:
                    (Y,) = runner.run(x0s[j:j + 1], ps[j:j + 1], inputs[j:j + 1])
                    outputs[j] = (Y[0], None)
                except RuntimeError as exc:
                    outputs[j] = (None, short_error(exc))
    per_item = [[] for _ in items]
    for (k, _s), out in zip(flights, outputs, strict=True):
        per_item[k].append(out)
    return per_item


def evaluate_chunk(runners, items, threads: int = 1) -> list[tuple[int, dict]]:
    """Every metric, ``status`` and ``error`` of each point of a chunk (:func:`plan`'s
    items, all of one structure) through its compiled runner; never raises."""
    runner = runners[items[0][1][0]]
    rows = runner.rows
    states = [rows.index(n) for n in ("z", "w", "theta", "q")]
    out = []
    for (index, (_g, _x0, _p, scen, lim, bounds, vehicle, variant)), flown in zip(
            items, _flights(runner, items, threads), strict=True):
        queue = iter(flown)

        def fly(s, queue=queue, bounds=bounds):
            Y, error = next(queue)
            if error is not None:
                raise SimulationFailed(math.nan, error)
            bounds.judge(runner.time, Y[states], s.reference.depth)
            return {"time": runner.time, **{name: Y[i] for i, name in enumerate(rows)}}

        try:
            res = {**measure(fly, scen, delta_max=lim, vehicle=vehicle, variant=variant),
                   "status": "ok", "error": ""}
        except SimulationDiverged as exc:
            res = lost_point(index, str(exc), "diverged")
        except SimulationFailed as exc:
            res = lost_point(index, f"the solver stopped: {exc.message}")
        out.append((index, res))
    return out


def lost_point(index, reason: str, status: str = "failed") -> dict:
    """The result of a point that did not finish: every metric NaN, ``status`` and ``reason``
    (``failed``: a point whose worker died twice running it, or that the solver gave up on;
    ``diverged``)."""
    return {**dict.fromkeys(METRIC_KEYS, math.nan), "status": status, "error": reason}


def evaluate(space, points, *, jobs: int = 1, engine_options: Mapping | None = None) -> list:
    """Every metric, ``status`` and ``error`` of each of ``points`` (``{name: value}``
    dicts), in order: planned by :func:`plan` and run here, one mapped call over ``jobs``
    threads per compiled structure.  For searches, whose next points depend on these; a
    bad value raises ``InputError`` naming it before anything runs."""
    points = list(points)
    tasks, runners, _ = plan(space, list(enumerate(points)), chunk=len(points),
                             engine_options=engine_options)
    results = run_batch(tasks, evaluate_chunk, runners, jobs=jobs)
    return [results[i] for i in range(len(points))]


def numerics_of(sims) -> list[dict]:
    """The numerics of every compiled simulator of a study, for ``metadata.json``."""
    return [{**BACKENDS["casadi"].solver_record(sim), "sample_time": sim.sample_time,
             "substeps": sim.substeps, "output_dt": float(sim.time[1] - sim.time[0]),
             "compile_time": sim.compile_time, "n_states": sim.nx, "n_parameters": sim.np}
            for sim in sims]


def controller_label(controller) -> str:
    """How a study records its controller: a name, ``FILE.py:FACTORY``, or the system's."""
    if isinstance(controller, str):
        return controller
    return f"{getattr(controller, 'name', getattr(controller, '__name__', '?'))} " \
           f"({type(controller).__name__})"


def study_signature(controller, space, settings: Mapping | None,
                    engine_options: Mapping | None, **fields) -> dict:
    """What defines a study of ``controller`` over ``space``, for ``metadata.json`` (a resume
    refuses another): the controller's label, the scenario, the study's own ``fields``, the
    fixed ``settings`` (repr'd) and the vehicle, and the engine options (repr'd) when any
    differ from the defaults -- recorded only then, so that earlier studies still resume."""
    signature = {"controller": controller_label(controller),
                 "scenario": space.scenario.as_dict(), **fields,
                 "settings": {k: repr(v) for k, v in sorted(dict(settings or {}).items())},
                 "vehicle": space.vehicle}
    if engine_options:
        signature["engine"] = {k: repr(v) for k, v in sorted(engine_options.items())}
    return signature


def study(space, values: list, *, table, names: tuple, columns: list, row, signature: dict,
          keys=None, out=None, resume: bool = False,
          jobs: int = 1, executor: str = "local", parallel: str = "auto",
          scheduler: str | None = None, chunk: int | None = None, jit: bool | None = None,
          progress: str | None = None, callback=None, metadata: Mapping | None = None,
          engine_options: Mapping | None = None):
    """The points ``values`` (``{name: value}`` dicts) of ``space`` as a study's table.

    ``row(index, result)`` makes a point's row of ``columns`` (``names`` identify it; those
    ``table`` declares in unit ``text`` hold words, :func:`~.store.text_columns`); with
    ``out``, the table is written as chunks finish (:class:`~.store.TableStore` of the
    declaration ``table``, ``signature`` the study's, ``resume`` skipping the points it
    holds).  Returns ``(rows, meta, store)``: the rows in order (numbers as floats), what
    ``metadata.json`` records, and the store (None without ``out``), whose table is
    complete and whose metadata says ``complete`` once the caller adds its own fields
    (:meth:`~.store.TableStore.metadata`).
    """
    keys = keys or [tuple(format_cell(v[n]) for n in names) for v in values]
    text = text_columns(table, columns)
    store = TableStore(out, table, signature, columns, names, resume, row) \
        if out is not None else None
    done = store.done(keys) if store is not None else {}
    todo = [i for i, k in enumerate(keys) if k not in done]
    if jit is None:
        jit = len(todo) >= JIT_POINTS and c_compiler() is not None
    parallel, chunk = local_mode(parallel, executor, jobs, len(todo), chunk)
    tasks, runners, sims = plan(space, [(i, values[i]) for i in todo], chunk=chunk,
                                engine_options={**dict(engine_options or {}), "jit": bool(jit)})
    meta = dict(space=space.describe(), controller=space.controller_name,
                numerics=numerics_of(sims), engine="casadi", executor=executor,
                parallel=parallel, jobs=jobs, jit=jit,
                columns={"metrics": list(METRIC_KEYS), "status": list(STATUSES)},
                **dict(metadata or {}))
    if store is not None:
        store.start(keys, done, **meta)
    results = run_batch(tasks, evaluate_chunk, runners, executor=executor, parallel=parallel,
                        jobs=jobs, scheduler=scheduler, store=store, lost=lost_point,
                        progress=progress, finished=len(values) - len(todo),
                        total=len(values), callback=callback, meta=meta)
    raw = {i: row(i, res) for i, res in results.items()}
    cells = [raw[i] if i in raw else done[k] for i, k in enumerate(keys)]
    rows = [{c: parse_cell(c, r[c], text) for c in columns} for r in cells]
    if store is not None:
        store.finish(cells)
    meta["simulated"] = len(todo)
    return rows, meta, store
