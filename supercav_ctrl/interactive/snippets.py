"""The explorer's current values as Python and as ``supercav-ctrl`` flags, to copy.

Both say what the explorer runs: the values that differ from the base design, on the
casadi engine.  The short Python form (a built-in factory or your function, then
:func:`~supercav_ctrl.simulate` with ``params=``) is given when the values are
controller settings, python-control parameters and ``vehicle.FIELD``; any other name
(``nominal.*``, limits, ``mass_change``, ...) goes through
:class:`~supercav_ctrl.DesignSpace`, as the explorer does.  The command is
``supercav-ctrl simulate --set NAME=VALUE`` for a built-in controller's settings, else a
one-point ``supercav-ctrl sweep --grid NAME=VALUE`` (which takes every study name).
"""

from __future__ import annotations

import inspect

from ..controllers.registry import CONTROLLERS, OUSTALOUP_AXES
from ..loop.scenarios import SCENARIOS, make_scenario

__all__ = ["python_code", "command_line"]


def _num(v) -> str:
    """A value as Python reads it, a float to 12 significant digits (``0.3``, not
    ``0.30000000000000004``)."""
    return f"{v:.12g}" if isinstance(v, float) else repr(v)


def _word(v) -> str:
    """A value as ``--set NAME=VALUE`` reads it (``0.3``, ``tanh``, ``true``, ``none``)."""
    if v is None or isinstance(v, bool):
        return str(v).lower()
    return v if isinstance(v, str) else _num(v)


def _is_setting(space, name: str) -> bool:
    """Whether ``name`` is a field of the built-in controller's settings (``sc.afosmc(NAME=)``,
    ``--set NAME=``)."""
    return name not in OUSTALOUP_AXES and hasattr(space.base_settings, name)


def python_code(controller, scenario, space, values: dict, settings: dict,
                numerics: dict) -> str:
    """Python that runs ``values`` (name -> number) of ``space`` as the explorer does."""
    scen = f'sc.scenarios.make_scenario("{scenario}")' if isinstance(scenario, str) \
        else "scenario"
    options = "".join(f", {k}={v!r}" for k, v in numerics.items())
    kinds = {n: space.kind(n) for n in values}
    builtin = isinstance(controller, str) and controller in CONTROLLERS
    if (builtin or inspect.isfunction(controller)) and all(
            k in ("param", "vehicle") or k == "setting" and _is_setting(space, n)
            for n, k in kinds.items()):
        args = {**settings, **{n: v for n, v in values.items() if kinds[n] == "setting"}}
        call = ", ".join(f"{k}={_num(v)}" for k, v in args.items())
        ctrl = f"sc.{space.spec.factory.__name__}({call})" if builtin else \
            f"{controller.__name__}()"
        params = [f'"{n}": {_num(v)}' for n, v in values.items() if kinds[n] == "param"]
        fields = ", ".join(f"{n[8:]}={_num(v)}" for n, v in values.items()
                           if kinds[n] == "vehicle")
        if fields:
            params.append(f'"vehicle": sc.VehicleParams({fields})')
        params = f", params={{{', '.join(params)}}}" if params else ""
        return (f"loop = sc.closed_loop({ctrl})\n"
                f'resp = sc.simulate(loop, {scen}, engine="casadi"{params}{options})')
    ctrl = f'"{controller}"' if isinstance(controller, str) else \
        getattr(controller, "__name__", "controller")
    extra = f", settings={settings!r}" if settings else ""
    point = ", ".join(f'"{n}": {_num(v)}' for n, v in values.items())
    return (f"space = sc.DesignSpace({ctrl}, {scen}{extra})\n"
            f"pt = space.point({{{point}}})\n"
            f'resp = sc.simulate(pt.loop, pt.scenario, engine="casadi", params=pt.params'
            f"{options})")


def _scenario_flags(scenario) -> tuple[list, str]:
    """The scenario flags, and a note when they do not give ``scenario`` exactly."""
    if isinstance(scenario, str):
        return ["--scenario", scenario], ""
    ref = scenario.reference
    flags = ["--scenario", scenario.name, "--reference-shape", ref.shape, "--reference-time",
             _num(ref.time), "--pitch", ref.pitch, "--duration", _num(scenario.duration)]
    same = scenario.name in SCENARIOS and scenario == make_scenario(
        scenario.name, shape=ref.shape, time=ref.time, pitch=ref.pitch, duration=scenario.duration)
    return flags, "" if same else "  # your scenario differs: no flags for the rest"


def command_line(controller, scenario, space, values: dict, settings: dict) -> str:
    """The ``supercav-ctrl`` command that runs ``values`` of ``space`` on the casadi engine."""
    ctrl = controller if isinstance(controller, str) else "FILE.py:FACTORY"
    flags, note = _scenario_flags(scenario)
    words = ["--controller", ctrl, *flags, *(f"--set {k}={_word(v)}" for k, v in settings.items())]
    if ctrl in CONTROLLERS and all(_is_setting(space, n) for n in values):
        words = ["simulate", *words, "--engine", "casadi",
                 *(f"--set {n}={_num(v)}" for n, v in values.items())]
    else:
        words = ["sweep", *words, *(f"--grid {n}={_num(v)}" for n, v in values.items()),
                 "--out", "explored"]
    return "supercav-ctrl " + " ".join(words) + note
