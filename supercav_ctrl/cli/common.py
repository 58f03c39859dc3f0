"""What several subcommands share: the controller, its settings and the scenario options,
the batch options of the studies (``sweep``, ``robust``), ``--out``, argument types."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from ..controllers.registry import CONTROLLERS
from ..loop.reference import PITCH_MODES, REFERENCE_SHAPES
from ..loop.scenarios import SCENARIOS, make_scenario
from ..model.errors import InputError, allowed, check_number
from .main import UsageError

__all__ = ["add_controller_option", "add_engine_option", "add_settings_option",
           "add_scenario_options", "add_batch_options", "add_jobs_option", "add_out_option",
           "scenario_from", "parse_setting", "number_settings", "settings_from",
           "controller_from", "batch_from", "integer", "number", "checked",
           "prepare_out", "check_scheduler",
           "add_hardware_options", "hardware_from", "study_settings", "loop_from",
           "add_study_options", "study_from",
           "MAX_DURATION", "MAX_SAMPLE_TIME"]

#: Longest scenario the command line simulates [s] (a 10-s run records 10,001 samples).
MAX_DURATION = 600.0
#: Longest sample time of a digital controller on the command line [s].
MAX_SAMPLE_TIME = 0.1


def number(lo: float | None = None, hi: float | None = None, *, open_lo: bool = False,
           what: str = "", kind: type = float):
    """An argparse type: a finite float in [lo, hi] (``open_lo``: > lo); ``kind=int``: an
    integer.  The message of a value outside states the range."""
    def parse(text):
        try:
            v = kind(text)
        except ValueError:
            noun = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {noun}") from None
        try:
            return check_number(text, v, lo, hi, integer=kind is int, open_low=open_lo)
        except InputError:
            shown = f"{v:,}" if kind is int else text
            rng = allowed(lo, hi, integer=kind is int, open_low=open_lo)
            raise argparse.ArgumentTypeError(f"{shown} is invalid: must be {rng}{what}") from None
    return parse


def integer(lo: int | None = None, hi: int | None = None, what: str = ""):
    """An argparse type: an integer in [lo, hi] (:func:`number` of ``kind=int``)."""
    return number(lo, hi, what=what, kind=int)


def checked(flag: str, check, *args, errors=InputError, **kwargs):
    """``check(*args, **kwargs)``; an ``errors`` exception it raises is the one-line usage
    error ``FLAG: message``."""
    try:
        return check(*args, **kwargs)
    except errors as exc:
        raise UsageError(f"{flag}: {exc}") from None


def add_out_option(p: argparse.ArgumentParser) -> None:
    """``--out DIR``, required: where a command writes its files."""
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")


def add_jobs_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--jobs J``: ``what`` runs at once (threads, processes, ...), all cores by default."""
    p.add_argument("--jobs", type=integer(1, 256), default=None, metavar="J",
                   help=f"{what} (default: all cores)")


def add_batch_options(p: argparse.ArgumentParser, *, points: str, table: str) -> None:
    """Where a study run by the batch driver runs (``--jobs``, ``--executor``,
    ``--parallel``, ``--scheduler``), ``--resume`` (the ``points`` already in ``table``),
    ``--jit``, the numerics (``--rtol``, ``--atol``, ``--integrator``: how the study's runs
    are integrated) and ``--out``: the options of ``sweep`` and ``robust``."""
    from ..runs.backends import BACKENDS, INTEGRATORS
    from ..runs.batch import EXECUTORS, PARALLEL_MODES, PROCESS_POINTS
    from ..runs.points import JIT_POINTS

    g = p.add_argument_group("batch")
    add_jobs_option(g, "threads, processes or local Dask workers")
    g.add_argument("--executor", default="local", choices=EXECUTORS,
                   help="run on this machine, or on a Dask cluster")
    g.add_argument("--parallel", default="auto", choices=PARALLEL_MODES,
                   help="how --executor local uses the cores (auto: worker processes from "
                   f"{PROCESS_POINTS} points where the platform forks, else threads)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (tcp://host:port); default with "
                   "--executor dask: a local cluster on 127.0.0.1")
    g.add_argument("--resume", action="store_true",
                   help=f"continue the study in DIR, skipping the {points} already in {table}")
    g.add_argument("--jit", default=None, action=argparse.BooleanOptionalAction,
                   help=f"compile the simulator to C (default: if a C compiler is found and "
                   f"there are >= {JIT_POINTS} {points} to run)")
    d = BACKENDS["casadi"].defaults
    g = p.add_argument_group("numerics")
    g.add_argument("--rtol", type=number(1e-14, 1e-2), default=None, metavar="R",
                   help=f"relative tolerance of the engine's integrator [-] (default "
                   f"{d['rtol']:.0e})".replace("e-0", "e-"))
    g.add_argument("--atol", type=number(1e-14, 1e-2), default=None, metavar="A",
                   help=f"absolute tolerance [m, m/s, rad, rad/s: each state's own unit] "
                   f"(default {d['atol']:.0e}: every metric within 1e-4 of a tight solution, "
                   f"docs/engine.md)".replace("e-0", "e-"))
    g.add_argument("--integrator", default=None,
                   choices=[k for k, engines in INTEGRATORS.items() if "casadi" in engines],
                   help="what integrates a continuous loop: ndf, the engine's own "
                   "variable-order BDF in C (default where a C compiler exists), casadi's "
                   "cvodes (default without one), or hold (sample-and-hold)")
    add_out_option(p)


def batch_from(args) -> dict:
    """The batch options as keyword arguments of :func:`~supercav_ctrl.sweep` and
    :func:`~supercav_ctrl.robust` (the command line recorded in the metadata; the
    ``--rtol`` / ``--atol`` / ``--integrator`` given as engine options), after the
    checks that fail before any work: Dask installed, the scheduler answering, ``--out``
    writable."""
    if args.executor == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UsageError('--executor dask needs Dask: python3 -m pip install '
                             '"supercav_ctrl[dask]"') from None
        if args.scheduler:
            check_scheduler(args.scheduler)
    prepare_out(args.out)
    return dict(out=args.out, jobs=args.jobs, executor=args.executor, parallel=args.parallel,
                scheduler=args.scheduler, resume=args.resume, jit=args.jit,
                progress=not args.quiet, metadata={"command_line": args.command_line},
                **{k: v for k in ("rtol", "atol", "integrator")
                   if (v := getattr(args, k)) is not None})


def prepare_out(path, flag: str = "--out") -> Path:
    """The output directory, created (with its parents) and checked writable -- before any
    work; a path that is a file, or where no directory can be made or written, is a one-line
    error naming the flag."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-check-"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag} {path}: cannot create or write the directory "
                         f"({exc.strerror or exc})") from None
    return path


def check_scheduler(address: str, timeout: float = 3.0) -> None:
    """A Dask scheduler address that answers (a one-line error before any work if not)."""
    import socket
    from urllib.parse import urlparse

    url = urlparse(address if "://" in address else f"tcp://{address}")
    if not url.hostname or not url.port:
        raise UsageError(f"--scheduler {address!r}: give tcp://HOST:PORT")
    try:
        with socket.create_connection((url.hostname, url.port), timeout=timeout):
            pass
    except OSError as exc:
        raise UsageError(f"--scheduler {address}: no Dask scheduler answers there "
                         f"({exc.strerror or exc})") from None


def add_controller_option(p: argparse.ArgumentParser, default: str = "afosmc") -> None:
    p.add_argument("--controller", default=default, metavar="NAME|FILE.py:FACTORY",
                   help="a built-in controller (" + ", ".join(CONTROLLERS) + "), or a "
                   "python-control controller from your code: FILE.py:FACTORY or "
                   "module:FACTORY, a callable returning the system (inputs among the loop "
                   "signals, outputs including delta_e, delta_c [rad])")


def add_engine_option(p: argparse.ArgumentParser) -> None:
    """``--engine``: what simulates a run (:data:`~supercav_ctrl.runs.simulation.ENGINES`)."""
    from ..runs.simulation import ENGINES

    p.add_argument("--engine", choices=ENGINES, default="python-control",
                   help="python-control's input_output_response (the reference), the loop "
                   "compiled into one python-control system, or the casadi engine")


def add_settings_option(p: argparse.ArgumentParser) -> None:
    """``--set NAME=VALUE``, repeatable: a built-in controller's settings
    (:func:`settings_from`)."""
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="fixed",
                   help="a built-in controller setting, for every run (e.g. switching=tanh, "
                   "lambda1=20, delta_max=0.5, sample_time=0.001); repeat for more")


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
                   help="raw step (the paper's) or a reference shaped over --reference-time")
    g.add_argument("--reference-time", type=number(0.0, MAX_DURATION, open_lo=True), default=1.0,
                   metavar="S", help="duration of a shaped reference [s]")
    g.add_argument("--pitch", choices=PITCH_MODES, default="level",
                   help="pitch reference: level (the paper's theta_d = 0) or along the flight "
                   "path")
    g.add_argument("--duration", type=number(0.0, MAX_DURATION, open_lo=True), default=10.0,
                   metavar="S", help="simulated time [s]")
    g.add_argument("--seed", type=integer(0), default=0,
                   help="seed of the payload changes (mass_change), and of tune's and robust's "
                   "random draws")
    g.add_argument("--disturbance", type=number(), default=200.0, metavar="N",
                   help="disturbance force from t = 3 s of the disturbance scenario [N]")


def scenario_from(args, vehicle=None, *, name: str | None = None):
    """The :class:`~supercav_ctrl.scenarios.Scenario` of the scenario flags (``name``: that
    scenario instead of ``--scenario``, with the same flags)."""
    return checked("scenario", make_scenario, name or args.scenario, seed=args.seed,
                   disturbance_size=args.disturbance, vehicle=vehicle,
                   shape=args.reference_shape, time=args.reference_time, pitch=args.pitch,
                   duration=args.duration, errors=ValueError)


#: The words a ``NAME=VALUE`` setting reads as a value (any case), and the value each is.
_WORDS = {"true": True, "false": False, "none": None}


def parse_setting(text: str, flag: str = "--set") -> tuple[str, object]:
    """``NAME=VALUE`` of ``flag``: a number, true/false, none, or a word."""
    name, _, value = (t.strip() for t in text.partition("="))
    if not name or not value:
        raise UsageError(f"{flag} {text!r} must be NAME=VALUE")
    if value.lower() in _WORDS:
        return name, _WORDS[value.lower()]
    try:
        return name, float(value)
    except ValueError:
        return name, value


def number_settings(texts, flag: str) -> dict:
    """The ``NAME=NUMBER`` of a repeatable ``flag``, as a dict (a value that is not a number
    is a one-line error naming the flag)."""
    out = {}
    for text in texts:
        name, value = parse_setting(text, flag)
        if not isinstance(value, float):
            raise UsageError(f"{flag} {text!r} is invalid: {value!r} must be a number")
        out[name] = value
    return out


def settings_from(args) -> dict:
    return dict(parse_setting(s) for s in getattr(args, "fixed", []) or [])


def add_hardware_options(p: argparse.ArgumentParser) -> None:
    """``--actuator-bandwidth``, ``--actuator-damping``, ``--actuator-rate``,
    ``--actuator-delay``, ``--pade-order``: the servos and the delay between the controller
    and the vehicle (:class:`~supercav_ctrl.loop.hardware.Hardware`, its ranges)."""
    from ..loop.hardware import RANGES

    def kind(field):
        lo, hi, unit, closed = RANGES[field]
        return number(lo, hi, open_lo=not closed, what=f" {unit}")

    g = p.add_argument_group("actuators (default: ideal, the commands clipped at the limits)")
    g.add_argument("--actuator-bandwidth", type=kind("bandwidth"), default=None, metavar="HZ",
                   help="servo natural frequency of both surfaces [Hz] (a second-order servo; "
                   "default: none)")
    g.add_argument("--actuator-damping", type=kind("damping"), default=0.7, metavar="ZETA",
                   help="servo damping ratio [-]")
    g.add_argument("--actuator-rate", type=kind("rate"), default=None, metavar="RAD/S",
                   help="servo rate limit [rad/s] (needs --actuator-bandwidth; default: none)")
    g.add_argument("--actuator-delay", type=kind("delay"), default=0.0, metavar="S",
                   help="transport delay of both commands [s]: Padé in a continuous loop, a "
                   "whole number of samples of a digital controller")
    g.add_argument("--pade-order", type=integer(*RANGES["pade_order"][:2]), default=5,
                   metavar="N", help="order of the delay's Padé approximation [-]")
    g.add_argument("--sensor-noise", action="append", default=[], metavar="SIGNAL=SD",
                   help="white Gaussian noise of standard deviation SD on a sensed signal "
                   "(z [m], w [m/s], theta [rad], q [rad/s]) of a digital controller, a new "
                   "number each sample; repeat for several signals")
    g.add_argument("--noise-seed", type=integer(0, 2 ** 32 - 1), default=0, metavar="N",
                   help="seed of the sensor noise (the same seed, the same numbers on every "
                   "engine)")


def hardware_from(args, sample_time: float | None = None):
    """The :class:`~supercav_ctrl.loop.hardware.Hardware` of the actuator flags (None when
    ideal); a rate without a bandwidth, or a delay that is not a whole number of samples of
    ``sample_time``, is a one-line error naming the flag."""
    from ..loop.hardware import Hardware, delay_block

    if args.actuator_rate is not None and args.actuator_bandwidth is None:
        raise UsageError("--actuator-rate needs --actuator-bandwidth: a rate limit is a servo's")
    noise = number_settings(args.sensor_noise, "--sensor-noise")
    hw = checked("--sensor-noise", Hardware, bandwidth=args.actuator_bandwidth,
                 damping=args.actuator_damping, rate=args.actuator_rate,
                 delay=args.actuator_delay, pade_order=args.pade_order, noise=noise,
                 seed=args.noise_seed)
    if sample_time is not None and hw.delay:
        checked("--actuator-delay", delay_block, hw, sample_time, errors=ValueError)
    return None if hw.ideal else hw


def study_settings(args) -> dict:
    """The ``--set`` settings of a study (``sweep``, ``robust``, ``tune``), with the
    actuator flags' :func:`hardware_from` (at the settings' ``sample_time``) as
    ``hardware`` unless ideal."""
    fixed = settings_from(args)
    if (hw := hardware_from(args, fixed.get("sample_time"))) is not None:
        fixed["hardware"] = hw
    return fixed


def add_study_options(p: argparse.ArgumentParser) -> None:
    """``--controller``, the scenario flags and the actuator flags: what a study (``sweep``,
    ``robust``, ``tune``) flies."""
    add_controller_option(p)
    add_scenario_options(p)
    add_hardware_options(p)


def study_from(args) -> tuple:
    """``(controller, settings, scenario)`` of a study's flags: :func:`controller_from`,
    :func:`study_settings` and :func:`scenario_from`, checked in this order."""
    return controller_from(args), study_settings(args), scenario_from(args)


def loop_from(args, settings: dict, delta_max=None):
    """The closed loop of ``--controller`` with ``settings`` (its ``sample_time`` popped),
    behind the actuator flags' :func:`hardware_from` (``simulate``, ``margins``):
    ``(loop, the controller's name, the sample time)``."""
    from ..controllers.registry import resolve_controller
    from ..loop.assembly import closed_loop

    sample_time = settings.pop("sample_time", None)
    hardware = hardware_from(args, sample_time)
    ctrl, spec, _ = resolve_controller(controller_from(args), sample_time=sample_time,
                                       settings=settings)
    loop = closed_loop(ctrl, delta_max=delta_max, hardware=hardware)
    return loop, spec.name if spec is not None else ctrl.name, sample_time
