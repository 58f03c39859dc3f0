"""One run: a loop on a scenario, on either engine, with every metric -- defined once.

:func:`simulate` is the toolbox's entry point for a single simulation: the
python-control interconnection (the reference) or the compiled casadi engine,
the same ``TimeResponseData`` either way.  :func:`run` simulates a controller
on a scenario and computes every metric -- with the undisturbed twin run that
disturbance attenuation needs -- and never raises for a diverged or failed
run: it returns a :class:`RunResult` whose status says so.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

from ..engine.entry import simulate_casadi
from ..engine.pcsystem import compiled_system
from ..engine.simulator import held_loop
from ..loop.assembly import closed_loop
from ..loop.scenarios import Scenario
from ..loop.scenarios import step as step_scenario
from ..loop.simulate import simulate_python_control
from ..model.discretize import check_sample_time
from ..model.domain import SimulationDiverged, SimulationFailed
from ..model.errors import InputError
from ..model.fielddoc import document_fields
from ..model.vehicle import supercav_plant
from .metrics import METRIC_KEYS, compute_metrics, signals

__all__ = ["simulate", "run", "run_loop", "RunResult", "ENGINES"]

#: The engines of :func:`simulate`.
ENGINES = ("python-control", "python-control-compiled", "casadi")


def simulate(loop, scenario: Scenario | None = None, *, engine: str = "python-control",
             params: dict | None = None, method: str | None = None, rtol: float | None = None,
             atol: float | None = None, max_step: float = math.inf, initial_state=None,
             fallback: float | None = None, **engine_options):
    """Simulate a closed loop on a scenario.

    Parameters
    ----------
    loop : ClosedLoop
        From :func:`~supercav_ctrl.closed_loop`.
    scenario : Scenario, optional
        Default: the 3 m step (:func:`supercav_ctrl.scenarios.step`).
    engine : {"python-control", "python-control-compiled", "casadi"}
        ``"python-control"`` (default): ``ct.input_output_response`` on the
        interconnected loop, the reference path.  ``"python-control-compiled"``:
        the same call on the loop compiled into one ``NonlinearIOSystem``
        (:func:`supercav_ctrl.engine.compiled_system`), by default with LSODA at
        rtol = atol = 1e-8 and the exact Jacobian (faster, and closer to the
        converged solution than the interconnection at its 1e-6;
        ``method="BDF", rtol=1e-6, atol=1e-6`` repeats the interconnection's call).
        ``"casadi"``: the interconnection compiled and integrated by the engine
        (:func:`supercav_ctrl.engine.simulate_casadi`); ``engine_options`` go to it.
    params : dict, optional
        python-control parameter overrides for this run, e.g.
        ``{"lambda1": 20.0}`` or ``{"vehicle": sc.VehicleParams(V=80.0)}``.
    method, rtol, atol, max_step
        ``solve_ivp`` settings for a continuous-time loop (python-control
        defaults: BDF, rtol 1e-6, atol 1e-6; compiled system: LSODA, 1e-8,
        1e-8); cvodes tolerances on the casadi engine.  A sampled-data loop
        steps at its sample time (plant by RK4).
    initial_state : array or dict, optional
        Loop state at t = 0, or ``{state label: value}`` on top of the default
        zero state (level flight at depth 0, controller at rest).
    fallback : float, optional
        Opt-in: if the variable-step solver gives up with the state inside the
        model's domain (a non-smooth right-hand side it cannot step across),
        simulate the sampled-data loop instead -- the controller discretized at
        ``fallback`` s, the plant by RK4 -- and record it in
        ``numerics["fallback"]`` (with a warning).  Never silent; off by default.
    **engine_options
        Options of the casadi engine (``engine="casadi"``:
        :func:`supercav_ctrl.engine.simulate_casadi`, e.g. ``hold`` [s], ``substeps``,
        ``jit``), or ``jit`` for ``"python-control-compiled"``; any other is a
        ``TypeError``.

    Returns
    -------
    control.TimeResponseData
        With ``numerics`` (solver, tolerances, switching, boundary layer,
        sample time, Oustaloup settings, calls, wall time), ``scenario``,
        ``vehicle_params`` and ``variant``.

    Raises
    ------
    SimulationDiverged
        If the state leaves ``loop.bounds`` (time, the physical reason, the
        partial response where there is one) -- also when a solver gave up
        after the state had left it.
    SimulationFailed
        If the solver stops early with the state inside the domain (the
        message says so; see ``fallback``).
    """
    scenario = scenario if scenario is not None else step_scenario()
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if fallback is not None:
        fallback = check_sample_time(fallback, "fallback")
        try:
            return simulate(loop, scenario, engine=engine, params=params, method=method,
                            rtol=rtol, atol=atol, max_step=max_step,
                            initial_state=initial_state, **engine_options)
        except SimulationFailed as exc:
            if not getattr(exc, "inside_domain", False) or loop.sample_time is not None:
                raise
            failure = exc
        warnings.warn(f"{failure}; simulating the sampled-data loop at {fallback:g} s instead",
                      RuntimeWarning, stacklevel=2)
        if engine == "casadi":
            opts = {k: v for k, v in engine_options.items() if k != "hold"}
            resp = simulate_casadi(loop, scenario, params=params, method="hold",
                                   initial_state=initial_state, hold=fallback, **opts)
        else:
            digital = held_loop(loop, fallback, loop.substeps)
            resp = simulate_python_control(digital, scenario, initial_state=initial_state,
                                           params=params)
        resp.numerics["fallback"] = {
            "sample_time": fallback, "failure": str(failure), "failed_at": failure.time,
            "integration": f"sampled-data loop: controller discretized at {fallback:g} s "
                           f"(filters by zero-order hold, other states by forward Euler), "
                           f"plant by RK4"}
        return resp
    if engine == "casadi":
        if math.isfinite(max_step):
            raise TypeError("max_step applies to the python-control engine only")
        return simulate_casadi(loop, scenario, params=params, method=method, rtol=rtol,
                               atol=atol, initial_state=initial_state, **engine_options)
    if engine not in ENGINES:
        raise InputError(f"engine = {engine!r} is unknown; valid: "
                         + ", ".join(map(repr, ENGINES)))
    system = None
    if engine == "python-control-compiled":
        jit = engine_options.pop("jit", False)
        system = compiled_system(loop, scenario, params, jit=jit)
    if engine_options:
        raise TypeError("simulate() got unknown keyword argument(s): "
                        + ", ".join(sorted(engine_options)))
    return simulate_python_control(loop, scenario, method=method, rtol=rtol, atol=atol,
                                   max_step=max_step, initial_state=initial_state,
                                   params=params, system=system)


@document_fields(section="Attributes")
@dataclasses.dataclass
class RunResult:
    """One run: its label, status, metrics, numerics and recorded signals."""

    label: str
    """The run's label (default ``"CONTROLLER/SCENARIO"``)."""
    controller: str
    """The controller's name."""
    scenario: Scenario
    """The scenario flown."""
    status: str
    """``"ok"``, ``"diverged"`` (the state left the model's domain) or ``"failed"`` (the
    solver stopped with the state inside it)."""
    metrics: dict
    """Every criterion of :data:`~supercav_ctrl.metrics.METRIC_UNITS` by name, in the unit
    given there (NaN for a run that did not finish)."""
    numerics: dict
    """Solver, tolerances, switching, boundary layer, sample time and Oustaloup settings of
    the run (the response's ``numerics``; empty for a failed run)."""
    signals: dict
    """Recorded arrays by name (``"time"`` [s], ``"z"`` [m], ``"delta_e"`` [rad], ...);
    partial for a diverged run, empty for a failed one."""
    message: str = ""
    """Why the run did not finish (empty if it did)."""
    time_reached: float = math.nan
    """Last time of the run [s]: the end of the scenario, or where it stopped."""


def run_loop(loop, scenario: Scenario, *, engine: str = "python-control", params=None,
             label: str | None = None, controller: str | None = None,
             **simulate_options) -> RunResult:
    """Simulate ``loop`` on ``scenario`` and compute every metric; never raises for a run
    that diverged or that the solver gave up on.

    A scenario with a disturbance force is simulated a second time without it
    (:meth:`Scenario.undisturbed`), for ``disturbance_attenuation``.
    """
    controller = controller or loop.controller.name
    label = label or f"{controller}/{scenario.name}"
    try:
        resp = simulate(loop, scenario, engine=engine, params=params, **simulate_options)
    except SimulationDiverged as exc:
        part = signals(exc.response) if exc.response is not None else {}
        return RunResult(label, controller, scenario, "diverged",
                         dict.fromkeys(METRIC_KEYS, math.nan),
                         getattr(exc.response, "numerics", {}), part, str(exc), exc.time)
    except SimulationFailed as exc:
        return RunResult(label, controller, scenario, "failed",
                         dict.fromkeys(METRIC_KEYS, math.nan), {}, {}, str(exc), exc.time)
    undisturbed = None
    twin = scenario.undisturbed()
    if twin is not None:
        try:
            undisturbed = simulate(loop, twin, engine=engine, params=params, **simulate_options)
        except (SimulationDiverged, SimulationFailed):
            undisturbed = None
    m = compute_metrics(resp, undisturbed=undisturbed)
    return RunResult(label, controller, scenario, "ok", m, resp.numerics, signals(resp), "",
                     float(resp.time[-1]))


def run(kind, scenario: Scenario, *, engine: str = "python-control", planing: bool = True,
        label: str | None = None, params=None, plant=None, **options) -> RunResult:
    """Simulate one controller on one scenario, with every metric; see :func:`run_loop`.

    Never raises for a run that diverged or that the solver gave up on: the
    result's ``status`` says so.

    Parameters
    ----------
    kind : str, callable or python-control system
        A name of :data:`~supercav_ctrl.controllers.CONTROLLERS`, ``"FILE.py:FACTORY"``
        / ``"module:FACTORY"``, a factory or the controller system.
    scenario : Scenario
        The scenario flown (:mod:`supercav_ctrl.scenarios`).
    engine : {"python-control", "python-control-compiled", "casadi"}
        As in :func:`simulate`.
    planing : bool
        Planing force on (default) or off in the default plant.
    label : str, optional
        The result's label (default ``"CONTROLLER/SCENARIO"``).
    params : dict, optional
        python-control parameter overrides for the run (as in :func:`simulate`).
    plant : VehiclePlant, optional
        The vehicle flown (default: :func:`~supercav_ctrl.supercav_plant` with
        ``planing``).
    **options
        Settings of a built-in controller (``lambda1=20.0``, ``switching="tanh"``, ...)
        and ``sample_time`` [s] (a digital controller).

    Returns
    -------
    RunResult
        Status ``"ok"``, ``"diverged"`` or ``"failed"``, every metric (NaN for a run
        that did not finish), the numerics and the recorded signals.

    Raises
    ------
    ValueError
        For an unknown controller or a bad setting (before anything is simulated).

    Examples
    --------
    >>> import supercav_ctrl as sc
    >>> r = sc.run("state-feedback", sc.scenarios.step(duration=2.0), engine="casadi")
    >>> r.status
    'ok'
    """
    from ..controllers.registry import resolve_controller

    sample_time = options.pop("sample_time", None)
    ctrl, spec, _ = resolve_controller(kind, sample_time=sample_time, settings=options)
    plant = plant if plant is not None else supercav_plant(planing=planing)
    loop = closed_loop(ctrl, plant)
    name = spec.name if spec is not None else ctrl.name
    return run_loop(loop, scenario, engine=engine, params=params, label=label, controller=name)
