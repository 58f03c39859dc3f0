"""Batches of closed-loop runs on the compiled engine: plan, run, keep -- for every study.

The machinery sweeps, tuning and robustness studies share:

* :func:`plan_tasks` -- points of a :class:`~supercav_ctrl.studies.design.DesignSpace`
  grouped by compiled structure into chunks of :data:`Task` (one simulator per
  structure and grid, a parameter vector per point);
* :func:`evaluate_points` -- a chunk through one compiled function, every metric
  per point (with the undisturbed twin run where a disturbance needs it), a
  status and the error of a point that diverged or that the solver gave up on;
  never raises;
* :func:`execute` -- the chunks on threads, worker processes or a Dask cluster,
  yielded as they finish; :func:`run_tasks` -- the same with a progress bar,
  each chunk's rows appended to the study's file as it finishes;
* :func:`evaluate` -- plan and run a handful of points in this process, results
  in order (the inner loop of a search: tuning, a worst case);
* :class:`ResultsFile` -- a table written row by row as chunks finish, with its
  ``metadata.json``, so an interrupted study keeps every finished point and
  ``resume`` skips them.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..engine.entry import get_simulator
from ..engine.failures import quiet_stderr, short_error
from ..model.errors import InputError
from .design import DesignSpace
from .metrics import METRIC_KEYS, compute_metrics

__all__ = ["STATUSES", "METRIC_ROWS", "JIT_POINTS", "PARALLEL_MODES", "PROCESS_POINTS",
           "check_parallel", "local_mode", "Task", "plan_tasks", "evaluate_points",
           "evaluate", "execute", "run_tasks", "ResultsFile", "format_cell", "parse_cell",
           "read_table", "numerics_of", "have_compiler", "controller_label", "TableRows"]

#: Status of a point: finished, left the model's domain, or the solver gave up.
STATUSES = ("ok", "diverged", "failed")

#: From how many runs a study compiles its simulator to C (about 2.4 s once, 0.4 s from the
#: disk cache; a run then takes about 10 ms instead of 24 ms for the AFOSMC's 10-s step: it
#: pays from about 170 runs on one core).
JIT_POINTS = 200

#: How ``executor="local"`` uses the cores: ``"auto"`` (worker processes for a study of
#: at least :data:`PROCESS_POINTS` points where the platform forks, else threads), or either.
PARALLEL_MODES = ("auto", "threads", "processes")

#: From how many points ``parallel="auto"`` runs worker processes instead of casadi's
#: threads.  Measured (``python benchmarks/run.py``, AFOSMC 10-s step, 2 cores, each sweep
#: compiling its own simulator): 1,000 points 1.14x faster interpreted, 1.23x compiled to
#: C, 1.34x loaded compiled from the disk cache -- casadi's threaded map shares one
#: function's memory between the threads, two processes do not; equal at 100 points;
#: slower at 10 (starting the workers costs more than it saves).
PROCESS_POINTS = 100

#: Outputs a study records per point (what :func:`compute_metrics` reads).
METRIC_ROWS = ("z", "w", "theta", "q", "planing_force", "delta_e", "delta_c", "delta_e_cmd",
               "delta_c_cmd", "z_cmd", "z_ref")


# ----------------------------------------------------------------------------- cells
def format_cell(value) -> str:
    """A CSV cell: integers as such, floats with ``repr`` precision, None empty."""
    if value is None:
        return ""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def parse_cell(column: str, text: str):
    """A CSV cell back: the text of ``status``/``error``, else a float (empty: NaN)."""
    if column in ("status", "error"):
        return text
    if text == "":
        return math.nan
    return float(text)


def read_table(path: Path, *, check: bool = False,
               text=("status", "error")) -> tuple[list[str], list[dict]]:
    """Header and rows of a study's CSV table; a last line cut by a kill is dropped.

    With ``check``, a finished row whose cell cannot be read back (a number
    column -- any but the ``text`` columns -- that holds no number) raises
    ``InputError`` naming the file, the row and the column -- so a damaged
    file is refused before any work.
    """
    import io

    body = path.read_text()
    if body and not body.endswith("\n"):
        body = body[:body.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(body, newline=""))
    header = next(reader, None)
    if header is None:
        return [], []
    rows = []
    for number, rec in enumerate(reader, start=1):
        row = dict(zip(header, rec, strict=False))
        if len(rec) == len(header) and row.get("status") in STATUSES:
            if check:
                for column, cell in row.items():
                    if column in text:
                        continue
                    try:
                        parse_cell(column, cell)
                    except ValueError:
                        raise InputError(f"resume: {path}, row {number}, column {column!r}: "
                                         f"{cell!r} is not a number; repair or delete the "
                                         f"row (it is then simulated again)") from None
            rows.append(row)
    return header, rows


class TableRows:
    """Row access a study's result shares: ``len``, iteration over the row dicts, a column
    as an array (``result["iae"]``), and ``to_pandas()``.  The class sets ``rows`` and
    ``columns``; the text columns are :meth:`is_text` (``status``, ``error`` here)."""

    def is_text(self, column: str) -> bool:
        return column in ("status", "error")

    def __len__(self):
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        """A column as an array: floats, or objects for a text column."""
        if column not in self.columns:
            raise KeyError(f"{column!r} is not a column; columns: {', '.join(self.columns)}")
        return np.array([r[column] for r in self.rows],
                        dtype=object if self.is_text(column) else float)

    def to_pandas(self):
        """A ``pandas.DataFrame`` of the rows; needs pandas (the ``analysis`` extra:
        ``pip install "supercav_ctrl[analysis]"``)."""
        from ..report.files import require_pandas

        return require_pandas().DataFrame(self.rows, columns=list(self.columns))


# ----------------------------------------------------------------------------- evaluation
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


# ----------------------------------------------------------------------------- planning
def check_parallel(parallel: str) -> None:
    """Raise :class:`InputError` unless ``parallel`` is one of :data:`PARALLEL_MODES`."""
    if parallel not in PARALLEL_MODES:
        raise InputError(f"parallel = {parallel!r} is unknown; valid: "
                         + ", ".join(repr(m) for m in PARALLEL_MODES))


def local_mode(parallel: str, executor: str, jobs: int, points: int,
               chunk: int | None = None) -> tuple[str | None, int]:
    """How a study of ``points`` runs on ``jobs`` cores: ``(parallel, chunk)``.

    ``parallel`` resolved (``"auto"``: processes from :data:`PROCESS_POINTS`
    points where the platform can fork, else threads; ``None`` for Dask) and
    the points per task (default: 4 per thread, so that one casadi call keeps
    every thread busy; 16 per process or Dask task, fewer round trips yet
    small enough to balance and to keep on resume).  A bad mode raises
    :class:`InputError` naming the valid ones.
    """
    import multiprocessing as mp

    check_parallel(parallel)
    if executor != "local":
        mode = None
    elif parallel == "auto":
        fork = "fork" in mp.get_all_start_methods()
        mode = "processes" if jobs > 1 and points >= PROCESS_POINTS and fork else "threads"
    else:
        mode = parallel
    if chunk:
        return mode, int(chunk)
    return mode, (min(64, 4 * jobs) if mode == "threads" else 16)


def have_compiler() -> bool:
    """Whether a C compiler is on the PATH (for ``jit``)."""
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
            raise InputError(f"point {where}: {exc}") from None
        g["tasks"].append((index, pt.loop.initial_state(), pvec, pt.scenario, pt.limits,
                           pt.loop.bounds, pt.vehicle, pt.loop.plant.variant))
    unique = {g["id"]: g for g in groups.values()}
    runners = {k: g["sim"].runner(rows) for k, g in unique.items()}
    tasks = []
    for k, g in unique.items():
        for i in range(0, len(g["tasks"]), chunk):
            tasks.append((k, g["tasks"][i:i + chunk]))
    return tasks, runners, [g["sim"] for g in unique.values()]


def evaluate(space: DesignSpace, points, *, jobs: int = 1,
             engine_options: Mapping | None = None) -> list[dict]:
    """Every metric, ``status`` and ``error`` of each of ``points`` (``{name: value}``
    dicts), in order: planned by :func:`plan_tasks` and run here, one mapped call over
    ``jobs`` threads per compiled structure.  For searches, whose next points depend on
    these; a bad value raises ``ValueError`` naming it before anything runs.
    """
    points = list(points)
    if not points:
        return []
    tasks, runners, _ = plan_tasks(space, list(enumerate(points)), chunk=len(points),
                                   engine_options=engine_options)
    results = {}
    for key, pts in tasks:
        results.update(dict(evaluate_points(runners[key], pts, threads=jobs)))
    return [results[i] for i in range(len(points))]


def numerics_of(sims) -> list[dict]:
    """The numerics of every compiled simulator of a study, for ``metadata.json``."""
    return [{"method": sim.method, "integrator": sim.integrator,
             "rtol": sim.rtol if sim.method == "cvodes" else None,
             "atol": sim.atol if sim.method == "cvodes" else None,
             "sample_time": sim.sample_time, "substeps": sim.substeps,
             "breakpoints": list(sim.breakpoints), "jit": sim.jit,
             "output_dt": float(sim.time[1] - sim.time[0]),
             "compile_time": sim.compile_time,
             "compiled_from_cache": sim.from_cache if sim.compiled_to_c else None,
             "n_states": sim.nx, "n_parameters": sim.np} for sim in sims]


def controller_label(controller) -> str:
    """How a sweep records its controller: a name, ``FILE.py:FACTORY``, or the system's name."""
    if isinstance(controller, str):
        return controller
    if isinstance(controller, DesignSpace):
        return controller.controller_name
    return f"{getattr(controller, 'name', getattr(controller, '__name__', '?'))} " \
           f"({type(controller).__name__})"


# ----------------------------------------------------------------------------- files
class ResultsFile:
    """``DIR/TABLE.csv`` and ``DIR/metadata.json`` of a study: resume, append, finish.

    ``signature`` describes the study (``metadata.json`` records it under
    ``command``; ``resume`` refuses a file of another study); ``names`` are
    the columns that identify a point; ``text`` the columns that hold words
    (the others must hold numbers for a resume to accept the file).
    """

    def __init__(self, out, signature: dict, columns: list, names: tuple, resume: bool, *,
                 table: str = "sweep.csv", command: str = "sweep",
                 text=("status", "error")):
        self.out = Path(out)
        self.text = tuple(text)
        self.signature, self.columns, self.names = signature, columns, names
        self.command = command
        self.csv = self.out / table
        self.meta = self.out / "metadata.json"
        self.resume = resume
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"out = {str(self.out)!r} exists and is not a directory")
        if self.csv.exists() and not resume:
            raise InputError(f"{self.csv} exists: pass --resume to continue that {command}, or "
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
                old = json.loads(self.meta.read_text()).get(self.command)
            except (ValueError, AttributeError):
                raise InputError(f"resume: {self.meta} is not a readable metadata.json") \
                    from None
            if old is not None and old != json_safe(self.signature):
                raise InputError(f"resume: {self.meta} describes another {self.command} "
                                 f"(controller, scenario, grid, settings or numerics differ)")
        header, old_rows = read_table(self.csv, check=True, text=self.text)
        if header != self.columns and header != self._without_error():
            raise InputError(f"resume: {self.csv} has other columns than this {self.command}")
        wanted = set(keys)
        for r in old_rows:  # a finished table leaves out an error column nobody wrote in
            r.setdefault("error", "")
        return {k: r for r in old_rows if (k := tuple(r[n] for n in self.names)) in wanted}

    def _without_error(self) -> list:
        return [c for c in self.columns if c != "error"]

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
            w.writerow([format_cell(row[c]) for c in self.columns])
        self.fh.flush()

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None

    def finish(self, rows_in_order) -> None:
        """Rewrite the table in grid order (the file an uninterrupted run writes), without
        the ``error`` column if every point finished."""
        self.close()
        rows_in_order = [list(r) for r in rows_in_order]
        keep = list(range(len(self.columns)))
        if "error" in self.columns:
            j = self.columns.index("error")
            if all(r[j] == "" for r in rows_in_order):
                keep.remove(j)
        self.written = [self.columns[j] for j in keep]
        with open(self.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.written)
            for row in rows_in_order:
                w.writerow([row[j] for j in keep])

    def metadata(self, **fields) -> dict:
        """Write ``metadata.json``: the study's signature, ``fields`` and the table's
        columns with their units and meanings."""
        from ..report.columns import file_entry
        from ..report.files import metadata, write_json

        files = {self.csv.name: file_entry(self.command, self.csv.name,
                                           getattr(self, "written", self.columns),
                                           controller=self.signature.get("controller"))}
        meta = metadata(command=self.command, **{self.command: self.signature}, **fields,
                        files=files)
        write_json(self.meta, meta)
        return meta


# ----------------------------------------------------------------------------- executors
_WORKER_RUNNERS: dict = {}


def _init_worker(runners):
    _WORKER_RUNNERS.clear()
    _WORKER_RUNNERS.update(runners)


def _process_task(key, points):
    return evaluate_points(_WORKER_RUNNERS[key], points, threads=1)


def _dask_task(runners, key, points):
    return evaluate_points(runners[key], points, threads=1)


def execute(tasks, runners, executor: str = "local", parallel: str = "threads",
            scheduler: str | None = None, jobs: int = 1):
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
        raise InputError("executor='dask' needs Dask: pip install \"supercav_ctrl[dask]\"") \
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




def run_tasks(tasks, runners, *, executor: str = "local", parallel: str = "threads",
              scheduler: str | None = None, jobs: int = 1, row=None, output=None,
              meta: Mapping | None = None, finished: int = 0, total: int | None = None,
              progress: str | None = None, callback=None) -> dict:
    """Run planned chunks (:func:`plan_tasks`) with :func:`execute`; ``{index: row}``.

    ``row(index, result)`` makes a point's table row from its result (default:
    the result itself); each chunk's rows are appended to ``output`` (a
    :class:`ResultsFile`) as the chunk finishes, and if the run stops (an error,
    Ctrl-C, a ``callback`` that raises) its ``metadata.json`` says
    ``interrupted`` with ``meta``.  ``finished`` points were done before (a
    resumed study) out of ``total``; ``progress`` is the description of a
    progress bar (None: no bar); ``callback(done, total)`` runs after every chunk.
    """
    n_todo = sum(len(pts) for _key, pts in tasks)
    total = total if total is not None else finished + n_todo
    results: dict = {}
    bar = None
    if progress and n_todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, initial=finished, unit="sim", desc=progress, smoothing=0.1)
    n_done = finished
    try:
        for chunk_results in execute(tasks, runners, executor, parallel, scheduler, jobs):
            for index, res in chunk_results:
                results[index] = row(index, res) if row is not None else res
            if output is not None:
                output.append([results[index] for index, _ in chunk_results])
            n_done += len(chunk_results)
            if bar is not None:
                bar.update(len(chunk_results))
            if callback is not None:
                callback(n_done, total)
    except BaseException:
        if output is not None:
            output.close()
            output.metadata(status="interrupted", finished=n_done, **dict(meta or {}))
        raise
    finally:
        if bar is not None:
            bar.close()
    return results
