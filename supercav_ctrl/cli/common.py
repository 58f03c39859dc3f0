"""What several subcommands share: the controller and the scenario options, ``--set``."""

from __future__ import annotations

import argparse

from ..controllers.registry import CONTROLLERS
from ..loop.reference import PITCH_MODES, REFERENCE_SHAPES
from ..loop.scenarios import SCENARIOS, make_scenario
from .main import UsageError

__all__ = ["add_controller_option", "add_scenario_options", "scenario_from", "parse_setting",
           "settings_from", "controller_from", "command_words"]


def add_controller_option(p: argparse.ArgumentParser, default: str = "afosmc") -> None:
    p.add_argument("--controller", default=default, metavar="NAME|FILE.py:FACTORY",
                   help="a built-in controller (" + ", ".join(CONTROLLERS) + "), or a "
                   "python-control controller from your code: FILE.py:FACTORY or "
                   "module:FACTORY, a callable returning the system (inputs among the loop "
                   "signals, outputs including delta_e, delta_c [rad])")


def controller_from(args) -> str:
    """The ``--controller`` value, checked: a built-in name, or ``FILE.py:FACTORY`` /
    ``module:FACTORY`` whose factory loads (so that a bad one fails before any work)."""
    from ..controllers.registry import load_factory

    text = args.controller
    if text in CONTROLLERS:
        return text
    if ":" not in text:
        raise UsageError(f"--controller {text!r} is unknown; valid: "
                         + ", ".join(CONTROLLERS) + ", FILE.py:FACTORY or module:FACTORY")
    load_factory(text)
    return text


def add_scenario_options(p: argparse.ArgumentParser, *, default: str = "step") -> None:
    """The scenario flags of ``simulate``, ``sweep`` and ``tune``."""
    g = p.add_argument_group("scenario")
    g.add_argument("--scenario", choices=SCENARIOS, default=default,
                   help="the paper's experiment: 3 m step, payload changes, or a disturbance "
                   "from t = 3 s (planing on)")
    g.add_argument("--reference-shape", choices=REFERENCE_SHAPES, default="step",
                   help="raw step (the paper's) or a shaped reference")
    g.add_argument("--reference-time", type=float, default=1.0, metavar="S",
                   help="duration of a shaped reference [s]")
    g.add_argument("--pitch", choices=PITCH_MODES, default="level",
                   help="pitch reference: level (the paper's theta_d = 0) or along the flight "
                   "path")
    g.add_argument("--duration", type=float, default=10.0, metavar="S", help="simulated time [s]")
    g.add_argument("--seed", type=int, default=0,
                   help="seed of the payload changes (mass_change) and of random searches")
    g.add_argument("--disturbance", type=float, default=200.0, metavar="N",
                   help="disturbance force from t = 3 s of the disturbance scenario [N]")


def scenario_from(args, params=None):
    """The :class:`~supercav_ctrl.scenarios.Scenario` of the scenario flags."""
    try:
        return make_scenario(args.scenario, seed=args.seed, disturbance_size=args.disturbance,
                             params=params, shape=args.reference_shape,
                             time=args.reference_time, pitch=args.pitch,
                             duration=args.duration)
    except ValueError as exc:
        raise UsageError(f"scenario: {exc}") from None


def parse_setting(text: str) -> tuple[str, object]:
    """``NAME=VALUE``: a number, true/false, none, or a word."""
    if "=" not in text:
        raise UsageError(f"--set {text!r} must be NAME=VALUE")
    name, _, value = (t.strip() for t in text.partition("="))
    if not name or not value:
        raise UsageError(f"--set {text!r} must be NAME=VALUE")
    low = value.lower()
    if low in ("true", "false"):
        return name, low == "true"
    if low == "none":
        return name, None
    try:
        return name, float(value)
    except ValueError:
        return name, value


def settings_from(args) -> dict:
    return dict(parse_setting(s) for s in getattr(args, "fixed", []) or [])


def command_words(args, *names) -> list[str]:
    """``--flag value`` words of the shared options, for the recorded command line."""
    words = []
    for name in names:
        v = getattr(args, name, None)
        if v is None:
            continue
        words += [f"--{name.replace('_', '-')}", str(v)]
    return words
