"""What a study may vary, and how each name reaches the loop (one definition for all studies).

A :class:`DesignSpace` is a controller (any python-control system, a factory,
or a built-in name with its settings), the vehicle it flies, the actuator
limits and a scenario.  Sweeps, tuning and robustness studies name the
quantities they vary; :meth:`DesignSpace.point` turns values of those names
into ``(loop, params, scenario)`` -- the loop to simulate, its python-control
parameter overrides and the scenario:

======================  ======  =============================================
name                    unit    what it changes
======================  ======  =============================================
a ``params`` key        --      a python-control parameter of a controller
                                block (the built-in gains: ``lambda1``,
                                ``k2``, ...; a user's ``gain``): a run-time
                                parameter, no rebuild
a numeric setting       --      a built-in controller setting that is not a
                                parameter (``beta``, Oustaloup ``wb``,
                                ``wh`` [rad/s], ``N``): the controller is
                                rebuilt with it
``vehicle.FIELD``       --      a :class:`~supercav_ctrl.VehicleParams` field
                                of the vehicle *flown* (the controller keeps
                                its design model)
``nominal.FIELD``       --      the same field of the controller's design
                                model (rebuilt by its factory)
``delta_max``           rad     deflection limit of both surfaces (actuator,
                                and a built-in controller's allocation);
                                ``delta_e_max``, ``delta_c_max`` one each
``mass_change``         kg      constant payload change from t = 0 (added to
                                the scenario's own schedule)
``disturbance``         N       vertical disturbance force from the
                                scenario's ``dist_start`` (3 s)
``depth``               m       depth command
``actuator.FIELD``      --      a servo or delay field of the space's
                                :class:`~supercav_ctrl.loop.hardware.Hardware`
                                (``bandwidth`` [Hz], ``damping`` [-], ``rate``
                                [rad/s], ``delay`` [s]): new numbers of the
                                same compiled loop
``noise_SIGNAL``        unit    standard deviation of the sensor noise on
                                SIGNAL, ``noise_seed`` its seed (when the
                                space's hardware has noise on SIGNAL): a
                                parameter of the same compiled loop
======================  ======  =============================================
"""

from __future__ import annotations

import dataclasses
import functools
import math

from ..controllers.common import ALLOCATION_PARAMS, ActuatorLimits
from ..controllers.registry import OUSTALOUP_AXES, resolve_controller, takes_vehicle
from ..loop.assembly import closed_loop
from ..loop.hardware import ACTUATOR_PARAMS, Hardware
from ..loop.scenarios import Scenario, make_scenario
from ..model.deprecation import renamed
from ..model.errors import InputError, at_point, check_number
from ..model.params import VehicleParams
from ..model.vehicle import check_vehicle, supercav_plant

__all__ = ["DesignSpace", "Point", "LIMIT_AXES", "SCENARIO_AXES", "INTEGER_AXES",
           "VEHICLE_FIELDS", "ACTUATOR_AXES"]

LIMIT_AXES = ("delta_max", "delta_e_max", "delta_c_max")
SCENARIO_AXES = ("mass_change", "disturbance", "depth")
INTEGER_AXES = ("N",)
#: The hardware a study may vary (:class:`~supercav_ctrl.loop.hardware.Hardware` fields).
ACTUATOR_AXES = ("actuator.bandwidth", "actuator.damping", "actuator.rate", "actuator.delay")
#: Fields of :class:`VehicleParams` (for ``vehicle.FIELD`` and ``nominal.FIELD``).
VEHICLE_FIELDS = tuple(f.name for f in dataclasses.fields(VehicleParams))


@dataclasses.dataclass
class Point:
    """One point of a study: what to simulate."""

    loop: object  #: the ClosedLoop
    params: dict  #: python-control parameter overrides
    scenario: Scenario
    delta_max: ActuatorLimits  #: the actuators' deflection limits at the point
    vehicle: VehicleParams  #: the vehicle flown


def _param_keys(system) -> set:
    """python-control parameter keys of a system and of its blocks."""
    import control as ct

    keys = set(system.params)
    if isinstance(system, ct.InterconnectedSystem):
        for sub in system.syslist:
            keys |= _param_keys(sub)
    return keys


class DesignSpace:
    """A controller on a vehicle in a scenario, and the names a study may vary.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in name (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``),
        ``"FILE.py:FACTORY"`` / ``"module:FACTORY"``, a factory (a callable
        returning the controller; it may take ``vehicle=`` for
        ``nominal.FIELD``) or a system.
    scenario : str or Scenario
    settings : dict, optional
        Built-in controller settings (``{"switching": "tanh", "delta_max": 0.5}``),
        ``sample_time`` and ``hardware`` (a :class:`~supercav_ctrl.loop.hardware.Hardware`:
        servos, rate limits, delay of every loop of the space).
    vehicle : VehicleParams, optional
        The vehicle flown and, by default, designed for.
    nominal : VehicleParams, optional
        The controller's design model (default: ``vehicle``).
    variant, planing
        Plant model variant and planing force.
    delta_max : deflection limits, optional
        Default: the controller's own (built-in) or +-0.35 rad.
    seed : int
        Seed of a named ``mass_change`` scenario.
    bounds : DivergenceBounds, optional
        Domain of validity of the loop (default ``DivergenceBounds()``).
    disturbance : float, optional
        Force of a named ``disturbance`` scenario [N] (default 200).
    """

    @renamed(limits="delta_max")
    def __init__(self, controller="afosmc", scenario="step", *, settings=None, vehicle=None,
                 nominal=None, variant: str = "dk", planing: bool = True, delta_max=None,
                 seed: int = 0, bounds=None, disturbance: float | None = None):
        settings = dict(settings or {})
        self.sample_time = settings.pop("sample_time", None)
        self.hardware = settings.pop("hardware", None)  # closed_loop checks it is a Hardware
        self.vehicle = check_vehicle(vehicle if vehicle is not None else VehicleParams())
        self.nominal = nominal if nominal is not None else self.vehicle
        self.variant, self.planing = variant, planing
        self.system, self.spec, self.factory = resolve_controller(
            controller, vehicle=self.nominal, variant=variant, sample_time=self.sample_time,
            settings=settings)
        self.base_settings = getattr(self.system, "settings", None) if self.spec else None
        if isinstance(scenario, str):
            scenario = make_scenario(scenario, seed=seed, disturbance_size=disturbance,
                                     vehicle=self.vehicle)
        if not isinstance(scenario, Scenario):
            raise TypeError("scenario must be a scenario name or a Scenario")
        self.scenario = scenario
        self.plant = supercav_plant(self.vehicle, variant=variant, planing=planing)
        self.bounds = bounds
        self.loop = closed_loop(self.system, self.plant, delta_max=delta_max, bounds=bounds,
                                hardware=self.hardware)
        self.delta_max = self.loop.delta_max
        # the controller's parameters, and the sensor noise's (its deviations, its seed)
        self._params = _param_keys(self.system) | {
            k for k in _param_keys(self.loop) if k.startswith("noise_")}
        self._loops = functools.lru_cache(maxsize=256)(self._build_loop)

    # ------------------------------------------------------------------ names
    @property
    def controller_name(self) -> str:
        return self.spec.name if self.spec else self.system.name

    @functools.cached_property
    def _kinds(self) -> dict[str, str]:
        """Every name a study may vary -> its kind, in the order of the module table; a name
        of two kinds is the first of scenario, actuator, limit, param, setting, vehicle,
        nominal.  ``nominal.*`` only for a controller that can be rebuilt for another design
        model: a built-in one, or a factory that takes ``vehicle=``."""
        params = [k for k in sorted(self._params) if k not in ALLOCATION_PARAMS]
        redesigns = self.spec is not None or (self.factory is not None
                                               and takes_vehicle(self.factory) is not None)
        by_kind = {"scenario": SCENARIO_AXES, "actuator": ACTUATOR_AXES, "limit": LIMIT_AXES,
                   "param": params, "setting": self.spec.numeric() if self.spec else (),
                   "vehicle": [f"vehicle.{f}" for f in VEHICLE_FIELDS],
                   "nominal": [f"nominal.{f}" for f in VEHICLE_FIELDS if redesigns]}
        order = [*by_kind["setting"], *params, *LIMIT_AXES, *by_kind["vehicle"],
                 *by_kind["nominal"], *SCENARIO_AXES, *ACTUATOR_AXES]
        return {n: next(k for k, names in by_kind.items() if n in names) for n in order}

    def axis_names(self) -> tuple[str, ...]:
        """Every name a study may vary (see the module table)."""
        return tuple(self._kinds)

    def kind(self, name: str, where: str | None = None) -> str:
        """``"param"``, ``"setting"``, ``"vehicle"``, ``"nominal"``, ``"limit"``,
        ``"scenario"`` or ``"actuator"``; ``ValueError`` listing the valid names for any
        other (its message starting with ``where:``, if given: the grid or spec it is in)."""
        if name in self._kinds:
            return self._kinds[name]
        raise InputError((f"{where}: " if where else "") + f"unknown parameter {name!r} for "
                         f"{self.controller_name}; valid: " + ", ".join(self.axis_names()))

    def value(self, name: str) -> float:
        """The base value of ``name`` (the controller's, the vehicle's, the scenario's)."""
        kind = self.kind(name)
        if kind == "param":
            return float(self.loop.params[name])
        if kind == "setting":
            return float(self.spec.setting(self.base_settings, name))
        if kind == "limit":  # delta_max: both surfaces' (the fin's, as the limits' first)
            return getattr(self.delta_max, "delta_e_max" if name == "delta_max" else name)
        if kind in ("vehicle", "nominal", "actuator"):  # a field (a hardware one may be None)
            owner = {"vehicle": self.vehicle, "nominal": self.nominal,
                     "actuator": self.hardware or Hardware()}[kind]
            v = getattr(owner, name.partition(".")[2])
            return math.nan if v is None else float(v)
        return {"mass_change": 0.0, "disturbance": self.scenario.dist_force,
                "depth": self.scenario.reference.depth}[name]

    # ------------------------------------------------------------------ points
    def point(self, values: dict) -> Point:
        """The loop, parameter overrides and scenario of ``values`` (name -> number).

        Raises ``ValueError`` naming the value and its allowed range.
        """
        with at_point(values):
            return self._point(values)

    def _point(self, values: dict) -> Point:
        settings, nominal, params, vehicle, hardware = {}, {}, {}, {}, {}
        # the values each kind of name collects: by name, or by the field it names
        by_name = {"param": params, "setting": settings}
        by_field = {"vehicle": vehicle, "nominal": nominal, "actuator": hardware}
        lim = self.delta_max
        scen = self.scenario
        for name, v in values.items():
            kind = self.kind(name)
            if kind in by_name:
                by_name[kind][name] = v
            elif kind in by_field:
                by_field[kind][name.partition(".")[2]] = float(v) if kind == "actuator" else v
            elif kind == "limit":  # delta_max: both surfaces; delta_e_max, delta_c_max: one
                lim = ActuatorLimits(v, v) if name == "delta_max" else \
                    dataclasses.replace(lim, **{name: v})
            elif name == "mass_change":
                sched = [(t, dm + v) for t, dm in scen.mass_schedule if t > 0]
                scen = scen.replace(mass_schedule=((0.0, scen.initial_mass_change + v), *sched))
            elif name == "disturbance":
                scen = scen.replace(dist_force=float(v))
            else:
                scen = scen.replace(reference=scen.reference.replace(depth=float(v)))
        for k in INTEGER_AXES:
            if k in settings:
                settings[k] = check_number(k, settings[k], integer=True)
        loop = self._loops(*(tuple(sorted(d.items())) for d in (settings, nominal, hardware)))
        if lim != self.delta_max:
            if not all(math.isfinite(x) for x in lim.as_tuple()):
                raise InputError("deflection limits in a study must be finite")
            params.update(zip(ACTUATOR_PARAMS, lim.as_tuple(), strict=True))
            if ALLOCATION_PARAMS[0] in self._params:  # the controller allocates within them
                params.update(zip(ALLOCATION_PARAMS, lim.as_tuple(), strict=True))
        flown = self.vehicle.replace(**vehicle) if vehicle else self.vehicle
        if vehicle:
            params["vehicle"] = flown
        return Point(loop, params, scen, lim, flown)

    def _build_loop(self, settings: tuple, nominal: tuple, hardware: tuple):
        """The loop of rebuilt settings, design model or hardware (``(name, value)`` pairs,
        sorted), or the base loop; ``self._loops`` keeps the last 256."""
        settings, nominal, hardware = dict(settings), dict(nominal), dict(hardware)
        if not settings and not nominal and not hardware:
            return self.loop
        design = self.nominal.replace(**nominal) if nominal else self.nominal
        if not settings and not nominal:
            ctrl = self.system
        elif self.spec is not None:
            st = self.spec.with_settings(self.base_settings, settings)
            ctrl = self.spec.factory(design, variant=self.variant, settings=st,
                                     sample_time=self.sample_time)
        else:  # a user's factory, for another design model (as the space's own controller)
            ctrl = resolve_controller(self.factory, vehicle=design, sample_time=self.sample_time)[0]
        hw = (self.hardware or Hardware()).replace(**hardware) if hardware else self.hardware
        return closed_loop(ctrl, self.plant, delta_max=self.delta_max, bounds=self.bounds,
                           hardware=hw)

    def check(self, values: dict) -> None:
        """Raise ``InputError`` naming the value if ``values`` is not a valid point (every
        value checked where it lands: settings, vehicle fields, block parameters)."""
        from ..engine.compiler import structure_of

        pt = self.point(values)
        with at_point(values, InputError):
            structure_of(pt.loop, pt.params)

    def settings_of(self, values: dict):
        """The built-in controller settings at ``values`` (gains and settings applied), or
        None for a user's controller."""
        if self.spec is None:
            return None
        changes = {k: v for k, v in values.items() if self.kind(k) in ("param", "setting")
                   and (k in OUSTALOUP_AXES or hasattr(self.base_settings, k))}
        return self.spec.with_settings(self.base_settings, changes)

    def describe(self) -> dict:
        """What defines the space, for ``metadata.json``."""
        return {"controller": self.controller_name,
                "controller_class": type(self.system).__name__,
                "settings": self.base_settings, "sample_time": self.sample_time,
                "vehicle": self.vehicle, "nominal": self.nominal, "variant": self.variant,
                "planing": self.planing, "delta_max": list(self.delta_max.as_tuple()),
                "hardware": self.hardware,
                "scenario": self.scenario.as_dict()}
