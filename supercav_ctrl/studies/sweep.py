"""Parameter sweeps on the casadi engine: Cartesian grids, all cores or a Dask cluster, resume.

:func:`sweep` evaluates a controller on a scenario over the Cartesian product
of parameter grids and returns a :class:`SweepTable` (one row per point: the
parameters, every metric of :mod:`supercav_ctrl.studies.metrics`, a status
and the error text of a diverged or failed point).  With ``out=DIR`` it also
writes ``DIR/sweep.csv`` (row by row, as points finish), ``DIR/metadata.json``
and figures (a metric against one axis; heat maps for two).

The controller is any python-control system, a factory, or a built-in name;
the axes are the names of :class:`~supercav_ctrl.studies.design.DesignSpace`
-- a controller's python-control parameters and numeric settings,
``vehicle.FIELD`` (the vehicle flown), ``nominal.FIELD`` (the design model),
the deflection limits and the scenario's payload, disturbance and depth.

Every point of a structure runs through one compiled simulator with a new
parameter vector (a new gain, vehicle speed or beta is new numbers, not a
new compilation).  Locally the points are mapped over threads by casadi
(``executor="local"``; ``parallel="processes"`` uses worker processes
instead); ``executor="dask"`` sends chunks of points to a Dask cluster.
``docs/engine.md`` gives the measured throughput.

Resume: ``sweep.csv`` is appended as chunks finish, so an interrupted sweep
keeps every finished point; ``resume=True`` skips the points already in it
(identified by their parameter values) and, at the end, the file is rewritten
in grid order -- the same file an uninterrupted run writes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import math
import os
import shutil
import time as _time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..engine.simulator import get_simulator, short_error
from ..loop.scenarios import Scenario
from .design import INTEGER_AXES, DesignSpace
from .metrics import METRIC_KEYS, compute_metrics

__all__ = ["sweep", "SweepTable", "parse_grid", "axis_names", "grid_points", "STATUSES",
           "METRIC_ROWS", "evaluate_points", "Task", "plan_tasks"]

#: Status of a point: finished, left the model's domain, or the solver gave up.
STATUSES = ("ok", "diverged", "failed")

#: Outputs the sweep records per point (what :func:`compute_metrics` reads).
METRIC_ROWS = ("z", "w", "theta", "q", "planing_force", "delta_e", "delta_c", "delta_e_cmd",
               "delta_c_cmd", "z_cmd", "z_ref")


# ----------------------------------------------------------------------------- axes
_SPACES: dict = {}


def _space(controller) -> DesignSpace:
    """The design space of a controller (cached for names)."""
    if isinstance(controller, DesignSpace):
        return controller
    if isinstance(controller, str):
        if controller not in _SPACES:
            _SPACES[controller] = DesignSpace(controller)
        return _SPACES[controller]
    return DesignSpace(controller)


def axis_names(controller="afosmc") -> tuple[str, ...]:
    """Names a sweep over ``controller`` can vary (:class:`DesignSpace` table)."""
    return _space(controller).axis_names()


def _number(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"grid {spec!r}: {text.strip()!r} is not a number") from None
    if math.isnan(value):
        raise ValueError(f"grid {spec!r}: NaN is not a grid value")
    return value


def parse_grid(spec: str, controller="afosmc") -> tuple[str, list]:
    """``"NAME=LO:HI:N"`` (N values from LO to HI inclusive) or ``"NAME=a,b,c"``.

    Returns ``(name, values)``; raises ``ValueError`` with one line naming the
    problem (unknown parameter, empty range, non-numeric value).
    """
    if "=" not in spec:
        raise ValueError(f"grid {spec!r} must be NAME=LO:HI:N or NAME=a,b,c")
    name, _, body = spec.partition("=")
    name, body = name.strip(), body.strip()
    space = _space(controller)
    try:
        space.kind(name)
    except ValueError as exc:
        raise ValueError(f"grid {spec!r}: {exc}") from None
    if not body:
        raise ValueError(f"grid {spec!r}: empty range (no values after '=')")
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise ValueError(f"grid {spec!r}: a range is LO:HI:N (three fields)")
        lo, hi = _number(parts[0], spec), _number(parts[1], spec)
        try:
            n = int(parts[2])
        except ValueError:
            raise ValueError(f"grid {spec!r}: N = {parts[2].strip()!r} must be an integer "
                             f"count of values") from None
        if n < 1:
            raise ValueError(f"grid {spec!r}: empty range (N = {n} values)")
        if n == 1 and lo != hi:
            raise ValueError(f"grid {spec!r}: one value cannot span LO to HI; use N >= 2 "
                             f"or NAME=value")
        values = np.linspace(lo, hi, n).tolist()
    else:
        items = [t for t in body.split(",")]
        if any(not t.strip() for t in items):
            raise ValueError(f"grid {spec!r}: empty value in the list")
        values = [_number(t, spec) for t in items]
    if name in INTEGER_AXES:
        if any(v != round(v) for v in values):
            raise ValueError(f"grid {spec!r}: {name} takes integer values")
        values = [int(round(v)) for v in values]
    return name, values


def _normalize_grid(grid, space: DesignSpace) -> dict[str, list]:
    if grid is None:
        raise ValueError("sweep: give at least one grid axis")
    if isinstance(grid, str):
        grid = [grid]
    out: dict[str, list] = {}
    items = grid.items() if isinstance(grid, Mapping) else [parse_grid(g, space) for g in grid]
    for name, values in items:
        if name in out:
            raise ValueError(f"grid: parameter {name!r} given twice")
        try:
            space.kind(name)
        except ValueError as exc:
            raise ValueError(f"grid: {exc}") from None
        values = [values] if np.ndim(values) == 0 else list(values)
        if not values:
            raise ValueError(f"grid {name}: empty range")
        clean = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
                raise ValueError(f"grid {name}: {v!r} is not a number")
            v = float(v)
            if math.isnan(v):
                raise ValueError(f"grid {name}: NaN is not a grid value")
            if name in INTEGER_AXES:
                if v != round(v):
                    raise ValueError(f"grid {name}: takes integer values, got {v!r}")
                v = int(round(v))
            clean.append(v)
        out[name] = clean
    if not out:
        raise ValueError("sweep: give at least one grid axis")
    return out


def grid_points(grid: Mapping[str, Sequence]) -> list[tuple]:
    """The Cartesian product of the axes, in order (the last axis varies fastest)."""
    return list(itertools.product(*grid.values()))


# ----------------------------------------------------------------------------- evaluation
def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


#: One point for :func:`evaluate_points`: picklable, so it runs in threads, worker
#: processes or on a Dask worker.
Task = tuple  # (index, x0, p, scenario, limits, bounds, vehicle, variant)


def evaluate_points(runner, points, threads: int = 1) -> list[tuple[int, dict]]:
    """Run a chunk of points through a :class:`~supercav_ctrl.engine.Runner`; never raises.

    ``points`` are :data:`Task` tuples ``(index, x0, p, scenario, limits, bounds,
    vehicle, variant)``.  A scenario with a disturbance force is also run without it
    (:meth:`~supercav_ctrl.scenarios.Scenario.undisturbed`), for
    ``disturbance_attenuation``.  Returns ``(index, result)`` pairs, result a
    dict of metric values, ``status`` and ``error``.
    """
    runs = []  # (point position, undisturbed?)
    x0s, ps, inputs = [], [], []
    for k, (_i, x0, p, scen, *_rest) in enumerate(points):
        for quiet, sc in ((False, scen), (True, scen.undisturbed())):
            if sc is None:
                continue
            runs.append((k, quiet))
            x0s.append(x0)
            ps.append(p)
            inputs.append(runner.inputs(sc))
    outputs: list = [None] * len(runs)
    errors: list = [None] * len(runs)
    # casadi reports a failed point on stderr as well (with a dump of the function's
    # inputs); the row's error column keeps the message, so the terminal is spared.
    from ..engine.quiet import quiet_stderr

    with contextlib.redirect_stderr(io.StringIO()), quiet_stderr():
        try:
            (Y,) = runner.run(np.array(x0s), np.array(ps), inputs, threads=threads)
            outputs = list(Y)
        except RuntimeError:  # isolate the point(s) the solver failed on
            for j in range(len(runs)):
                try:
                    (Y,) = runner.run(np.array(x0s[j:j + 1]), np.array(ps[j:j + 1]),
                                      inputs[j:j + 1])
                    outputs[j] = Y[0]
                except RuntimeError as exc:
                    errors[j] = short_error(exc)
    rows = runner.rows
    state_rows = [rows.index(n) for n in ("z", "w", "theta", "q")]
    results = {}
    und = {k: outputs[j] for j, (k, quiet) in enumerate(runs) if quiet}
    for j, (k, quiet) in enumerate(runs):
        if quiet:
            continue
        index, _x0, _p, scen, lim, bounds, vehicle, variant = points[k]
        res = dict.fromkeys(METRIC_KEYS, math.nan)
        if errors[j] is not None:
            res.update(status="failed", error=f"the solver stopped: {errors[j]}")
            results[index] = res
            continue
        Y = outputs[j]
        z_cmd = scen.reference.depth
        bad = bounds.verdict(runner.time, Y[state_rows], z_cmd)
        if bad is not None:
            res.update(status="diverged", error=f"diverged at t = {bad[1]:.4f} s: {bad[2]}")
            results[index] = res
            continue
        sig = {"time": runner.time, **{name: Y[i] for i, name in enumerate(rows)}}
        quiet = und.get(k)
        undisturbed = None
        if quiet is not None and bounds.verdict(runner.time, quiet[state_rows], z_cmd) is None:
            undisturbed = {"time": runner.time, **{name: quiet[i] for i, name in enumerate(rows)}}
        res.update(compute_metrics(sig, scenario=scen, limits=lim, undisturbed=undisturbed,
                                   params=vehicle, variant=variant))
        res.update(status="ok", error="")
        results[index] = res
    return sorted(results.items())


# ----------------------------------------------------------------------------- table
class SweepTable:
    """Result of :func:`sweep`: one row per grid point, in grid order.

    ``columns``: the axis names, then :data:`~supercav_ctrl.metrics.METRIC_KEYS`,
    ``status`` and ``error``.  ``rows``: dicts by column (parameters and metrics
    as floats, NaN where a metric is undefined or the point did not finish).
    """

    def __init__(self, axes: Sequence[str], rows: list[dict], path: Path | None = None,
                 metadata: dict | None = None):
        self.axes = tuple(axes)
        self.columns = (*self.axes, *METRIC_KEYS, "status", "error")
        self.rows = rows
        self.path = path
        self.metadata = metadata or {}

    def __len__(self):
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, name: str) -> np.ndarray:
        """One column as an array (floats, or strings for ``status``/``error``)."""
        if name not in self.columns:
            raise KeyError(f"{name!r} is not a column; columns: {', '.join(self.columns)}")
        values = [r[name] for r in self.rows]
        return np.array(values, dtype=object if name in ("status", "error") else float)

    def ok(self) -> SweepTable:
        """The rows with status ``"ok"``."""
        return SweepTable(self.axes, [r for r in self.rows if r["status"] == "ok"], self.path,
                          self.metadata)

    def best(self, metric: str = "iae") -> dict:
        """The finished row with the smallest ``metric``."""
        ok = [r for r in self.rows if r["status"] == "ok" and math.isfinite(r[metric])]
        if not ok:
            raise ValueError("no finished point")
        return min(ok, key=lambda r: r[metric])

    def to_pandas(self):
        """A ``pandas.DataFrame`` of the table (pandas is imported only here)."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(self.columns))

    def __repr__(self):
        counts = {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}
        return (f"SweepTable({len(self.rows)} points over {', '.join(self.axes)}; "
                + ", ".join(f"{v} {k}" for k, v in counts.items()) + ")")


def _parse_cell(column: str, text: str):
    if column in ("status", "error"):
        return text
    if text == "":
        return math.nan
    return float(text)


def _read_csv(path: Path) -> tuple[list[str], list[dict]]:
    """Header and rows of a sweep.csv; a last line cut by a kill is dropped."""
    import io

    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None:
        return [], []
    rows = []
    for rec in reader:
        row = dict(zip(header, rec, strict=False))
        if len(rec) == len(header) and row.get("status") in STATUSES:
            rows.append(row)
    return header, rows


# ----------------------------------------------------------------------------- planning
def _have_compiler() -> bool:
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def plan_tasks(space: DesignSpace, assignments, *, rows=METRIC_ROWS, chunk: int = 16,
               engine_options: Mapping | None = None):
    """Simulators, runners and chunks of :data:`Task` for ``assignments``.

    ``assignments`` are ``(index, {name: value})`` pairs.  Points whose loops
    share a structure and whose scenarios share a grid run through one
    compiled simulator.  Returns ``(tasks, runners, sims)``: ``tasks`` are
    ``(runner key, [Task, ...])`` chunks.  A bad value raises ``ValueError``
    naming it -- before anything is simulated.
    """
    engine_options = dict(engine_options or {})
    groups: dict = {}
    for index, values in assignments:
        pt = space.point(values)
        gkey = (id(pt.loop), tuple(sorted(pt.params)), pt.scenario.duration,
                pt.scenario.output_dt, pt.scenario.breakpoints, pt.scenario.reference.shape,
                pt.scenario.reference.pitch)
        g = groups.get(gkey)
        if g is None:
            sim = get_simulator(pt.loop, pt.scenario, pt.params, **engine_options)
            key = next((k for k, other in groups.items() if other["sim"] is sim), None)
            g = groups[gkey] = groups[key] if key is not None else \
                {"sim": sim, "loop": pt.loop, "tasks": [], "id": len(groups)}
        sim = g["sim"]
        sim.check_scenario(pt.scenario, pt.vehicle)
        try:
            pvec = sim.pack(pt.loop, pt.params)
        except ValueError as exc:
            where = ", ".join(f"{k} = {v!r}" for k, v in values.items())
            raise ValueError(f"point {where}: {exc}") from None
        g["tasks"].append((index, pt.loop.initial_state(), pvec, pt.scenario, pt.limits,
                           pt.loop.bounds, pt.vehicle, pt.loop.plant.variant))
    unique = {g["id"]: g for g in groups.values()}
    runners = {k: g["sim"].runner(rows) for k, g in unique.items()}
    tasks = []
    for k, g in unique.items():
        for i in range(0, len(g["tasks"]), chunk):
            tasks.append((k, g["tasks"][i:i + chunk]))
    return tasks, runners, [g["sim"] for g in unique.values()]


def _numerics(sims) -> list[dict]:
    return [{"method": sim.method, "rtol": sim.rtol if sim.method == "cvodes" else None,
             "atol": sim.atol if sim.method == "cvodes" else None,
             "sample_time": sim.sample_time, "substeps": sim.substeps,
             "breakpoints": list(sim.breakpoints), "jit": sim.jit,
             "output_dt": float(sim.time[1] - sim.time[0]),
             "compile_time": sim.compile_time, "n_states": sim.nx,
             "n_parameters": sim.np} for sim in sims]


def controller_label(controller) -> str:
    """How a sweep records its controller: a name, ``FILE.py:FACTORY``, or the system's name."""
    if isinstance(controller, str):
        return controller
    if isinstance(controller, DesignSpace):
        return controller.controller_name
    return f"{getattr(controller, 'name', getattr(controller, '__name__', '?'))} " \
           f"({type(controller).__name__})"


# ----------------------------------------------------------------------------- files
class _Output:
    """``DIR/sweep.csv`` and ``DIR/metadata.json`` of a sweep: resume, append, finish."""

    def __init__(self, out, signature: dict, columns: list, names: tuple, resume: bool):
        self.out = Path(out)
        self.signature, self.columns, self.names = signature, columns, names
        self.csv = self.out / "sweep.csv"
        self.meta = self.out / "metadata.json"
        self.resume = resume
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"out = {str(self.out)!r} exists and is not a directory")
        if self.csv.exists() and not resume:
            raise ValueError(f"{self.csv} exists: pass --resume to continue that sweep, or "
                             f"choose another --out")
        self.fh = None

    def done(self, keys) -> dict:
        """Rows an earlier run finished, by point key (validated against this sweep)."""
        if not (self.resume and self.csv.exists()):
            return {}
        import json

        from ..report.files import json_safe

        if self.meta.exists():
            try:
                old = json.loads(self.meta.read_text()).get("sweep")
            except (ValueError, AttributeError):
                raise ValueError(f"resume: {self.meta} is not a readable metadata.json") \
                    from None
            if old is not None and old != json_safe(self.signature):
                raise ValueError(f"resume: {self.meta} describes another sweep "
                                 f"(controller, scenario, grid or settings differ)")
        header, old_rows = _read_csv(self.csv)
        if header != self.columns:
            raise ValueError(f"resume: {self.csv} has other columns than this sweep")
        wanted = set(keys)
        return {k: r for r in old_rows if (k := tuple(r[n] for n in self.names)) in wanted}

    def start(self, keys, done: dict, **meta) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        self.fh = open(self.csv, "w", newline="")
        w = csv.writer(self.fh)
        w.writerow(self.columns)
        for k in keys:
            if k in done:
                w.writerow([done[k][c] for c in self.columns])
        self.fh.flush()
        self.metadata(status="running", **meta)

    def append(self, rows) -> None:
        w = csv.writer(self.fh)
        for row in rows:
            w.writerow([_format(row[c]) for c in self.columns])
        self.fh.flush()

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None

    def finish(self, rows_in_order) -> None:
        """Rewrite the table in grid order (the file an uninterrupted run writes)."""
        self.close()
        with open(self.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for row in rows_in_order:
                w.writerow(row)

    def metadata(self, **fields) -> dict:
        from ..report.files import metadata, write_json

        meta = metadata(command="sweep", sweep=self.signature, **fields)
        write_json(self.meta, meta)
        return meta


# ----------------------------------------------------------------------------- sweep
def sweep(controller="afosmc", scenario="step", grid=None, *, seed: int = 0,
          settings: Mapping | None = None, vehicle=None, out=None, jobs: int | None = None,
          executor: str = "local", parallel: str = "threads", scheduler: str | None = None,
          resume: bool = False, progress: bool = True, jit: bool | None = None,
          chunk: int | None = None, callback=None, metadata: Mapping | None = None,
          **engine_options) -> SweepTable:
    """Evaluate ``controller`` on ``scenario`` over the Cartesian product of ``grid``.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in name (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``),
        ``"FILE.py:FACTORY"`` / ``"module:FACTORY"``, a factory, or the
        controller system itself.
    scenario : str or Scenario
        ``"step"``, ``"mass_change"`` (drawn with ``seed``), ``"disturbance"``,
        or a :class:`~supercav_ctrl.scenarios.Scenario`.
    grid : mapping name -> values, or sequence of ``"NAME=LO:HI:N"`` / ``"NAME=a,b,c"``
        The axes (:func:`axis_names`); the last varies fastest.
    settings : mapping, optional
        Fixed built-in controller settings for every point (e.g.
        ``{"switching": "tanh"}``, ``{"limits": 0.5}``) and ``sample_time``.
    vehicle : VehicleParams, optional
        The vehicle flown and designed for (default: the paper's).
    out : path, optional
        Directory for ``sweep.csv``, ``metadata.json`` and figures.
    jobs : int, optional
        Threads (or processes, or Dask workers of a local cluster); default
        all cores.
    executor : {"local", "dask"}
    parallel : {"threads", "processes"}
        How ``executor="local"`` uses the cores.
    scheduler : str, optional
        Address of a running Dask scheduler (``executor="dask"``); default: a
        local cluster of ``jobs`` worker processes on 127.0.0.1.
    resume : bool
        Continue the sweep in ``out`` (skip the points already in its ``sweep.csv``).
    progress : bool
        Show a progress bar (points done and the rate).
    jit : bool, optional
        Compile the simulator to C (default: when a C compiler is found and
        there are at least 500 points to run).
    chunk : int, optional
        Points per task (default: 4 per thread; 16 per process or Dask task).
    callback : callable, optional
        ``callback(done, total)`` after every chunk (raise to stop).
    metadata : mapping, optional
        Extra fields for ``metadata.json`` (e.g. the command line).
    **engine_options
        Engine settings: ``rtol``, ``atol``, ``hold``, ``substeps``, ...

    Returns
    -------
    SweepTable

    Raises
    ------
    ValueError
        For a bad grid, setting or executor (one line naming it).
    """
    t_start = _time.perf_counter()
    if executor not in ("local", "dask"):
        raise ValueError(f"executor = {executor!r} is unknown; valid: 'local', 'dask'")
    if parallel not in ("threads", "processes"):
        raise ValueError(f"parallel = {parallel!r} is unknown; valid: 'threads', 'processes'")
    if scheduler is not None and executor != "dask":
        raise ValueError("a scheduler address needs executor='dask'")
    jobs = int(jobs) if jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise ValueError(f"jobs = {jobs} must be >= 1")
    if not isinstance(scenario, (str, Scenario)):
        raise TypeError("scenario must be a scenario name or a Scenario")
    space = DesignSpace(controller, scenario, settings=settings, seed=seed, vehicle=vehicle)
    grid = _normalize_grid(grid, space)
    names = tuple(grid)
    values = grid_points(grid)
    keys = [tuple(_format(x) for x in v) for v in values]
    columns = [*names, *METRIC_KEYS, "status", "error"]
    signature = {"controller": controller_label(controller),
                 "scenario": space.scenario.as_dict(), "grid": grid,
                 "settings": {k: repr(v) for k, v in sorted(dict(settings or {}).items())},
                 "vehicle": space.vehicle}
    output = _Output(out, signature, columns, names, resume) if out is not None else None
    done = output.done(keys) if output is not None else {}
    todo = [i for i, k in enumerate(keys) if k not in done]
    if jit is None:
        jit = len(todo) >= 500 and _have_compiler()
    # Threads: one casadi map call of 4 points per thread; processes and Dask: 16 points
    # per task (fewer round trips; still small enough to balance and to keep on resume).
    chunk = int(chunk) if chunk else (min(64, 4 * jobs) if executor == "local"
                                      and parallel == "threads" else 16)
    tasks, runners, sims = plan_tasks(
        space, [(i, dict(zip(names, values[i], strict=True))) for i in todo], chunk=chunk,
        engine_options={**engine_options, "jit": bool(jit)})
    meta = dict(space=space.describe(), controller=space.controller_name, grid=grid,
                points=len(values), numerics=_numerics(sims), engine="casadi",
                executor=executor, parallel=parallel if executor == "local" else None,
                jobs=jobs, jit=jit, columns={"metrics": list(METRIC_KEYS),
                                             "status": list(STATUSES)}, **dict(metadata or {}))
    if output is not None:
        output.start(keys, done, **meta)
    results: dict[int, dict] = {}
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(values), initial=len(values) - len(todo), unit="sim",
                   desc=f"sweep {space.controller_name}/{space.scenario.name}", smoothing=0.1)
    n_done = len(values) - len(todo)
    try:
        for chunk_results in _execute(tasks, runners, executor, parallel, scheduler, jobs):
            for index, res in chunk_results:
                results[index] = {**dict(zip(names, values[index], strict=True)), **res}
            if output is not None:
                output.append([results[index] for index, _ in chunk_results])
            n_done += len(chunk_results)
            if bar is not None:
                bar.update(len(chunk_results))
            if callback is not None:
                callback(n_done, len(values))
    except BaseException:
        if output is not None:
            output.close()
            output.metadata(status="interrupted", finished=n_done, **meta)
        raise
    finally:
        if bar is not None:
            bar.close()
    rows = []
    for i, k in enumerate(keys):
        if i in results:
            res = results[i]
            rows.append({**dict(zip(names, values[i], strict=True)),
                         **{m: float(res[m]) for m in METRIC_KEYS}, "status": res["status"],
                         "error": res["error"]})
        else:
            rows.append({c: _parse_cell(c, done[k][c]) for c in columns})
    wall = _time.perf_counter() - t_start
    table = SweepTable(names, rows, output.csv if output is not None else None)
    if output is not None:
        output.finish([[_format(results[i][c]) for c in columns] if i in results
                       else [done[k][c] for c in columns] for i, k in enumerate(keys)])
        counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
        table.metadata = output.metadata(
            status="complete", counts=counts, wall_time=wall, simulated=len(todo),
            rate=len(todo) / wall if wall > 0 else None, **meta)
        from ..report.plotting import sweep_figures

        sweep_figures(table, output.out)
    return table

# ----------------------------------------------------------------------------- executors
_WORKER_RUNNERS: dict = {}


def _init_worker(runners):
    _WORKER_RUNNERS.clear()
    _WORKER_RUNNERS.update(runners)


def _process_task(key, points):
    return evaluate_points(_WORKER_RUNNERS[key], points, threads=1)


def _dask_task(runners, key, points):
    return evaluate_points(runners[key], points, threads=1)


def _execute(tasks, runners, executor, parallel, scheduler, jobs):
    """Yield the results of each task (a chunk of points) as it finishes."""
    if executor == "local" and parallel == "threads":
        for key, pts in tasks:
            yield evaluate_points(runners[key], pts, threads=jobs)
        return
    if executor == "local":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # fork where there is one (no re-import of the caller's script; casadi keeps no
        # threads between calls), else spawn.
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method),
                                 initializer=_init_worker, initargs=(runners,)) as pool:
            futures = [pool.submit(_process_task, key, pts) for key, pts in tasks]
            try:
                for fut in as_completed(futures):
                    yield fut.result()
            finally:
                for fut in futures:
                    fut.cancel()
        return
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("executor='dask' needs Dask: pip install \"supercav_ctrl[dask]\"") \
            from None
    cluster = None
    if scheduler is None:
        import logging

        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=30)
    try:
        shared = client.scatter(runners, broadcast=True)
        futures = [client.submit(_dask_task, shared, key, pts, pure=False)
                   for key, pts in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


