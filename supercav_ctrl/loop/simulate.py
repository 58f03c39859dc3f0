"""The closed loop through python-control's ``input_output_response`` (the reference path).

:func:`simulate_python_control` is what ``simulate(loop, scenario)`` runs by
default: the interconnected loop, integrated by ``solve_ivp`` (BDF, rtol = atol =
1e-6 unless told otherwise) or stepped at its sample time.  It records the
numerics with the result and never returns a diverged trajectory as if it
were one (:class:`~supercav_ctrl.model.domain.SimulationDiverged`, with the
time and the reason).  The casadi engine is checked against this path.
"""

from __future__ import annotations

import math
import time as _time

import control as ct
import numpy as np

from ..controllers.registry import describe
from ..model.domain import SimulationDiverged, SimulationFailed
from ..model.errors import InputError
from .assembly import ClosedLoop, Diverged
from .response import loop_response
from .scenarios import Scenario

__all__ = ["simulate_python_control", "loop_numerics", "SOLVER_DEFAULTS",
           "COMPILED_SOLVER_DEFAULTS", "JACOBIAN_METHODS", "run_params", "effective_vehicle",
           "recording_grid"]

#: Default solver settings of the python-control path (continuous-time loops).
SOLVER_DEFAULTS = {"method": "BDF", "rtol": 1e-6, "atol": 1e-6}

#: Default solver settings for the loop compiled into one system
#: (``engine="python-control-compiled"``), chosen by measurement
#: (``benchmarks/results/compiled_solver.md``): LSODA at 1e-8 with the exact Jacobian runs
#: 6.3-9.9x the interconnection for the three built-in controllers on the step, the
#: disturbance and the payload scenario (BDF's own call: 3.7-8.5x), with the integral
#: criteria within 1.1e-7 and the peak planing force within 9e-8 of the converged solution
#: (the interconnection: 8e-6 and 5e-5).  LSODA at 1e-6 is faster still (8.9-12.3x) but
#: its chattering index is 2-3 % off on the STWSMC (19 % with finite differences).
COMPILED_SOLVER_DEFAULTS = {"method": "LSODA", "rtol": 1e-8, "atol": 1e-8}

#: solve_ivp methods handed the compiled system's exact Jacobian.  BDF keeps scipy's
#: finite differences, so ``method="BDF"`` repeats the interconnection's solver call (the
#: exact sparse Jacobian does not make BDF clearly faster: AFOSMC 0.31 -> 0.29 s, STWSMC
#: 1.82 -> 1.67 s, ``benchmarks/results/cost_floor.md``).
JACOBIAN_METHODS = ("LSODA", "Radau")


def run_params(loop, scenario: Scenario, params: dict | None = None) -> dict:
    """The python-control parameters of a run: the scenario and the caller's overrides."""
    if params is not None and not isinstance(params, dict):
        raise TypeError(f"params must be a dict of python-control parameters, got "
                        f"{type(params).__name__}")
    out = dict(params or {})
    unknown = sorted(set(out) - set(loop.params))
    if unknown:
        raise InputError(f"params: {', '.join(map(repr, unknown))} is not a parameter of the "
                         f"loop; parameters: {', '.join(sorted(loop.params))}")
    out["scenario"] = scenario
    return out


def effective_vehicle(loop, params: dict | None = None):
    """The :class:`~supercav_ctrl.VehicleParams` the plant flies with in a run."""
    return (params or {}).get("vehicle", loop.params.get("vehicle", loop.vehicle_params))


def recording_grid(loop, scenario: Scenario) -> np.ndarray:
    """The times a run is recorded at: the scenario's grid, or every sample of a digital loop."""
    if loop.sample_time is None:
        return scenario.timepts
    n = int(round(scenario.duration / loop.sample_time))
    if n < 1:
        raise InputError(f"the sample time {loop.sample_time:g} s is longer than the "
                         f"scenario's duration {scenario.duration:g} s")
    return np.linspace(0.0, n * loop.sample_time, n + 1)


def loop_numerics(loop, scenario) -> dict:
    """The numerics of a loop on a scenario, as recorded with its response."""
    out = describe(loop.controller)
    out.update({
        "sample_time": loop.sample_time,
        "substeps": loop.substeps,
        "actuator_limits": list(loop.limits.as_tuple()),
        "output_dt": scenario.output_dt,
        "divergence_bounds": loop.bounds.as_dict(),
        "variant": loop.plant.variant,
        "planing": loop.plant.planing,
    })
    return out


def _judged(loop, scenario, t, x, message):
    """A solver failure told apart (as the engine does): diverged, or a non-smooth
    right-hand side the integrator could not cross with the state inside the domain."""
    z_cmd = scenario.reference.depth
    reason = loop.bounds.violation(list(x), z_cmd)
    if reason is not None:
        return SimulationDiverged(t, reason)
    ratio = float(loop.bounds.ratio(list(x), z_cmd))
    out = SimulationFailed(t, f"{message.strip()} with the state inside the model's domain "
                              f"(largest |signal|/bound {ratio:.2f}: "
                              f"{loop.bounds.closest(x, z_cmd)}): the integrator could not step "
                              f"across a non-smooth right-hand side (a switching surface); "
                              f"simulate(..., fallback=TS) runs the sampled-data loop instead")
    out.inside_domain = True
    return out


def simulate_python_control(loop: ClosedLoop, scenario: Scenario, *, method=None, rtol=None,
                            atol=None, max_step: float = math.inf, initial_state=None,
                            params: dict | None = None, system=None):
    """Simulate ``loop`` on ``scenario`` with ``ct.input_output_response``.

    See :func:`supercav_ctrl.simulate` for the parameters and the result.
    ``system`` (default: the loop itself) is the python-control system to
    integrate -- the loop compiled into one ``NonlinearIOSystem`` with the same
    states and signals (``engine="python-control-compiled"``), whose solver
    defaults are :data:`COMPILED_SOLVER_DEFAULTS` and which gives the methods
    in :data:`JACOBIAN_METHODS` its exact Jacobian.
    """
    T = recording_grid(loop, scenario)
    x0 = loop.initial_state(initial_state)
    prm = run_params(loop, scenario, params)
    system = loop if system is None else system
    bounds = loop.bounds
    ps = loop.plant_states
    z_cmd = scenario.reference.depth
    numerics = loop_numerics(loop, scenario)
    calls = [0]
    rhs = system._rhs

    def counted_rhs(t, x, u):
        calls[0] += 1
        return rhs(t, x, u)

    system._rhs = counted_rhs
    t_start = _time.perf_counter()
    try:
        if loop.sample_time is None:
            opts = dict(SOLVER_DEFAULTS if system is loop else COMPILED_SOLVER_DEFAULTS)
            opts.update({k: v for k, v in (("method", method), ("rtol", rtol), ("atol", atol))
                         if v is not None})
            last = [0.0, x0[ps]]

            def event(t, x):
                last[0], last[1] = t, x[ps]
                return bounds.margin(x[ps], z_cmd)

            event.terminal = True
            kw = {"rtol": opts["rtol"], "atol": opts["atol"], "events": event}
            if math.isfinite(max_step):
                kw["max_step"] = max_step
            exact = opts["method"] in JACOBIAN_METHODS and hasattr(system, "state_jacobian")
            if exact:
                kw["jac"] = system.state_jacobian
            numerics.update(solver=opts["method"], rtol=opts["rtol"], atol=opts["atol"],
                            max_step=max_step if math.isfinite(max_step) else None,
                            jacobian="exact (compiled)" if exact else "finite differences")
            try:
                resp = ct.input_output_response(
                    system, T, 0.0, x0, params=prm, solve_ivp_method=opts["method"],
                    solve_ivp_kwargs=kw, evaluation_times=T)
            except RuntimeError as exc:
                raise _judged(loop, scenario, last[0], last[1], str(exc)) from None
        else:
            numerics.update(solver=f"fixed-step RK4, {numerics['substeps']} sub-steps per "
                                   f"sample", rtol=None, atol=None, max_step=None,
                            jacobian=None)
            try:
                resp = ct.input_output_response(system, T, 0.0, x0, params=prm,
                                                evaluation_times=T)
            except Diverged as exc:
                raise SimulationDiverged(exc.t, exc.reason) from None
    finally:
        system._rhs = rhs
    resp = loop_response(resp)
    numerics["rhs_calls"] = calls[0]
    numerics["wall_time"] = _time.perf_counter() - t_start
    numerics["engine"] = "python-control" if system is loop else "python-control-compiled"
    resp.numerics = numerics
    resp.scenario = scenario
    resp.vehicle_params = effective_vehicle(loop, params)
    resp.variant = loop.plant.variant
    complete = resp.time[-1] >= T[-1] - 1e-9
    bad = bounds.verdict(resp.time, resp.states[ps], z_cmd)
    if bad is not None:
        raise SimulationDiverged(bad[1], bad[2], resp)
    if not complete:  # the event stopped the run between two samples: judge it where it fired
        t_event, x_event = (last[0], last[1]) if loop.sample_time is None else \
            (resp.time[-1], resp.states[ps, -1])
        reason = bounds.violation(list(x_event), z_cmd) or bounds.closest(x_event, z_cmd)
        raise SimulationDiverged(float(t_event), reason, resp)
    return resp
