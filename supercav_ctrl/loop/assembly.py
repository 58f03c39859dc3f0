"""The closed loop: reference, environment, any controller, actuator limits and the plant.

:func:`closed_loop` wires five kinds of blocks by signal name into one
python-control interconnection, a :class:`ClosedLoop`:

===============  ==========================================================
block            role
===============  ==========================================================
``reference``    depth command and the trajectory to track (from the scenario)
``environment``  payload change and disturbance force/moment (from the scenario)
controller       any python-control IO system (see below)
``actuator``     deflection limits of the fin and the cavitator
``vehicle``      the plant (:func:`~supercav_ctrl.model.vehicle.supercav_plant`)
===============  ==========================================================

**The controller** is any python-control system -- ``NonlinearIOSystem``,
``StateSpace``, ``InterconnectedSystem`` -- whose inputs are loop signals
(:data:`LOOP_SIGNALS`: the plant outputs ``z, w, theta, q, planing_force``;
the reference ``z_cmd, z_ref, z_ref_dot, z_ref_ddot, theta_ref,
theta_ref_dot, theta_ref_ddot``; the environment ``mass_change, dist_force,
dist_moment``) and whose outputs include ``delta_e, delta_c`` [rad], the
deflection *commands*.  Its other outputs become loop outputs.  An
interconnected controller is wired block by block (one flat interconnection:
python-control evaluates it 2.6 times faster than nested).  A continuous
controller gives a continuous loop; a discrete one (``dt = Ts``) a
sampled-data loop whose plant is integrated by RK4 over each sample.

**Initial state.**  The loop starts at python-control's default, the zero
state: level flight at depth 0 with every controller state at zero.  The
built-in controllers are written so that zero is their rest state (the
AFOSMC's states are its correction factors minus 1).  A controller whose rest
state is not zero states it through :meth:`ClosedLoop.initial_state`
(``simulate(..., initial_state={label: value})``).

The reference and environment blocks read the scenario from the system
parameter ``"scenario"``, which :func:`~supercav_ctrl.simulate` passes to
``input_output_response``; the loop itself is scenario-independent.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from ..controllers.common import ActuatorLimits
from ..model.deprecation import renamed, warn
from ..model.discretize import rk4_discretize
from ..model.domain import DivergenceBounds, SimulationDiverged
from ..model.errors import InputError, check_choice, check_number
from ..model.lawsys import LawSystem
from ..model.ops import NUMPY, SCALAR
from ..model.vehicle import INPUTS as PLANT_INPUTS
from ..model.vehicle import OUTPUTS as PLANT_OUTPUTS
from ..model.vehicle import VehiclePlant, supercav_plant
from .hardware import Hardware, actuator_block, delay_block, noise_block
from .reference import REFERENCE_SIGNALS, reference_signals
from .scenarios import ENVIRONMENT_SIGNALS
from .scenarios import step as step_scenario
from .signals import SIGNALS

__all__ = ["closed_loop", "ClosedLoop", "ScenarioSignals", "LOOP_SIGNALS", "SIGNAL_UNITS",
           "actuator"]

#: Signals a controller may take as inputs (the plant's outputs, the reference, the
#: environment).
LOOP_SIGNALS = (*PLANT_OUTPUTS, *REFERENCE_SIGNALS, *ENVIRONMENT_SIGNALS)

#: Unit and meaning of every signal of the loop (the table of :mod:`.signals`, without the
#: time): those a controller may read (:data:`LOOP_SIGNALS`), the deflections, and the other
#: outputs of the built-in controllers (which the loop records).  A user's controller may
#: have outputs not listed here; their units are its author's.
SIGNAL_UNITS = {name: (s.unit, s.meaning) for name, s in SIGNALS.items() if name != "time"}

#: Names of the loop's own blocks.
_RESERVED = ("reference", "environment", "delay", "actuator", "vehicle", "sensor")


# ----------------------------------------------------------------------------- blocks
class ScenarioSignals(ct.NonlinearIOSystem):
    """The exogenous signals of a scenario as a block with no inputs and no states.

    ``kind="reference"``: :data:`~supercav_ctrl.loop.reference.REFERENCE_SIGNALS`
    (the flight-path pitch reference uses the speed ``V`` [m/s] the loop was
    built with: guidance flies the design speed); ``kind="environment"``:
    :data:`~supercav_ctrl.loop.scenarios.ENVIRONMENT_SIGNALS`.  The scenario
    is the python-control parameter ``"scenario"``.  The casadi engine takes
    these blocks' outputs as the loop's exogenous inputs.

    Parameters
    ----------
    kind : {"reference", "environment"}
        Which signals (:attr:`KINDS`).
    V : float
        Forward speed [m/s] of the flight-path pitch reference.
    dt : 0, True or float
        python-control's sample time of the block (0: continuous).
    """

    #: The kinds of block, and their outputs.
    KINDS = {"reference": REFERENCE_SIGNALS, "environment": ENVIRONMENT_SIGNALS}

    def __init__(self, kind: str, V: float, dt=0):
        check_choice("ScenarioSignals kind", kind, tuple(self.KINDS))
        self.kind, self.V = kind, float(V)
        last = [None, None]

        def outfcn(t, x, u, params):
            scenario = params["scenario"]
            key = (t, id(scenario))
            if last[0] != key:
                last[0] = key
                last[1] = np.array(self.signals(float(t), scenario, SCALAR), dtype=float)
            return last[1]

        super().__init__(None, outfcn, name=kind, inputs=0, outputs=list(self.KINDS[kind]),
                         params={"scenario": step_scenario()}, dt=dt)

    def signals(self, t, scenario, ops=NUMPY):
        """The block's outputs at time ``t`` (float, array or casadi symbol)."""
        if self.kind == "reference":
            return reference_signals(t, scenario.reference, self.V, ops)
        return scenario.environment_signals(t, ops)


def actuator(delta_max: ActuatorLimits, dt=0) -> LawSystem:
    """The actuators: commands clipped surface by surface at ``delta_max`` [rad].

    python-control parameters ``actuator_delta_e_max``, ``actuator_delta_c_max``
    (:func:`~supercav_ctrl.loop.hardware.actuator_block` without hardware).
    """
    return actuator_block(None, delta_max, dt)


# ----------------------------------------------------------------------------- the loop
class ClosedLoop(ct.InterconnectedSystem):
    """A closed loop built by :func:`closed_loop`: an ordinary python-control interconnection.

    ``ct.input_output_response(loop, T, 0, X0=0, params={"scenario": s})``
    simulates it directly; :func:`~supercav_ctrl.simulate` adds the numerics,
    the divergence verdict and the casadi engine.

    Attributes
    ----------
    controller : the controller system as given
    plant : VehiclePlant (continuous; discretized inside a sampled-data loop)
    delta_max : ActuatorLimits of the actuator block
    bounds : DivergenceBounds (domain of validity)
    sample_time : float or None (None: continuous time)
    substeps : int or None (RK4 steps of the plant per sample)
    hardware : Hardware or None (servos, rate limits, delay; None: ideal)
    plant_states : slice of the loop state holding z, w, theta, q
    controller_states : slice of the loop state holding the controller's states
    """

    def initial_state(self, values=None) -> np.ndarray:
        """The loop's initial state: zero (level flight at depth 0, controller at rest),
        with ``values`` -- an array, or ``{state label: value}`` -- applied."""
        x0 = np.zeros(self.nstates)
        if values is None:
            return x0
        if isinstance(values, dict):
            for label, v in values.items():
                if label not in self.state_index:
                    raise InputError(f"initial_state: {label!r} is not a state of the loop; "
                                     f"states: {', '.join(self.state_labels)}")
                x0[self.state_index[label]] = float(v)
            return x0
        x = np.asarray(values, dtype=float).reshape(-1)
        if x.shape != (self.nstates,):
            raise InputError(f"initial_state must have {self.nstates} elements (the loop's "
                             f"states), got {x.size}")
        return x

    def recording_grid(self, scenario) -> np.ndarray:
        """The times a run on ``scenario`` is recorded at: the scenario's grid, or every
        sample of a sampled-data loop."""
        if self.sample_time is None:
            return scenario.timepts
        n = int(round(scenario.duration / self.sample_time))
        if n < 1:
            raise InputError(f"the sample time {self.sample_time:g} s is longer than the "
                             f"scenario's duration {scenario.duration:g} s")
        return np.linspace(0.0, n * self.sample_time, n + 1)

    def rebuilt(self, controller=None, **changes) -> ClosedLoop:
        """This loop built again by :func:`closed_loop` with ``controller`` (default its own)
        and keyword ``changes`` (e.g. ``hardware=``); the plant, deflection limits, RK4
        sub-steps, bounds and hardware are kept unless changed."""
        keep = {"delta_max": self.delta_max, "substeps": self.substeps or 10,
                "bounds": self.bounds, "hardware": self.hardware}
        return closed_loop(self.controller if controller is None else controller, self.plant,
                           **{**keep, **changes})

    @property
    def limits(self):
        """Deprecated (0.2): :attr:`delta_max`."""
        warn("ClosedLoop.limits", "ClosedLoop.delta_max")
        return self.delta_max

    @property
    def vehicle_params(self):
        """The plant's default :class:`~supercav_ctrl.VehicleParams`."""
        return self.plant.vehicle_params


def check_closed_loop(loop) -> ClosedLoop:
    """``loop`` if it is a :class:`ClosedLoop`, the one kind of system the casadi engine
    compiles (:class:`~supercav_ctrl.engine.Simulator`, ``simulate(..., engine="casadi")``),
    else ``TypeError`` naming what it got."""
    if not isinstance(loop, ClosedLoop):
        raise TypeError(f"the casadi engine simulates a ClosedLoop from closed_loop(), got "
                        f"{type(loop).__name__}")
    return loop


def _flat_blocks(controller):
    """The controller's blocks and wiring for a flat loop, or None to wire it as one block.

    Returns ``(blocks, inputs, outputs)``: ``inputs`` holds ``(j, name, sources)`` for
    every input of every block (``blocks[j]``'s input ``name``), whose ``sources`` are
    ``(i, output, gain)`` of ``blocks[i]`` or ``(None, label, gain)`` of the controller's
    input ``label`` (a loop signal); ``outputs[label]`` is ``(j, name)``.
    """
    if not isinstance(controller, ct.InterconnectedSystem) or \
            isinstance(controller, ct.StateSpace):
        return None
    subs = list(controller.syslist)
    names = [s.name for s in subs]
    if len(set(names)) != len(names) or set(names) & set(_RESERVED):
        return None
    out_where = [(j, name) for j, s in enumerate(subs) for name in s.output_labels]
    in_where = [(j, name) for j, s in enumerate(subs) for name in s.input_labels]
    n_out = len(out_where)
    inputs = []
    for k, (j, sig) in enumerate(in_where):
        src = [(*out_where[i], g) for i, g in enumerate(controller.connect_map[k]) if g]
        src += [(None, controller.input_labels[e], g)
                for e, g in enumerate(controller.input_map[k]) if g]
        inputs.append((j, sig, src))
    outputs = {}
    for r, label in enumerate(controller.output_labels):
        nz = np.flatnonzero(controller.output_map[r])
        if nz.size != 1 or nz[0] >= n_out or controller.output_map[r, nz[0]] != 1:
            return None  # an output that is a sum or a passed-through input: keep it whole
        outputs[label] = out_where[nz[0]]
    return subs, inputs, outputs


def _state_labels(controller, tail) -> list[str]:
    """The loop's state labels: ``{block}_{state}``, as python-control names the states of
    an interconnection's blocks, with the controller as one block (``afosmc_dalpha1``,
    ``stwsmc_nu1``, ``vehicle_z``) whether it is wired whole or block by block."""
    delim = ct.config.defaults["iosys.state_name_delim"]
    labels = [f"{controller.name}{delim}{s}" for s in controller.state_labels]
    labels += [f"{blk.name}{delim}{s}" for blk in tail for s in blk.state_labels]
    twice = next((label for i, label in enumerate(labels) if label in labels[:i]), None)
    if twice is not None:
        raise InputError(f"closed_loop: two states of the loop are named {twice!r}; "
                         f"rename the controller's states or the controller")
    return labels


@renamed(limits="delta_max")
def closed_loop(controller, plant=None, *, delta_max=None, substeps: int = 10,
                bounds: DivergenceBounds | None = None, hardware: Hardware | None = None,
                name: str = "closed_loop") -> ClosedLoop:
    """Wire reference, environment, controller, actuator limits and plant by signal names.

    Parameters
    ----------
    controller : python-control IO system
        Inputs among :data:`LOOP_SIGNALS`, outputs including ``delta_e,
        delta_c`` [rad] (commands); continuous or discrete time.
    plant : VehiclePlant, optional
        Default :func:`~supercav_ctrl.supercav_plant` (planing on).
    delta_max : ActuatorLimits, float, pair or None, optional
        The actuators' deflection limits [rad]; default: the controller's own
        (``controller.settings.delta_max`` of a built-in controller), else +-0.35 rad.
    substeps : int
        RK4 steps per sample period of the plant in a sampled-data loop.
    bounds : DivergenceBounds, optional
        Domain of validity (default :class:`DivergenceBounds()`).
    hardware : Hardware, optional
        Servos, rate limits and transport delay between the commands and the plant
        (:mod:`.hardware`); None (default) or an ideal ``Hardware()``: the clip alone.
    name : str

    Returns
    -------
    ClosedLoop
        Outputs: the plant outputs ``z, w, theta, q, planing_force``; the
        applied ``delta_e, delta_c`` and the commanded ``delta_e_cmd,
        delta_c_cmd``; the controller's other outputs (``s1``, ``e1``,
        ``alpha1``, ...); the reference and environment signals.  No inputs
        (the scenario drives it).

    Raises
    ------
    ValueError
        A controller input that no block provides, a missing ``delta_e`` or
        ``delta_c`` output, a controller output named like a loop signal, a
        bad plant or time base (each message names it).
    """
    if not isinstance(controller, ct.InputOutputSystem):
        raise TypeError(f"controller must be a python-control system, got "
                        f"{type(controller).__name__}")
    if isinstance(controller, ClosedLoop):
        raise InputError(f"closed_loop: {controller.name!r} is a closed loop already, given "
                         f"where a controller is expected; simulate or run it as it is, or "
                         f"pass its controller (closed_loop(loop.controller))")
    plant = plant if plant is not None else supercav_plant()
    if not isinstance(plant, VehiclePlant) or plant.dt != 0:
        raise TypeError("plant must be a continuous supercav_plant() (a VehiclePlant)")
    missing = [s for s in ("delta_e", "delta_c") if s not in controller.output_labels]
    if missing:
        raise InputError(f"closed_loop: the controller {controller.name!r} has no output "
                         f"{', '.join(missing)} [rad]; its outputs: "
                         f"{', '.join(controller.output_labels)}")
    unknown = [s for s in controller.input_labels if s not in LOOP_SIGNALS]
    if unknown:
        raise InputError(f"closed_loop: no block provides the controller input(s) "
                         f"{', '.join(unknown)}; loop signals: {', '.join(LOOP_SIGNALS)}")
    extra = [s for s in controller.output_labels if s not in ("delta_e", "delta_c")]
    clash = [s for s in extra if s in (*LOOP_SIGNALS, "delta_e_cmd", "delta_c_cmd")]
    if clash:
        raise InputError(f"closed_loop: controller output(s) {', '.join(clash)} clash with "
                         f"loop signals of the same name; rename them")
    if controller.dt is True:
        raise InputError("closed_loop: the controller is discrete with an unspecified "
                         "sample time (dt=True); give it dt = Ts")
    dt = float(controller.dt) if controller.dt else 0  # the sample time, 0: continuous
    if delta_max is None:
        own = getattr(getattr(controller, "settings", None), "delta_max", None)
        delta_max = own if isinstance(own, ActuatorLimits) else ActuatorLimits()
    delta_max = ActuatorLimits.coerce(delta_max)
    bounds = bounds or DivergenceBounds()
    check_number("substeps", substeps, 1, integer=True)
    loop_plant = plant
    if dt:
        def check(t, x):  # the depth error is checked by simulate(), which knows the command
            xp = (0.0, *x[1:4])
            if not all(math.isfinite(v) for v in x) or bounds.margin(xp, 0.0) < 0:
                raise SimulationDiverged(t, bounds.reason(xp, 0.0))
        loop_plant = rk4_discretize(plant, dt, substeps, check=check)

    head = [ScenarioSignals(kind, plant.vehicle_params.V, dt) for kind in ScenarioSignals.KINDS]
    flat = _flat_blocks(controller)
    if flat is None:  # wired whole: one block, each input fed from the loop signal it names
        if controller.name in _RESERVED:
            raise InputError(f"closed_loop: rename the controller: {controller.name!r} is the "
                             f"name of one of the loop's blocks")
        flat = ([controller], [(0, s, [(None, s, 1)]) for s in controller.input_labels],
                {s: (0, s) for s in controller.output_labels})
    ctrl_blocks, ctrl_inputs, ctrl_outputs = flat
    if hardware is not None and not isinstance(hardware, Hardware):
        raise TypeError(f"hardware must be a Hardware, got {type(hardware).__name__}")
    hw = None if hardware is None or hardware.ideal else hardware
    if hw is not None and hw.noise and not dt:
        raise InputError("closed_loop: sensor noise (Hardware.noise) needs a sampled "
                         "controller (dt = Ts): white noise has no meaning in a continuous loop")
    sensor = [noise_block(hw, dt)] if hw is not None and hw.noise else []
    late = [delay_block(hw, dt)] if hw is not None and hw.delay else []
    act = actuator_block(hw, delta_max, dt, int(substeps))
    tail = [*sensor, *late, act, loop_plant]
    blocks = [*head, *ctrl_blocks, *tail]
    i_ref, i_env, i_ctrl = 0, 1, len(head)
    i_act, i_plant = len(blocks) - 2, len(blocks) - 1
    # each loop signal where it is computed (truth), and where the controller reads it
    truth = {sig: (i, sig) for i in (i_plant, i_ref, i_env) for sig in blocks[i].output_labels}
    i_sensor = i_ctrl + len(ctrl_blocks)
    measured = sensor[0].input_labels if sensor else []
    sources = {**truth, **{sig: (i_sensor, f"{sig}_measured") for sig in measured}}
    ctrl_out = {label: (i_ctrl + j, sig) for label, (j, sig) in ctrl_outputs.items()}
    connections = []
    for j, sig, feed in ctrl_inputs:
        srcs = [(*sources[name], g) if i is None else (i_ctrl + i, name, g) for i, name, g in feed]
        if srcs:
            connections.append([(i_ctrl + j, sig), *srcs])
    commands = {s: ctrl_out[s] for s in ("delta_e", "delta_c")}
    if late:
        connections += [[(i_act - 1, f"{s}_cmd"), commands[s]] for s in commands]
        commands = {s: (i_act - 1, f"{s}_late") for s in commands}
    connections += [[(i_act, f"{s}_cmd"), commands[s]] for s in commands]
    connections += [[(i_plant, s), (i_act, s)] for s in commands]
    connections += [[(i_plant, sig), (i_env, sig)] for sig in PLANT_INPUTS
                    if sig in ENVIRONMENT_SIGNALS]
    connections += [[(i_sensor, sig), truth[sig]] for sig in measured]
    outs = {**{s: truth[s] for s in PLANT_OUTPUTS},
            **{f"{s}_measured": sources[s] for s in measured},
            "delta_e": (i_act, "delta_e"), "delta_c": (i_act, "delta_c"),
            "delta_e_cmd": ctrl_out["delta_e"], "delta_c_cmd": ctrl_out["delta_c"],
            **{s: ctrl_out[s] for s in extra},
            **{s: truth[s] for s in (*REFERENCE_SIGNALS, *ENVIRONMENT_SIGNALS)}}
    loop = ClosedLoop(blocks, connections=connections, inplist=[], outlist=list(outs.values()),
                      outputs=list(outs), states=_state_labels(controller, tail), name=name,
                      dt=dt)
    loop.controller = controller
    loop.plant = plant
    loop.delta_max = delta_max
    loop.bounds = bounds
    loop.sample_time = dt or None
    loop.substeps = int(substeps) if dt else None
    loop.hardware = hardware
    offsets = np.cumsum([0, *[b.nstates for b in blocks]])
    loop.controller_states = slice(int(offsets[i_ctrl]), int(offsets[i_sensor]))
    loop.plant_states = slice(int(offsets[i_plant]), int(offsets[i_plant]) + 4)
    return loop
