"""Parameter sweeps on the casadi engine: Cartesian grids, all cores or a Dask cluster, resume.

:func:`sweep` evaluates a controller on a scenario over the Cartesian product
of parameter grids and returns a :class:`SweepTable` (one row per point: the
parameters, every metric of :mod:`supercav_ctrl.runs.metrics`, a status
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
new compilation).  Locally (``executor="local"``) the points run on worker
processes, or on threads by casadi's map (``parallel="auto"`` chooses processes
from :data:`~supercav_ctrl.runs.batch.PROCESS_POINTS` points where the
platform forks: measured 1.2x faster); ``executor="dask"`` sends chunks of
points to a Dask cluster.
``docs/engine.md`` gives the measured throughput.

Resume: ``sweep.csv`` is appended as chunks finish, so an interrupted sweep
keeps every finished point; ``resume=True`` skips the points already in it
(identified by their parameter values) and, at the end, the file is rewritten
in grid order -- the same file an uninterrupted run writes.
"""

from __future__ import annotations

import functools
import itertools
import math
import time as _time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..model.errors import InputError, check_number, parse_number
from ..runs.batch import executor_of
from ..runs.columns import Table
from ..runs.points import study, study_signature
from ..runs.store import TableRows
from .design import INTEGER_AXES, DesignSpace

__all__ = ["sweep", "SweepTable", "parse_grid", "check_grid", "axis_names", "grid_points",
           "MAX_POINTS", "MAX_VALUE", "TABLE"]

#: ``sweep.csv``: what a row is and its columns.
TABLE = Table("sweep", "sweep.csv", "one grid point",
              ["<each grid name>", "<every metric>", "status", "error"],
              {"<each grid name>": ("each name's", "the value of each --grid name at the point "
                                                   "(see the names a study varies)")})


# ----------------------------------------------------------------------------- axes
_named_space = functools.cache(DesignSpace)  # the design space of a built-in name


def _space(controller) -> DesignSpace:
    """The design space of a controller (cached for names)."""
    if isinstance(controller, DesignSpace):
        return controller
    return _named_space(controller) if isinstance(controller, str) else DesignSpace(controller)


def axis_names(controller="afosmc") -> tuple[str, ...]:
    """Names a sweep over ``controller`` can vary (:class:`DesignSpace` table)."""
    return _space(controller).axis_names()


#: Largest magnitude of a grid value (a gain of 1e308 overflows every equation).
MAX_VALUE = 1e12
#: Default bound on the number of points of a sweep (``max_points``).
MAX_POINTS = 100_000


def _clean(where: str, name: str, values) -> list:
    """The values of axis ``name`` as numbers (integers on an integer axis); an
    ``InputError`` starting with ``where`` for one that is not a number, not an integer on
    an integer axis, or beyond :data:`MAX_VALUE`."""
    clean = []
    for v in values:
        v = float(check_number(f"{where}: {name}", v, -MAX_VALUE, MAX_VALUE))
        if name in INTEGER_AXES:
            if v != round(v):
                raise InputError(f"{where}: {name} takes integer values, got {v!r}")
            v = int(round(v))
        clean.append(v)
    return clean


def parse_grid(spec: str, controller="afosmc", max_points: int = MAX_POINTS
               ) -> tuple[str, list]:
    """``"NAME=LO:HI:N"`` (N values from LO to HI inclusive) or ``"NAME=a,b,c"``.

    Values are rounded to 12 significant digits (``0.3``, not
    ``0.30000000000000004``).  Returns ``(name, values)``; raises ``InputError``
    with one line naming the problem (unknown parameter, empty range, a count above
    ``max_points``, a non-numeric or out-of-range value).
    """
    if "=" not in spec:
        raise InputError(f"grid {spec!r} must be NAME=LO:HI:N or NAME=a,b,c")
    name, _, body = (t.strip() for t in spec.partition("="))
    _space(controller).kind(name, f"grid {spec!r}")
    if not body:
        raise InputError(f"grid {spec!r}: empty range (no values after '=')")
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise InputError(f"grid {spec!r}: a range is LO:HI:N (three fields)")
        where = f"grid {spec!r}"
        lo, hi = _clean(where, name, (parse_number(parts[0], where), parse_number(parts[1], where)))
        n = check_number(f"{where}: N", parse_number(parts[2], where), integer=True)
        if n < 1:
            raise InputError(f"grid {spec!r}: empty range (N = {n} values)")
        if n > max_points:
            raise InputError(f"grid {spec!r}: {n} values, more than the {max_points} points a "
                             f"sweep takes (--max-points)")
        if n == 1 and lo != hi:
            raise InputError(f"grid {spec!r}: one value cannot span LO to HI; use N >= 2 "
                             f"or NAME=value")
        values = [float(f"{v:.12g}") for v in np.linspace(lo, hi, n)]
    else:
        items = body.split(",")
        if any(not t.strip() for t in items):
            raise InputError(f"grid {spec!r}: empty value in the list")
        values = [parse_number(t, f"grid {spec!r}") for t in items]
    return name, _clean(f"grid {spec!r}", name, values)


def check_grid(grid, space: DesignSpace, max_points: int = MAX_POINTS) -> dict[str, list]:
    """The axes of a grid -- ``{name: values}``, or ``"NAME=SPEC"`` strings (:func:`parse_grid`)
    -- checked: at least one, each a name of ``space`` given once, with numbers (integers on
    an integer axis) within :data:`MAX_VALUE`, and at most ``max_points`` points
    (:func:`grid_points`).  Returns ``{name: values}``; raises ``InputError`` naming the
    problem."""
    if isinstance(grid, str):
        grid = [grid]
    if not grid:  # None or no axis
        raise InputError("sweep: give at least one grid axis")
    out: dict[str, list] = {}
    items = (grid.items() if isinstance(grid, Mapping)
             else [parse_grid(g, space, max_points) for g in grid])
    for name, values in items:
        if name in out:
            raise InputError(f"grid: parameter {name!r} given twice")
        space.kind(name, "grid")
        values = [values] if np.ndim(values) == 0 else list(values)
        if not values:
            raise InputError(f"grid {name}: empty range")
        out[name] = _clean(f"grid {name}", name, values)
    grid_points(out, max_points)
    return out


def grid_points(grid: Mapping[str, Sequence], max_points: int = MAX_POINTS) -> list[tuple]:
    """The Cartesian product of the axes, in order (the last axis varies fastest); more than
    ``max_points`` points is an ``InputError`` stating the count."""
    n = math.prod(len(v) for v in grid.values())
    if n > max_points:
        sizes = " x ".join(f"{len(v)}" for v in grid.values())
        raise InputError(f"the grid has {sizes} = {n} points, more than --max-points "
                         f"{max_points}")
    return list(itertools.product(*grid.values()))


# ----------------------------------------------------------------------------- table
class SweepTable(TableRows):
    """Result of :func:`sweep`: one row per grid point, in grid order.

    ``columns``: the axis names, then :data:`~supercav_ctrl.metrics.METRIC_KEYS`,
    ``status`` and ``error``.  ``rows``: dicts by column (parameters and metrics
    as floats, NaN where a metric is undefined or the point did not finish).
    ``table["iae"]`` is one column as an array.

    Parameters
    ----------
    axes : sequence of str
        The grid's axis names, in order (each in its own unit: ``vehicle.V`` [m/s],
        ``mass_change`` [kg], ...).
    rows : list of dict
        One dict per point, keyed by :attr:`columns`; metrics in the units of
        :data:`~supercav_ctrl.metrics.METRIC_UNITS`.
    path : pathlib.Path, optional
        The ``sweep.csv`` the sweep wrote (None: not written).
    metadata : dict, optional
        What the sweep wrote to ``metadata.json`` (empty if it wrote nothing).
    """

    table = TABLE  # the declaration of sweep.csv: its text columns

    def __init__(self, axes: Sequence[str], rows: list[dict], path: Path | None = None,
                 metadata: dict | None = None):
        self.axes = tuple(axes)
        self.columns = tuple(TABLE.names(self.axes))
        self.rows = rows
        self.path = path
        self.metadata = metadata or {}

    def ok(self) -> SweepTable:
        """The rows with status ``"ok"``."""
        return SweepTable(self.axes, [r for r in self.rows if r["status"] == "ok"], self.path,
                          self.metadata)

    def best(self, metric: str = "iae") -> dict:
        """The finished row with the smallest ``metric``."""
        ok = [r for r in self.rows if r["status"] == "ok" and math.isfinite(r[metric])]
        if not ok:
            raise InputError("no finished point")
        return min(ok, key=lambda r: r[metric])

    def __repr__(self):
        return (f"SweepTable({len(self.rows)} points over {', '.join(self.axes)}; "
                f"{self.counts_text()})")


# ----------------------------------------------------------------------------- sweep
def sweep(controller="afosmc", scenario="step", grid=None, *, seed: int = 0,
          settings: Mapping | None = None, vehicle=None, planing: bool = True, out=None,
          jobs: int | None = None, executor: str = "local", parallel: str = "auto",
          scheduler: str | None = None, resume: bool = False, progress: bool = True,
          jit: bool | None = None, chunk: int | None = None, callback=None,
          metadata: Mapping | None = None, max_points: int = MAX_POINTS,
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
    seed : int
        Seed of the payload changes of a scenario given as ``"mass_change"`` (default 0).
    settings : mapping, optional
        Fixed built-in controller settings for every point (e.g.
        ``{"switching": "tanh"}``, ``{"limits": 0.5}``) and ``sample_time``.
    vehicle : VehicleParams, optional
        The vehicle flown and designed for (default: the paper's).
    planing : bool
        Planing force on (default, every experiment of the paper) or off.
    out : path, optional
        Directory for ``sweep.csv``, ``metadata.json`` and figures.
    jobs : int, optional
        Threads (or processes, or Dask workers of a local cluster); default
        all cores.
    executor : {"local", "dask"}
    parallel : {"auto", "threads", "processes"}
        How ``executor="local"`` uses the cores (default ``"auto"``: worker
        processes from :data:`~supercav_ctrl.runs.batch.PROCESS_POINTS`
        points where the platform forks, else threads; recorded resolved in
        ``metadata.json``).
    scheduler : str, optional
        Address of a running Dask scheduler (``executor="dask"``); default: a
        local cluster of ``jobs`` worker processes on 127.0.0.1.
    resume : bool
        Continue the sweep in ``out`` (skip the points already in its ``sweep.csv``).
    progress : bool
        Show a progress bar (points done and the rate).
    jit : bool, optional
        Compile the simulator to C (default: when a C compiler is found and
        there are at least :data:`~supercav_ctrl.runs.points.JIT_POINTS` points to run).
    chunk : int, optional
        Points per task (default: 4 per thread; 16 per process or Dask task).
    callback : callable, optional
        ``callback(done, total)`` after every chunk (raise to stop).
    metadata : mapping, optional
        Extra fields for ``metadata.json`` (e.g. the command line).
    max_points : int
        Largest grid accepted (default :data:`MAX_POINTS`; a larger one is an error
        stating its size before any work).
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
    jobs = executor_of(executor, parallel, scheduler, jobs)
    space = DesignSpace(controller, scenario, settings=settings, seed=seed, vehicle=vehicle,
                        planing=planing)
    grid = check_grid(grid, space, max_points)
    names = tuple(grid)
    values = [dict(zip(names, v, strict=True)) for v in itertools.product(*grid.values())]
    signature = study_signature(controller, space, settings, engine_options, grid=grid)
    if not planing:  # recorded only when off, so that earlier sweeps still resume
        signature["planing"] = False
    rows, meta, store = study(
        space, values, table=TABLE, names=names, columns=TABLE.names(names),
        row=lambda i, res: {**values[i], **res}, signature=signature, out=out, resume=resume,
        jobs=jobs, executor=executor, parallel=parallel, scheduler=scheduler, chunk=chunk,
        jit=jit, callback=callback,
        progress=f"sweep {space.controller_name}/{space.scenario.name}" if progress else None,
        metadata={"grid": grid, "points": len(values), **dict(metadata or {})},
        engine_options=engine_options)
    table = SweepTable(names, rows, store.path if store is not None else None)
    if store is not None:
        wall = _time.perf_counter() - t_start
        table.metadata = store.metadata(status="complete", counts=table.counts(), wall_time=wall,
                                        rate=meta["simulated"] / wall if wall > 0 else None,
                                        **meta)
    return table
