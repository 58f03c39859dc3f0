"""The casadi engine's entry point: what ``simulate(loop, scenario, engine="casadi")`` calls.

* :func:`simulate_casadi` -- one run: the loop's :class:`~.simulator.Simulator`
  (compiled once per structure and grid), the scenario's numbers, the
  trajectory, and the same ``TimeResponseData`` as the python-control path
  (same output labels, same time grid, states included), with its numerics;
* :func:`get_simulator` -- the simulators of this process, cached by the
  loop's structure, so a rebuilt loop of the same structure reuses one;
* :data:`ENGINE_DEFAULTS`, :data:`METHODS` -- the engine's options.
"""

from __future__ import annotations

import collections
import time as _time

import numpy as np

from ..loop.response import LoopResponse
from ..loop.scenarios import Scenario
from ..loop.simulate import SOLVER_DEFAULTS, effective_vehicle, loop_numerics, run_params
from ..model.domain import SimulationDiverged, SimulationFailed
from ..model.errors import InputError
from .failures import judged_failure
from .simulator import Simulator, _time_key

__all__ = ["simulate_casadi", "get_simulator", "needs_hold", "ENGINE_DEFAULTS", "METHODS"]

#: Integration methods: ``"cvodes"`` (``"BDF"`` is accepted as its synonym, so
#: that ``method="BDF"`` means the same for both engines) and ``"hold"`` (the
#: sample-and-hold scheme, forced on a continuous loop).  What integrates a
#: continuous loop is the ``integrator`` option.
METHODS = ("cvodes", "BDF", "hold")

#: Engine options and their defaults (``simulate(..., engine="casadi", **options)``).
ENGINE_DEFAULTS = {
    "rtol": None,  # None: as the python-control path (loop.simulate.SOLVER_DEFAULTS)
    "atol": None,
    "hold": 1e-4,  # [s] hold period of the sample-and-hold scheme on a continuous loop
    "substeps": None,  # RK4 plant steps per sample (default: the loop's, else 10)
    "max_num_steps": 10_000,  # cvodes steps per output interval (1 ms) before it gives up
    "linear_solver": "csparse",  # sparse LU of the Newton matrix (measured fastest)
    "jit": False,  # compile the right-hand side and its Jacobian to C (needs a C compiler)
    # what integrates a continuous loop: casadi's "cvodes", or "ndf", the engine's own
    # variable-order BDF in C (engine/ndf.py: the same problem, faster; needs a C compiler)
    "integrator": "cvodes",
}


def _options(method, rtol, atol, options) -> dict:
    unknown = set(options) - set(ENGINE_DEFAULTS)
    if unknown:
        raise TypeError("simulate(engine='casadi') got unknown keyword argument(s): "
                        + ", ".join(sorted(unknown)) + "; engine options: "
                        + ", ".join(ENGINE_DEFAULTS))
    opts = dict(ENGINE_DEFAULTS)
    opts.update(options)
    for name, value in (("rtol", rtol), ("atol", atol)):
        if value is not None:
            opts[name] = value
        if opts[name] is None:
            opts[name] = SOLVER_DEFAULTS[name]
    if method is not None and method not in METHODS:
        raise InputError(f"method = {method!r} is not a casadi engine method; valid: "
                         + ", ".join(map(repr, METHODS)))
    opts["method"] = "cvodes" if method in (None, "BDF") else method
    return opts


_SIMULATORS: collections.OrderedDict = collections.OrderedDict()


def needs_hold(loop) -> bool:
    """Whether a continuous loop must be simulated sample-and-hold: a built-in controller
    with the ideal ``sign`` (variable-step solvers fail on it)."""
    return getattr(getattr(loop.controller, "settings", None), "switching", None) == "sign"


def get_simulator(loop, scenario: Scenario, params: dict | None = None, *, method=None,
                  rtol=None, atol=None, **options) -> Simulator:
    """The :class:`Simulator` of ``loop`` for ``scenario``'s grid (compiled once, cached
    by the loop's structure, so a rebuilt loop of the same structure reuses it)."""
    from .compiler import structure_of

    opts = _options(method, rtol, atol, options)
    hold = None
    if loop.sample_time is None and (opts["method"] == "hold" or needs_hold(loop)):
        hold = float(opts["hold"])
    integrator = opts["integrator"]  # checked by the Simulator
    key = (structure_of(loop, params), hold, opts["substeps"], loop.bounds,
           _time_key(scenario, loop.sample_time is None and hold is None), opts["rtol"],
           opts["atol"], opts["max_num_steps"], opts["linear_solver"], opts["jit"], integrator)
    sim = _SIMULATORS.get(key)
    if sim is None:
        sim = Simulator(loop, scenario, params, hold=hold, substeps=opts["substeps"],
                        rtol=opts["rtol"], atol=opts["atol"],
                        max_num_steps=opts["max_num_steps"],
                        linear_solver=opts["linear_solver"], jit=opts["jit"],
                        integrator=integrator)
        _SIMULATORS[key] = sim
        while len(_SIMULATORS) > 32:
            _SIMULATORS.popitem(last=False)
    else:
        _SIMULATORS.move_to_end(key)
    return sim


def simulate_casadi(loop, scenario: Scenario, *, params: dict | None = None,
                    method: str | None = None, rtol: float | None = None,
                    atol: float | None = None, initial_state=None, **options):
    """Simulate a closed loop on a scenario with the compiled casadi engine.

    Parameters
    ----------
    loop : ClosedLoop
    scenario : Scenario
    params : dict, optional
        python-control parameter overrides (as ``input_output_response``).
    method : {"cvodes", "BDF", "hold"}, optional
        Default: the ``integrator`` for a continuous loop; the sample-and-hold
        scheme for a built-in controller with the ideal ``sign`` or a
        sampled-data loop.  ``"hold"`` forces the latter.
    rtol, atol : float, optional
        cvodes tolerances (default: the python-control path's,
        :data:`~supercav_ctrl.loop.simulate.SOLVER_DEFAULTS`).
    initial_state : array or dict, optional
        Loop state at t = 0 (default: zero, see :meth:`ClosedLoop.initial_state`).
    **options
        :data:`ENGINE_DEFAULTS`: ``hold`` [s], ``substeps``, ``max_num_steps``,
        ``linear_solver``, ``jit``, ``integrator`` (``"cvodes"``, or ``"ndf"``:
        the engine's own variable-order BDF in C, compiled once per structure
        and kept in the disk cache; needs a C compiler).

    Returns
    -------
    control.TimeResponseData
        The loop's outputs (same labels as the python-control path) and
        states on the scenario's grid (every sample for a sampled-data loop),
        with ``numerics``, ``scenario``, ``vehicle_params`` and ``variant``.

    Raises
    ------
    SimulationDiverged
        At the first recorded time the state is outside ``loop.bounds``
        (``response``: the trajectory up to that time).
    SimulationFailed
        If cvodes gives up.

    Notes
    -----
    The first call for a loop structure and a scenario grid compiles the
    casadi functions (``numerics["compile_time"]``); later calls -- with the
    same loop or any loop of the same structure -- reuse them.  The divergence
    time is resolved to the recording grid (the python-control path locates it
    exactly with an event).
    """
    import casadi as ca

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    t_start = _time.perf_counter()
    prm = run_params(loop, scenario, params)
    prm.pop("scenario")
    sim = get_simulator(loop, scenario, prm, method=method, rtol=rtol, atol=atol, **options)
    compiled_now = 0.0 if sim.used else sim.compile_time  # compiled by this call
    sim.used = True
    vehicle = effective_vehicle(loop, prm)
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
        raise judged_failure(loop, scenario, exc, T, Xp[loop.plant_states]) from None
    run_time = _time.perf_counter() - t_run
    outputs = Y if sim.rows == tuple(loop.output_labels) else \
        np.array([Y[sim.rows.index(name)] for name in loop.output_labels])
    numerics = loop_numerics(loop, scenario)
    if sim.integrator == "ndf":
        numerics.update(solver="ndf (variable-order BDF/NDF, orders 1-5, in C; Newton, "
                               "sparse LU without pivoting on the Jacobian's pattern)",
                        rtol=sim.rtol, atol=sim.atol, max_step=None,
                        jacobian="exact (automatic differentiation, sparse)",
                        integration="piecewise between the scenario's breakpoints "
                                    "(restarted at each)",
                        breakpoints=list(sim.breakpoints))
    elif sim.method == "cvodes":
        numerics.update(solver=f"cvodes (BDF, Newton, {sim.linear_solver} LU)",
                        rtol=sim.rtol, atol=sim.atol, max_step=None,
                        jacobian="exact (automatic differentiation, sparse)",
                        integration="piecewise between the scenario's breakpoints "
                                    "(cvodes restarted at each)",
                        breakpoints=list(sim.breakpoints))
    else:
        numerics.update(solver=f"fixed-step RK4, {sim.substeps} sub-steps per sample",
                        rtol=None, atol=None, max_step=None, jacobian=None,
                        integration=("sample-and-hold of the continuous controller every "
                                     f"{sim.sample_time:g} s" if sim.held else
                                     "sampled-data loop at its sample time"),
                        breakpoints=[])
        if sim.held:
            numerics["hold"] = sim.sample_time
    numerics.update(engine="casadi", casadi=ca.__version__, jit=sim.jit,
                    compiled_from_cache=sim.from_cache if sim.compiled_to_c else None,
                    rhs_calls=stats.get("rhs_calls"), steps=stats.get("steps"),
                    jacobian_evaluations=stats.get("jacobian_evaluations"),
                    compile_time=compiled_now, run_time=run_time,
                    wall_time=_time.perf_counter() - t_start)
    ps = loop.plant_states

    def response(n):
        resp = LoopResponse(sim.time[:n], outputs[:, :n], states=X[:, :n],
                            inputs=np.zeros((0, n)), issiso=False, input_labels=[],
                            output_labels=list(loop.output_labels),
                            state_labels=list(loop.state_labels), sysname=loop.name,
                            params={"scenario": scenario, **prm}, plot_inputs=False,
                            title=f"Input/output response for {loop.name}")
        resp.numerics = numerics
        resp.scenario = scenario
        resp.vehicle_params = vehicle
        resp.variant = loop.plant.variant
        return resp

    bad = loop.bounds.verdict(sim.time, X[ps], scenario.reference.depth)
    if bad is not None:
        raise SimulationDiverged(bad[1], bad[2], response(bad[0] + 1))
    return response(sim.time.size)
