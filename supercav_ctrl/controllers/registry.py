"""The controllers by name, and what each of their settings is (the one list of both).

:data:`CONTROLLERS` maps the command-line names to a :class:`ControllerSpec`:
the factory and its settings dataclass.  A settings field is *numeric* (a
number: a gain, beta, a boundary layer -- a sweep axis, a tuning variable) or
*structural* (a choice that changes the equations: switching function,
allocation, anti-windup, ...; set once per study, not swept):
:meth:`ControllerSpec.numeric` names the numeric ones, from the dataclass itself,
and the others but the limits ``delta_max`` and the Oustaloup settings are
structural.  The Oustaloup band ``wb``, ``wh`` and order ``N`` of a controller
with fractional operators are numeric too.

Nothing else in the toolbox needs to know which controllers exist: the loop,
the engine and the studies take any python-control system as the controller
(:func:`resolve_controller` turns a name, a factory or a system into one).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import math
import runpy
from collections.abc import Callable
from pathlib import Path

import control as ct

from ..model.deprecation import renamed, warn
from ..model.discretize import discretize
from ..model.errors import InputError, check_choice
from ..model.fielddoc import document_fields
from .afosmc import AFOSMCSettings, afosmc
from .common import ActuatorLimits
from .state_feedback import StateFeedbackSettings, state_feedback
from .stwsmc import STWSMCSettings, stwsmc

__all__ = ["ControllerSpec", "CONTROLLERS", "controller_spec", "spec_of", "make_controller",
           "load_factory", "resolve_controller", "describe", "OUSTALOUP_AXES"]

#: Fields of the Oustaloup settings a sweep may vary (band [rad/s], order).
OUSTALOUP_AXES = ("wb", "wh", "N")


@document_fields
@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """A built-in controller: its name, factory and settings dataclass."""

    name: str
    """The controller's name (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``)."""
    factory: Callable
    """The function that builds it (:func:`~supercav_ctrl.afosmc`, ...): a python-control
    system from a design vehicle and settings."""
    settings: type
    """Its settings dataclass (:class:`~supercav_ctrl.AFOSMCSettings`, ...)."""

    def numeric(self) -> tuple[str, ...]:
        """Settings that are numbers (sweep axes, tuning variables), with the Oustaloup band
        and order where the controller has fractional operators."""
        base = self.settings()
        names = [f.name for f in dataclasses.fields(base)
                 if isinstance(getattr(base, f.name), (int, float))
                 and not isinstance(getattr(base, f.name), bool)]
        if hasattr(base, "oustaloup"):
            names += list(OUSTALOUP_AXES)
        return tuple(names)

    def setting(self, settings, name):
        """The value of setting ``name`` (``wb``, ``wh``, ``N`` from the Oustaloup settings)."""
        if name in OUSTALOUP_AXES:
            return getattr(settings.oustaloup, name)
        return getattr(settings, name)

    def with_settings(self, settings, changes: dict):
        """``settings`` with ``changes`` (Oustaloup fields included), validated."""
        o = {k: v for k, v in changes.items() if k in OUSTALOUP_AXES}
        rest = {k: v for k, v in changes.items() if k not in OUSTALOUP_AXES}
        if o:
            rest["oustaloup"] = settings.oustaloup.replace(**o)
        return settings.replace(**rest) if rest else settings


#: The built-in controllers by command-line name.
CONTROLLERS = {
    "afosmc": ControllerSpec("afosmc", afosmc, AFOSMCSettings),
    "stwsmc": ControllerSpec("stwsmc", stwsmc, STWSMCSettings),
    "state-feedback": ControllerSpec("state-feedback", state_feedback, StateFeedbackSettings),
}


def controller_spec(name: str) -> ControllerSpec:
    """The spec of a built-in controller (``ValueError`` listing the valid names)."""
    return CONTROLLERS[check_choice("controller", name, CONTROLLERS)]


def spec_of(controller) -> ControllerSpec | None:
    """The spec of a system built by a built-in factory (by its ``settings``), else None."""
    settings = getattr(controller, "settings", None)
    return next((spec for spec in CONTROLLERS.values() if type(settings) is spec.settings), None)


@renamed(params="vehicle")
def make_controller(kind: str, vehicle=None, *, variant: str = "dk",
                    sample_time: float | None = None, **options):
    """Controller IO system by name (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``).

    Parameters
    ----------
    kind : str
        A name of :data:`CONTROLLERS`.
    vehicle : VehicleParams, optional
        Vehicle the controller is designed for (default parameters).
    variant : {"dk", "appendix-a"}
        Model variant of the design model.
    sample_time : float, optional
        A digital controller at this sample time [s].
    **options
        Settings of that controller (fields of its settings dataclass, e.g.
        ``lambda1=20.0``, ``switching="tanh"``), or ``settings=`` the dataclass itself.

    Returns
    -------
    control.InputOutputSystem
        What :func:`~supercav_ctrl.afosmc`, :func:`~supercav_ctrl.stwsmc` or
        :func:`~supercav_ctrl.state_feedback` returns.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones) or a bad setting.
    TypeError
        For an option the controller does not have.

    Examples
    --------
    >>> make_controller("stwsmc", k1=150.0).settings.k1
    150.0
    """
    return controller_spec(kind).factory(vehicle, variant=variant, sample_time=sample_time,
                                         **options)


@functools.cache
def load_factory(text: str) -> Callable:
    """A controller factory from ``"FILE.py:FACTORY"`` or ``"module:FACTORY"``.

    The factory is a callable returning a python-control system (it may take
    ``vehicle=`` -- the design :class:`~supercav_ctrl.VehicleParams` -- for
    ``nominal.FIELD`` studies).  A file is imported once per process.  Raises
    ``ValueError`` naming what is wrong.
    """
    path, sep, attr = text.rpartition(":")
    if not sep or not path or not attr.isidentifier():
        raise InputError(f"--controller {text!r}: a controller is a name ("
                         + ", ".join(CONTROLLERS) + "), FILE.py:FACTORY or module:FACTORY")
    if path.endswith(".py"):
        file = Path(path)
        if not file.is_file():
            raise InputError(f"--controller {text!r}: no file {path!r}")
        try:  # run as a module while it runs (a dataclass of the file finds its module)
            factory = runpy.run_path(str(file), run_name=f"_supercav_user_{file.stem}").get(attr)
        except Exception as exc:  # the user's file: say what it raised
            raise InputError(f"--controller {text!r}: importing {path} raised "
                             f"{type(exc).__name__}: {exc}") from None
    else:
        try:  # an attribute: a module's __getattr__ (lazy exports) answers too
            factory = getattr(importlib.import_module(path), attr, None)
        except ImportError as exc:
            raise InputError(f"--controller {text!r}: cannot import module {path!r} "
                             f"({exc})") from None
    if not callable(factory):
        raise InputError(f"--controller {text!r}: {path} has no callable {attr!r}")
    return factory


def takes_vehicle(factory) -> str | None:
    """The keyword a user's controller factory takes its design vehicle by: ``vehicle``,
    ``params`` (0.2's name, deprecated), or None if it takes neither."""
    try:
        names = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        return None
    return next((k for k in ("vehicle", "params") if k in names), None)


def call_factory(factory, vehicle=None):
    """A controller factory called with the design ``vehicle`` if it takes one (and one
    is given), else with no arguments."""
    key = takes_vehicle(factory) if vehicle is not None else None
    if key == "params":
        warn(f"a controller factory's params= argument ({factory.__name__})", "vehicle=")
    return factory(**{key: vehicle}) if key else factory()


def resolve_controller(controller, *, vehicle=None, variant: str = "dk",
                       sample_time: float | None = None, settings: dict | None = None):
    """``(system, spec, factory)`` for a controller given by name, factory or system.

    ``spec`` is the :class:`ControllerSpec` of a built-in controller (None for
    a user's), ``factory`` a callable that rebuilds the controller (for a design
    model with :func:`call_factory`) or None when there is none.  A user's factory
    gets ``vehicle`` only if it takes one (:func:`takes_vehicle`).
    """
    settings = dict(settings or {})
    if isinstance(controller, str) and controller in CONTROLLERS:
        spec = CONTROLLERS[controller]
        try:
            system = spec.factory(vehicle, variant=variant, sample_time=sample_time, **settings)
        except TypeError as exc:
            raise InputError(f"settings: {exc}") from None
        return system, spec, functools.partial(spec.factory, variant=variant,
                                               settings=system.settings, sample_time=sample_time)
    if isinstance(controller, str):
        controller = load_factory(controller)
    if settings:
        raise InputError("settings apply to the built-in controllers; set a user controller's "
                         "python-control parameters instead")
    if isinstance(controller, ct.InputOutputSystem):
        system, factory = controller, None
    elif callable(controller):
        factory = controller
        try:
            system = call_factory(factory, vehicle)
        except TypeError as exc:
            raise InputError(f"controller factory {getattr(factory, '__name__', factory)!r}: "
                             f"{exc}") from None
    else:
        raise TypeError(f"controller must be a name, a factory or a python-control system, "
                        f"got {type(controller).__name__}")
    if not isinstance(system, ct.InputOutputSystem):
        raise TypeError(f"the controller factory returned {type(system).__name__}, not a "
                        f"python-control system")
    if sample_time is not None and (system.dt == 0 or system.dt is None):
        system = discretize(system, sample_time)
    return system, spec_of(system), factory


def describe(controller) -> dict:
    """What is recorded of a controller with every result (its numerics)."""
    s = getattr(controller, "settings", None)
    spec = spec_of(controller)
    out = {"controller": spec.name if spec else controller.name,
           "controller_class": type(controller).__name__,
           "switching": getattr(s, "switching", None),
           "boundary_layer": None, "allocation": getattr(s, "allocation", None)}
    if hasattr(s, "phi1") and getattr(s, "switching", "sign") != "sign":
        out["boundary_layer"] = [s.phi1, s.phi2]
    osets = getattr(s, "oustaloup", None)
    if osets is not None:
        out["oustaloup"] = osets.as_dict()
    if s is not None and isinstance(getattr(s, "delta_max", None), ActuatorLimits):
        lim = s.delta_max.as_tuple()
        out["allocation_delta_max"] = [v if math.isfinite(v) else "inf" for v in lim]
    return out
