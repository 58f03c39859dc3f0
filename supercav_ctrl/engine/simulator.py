"""The compiled closed loop: one casadi function of a run, or of many runs mapped over cores.

:class:`Simulator` compiles a loop -- the python-control interconnection
itself, through :func:`~supercav_ctrl.engine.compiler.compile_system` --
for one time grid, with the scenario's signals as data, and integrates it:

==========================  ==================================================
loop                        integration
==========================  ==================================================
continuous                  cvodes (variable-order BDF, Newton iteration with
                            the exact sparse Jacobian by automatic
                            differentiation), restarted at every breakpoint of
                            the scenario (payload changes, disturbance on/off,
                            end of a shaped reference), output on the
                            scenario's grid; or, with ``integrator="ndf"``, the
                            same problem by the engine's own variable-order
                            BDF in C (:mod:`~supercav_ctrl.engine.ndf`)
continuous, ideal ``sign``  sample-and-hold: the loop with its controller
(or ``method="hold"``)      discretized at ``hold`` s (default 1e-4 s: filters
                            by zero-order hold, other states by forward Euler,
                            :func:`~supercav_ctrl.model.discretize.discretize`),
                            the plant by RK4 sub-steps -- variable-step solvers
                            stall or silently go wrong on an ideal ``sign``
sampled-data (a discrete    the loop's own discretization, step by step
controller)
==========================  ==================================================

The scenario enters as data: the reference is evaluated on casadi symbols
in time with its depth and shaping time as parameters, the environment
(payload, disturbance) is constant between breakpoints and enters each
segment as parameters; a fixed-step loop receives both sampled.  Sweeps and
the tuner reuse one :class:`Simulator` for every point of a structure
(:meth:`Simulator.runner` maps it over many points: a
:class:`~supercav_ctrl.engine.runner.Runner`; compiled to C, it is kept on
disk by :mod:`~supercav_ctrl.engine.cache`).  What ``simulate(...,
engine="casadi")`` calls -- the options, one run, its response and numerics --
is :class:`~supercav_ctrl.runs.backends.Casadi`'s (the cache of simulators is
:func:`get_simulator`'s); how a failed call is reported is
:mod:`~supercav_ctrl.engine.failures`'s.
"""

from __future__ import annotations

import collections
import contextlib
import math
import time as _time
import uuid
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..loop.assembly import ClosedLoop, check_closed_loop
from ..loop.reference import reference_signals
from ..loop.scenarios import ENVIRONMENT_SIGNALS, Scenario
from ..model.discretize import check_sample_time, discretize
from ..model.domain import SimulationFailed
from ..model.errors import InputError, check_choice
from ..model.ops import casadi_ops
from ..model.vehicle import mass_change_error
from .cache import _key, cached, compress, decompress
from .compiler import compile_system, remembered, structure_of
from .failures import quiet_casadi, short_error
from .ndf import NDFLibrary, NDFRunner
from .runner import (
    _JIT_INTEGRATOR_FLAGS,
    JIT_KEY,
    Runner,
    _exogenous,
    _jitted,
    _scenario_inputs,
    jit_options,
    local_times,
)

__all__ = ["Simulator", "FREEZE_MARGIN", "held_loop", "INTEGRATORS", "get_simulator", "time_key"]

#: Integrators of a continuous loop: casadi's cvodes, the engine's own BDF in C, or the
#: sample-and-hold scheme (the controller discretized at ``hold`` s).
INTEGRATORS = ("cvodes", "ndf", "hold")

#: The engine stops integrating (the state derivative is set to zero) once the
#: state is this far outside the divergence bounds (margin < -FREEZE_MARGIN,
#: i.e. 1.5 times a bound): the run is reported as diverged at the first
#: recorded time outside the bounds (margin < 0), where the trajectory is
#: still the model's, and the solver is spared a blow-up it would only fail on.
FREEZE_MARGIN = 0.5

#: Scenario numbers of one cvodes segment: depth, shaping time, the environment.
_SEGMENT_ROWS = ("depth", "ref_time", *ENVIRONMENT_SIGNALS)


def _segments(T: np.ndarray, breakpoints) -> list[tuple[float, float, np.ndarray, bool]]:
    """Integration segments ``(t0, t1, tout, end_is_extra)`` covering the grid ``T``.

    ``tout`` are the grid times in (t0, t1], plus t1 itself when it is not a
    grid time (``end_is_extra``: that column only carries the state on).
    """
    edges = [float(T[0]), *[b for b in breakpoints if T[0] < b < T[-1]], float(T[-1])]
    tol = 1e-9 * max(1.0, float(T[-1]))
    segs = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        tout = T[(T > a + tol) & (T <= b + tol)]
        extra = tout.size == 0 or abs(tout[-1] - b) > tol
        if extra:
            tout = np.append(tout, b)
        segs.append((a, b, tout, extra))
    return segs


def time_key(scenario: Scenario, continuous: bool) -> tuple:
    """What a scenario must share with a simulator's (grid, breakpoints, reference shape)."""
    ref = scenario.reference
    bp = scenario.breakpoints if continuous else ()
    return (scenario.duration, scenario.output_dt, bp, ref.shape, ref.pitch,
            ref.time if ref.shape != "step" else None)


def held_loop(loop: ClosedLoop, hold: float, substeps: int | None = None) -> ClosedLoop:
    """The sampled-data version of a continuous loop: its controller discretized at ``hold``
    s (:func:`~supercav_ctrl.model.discretize.discretize`), the plant by RK4 sub-steps."""
    hold = check_sample_time(hold, "hold")
    return loop.rebuilt(discretize(loop.controller, hold),
                        substeps=10 if substeps is None else substeps, name=loop.name)


class Simulator:
    """A compiled closed loop on one recording grid, for any parameter vector.

    Parameters
    ----------
    loop : ClosedLoop
    scenario : Scenario
        Fixes the recording grid, the breakpoints and the reference shape and
        pitch mode; any scenario that shares them can be simulated with it
        (different payloads, disturbance sizes, depths: :meth:`check_scenario`).
    params : dict, optional
        python-control parameter overrides the compiled structure must admit.
    hold : float, optional
        Simulate a continuous loop sample-and-hold at this period [s].
    substeps : int, optional
        RK4 steps of the plant per sample (held loops; default 10).
    integrator : {"cvodes", "ndf"}
        What integrates a continuous loop (:data:`INTEGRATORS`; ignored by the
        fixed-step scheme).
    rtol, atol, max_num_steps, linear_solver, jit
        Integrator settings (what ``simulate(..., engine="casadi")`` passes:
        :attr:`~supercav_ctrl.runs.backends.Casadi.defaults`); ``jit`` also
        compiles the fixed-step scheme.

    Attributes
    ----------
    fixed_step : bool
        Whether the loop is stepped at its (or the hold's) sample time, not integrated
        by :attr:`integrator`.
    model_loop : ClosedLoop
        The loop compiled (the held version of ``loop`` if ``hold``).
    compiled : CompiledSystem
    time : ndarray
        Recording grid [s].
    rows : tuple of str
        The loop's outputs, in order.
    compile_time : float
        Seconds spent building the casadi functions (compiling them to C, or
        loading them compiled from the disk cache, included).
    from_cache : bool
        Whether the compiled runs were loaded from the disk cache
        (:mod:`~supercav_ctrl.engine.cache`) rather than compiled.
    """

    #: Samples per compiled block of the fixed-step scheme (casadi's mapaccum
    #: takes super-linear time to build beyond a few thousand steps).
    BLOCK_STEPS = 2000

    def __init__(self, loop: ClosedLoop, scenario: Scenario, params: dict | None = None, *,
                 integrator: str = "cvodes", hold: float = 1e-4, substeps: int | None = None,
                 rtol: float = 1e-6, atol: float = 1e-8, max_num_steps: int = 10_000,
                 linear_solver: str = "csparse", jit: bool = False):
        import casadi as ca

        t_start = _time.perf_counter()
        self.loop = check_closed_loop(loop)
        check_choice("integrator", integrator, INTEGRATORS)
        self.held = integrator == "hold" and loop.sample_time is None
        self.model_loop = held_loop(loop, hold, substeps) if self.held else loop
        self.compiled = compile_system(self.model_loop, params)
        self.sample_time = self.model_loop.sample_time
        self.substeps = self.model_loop.substeps
        self.fixed_step = self.sample_time is not None
        # the continuous loop's integrator: cvodes, or the own BDF in C (engine/ndf.py);
        # None for the fixed-step scheme
        self.integrator = None if self.fixed_step else integrator
        self._ndf = None
        self.rtol, self.atol = float(rtol), float(atol)
        self.max_num_steps = int(max_num_steps)
        self.linear_solver, self.jit = linear_solver, bool(jit)
        self.rows = self.compiled.output_labels
        self.nx, self.np = self.compiled.nx, self.compiled.np
        self.V = loop.vehicle_params.V
        self.breakpoints = scenario.breakpoints if not self.fixed_step else ()
        self._key = time_key(scenario, not self.fixed_step)
        self._ref_shape = (scenario.reference.shape, scenario.reference.pitch)
        c = self.compiled
        x = ca.SX.sym("x", self.nx)
        p = ca.SX.sym("p", self.np)
        if not self.fixed_step:
            self.time = scenario.timepts
            t = ca.SX.sym("t")
            s = ca.SX.sym("s", len(_SEGMENT_ROWS))
            spec = SimpleNamespace(depth=s[0], shape=self._ref_shape[0], time=s[1],
                                   pitch=self._ref_shape[1])

            def signals(time):
                ref = reference_signals(time, spec, self.V, casadi_ops())
                return ref, ca.vertcat(*_exogenous(c.exogenous, ref,
                                                   [s[2 + i] for i in range(3)]))

            # cvodes integrates each segment in its own time tau from 0, the segment's
            # start t0 a parameter: segments with the same grid (the mass-change scenario's
            # twenty 0.5-s stretches) share one integrator, so one compilation.
            tau, t0 = ca.SX.sym("tau"), ca.SX.sym("t0")
            now = t0 + tau
            ref, r = signals(now)
            xdot = c.update(now, x, r, p) * self._guard(x, ref[0])
            y = c.output(t, x, signals(t)[1], p)
            P = ca.vertcat(p, s)
            self._cvodes_opts = {"reltol": self.rtol, "abstol": self.atol,
                                 "max_num_steps": self.max_num_steps,
                                 "linear_solver": linear_solver,
                                 "disable_internal_warnings": True}
            self._dae = {"t": tau, "x": x, "p": ca.vertcat(P, t0), "ode": xdot}
            self.segments = _segments(self.time, self.breakpoints)
            # cvodes' interpreted integrators always (about 0.1 s): the key of the compiled
            # runs in the disk cache, and the failure analysis; compiled ones on demand.
            self._integrators = {}  # {jit: the segments' cvodes integrators}
            if integrator == "cvodes":
                self._cvodes(False)
            self._yfun = ca.Function("closed_loop_outputs", [t, x, P], [y], ["t", "x", "p"],
                                     ["y"])
            self._ymaps = {}
            self._input_spec = ("segments", tuple(0.5 * (a + b) for a, b, _t, _e in
                                                  self.segments))
        else:
            Ts = self.sample_time
            if self.held:  # recorded on the scenario grid, every `every` samples
                m = int(round(scenario.output_dt / Ts))
                if m < 1 or abs(m * Ts - scenario.output_dt) > 1e-9 * scenario.output_dt:
                    raise InputError(f"hold = {Ts!r} s must divide the scenario's output_dt = "
                                     f"{scenario.output_dt!r} s")
                self.time = scenario.timepts
                self.every = m
            else:  # a sampled-data loop is recorded at every sample (as python-control does)
                self.time = loop.recording_grid(scenario)
                self.every = 1
            nrec = self.time.size
            nblocks = max(1, math.ceil(nrec * self.every / self.BLOCK_STEPS))
            self.block_records = math.ceil(nrec / nblocks)
            self.block_steps = self.block_records * self.every
            self.nblocks = math.ceil(nrec / self.block_records)
            self.sample_times = np.arange(self.nblocks * self.block_steps) * Ts
            d = ca.SX.sym("d", 1 + c.nr)  # time and exogenous signals at the sample
            r = d[1:]
            x_next = c.update(d[0], x, r, p)
            z_cmd = [label for *_, labels in c.exogenous for label in labels].index("z_cmd")
            keep = self._guard(x, r[z_cmd])
            x_next = keep * x_next + (1.0 - keep) * x
            y = c.output(d[0], x, r, p)
            self._step = ca.Function("closed_loop_step", [x, p, d], [x_next, y],
                                     ["x", "p", "d"], ["x_next", "y"])
            self._accums = {}
            self._input_spec = ("samples", self.sample_times, self.V, c.exogenous)
        self._runners = {}
        self.compile_time = _time.perf_counter() - t_start
        self.from_cache = False  # whether the compiled runs were loaded from the disk cache
        self.used = False  # simulate_casadi reports the compile time with the first run

    # ------------------------------------------------------------------ compiled pieces
    def _cvodes(self, jit: bool) -> list:
        """The cvodes integrators of the segments, compiled to C if ``jit`` (built once)."""
        if jit not in self._integrators:
            grids = [tuple(local_times(tout, a)) for a, _b, tout, _e in self.segments]
            shared = {grid: self._integrator(f"segment{k}", grid, jit)  # one per distinct grid
                      for k, grid in enumerate(dict.fromkeys(grids))}
            self._integrators[jit] = [shared[grid] for grid in grids]
        return self._integrators[jit]

    def _integrator(self, name: str, grid, jit: bool = False):
        """A cvodes integrator from the segment's own time 0 to the times ``grid``."""
        import casadi as ca

        opts = dict(self._cvodes_opts)
        # casadi writes a compiled integrator's C source to the current directory and, its
        # objects going to the private directory, never removes it: the source gets a name
        # of ours, removed once compiled (casadi is told not to).
        source = f"jit_supercav_{uuid.uuid4().hex}"
        if jit:
            # cvodes compiles the right-hand side and its Jacobian (about 1 s at -Og;
            # compiling only the right-hand side is faster to build but runs about 25 %
            # slower).
            opts.update(jit_options(_JIT_INTEGRATOR_FLAGS), jit_name=source,
                        jit_temp_suffix=False, jit_cleanup=False)
        try:
            return ca.integrator(name, "cvodes", self._dae, 0.0, list(grid), opts)
        finally:
            Path(source + ".c").unlink(missing_ok=True)

    @property
    def integrators(self) -> list:
        """The cvodes integrators of the segments (compiled to C if ``jit``; built on
        first use)."""
        return self._cvodes(self.jit)

    def _accum(self, jit: bool):
        """The fixed-step scheme over one block of samples (casadi ``mapaccum``)."""
        if jit not in self._accums:
            step = _jitted(self._step) if jit else self._step
            self._accums[jit] = step.mapaccum("block", self.block_steps, [0], [0])
        return self._accums[jit]

    def _guard(self, x, z_cmd):
        """1 while the plant state is within (1 + FREEZE_MARGIN) times the loop's bounds, else
        0."""
        ops = casadi_ops()
        ps = self.model_loop.plant_states
        worst = self.loop.bounds.ratio([x[ps.start + i] for i in range(4)], z_cmd, ops)
        return ops.if_else(worst < 1.0 + FREEZE_MARGIN, 1.0, 0.0)

    # ------------------------------------------------------------------ scenario data
    def check_scenario(self, scenario: Scenario, vehicle=None) -> None:
        """Raise ``ValueError`` unless ``scenario`` fits this simulator (and the mass of
        ``vehicle`` -- default the loop's -- stays > 0)."""
        if time_key(scenario, not self.fixed_step) != self._key:
            raise ValueError("scenario has another grid, breakpoints or reference shape than "
                             "the one this Simulator was compiled for")
        c = (vehicle or self.loop.vehicle_params).coefficients
        for _, dm in ((0.0, scenario.initial_mass_change), *scenario.mass_schedule):
            if not c.M + dm > 0:
                raise mass_change_error(dm, c)

    def pack(self, loop=None, params: dict | None = None) -> np.ndarray:
        """Parameter vector of ``loop`` (default: this simulator's; same structure) with
        python-control parameter overrides ``params``."""
        target = self.model_loop if loop is None else \
            (held_loop(loop, self.sample_time, self.substeps) if self.held else loop)
        return self.compiled.pack(target, params)

    def inputs(self, scenario: Scenario) -> list[np.ndarray]:
        """Numeric scenario inputs of the compiled functions (after x0 and p).

        cvodes: the depth, shaping time and environment of each segment
        (5 x segments).  Fixed step: the time and exogenous signals at every
        sample ((1 + nr) x steps), from their single definitions.
        """
        return _scenario_inputs(self._input_spec, scenario)

    # ------------------------------------------------------------------ compiled runs
    def runner(self, rows=None, states: bool = False) -> Runner:
        """The :class:`Runner` that returns ``rows`` (default all) and optionally the states."""

        rows = tuple(self.rows if rows is None else rows)
        key = (rows, states)
        if key in self._runners:
            return self._runners[key]
        idx = [self.rows.index(r) for r in rows]
        if self.integrator == "ndf":
            runner = self._runners[key] = NDFRunner(self, rows, idx, states)
            return runner
        fn = self._run_function(idx, states, False)  # with jit: what keys the compiled one
        blob = None
        if self.jit:  # compiled to C, or loaded compiled from the disk cache
            t0 = _time.perf_counter()
            fn, hit, blob = cached(f"{_key(fn, JIT_KEY)}.casadi.z",
                                   lambda: self._run_function(idx, states, True),
                                   decompress, compress)
            self.from_cache = hit if not self._runners else self.from_cache and hit
            self.compile_time += _time.perf_counter() - t0
        runner = self._runners[key] = Runner(fn, rows, states, self._input_spec, self.time,
                                             blob)
        return runner

    @property
    def compiled_to_c(self) -> bool:
        """Whether the runs are compiled to C (``jit``, or the own integrator, always)."""
        return self.jit or self.integrator == "ndf"

    def ndf_library(self) -> NDFLibrary:
        """The loop compiled with the own integrator (once; from the disk cache if there)."""
        if self._ndf is None:
            self._ndf = NDFLibrary(self._dae, self._yfun)
            self.compile_time += self._ndf.compile_time
            self.from_cache = self._ndf.from_cache
        return self._ndf

    def _run_function(self, idx, states: bool, jit: bool):
        """The casadi function of one run (for the fixed-step scheme its blocks of samples
        chained by ``mapaccum``): outputs ``idx`` and optionally the states; its pieces
        compiled to C if ``jit``."""
        import casadi as ca

        x0 = ca.MX.sym("x0", self.nx)
        p = ca.MX.sym("p", self.np)
        if not self.fixed_step:
            S = ca.MX.sym("s", len(_SEGMENT_ROWS), len(self.segments))
            pieces = self.chain(x0, p, S, self._cvodes(jit))
            X = ca.horzcat(*[Xk for Xk, _tk, _P in pieces])
            Y = ca.horzcat(*[self._output_map(idx, tk.size, jit)(ca.DM(tk[None, :]), Xk, P)
                             for Xk, tk, P in pieces])
            outs = [ca.densify(X), ca.densify(Y)] if states else [ca.densify(Y)]
            return ca.Function("closed_loop_run", [x0, p, S], outs)
        D = ca.MX.sym("d", 1 + self.compiled.nr, self.block_steps)
        Xn, Y = self._accum(jit)(x0, p, D)
        X = ca.horzcat(x0, Xn[:, :-1])[:, ::self.every]
        Y = Y[idx, ::self.every]
        outs = [Xn[:, -1], ca.densify(Y)]
        if states:
            outs.insert(1, ca.densify(X))
        # the blocks one after the other, each from the state the one before ended in
        blocks = ca.Function("closed_loop_block", [x0, p, D], outs).mapaccum(
            "blocks", self.nblocks, [0], [0])
        D = ca.MX.sym("d", 1 + self.compiled.nr, self.nblocks * self.block_steps)
        outs = [part[:, :self.time.size] for part in blocks(x0, p, D)[1:]]
        return ca.Function("closed_loop_run", [x0, p, D], outs)

    def chain(self, x0, p, S, integrators=None):
        """The cvodes segment chain: ``[(X, times, P), ...]``, stretches of the grid in order.

        ``X`` are the states at ``times`` (the grid, the initial sample
        included) and ``P`` the parameters the outputs there are evaluated
        with: ``p`` and the scenario numbers ``S[:, i]`` of the segment that
        holds the time (a sample exactly at a breakpoint takes the next
        segment's, as the scenario's signals are right-continuous).  casadi MX
        expressions of ``x0``, ``p`` and ``S`` (numbers give numbers), so the
        same chain serves runs, sweeps and gradient-based tuning.  ``integrators``:
        default :attr:`integrators`.
        """
        import casadi as ca

        integrators = self.integrators if integrators is None else integrators
        out = []
        xa = x0
        last = len(self.segments) - 1
        for i, (integ, (a, _b, tout, end_extra)) in enumerate(
                zip(integrators, self.segments, strict=True)):
            P = ca.vertcat(p, S[:, i])
            if i == 0:  # the initial sample
                out.append((x0, self.time[:1], P))
            X = integ(x0=xa, p=ca.vertcat(P, a))["xf"]
            xa = X[:, -1]
            m = tout.size - int(end_extra)  # the grid samples of the segment
            own = m - int(not end_extra and i < last)  # one at the breakpoint: the next one's
            if own:
                out.append((X[:, :own], tout[:own], P))
            if own < m:
                out.append((X[:, own:m], tout[own:m], ca.vertcat(p, S[:, i + 1])))
        return out

    def _output_map(self, idx, n, jit: bool | None = None):
        """The outputs ``idx`` (of :attr:`rows`) evaluated at ``n`` grid points (compiled
        to C if ``jit``, default the simulator's setting)."""
        import casadi as ca

        jit = self.jit if jit is None else jit
        key = (tuple(idx), n, jit)
        if key not in self._ymaps:
            sx_in = self._yfun.sx_in()
            y = self._yfun.call(sx_in)[0]
            fn = ca.Function("closed_loop_outputs", sx_in, [y[list(idx)]], ["t", "x", "p"],
                             ["y"], jit_options() if jit else {})
            # p is the same at every point: not repeated n times (a copy per sample costs
            # more than the outputs themselves)
            self._ymaps[key] = fn.map(n, [False, False, True], [False])
        return self._ymaps[key]

    def trajectory(self, x0, p, scenario: Scenario):
        """States (nx x n) and outputs (rows x n) on the recording grid, and solver statistics.

        Raises :class:`SimulationFailed` if cvodes gives up, with the time it
        reached and ``partial`` = (time, states) up to the last recorded sample
        before it.
        """
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        extra = self.inputs(scenario)
        runner = self.runner(states=True)
        if self.integrator == "ndf":  # a failure raises NDFFailed, a SimulationFailed
            return runner.run_one(x0, p, extra[0])
        try:
            with quiet_casadi():
                X, Y = runner.run(x0[None, :], np.asarray(p, float)[None, :], [extra])
        except RuntimeError as exc:
            t_fail, T, Xp = self.partial(x0, p, extra)
            err = SimulationFailed(t_fail, short_error(exc))
            err.partial = (T, Xp)
            raise err from None
        stats = {"rhs_calls": None, "steps": None, "jacobian_evaluations": None}
        if self.fixed_step:
            stats["steps"] = (self.time.size - 1) * self.every
            stats["rhs_calls"] = stats["steps"] * (self.substeps or 0) * 4
        return X[0], Y[0], stats

    def partial(self, x0, p, extra):
        """Where cvodes gave up, and the trajectory up to it: re-run segment by segment.

        Returns ``(t_fail, times, states)``: the time cvodes reached and the
        states on the recording grid before it.
        """
        if self.fixed_step:
            return float("nan"), self.time[:1], np.asarray(x0, float)[:, None]
        S = extra[0]
        xa = np.asarray(x0, float)
        times, cols = [self.time[:1]], [xa[:, None]]
        for i, (integ, (a, _b, tout, end_extra)) in enumerate(
                zip(self._cvodes(False), self.segments, strict=True)):
            P = np.concatenate([p, S[:, i], [a]])  # the segment's start: its time origin
            m = tout.size - int(end_extra)  # the grid samples of the segment
            try:
                with quiet_casadi():
                    X = integ(x0=xa, p=P)["xf"].full()
            except RuntimeError:
                t = a  # where cvodes got to, if it says so
                with contextlib.suppress(RuntimeError):
                    t = a + float(integ.stats().get("tcur", 0.0))
                t = t if np.isfinite(t) else a
                good = tout[:m][tout[:m] < t]
                if good.size:  # the grid before the failure, integrated again
                    part = self._integrator("partial", local_times(good, a))
                    with contextlib.suppress(RuntimeError), quiet_casadi():
                        cols.append(part(x0=xa, p=P)["xf"].full())
                        times.append(good)
                return t, np.concatenate(times), np.hstack(cols)
            xa = X[:, -1]
            times.append(tout[:m])
            cols.append(X[:, :m])
        return float(self.time[-1]), np.concatenate(times), np.hstack(cols)


_SIMULATORS: collections.OrderedDict = collections.OrderedDict()


def get_simulator(loop, scenario: Scenario, params: dict | None = None, **options) -> Simulator:
    """The :class:`Simulator` of ``loop`` for ``scenario``'s grid with ``options`` (those of
    :class:`Simulator`), compiled once and kept (the last 32) by the loop's structure: a
    rebuilt loop of the same structure reuses it."""
    held = loop.sample_time is None and options.get("integrator") == "hold"
    run = (held and options.get("hold"), time_key(scenario, loop.sample_time is None and not held),
           tuple(sorted((k, v) for k, v in options.items() if k != "hold")))
    # a loop's own simulators, by run (with parameter overrides: a throwaway dict)
    mine = loop.__dict__.setdefault("_simulators", {}) if not params else {}
    if run in mine and mine[run] in _SIMULATORS.values():  # this loop's own, still kept
        return mine[run]
    key = (structure_of(loop, params), loop.bounds, *run)
    mine[run] = sim = remembered(_SIMULATORS, key,
                                 lambda: Simulator(loop, scenario, params, **options))
    return sim
