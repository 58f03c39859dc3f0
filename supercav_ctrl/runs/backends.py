"""The run contract: a closed loop on a scenario, on any back end, the one way.

Every back end is a :class:`Backend`: a loop, a scenario and numerics options in; out a
:class:`~supercav_ctrl.loop.response.LoopResponse` (a ``ct.TimeResponseData``) with its
numerics record (:func:`record`), or the verdict -- the one family of
:class:`~supercav_ctrl.model.domain.SimulationError` (diverged, with the time and the
physical reason in the one wording of :class:`~supercav_ctrl.model.domain.DivergenceBounds`;
or failed, the solver having stopped).  Callers never branch on which back end runs:
:func:`~supercav_ctrl.simulate` picks one by name, once.

===========================  ==========================================================
back end                     how the loop is integrated
===========================  ==========================================================
``python-control``           ``ct.input_output_response`` on the interconnection (the
                             reference path): ``solve_ivp`` (BDF, rtol = atol = 1e-6),
                             or the loop's own sample time
``python-control-compiled``  the same call on the loop compiled into one
                             ``NonlinearIOSystem`` (LSODA, rtol = atol = 1e-8, the
                             exact Jacobian)
``casadi``                   the compiled engine: the engine's own variable-order BDF
                             in C (``ndf``, the default where a C compiler exists; else
                             casadi's ``cvodes``), rtol 1e-6, atol 1e-8; the
                             sample-and-hold scheme (``hold``) for the ideal ``sign``
===========================  ==========================================================

:data:`INTEGRATORS` is the one list of ``integrator=`` values, each with the back ends
that take it.
"""

from __future__ import annotations

import math
import time as _time

import control as ct
import numpy as np

from ..controllers.registry import describe
from ..engine.cache import c_compiler
from ..engine.simulator import get_simulator
from ..loop.assembly import check_closed_loop
from ..loop.response import LoopResponse
from ..model.domain import SimulationDiverged, SimulationFailed
from ..model.errors import InputError, check_choice, check_number

__all__ = ["Backend", "BACKENDS", "INTEGRATORS", "backend", "check_params", "record", "respond"]

#: Every ``integrator=`` value and the back ends that take it: ``solve_ivp``'s methods
#: for the python-control paths; for the engine its own BDF in C (``ndf``), casadi's
#: ``cvodes`` and the sample-and-hold scheme (``hold``: the controller discretized at
#: ``hold`` s, the plant by RK4).
INTEGRATORS = {
    **{m: ("python-control", "python-control-compiled")
       for m in ("BDF", "LSODA", "Radau", "RK45", "RK23", "DOP853")},
    "ndf": ("casadi",), "cvodes": ("casadi",), "hold": ("casadi",),
}

#: solve_ivp methods handed the compiled system's exact Jacobian.  BDF keeps scipy's
#: finite differences, so ``integrator="BDF"`` repeats the interconnection's solver call
#: (the exact sparse Jacobian does not make BDF clearly faster: AFOSMC 0.31 -> 0.29 s,
#: STWSMC 1.82 -> 1.67 s, ``benchmarks/results/cost_floor.md``).
JACOBIAN_METHODS = ("LSODA", "Radau")


def check_params(params, system, of: str = "the loop") -> dict:
    """A copy of ``params``, python-control parameter overrides of ``system``, checked: a
    dict (else ``TypeError``) of its parameters (else ``InputError`` naming them and ``of``,
    who has them)."""
    if params is not None and not isinstance(params, dict):
        raise TypeError(f"params must be a dict of python-control parameters, got "
                        f"{type(params).__name__}")
    unknown = sorted(set(params or {}) - set(system.params))
    if unknown:
        raise InputError(f"params: {', '.join(map(repr, unknown))} is not a parameter of "
                         f"{of}; parameters: {', '.join(sorted(system.params))}")
    return dict(params or {})


def record(loop, scenario, **solver) -> dict:
    """The numerics record of a run (``response.numerics``): the controller's settings
    (switching, boundary layer, Oustaloup band and order), the loop's sample time,
    actuator limits and domain, then ``solver`` -- the back end's part."""
    out = describe(loop.controller)
    out.update({
        "sample_time": loop.sample_time,
        "substeps": loop.substeps,
        "actuator_delta_max": list(loop.delta_max.as_tuple()),
        "output_dt": scenario.output_dt,
        "divergence_bounds": loop.bounds.as_dict(),
        "variant": loop.plant.variant,
        "planing": loop.plant.planing,
        "hardware": hw.as_dict() if (hw := getattr(loop, "hardware", None)) else None,
    })
    out.update(solver)
    return out


def respond(loop, scenario, time, outputs, states, numerics, params) -> LoopResponse:
    """The :class:`LoopResponse` of a run: the loop's outputs and states at ``time``, with
    ``numerics``, ``scenario``, ``vehicle_params`` (the vehicle flown) and ``variant``."""
    # python-control checks (and copies) one sample; the run's arrays are then taken as
    # they are -- fresh memory of each run, 8 MB for the AFOSMC's 10-s run, whose copy
    # cost a third of a compiled run
    resp = LoopResponse(time[:1], outputs[:, :1], states=states[:, :1], inputs=np.zeros((0, 1)),
                        issiso=False, input_labels=[], output_labels=list(loop.output_labels),
                        state_labels=list(loop.state_labels), sysname=loop.name,
                        params={"scenario": scenario, **params}, plot_inputs=False,
                        title=f"Input/output response for {loop.name}")
    resp.t, resp.y, resp.x = np.asarray(time), outputs, states
    resp.u = np.zeros((0, len(time)))
    resp.numerics = numerics
    resp.scenario = scenario
    resp.vehicle_params = params.get("vehicle", loop.params.get("vehicle", loop.vehicle_params))
    resp.variant = loop.plant.variant
    return resp


class Backend:
    """A way to simulate a closed loop on a scenario: the run contract.

    ``defaults`` are the numerics options the back end takes, with their defaults;
    :meth:`options` checks a run's options against them (an unknown one is a
    ``TypeError`` listing the valid ones, a bad value an ``InputError`` naming it);
    :meth:`simulate` runs.
    """

    name = ""
    defaults: dict = {}

    def options(self, options: dict) -> dict:
        """``options`` over :attr:`defaults`, checked."""
        unknown = sorted(set(options) - set(self.defaults))
        if unknown:
            raise TypeError(f"simulate(engine={self.name!r}) got unknown keyword argument(s): "
                            f"{', '.join(unknown)}; its options: {', '.join(self.defaults)}")
        opts = {**self.defaults, **{k: v for k, v in options.items() if v is not None}}
        integrator = opts.get("integrator")
        if integrator is not None and self.name not in INTEGRATORS.get(integrator, ()):
            valid = [k for k, engines in INTEGRATORS.items() if self.name in engines]
            raise InputError(f"integrator = {integrator!r} is unknown for engine {self.name!r}; "
                             f"valid: {', '.join(map(repr, valid))}")
        for key in ("rtol", "atol", "hold"):
            if key in opts:
                check_number(key, opts[key], 0, open_low=True)
        for key in ("substeps", "max_num_steps"):
            if opts.get(key) is not None:
                check_number(key, opts[key], 1, integer=True)
        if "max_step" in opts:
            check_number("max_step", opts["max_step"], 0, open_low=True, finite=False)
        return opts

    def simulate(self, loop, scenario, *, params=None, initial_state=None, **options):
        """``loop`` on ``scenario``: a :class:`LoopResponse`, or the verdict raised."""
        raise NotImplementedError


class PythonControl(Backend):
    """``ct.input_output_response`` on the interconnection (the reference path).

    A continuous loop is integrated by ``solve_ivp`` (``integrator``, ``rtol``,
    ``atol``, ``max_step``) with a terminal event at the edge of the model's domain; a
    sampled-data loop steps at its sample time (the plant by RK4).
    """

    name = "python-control"
    defaults = {"integrator": "BDF", "rtol": 1e-6, "atol": 1e-6, "max_step": math.inf}

    def system(self, loop, scenario, params, opts):
        """The python-control system integrated (here the loop itself)."""
        return loop

    def simulate(self, loop, scenario, *, params=None, initial_state=None, **options):
        opts = self.options(options)
        T = loop.recording_grid(scenario)
        x0 = loop.initial_state(initial_state)
        prm = {**check_params(params, loop), "scenario": scenario}
        system = self.system(loop, scenario, prm, opts)
        bounds, ps, z_cmd = loop.bounds, loop.plant_states, scenario.reference.depth
        calls = [0]
        rhs = system._rhs

        def counted_rhs(t, x, u):
            calls[0] += 1
            return rhs(t, x, u)

        system._rhs = counted_rhs
        t_start = _time.perf_counter()
        last = [0.0, x0[ps]]
        try:
            if loop.sample_time is None:
                def event(t, x):
                    last[0], last[1] = t, x[ps]
                    return bounds.margin(x[ps], z_cmd)

                event.terminal = True
                kw = {"rtol": opts["rtol"], "atol": opts["atol"], "events": event}
                if math.isfinite(opts["max_step"]):
                    kw["max_step"] = opts["max_step"]
                exact = opts["integrator"] in JACOBIAN_METHODS and \
                    hasattr(system, "state_jacobian")
                if exact:
                    kw["jac"] = system.state_jacobian
                solver = dict(solver=opts["integrator"], rtol=opts["rtol"], atol=opts["atol"],
                              max_step=kw.get("max_step"),
                              jacobian="exact (compiled)" if exact else "finite differences")
                try:
                    resp = ct.input_output_response(
                        system, T, 0.0, x0, params=prm, solve_ivp_method=opts["integrator"],
                        solve_ivp_kwargs=kw, evaluation_times=T)
                except RuntimeError as exc:
                    raise bounds.failure(last[0], str(exc), [last[0]], last[1][:, None],
                                         z_cmd) from None
            else:
                solver = dict(solver=f"fixed-step RK4, {loop.substeps} sub-steps per sample",
                              rtol=None, atol=None, max_step=None, jacobian=None)
                resp = ct.input_output_response(system, T, 0.0, x0, params=prm,
                                                evaluation_times=T)
        finally:
            system._rhs = rhs
        numerics = record(loop, scenario, engine=self.name, **solver, rhs_calls=calls[0],
                          wall_time=_time.perf_counter() - t_start)
        out = respond(loop, scenario, resp.time, resp.outputs, resp.states, numerics, prm)
        complete = resp.time[-1] >= T[-1] - 1e-9
        bounds.judge(out.time, out.states[ps], z_cmd, response=out)
        if not complete:  # the event stopped the run between two samples: judged where it fired
            bounds.judge([last[0]], np.asarray(last[1])[:, None], z_cmd, complete=False,
                         response=out)
        return out


class PythonControlCompiled(PythonControl):
    """The same call on the loop compiled into one ``NonlinearIOSystem``
    (:func:`~supercav_ctrl.engine.compiled_system`), with the exact Jacobian.

    Defaults chosen by measurement (``benchmarks/results/compiled_solver.md``): LSODA at
    1e-8 with the exact Jacobian runs 6.3-9.9x the interconnection for the three built-in
    controllers on the step, the disturbance and the payload scenario (BDF's own call:
    3.7-8.5x), with the integral criteria within 1.1e-7 and the peak planing force within
    9e-8 of the converged solution (the interconnection: 8e-6 and 5e-5).  LSODA at 1e-6
    is faster still (8.9-12.3x) but its chattering index is 2-3 % off on the STWSMC (19 %
    with finite differences).
    """

    name = "python-control-compiled"
    defaults = {"integrator": "LSODA", "rtol": 1e-8, "atol": 1e-8, "max_step": math.inf,
                "jit": False}

    def system(self, loop, scenario, params, opts):
        from ..engine.pcsystem import compiled_system

        return compiled_system(loop, scenario, params, jit=opts["jit"])


class Casadi(Backend):
    """The compiled engine (:class:`~supercav_ctrl.engine.Simulator`).

    ``integrator``: ``"ndf"``, the engine's own variable-order BDF in C (the default
    where a C compiler exists), ``"cvodes"`` (the default without one) or ``"hold"``
    (sample-and-hold at ``hold`` s; chosen by itself for a built-in controller with the
    ideal ``sign``; a sampled-data loop always steps at its sample time).  The default
    tolerances, rtol 1e-6 and atol 1e-8, keep every metric within 1e-4 of a tight
    solution (``benchmarks/results/fixed_step.md``).
    """

    name = "casadi"
    defaults = {"integrator": None, "rtol": 1e-6, "atol": 1e-8, "hold": 1e-4, "substeps": None,
                "max_num_steps": 10_000, "linear_solver": "csparse", "jit": False}

    def engine_options(self, loop, options: dict) -> tuple[dict, str]:
        """The :func:`~supercav_ctrl.engine.get_simulator` options of a run, and how the
        integrator was chosen (recorded in the numerics)."""
        opts = self.options(options)
        if opts["integrator"] is not None:
            chosen = "given"
        elif loop.sample_time is None and getattr(  # variable-step solvers fail on the sign
                getattr(loop.controller, "settings", None), "switching", None) == "sign":
            opts["integrator"], chosen = "hold", "default for the ideal sign"
        elif c_compiler() is not None:
            opts["integrator"], chosen = "ndf", "default (a C compiler was found)"
        else:
            opts["integrator"], chosen = "cvodes", "default (no C compiler was found)"
        return opts, chosen

    @staticmethod
    def solver_record(sim) -> dict:
        """What a compiled simulator integrates with: the solver part of the record."""
        import casadi as ca

        solver = {"ndf": "ndf (variable-order BDF/NDF, orders 1-5, in C; Newton, sparse LU "
                         "without pivoting on the Jacobian's pattern)",
                  "cvodes": f"cvodes (BDF, Newton, {sim.linear_solver} LU)"}.get(
            sim.integrator, f"fixed-step RK4, {sim.substeps} sub-steps per sample")
        out = {"engine": "casadi", "casadi": ca.__version__, "solver": solver,
               "integrator": sim.integrator or "hold", "jit": sim.jit,
               "compiled_from_cache": sim.from_cache if sim.compiled_to_c else None}
        if not sim.fixed_step:
            out.update(rtol=sim.rtol, atol=sim.atol, max_step=None,
                       jacobian="exact (automatic differentiation, sparse)",
                       integration="piecewise between the scenario's breakpoints "
                                   "(restarted at each)", breakpoints=list(sim.breakpoints))
        else:
            out.update(rtol=None, atol=None, max_step=None, jacobian=None, breakpoints=[],
                       integration=("sample-and-hold of the continuous controller every "
                                    f"{sim.sample_time:g} s" if sim.held else
                                    "sampled-data loop at its sample time"))
            if sim.held:
                out["hold"] = sim.sample_time
        return out

    def simulate(self, loop, scenario, *, params=None, initial_state=None, **options):
        check_closed_loop(loop)
        t_start = _time.perf_counter()
        opts, chosen = self.engine_options(loop, options)
        prm = check_params(params, loop)
        sim = get_simulator(loop, scenario, prm, **opts)
        compiled_now = 0.0 if sim.used else sim.compile_time  # compiled by this call
        sim.used = True
        vehicle = prm.get("vehicle", loop.params.get("vehicle", loop.vehicle_params))
        sim.check_scenario(scenario, vehicle)
        p = sim.pack(loop, prm)
        x0 = loop.initial_state(initial_state)
        if sim.held:  # the held loop has the same states, in the same order
            x0 = sim.model_loop.initial_state(x0)
        t_run = _time.perf_counter()
        try:
            X, Y, stats = sim.trajectory(x0, p, scenario)
        except SimulationFailed as exc:
            T, Xp = exc.partial
            raise loop.bounds.failure(exc.time, exc.message, T, Xp[loop.plant_states],
                                      scenario.reference.depth) from None
        run_time = _time.perf_counter() - t_run
        outputs = Y if sim.rows == tuple(loop.output_labels) else \
            np.array([Y[sim.rows.index(name)] for name in loop.output_labels])
        numerics = record(loop, scenario, **self.solver_record(sim), integrator_choice=chosen,
                          rhs_calls=stats.get("rhs_calls"), steps=stats.get("steps"),
                          jacobian_evaluations=stats.get("jacobian_evaluations"),
                          compile_time=compiled_now, run_time=run_time,
                          wall_time=_time.perf_counter() - t_start)
        bad = loop.bounds.verdict(sim.time, X[loop.plant_states], scenario.reference.depth)
        n = sim.time.size if bad is None else bad[0] + 1
        out = respond(loop, scenario, sim.time[:n], outputs[:, :n], X[:, :n], numerics, prm)
        if bad is not None:
            raise SimulationDiverged(bad[1], bad[2], out)
        return out


#: The back ends by name (:func:`~supercav_ctrl.simulate`'s ``engine``).
BACKENDS = {b.name: b for b in (PythonControl(), PythonControlCompiled(), Casadi())}


def backend(engine: str) -> Backend:
    """The back end called ``engine`` (an ``InputError`` listing them for any other)."""
    check_choice("engine", engine, tuple(BACKENDS))
    return BACKENDS[engine]

