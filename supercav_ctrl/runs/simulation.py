"""One run: a loop on a scenario, on any back end, with every metric -- defined once.

:func:`simulate` is the toolbox's entry point for a single simulation: it picks the
back end by name (:mod:`.backends`: the python-control interconnection, the reference;
the loop compiled into one python-control system; the compiled casadi engine) and
returns the same ``TimeResponseData`` from each.  :func:`run` simulates a controller (or
a closed loop) on a scenario and computes every metric -- with the undisturbed twin run
that disturbance attenuation needs (:func:`measure`, the one place that flies it) -- and
never raises for a diverged or failed run: it returns a :class:`RunResult` whose status
says so.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings

from ..controllers.registry import resolve_controller, spec_of
from ..engine.simulator import held_loop
from ..loop.assembly import ClosedLoop, closed_loop
from ..loop.scenarios import Scenario
from ..loop.scenarios import step as step_scenario
from ..model.deprecation import warn
from ..model.discretize import check_sample_time
from ..model.domain import SimulationDiverged, SimulationError, SimulationFailed
from ..model.fielddoc import document_fields
from ..model.vehicle import supercav_plant
from .backends import BACKENDS, backend
from .metrics import METRIC_KEYS, compute_metrics, signals

__all__ = ["simulate", "run", "measure", "RunResult", "ENGINES", "run_loop"]

#: The engines of :func:`simulate` (:data:`~.backends.BACKENDS`).
ENGINES = tuple(BACKENDS)


def simulate(loop, scenario: Scenario | None = None, *, engine: str = "python-control",
             params: dict | None = None, initial_state=None, fallback: float | None = None,
             **numerics):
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
        ``integrator="BDF", rtol=1e-6, atol=1e-6`` repeats the interconnection's call).
        ``"casadi"``: the loop compiled and integrated by the engine -- by its own
        variable-order BDF in C where a C compiler exists (else cvodes), at rtol 1e-6
        and atol 1e-8, every metric within 1e-4 of a tight solution.
    params : dict, optional
        python-control parameter overrides for this run, e.g.
        ``{"lambda1": 20.0}`` or ``{"vehicle": sc.VehicleParams(V=80.0)}``.
    initial_state : array or dict, optional
        Loop state at t = 0, or ``{state label: value}`` on top of the default
        zero state (level flight at depth 0, controller at rest).
    fallback : float, optional
        Opt-in: if the variable-step solver gives up with the state inside the
        model's domain (a non-smooth right-hand side it cannot step across),
        simulate the sampled-data loop instead -- the controller discretized at
        ``fallback`` s, the plant by RK4 -- and record it in
        ``numerics["fallback"]`` (with a warning).  Never silent; off by default.
    **numerics
        The back end's numerics options (:attr:`~.backends.Backend.defaults`):
        ``integrator`` (:data:`~.backends.INTEGRATORS`: ``"BDF"``, ``"LSODA"``, ...
        for the python-control paths; ``"ndf"``, ``"cvodes"``, ``"hold"`` for the
        engine), ``rtol``, ``atol``; ``max_step`` (python-control); ``hold`` [s],
        ``substeps``, ``max_num_steps``, ``linear_solver``, ``jit`` (engine);
        ``jit`` (compiled).  Any other is a ``TypeError``; ``method`` is the
        deprecated name of ``integrator``.

    Returns
    -------
    LoopResponse
        A ``control.TimeResponseData`` with ``numerics`` (the back end, solver,
        tolerances, switching, boundary layer, sample time, Oustaloup settings, calls,
        wall time), ``scenario``, ``vehicle_params`` and ``variant``.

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
    if "method" in numerics:
        warn("simulate(method=...)", "integrator=")
        method = numerics.pop("method")
        numerics.setdefault("integrator", "cvodes" if engine == "casadi" and method == "BDF"
                            else method)
    be = backend(engine)
    if fallback is not None:
        fallback = check_sample_time(fallback, "fallback")
    try:
        return be.simulate(loop, scenario, params=params, initial_state=initial_state,
                           **numerics)
    except SimulationFailed as exc:
        if fallback is None or not exc.inside_domain or loop.sample_time is not None:
            raise
        failure = exc
    warnings.warn(f"{failure}; simulating the sampled-data loop at {fallback:g} s instead",
                  RuntimeWarning, stacklevel=2)
    if engine == "casadi":
        resp = be.simulate(loop, scenario, params=params, initial_state=initial_state,
                           **{**numerics, "integrator": "hold", "hold": fallback})
    else:
        resp = BACKENDS["python-control"].simulate(held_loop(loop, fallback, loop.substeps),
                                                   scenario, initial_state=initial_state,
                                                   params=params)
    resp.numerics["fallback"] = {
        "sample_time": fallback, "failure": str(failure), "failed_at": failure.time,
        "integration": f"sampled-data loop: controller discretized at {fallback:g} s "
                       f"(filters by zero-order hold, other states by forward Euler), "
                       f"plant by RK4"}
    return resp


def measure(fly, scenario: Scenario, **metric_options) -> dict:
    """Every metric of ``scenario`` flown by ``fly`` -- and, when the scenario has a
    disturbance force, of its undisturbed twin (:meth:`Scenario.undisturbed`), which
    ``disturbance_attenuation`` compares against.  The one place the twin is flown.

    ``fly(scenario)`` returns the run's response (or its signals by name) and raises
    :class:`SimulationError` for a run that did not finish: that of ``scenario`` goes
    to the caller; a twin that did not finish leaves the attenuation NaN.
    ``metric_options`` go to :func:`~.metrics.compute_metrics`.
    """
    main = fly(scenario)
    twin = scenario.undisturbed()
    undisturbed = None
    if twin is not None:
        with contextlib.suppress(SimulationError):  # a twin that did not finish: attenuation NaN
            undisturbed = fly(twin)
    return compute_metrics(main, undisturbed=undisturbed, scenario=scenario, **metric_options)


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


def run(controller, scenario: Scenario | None = None, *, engine: str = "python-control",
        params=None, label: str | None = None, settings: dict | None = None,
        planing: bool = True, plant=None, fallback: float | None = None,
        **numerics) -> RunResult:
    """Simulate a controller on a scenario with every metric; never raise for a lost run.

    A run that diverged or that the solver gave up on is a result too: its ``status``
    says so.

    Parameters
    ----------
    controller : str, callable, python-control system or ClosedLoop
        A name of :data:`~supercav_ctrl.controllers.CONTROLLERS`, ``"FILE.py:FACTORY"``
        / ``"module:FACTORY"``, a factory, the controller system, or a closed loop
        (:func:`~supercav_ctrl.closed_loop`) as it is.
    scenario : Scenario, optional
        The scenario flown (:mod:`supercav_ctrl.scenarios`; default the 3 m step).  One
        with a disturbance force is flown a second time without it, for
        ``disturbance_attenuation`` (:func:`measure`).
    engine : {"python-control", "python-control-compiled", "casadi"}
        As in :func:`simulate`.
    params : dict, optional
        python-control parameter overrides for the run (as in :func:`simulate`).
    label : str, optional
        The result's label (default ``"CONTROLLER/SCENARIO"``).
    settings : dict, optional
        Settings of a built-in controller (``{"lambda1": 20.0, "switching": "tanh"}``)
        and ``sample_time`` [s] (a digital controller); not for a closed loop.
    planing : bool
        Planing force on (default) or off in the default plant.
    plant : VehiclePlant, optional
        The vehicle flown (default: :func:`~supercav_ctrl.supercav_plant` with
        ``planing``).
    fallback : float, optional
        As in :func:`simulate`.
    **numerics
        The back end's numerics options, as in :func:`simulate`.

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
    scenario = scenario if scenario is not None else step_scenario()
    settings = dict(settings or {})
    if isinstance(controller, ClosedLoop):
        loop = controller
        spec = spec_of(loop.controller)
    else:
        # the back end's options, and 0.2's method= (which simulate renames)
        numeric_keys = {"method", *(BACKENDS[engine].defaults if engine in BACKENDS else ())}
        old = {k: numerics.pop(k) for k in list(numerics) if k not in numeric_keys}
        if old:  # 0.2 took a built-in controller's settings as keyword arguments
            warn(f"run(..., {', '.join(f'{k}=' for k in old)})", "run(..., settings={...})")
            settings.update(old)
        sample_time = settings.pop("sample_time", None)
        ctrl, spec, _ = resolve_controller(controller, sample_time=sample_time,
                                           settings=settings)
        loop = closed_loop(ctrl, plant if plant is not None else supercav_plant(planing=planing))
    name = spec.name if spec is not None else loop.controller.name
    label = label or f"{name}/{scenario.name}"
    flown = []  # the scenario's response first, then its twin's

    def fly(scn):
        flown.append(simulate(loop, scn, engine=engine, params=params, fallback=fallback,
                              **numerics))
        return flown[-1]

    try:
        m = measure(fly, scenario)
    except (SimulationDiverged, SimulationFailed) as exc:  # a diverged run keeps its response
        part = getattr(exc, "response", None)
        status = "diverged" if isinstance(exc, SimulationDiverged) else "failed"
        return RunResult(label, name, scenario, status, dict.fromkeys(METRIC_KEYS, math.nan),
                         getattr(part, "numerics", {}), signals(part) if part is not None else {},
                         str(exc), exc.time)
    resp = flown[0]
    return RunResult(label, name, scenario, "ok", m, resp.numerics, signals(resp), "",
                     float(resp.time[-1]))


def run_loop(loop, scenario: Scenario, *, controller=None, **options) -> RunResult:
    """Deprecated (0.2): :func:`run` takes the closed loop itself."""
    warn("run_loop(loop, ...)", "run(loop, ...)")
    return run(loop, scenario, **options)
