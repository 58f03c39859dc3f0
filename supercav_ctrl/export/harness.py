"""The exported C controller, compiled and loaded, in the loop against the plant.

:func:`compile_library` compiles an export (with the system's C compiler,
:func:`~supercav_ctrl.engine.cache.c_compiler`, and the flags the code is checked with,
``-std=c99 -Wall -Wextra -Werror``) into a shared library together with a small glue
file (the size and offsets of the state struct); :class:`CController` loads it with
``ctypes``:

>>> lib = CController(exported, compile_library(exported))     # doctest: +SKIP
>>> lib.init(); y = lib.step(u); lib.params[lib.index("lambda1")] = 20.0

Two ways to check it against the Python digital controller, the one
``closed_loop(discretize(ctrl, Ts))`` simulates:

* :func:`replay` -- open loop: the Python loop's recorded controller inputs fed
  to ``NAME_step``; its outputs compared sample by sample (no feedback to
  amplify rounding);
* closed loop: :func:`c_system` is the C controller as a python-control
  discrete-time system, so ``closed_loop(c_system(ctrl))`` is an ordinary
  sampled-data loop -- the loop's own reference, environment, actuator limits and
  RK4 plant -- and :func:`~supercav_ctrl.runs.simulation.run` flies it with every
  metric, the undisturbed twin and the verdict, as it flies the Python loop.

:func:`verify` does both on one scenario and returns the :class:`Agreement`.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import math
import os
import subprocess
from pathlib import Path

import control as ct
import numpy as np

from ..engine.cache import c_compiler
from ..loop.assembly import closed_loop
from ..loop.scenarios import Scenario
from ..runs.metrics import METRIC_KEYS, signals
from ..runs.simulation import RunResult, run
from .codegen import STRICT_FLAGS, ExportedController

__all__ = ["compile_library", "CompileError", "CController", "replay", "c_system", "verify",
           "Agreement", "OPT_FLAGS"]

#: Optimization flags of the harness's builds (contraction stays off under -std=c99).
OPT_FLAGS = ("-O2",)


class CompileError(RuntimeError):
    """The C compiler refused the exported code (the message holds its output)."""


def _glue(e: ExportedController) -> str:
    n = e.name  # the layout: sizeof the state struct, the offsets of its params, x and k
    return f"""/* Harness glue for {n}: the layout of its state struct (not part of the export). */
#include <stddef.h>
#include "{n}.h"

const size_t {n}_harness_layout[4] = {{
    sizeof({n}_state),
    offsetof({n}_state, params),
    offsetof({n}_state, x),
    offsetof({n}_state, k),
}};
"""


def _run_compiler(cmd: list[str]) -> None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except OSError as exc:
        raise CompileError(f"{cmd[0]}: {exc}") from None
    if proc.returncode != 0 or proc.stderr.strip():
        raise CompileError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n"
                           f"{proc.stderr.strip()}")


def compile_library(e: ExportedController, build_dir=None, *, cc: str | None = None,
                    flags=STRICT_FLAGS + OPT_FLAGS) -> Path:
    """Compile the export and the harness glue into a shared library; its path.

    ``build_dir`` defaults to ``DIR/build`` beside the export.  Any compiler
    output (a warning included) is a :class:`CompileError`.  The library's name
    carries a hash of the sources, so a new export is never confused with a
    library already loaded in the process.
    """
    cc = cc or c_compiler()
    if cc is None:
        raise CompileError("no C compiler found: install gcc or clang, or set CC")
    build = Path(build_dir) if build_dir is not None else e.directory / "build"
    build.mkdir(parents=True, exist_ok=True)
    glue = build / f"{e.name}_harness.c"
    glue.write_text(_glue(e))
    digest = hashlib.sha1(e.source.read_bytes() + e.header.read_bytes()
                          + glue.read_bytes() + " ".join(flags).encode()).hexdigest()[:10]
    lib = build / f"lib{e.name}_{digest}.so"
    if not lib.exists():
        tmp = lib.with_suffix(f".{os.getpid()}.tmp")
        _run_compiler([cc, *flags, "-fPIC", "-shared", "-I", str(e.directory), "-o", str(tmp),
                       str(e.source), str(glue), "-lm"])
        tmp.replace(lib)
    return lib


class CController:
    """The exported controller loaded with ``ctypes``: one state struct, ``init``, ``step``.

    The struct is a buffer of the size C gives it; ``params`` and ``x`` are numpy views
    of its arrays at the offsets C gives them (writing to ``params`` changes the
    parameters of the next step, as a C caller would).
    """

    def __init__(self, exported: ExportedController, library):
        self.exported = e = exported
        self.lib = ctypes.CDLL(str(library))
        size, params, x, k = (ctypes.c_size_t * 4).in_dll(self.lib, f"{e.name}_harness_layout")
        self.state = (ctypes.c_double * (size // 8))()  # 8-byte aligned, as the struct is
        words = np.ctypeslib.as_array(self.state)
        self.params = words[params // 8:][:e.nparams]
        self.x = words[x // 8:][:e.nx]
        self._k = ctypes.c_ulonglong.from_buffer(self.state, k)
        self._ref = ctypes.byref(self.state)
        self._init = getattr(self.lib, f"{e.name}_init")
        self._init.restype, self._init.argtypes = None, [ctypes.c_void_p]
        self._step = getattr(self.lib, f"{e.name}_step")
        dp = ctypes.POINTER(ctypes.c_double)
        self._step.restype, self._step.argtypes = ctypes.c_int, [ctypes.c_void_p, dp, dp]
        self._in = np.zeros(max(e.nin, 1))
        self._out = np.zeros(max(e.nout, 1))
        self._in_p = self._in.ctypes.data_as(dp)
        self._out_p = self._out.ctypes.data_as(dp)
        self.init()

    @property
    def k(self) -> int:
        """Samples since :meth:`init`."""
        return int(self._k.value)

    def init(self) -> None:
        """``NAME_init``: rest state, default parameters."""
        self._init(self._ref)

    def index(self, key: str) -> int:
        """Index of a scalar parameter in :attr:`params` (see ``ExportedController``)."""
        return self.exported.param_index(key)

    def step(self, u) -> np.ndarray:
        """``NAME_step`` with the inputs ``u``; the outputs (a new array)."""
        self._in[:self.exported.nin] = u
        flag = self._step(self._ref, self._in_p, self._out_p)
        if flag:
            raise RuntimeError(f"{self.exported.name}_step returned {flag}")
        return self._out[:self.exported.nout].copy()

    def run(self, U) -> np.ndarray:
        """:meth:`step` on every row of ``U`` (samples x inputs); the outputs, one row each."""
        e = self.exported
        U = np.asarray(U, dtype=float).reshape(len(U), e.nin)
        return np.array([self.step(u) for u in U]).reshape(len(U), e.nout)


# ----------------------------------------------------------------------------- signals
#: The loop's names of a controller's outputs (the deflections are the commands there).
_LOOP_NAMES = {"delta_e": "delta_e_cmd", "delta_c": "delta_c_cmd"}


def controller_inputs(exported: ExportedController, recorded: dict) -> np.ndarray:
    """The controller's inputs (samples x inputs) from a recorded loop run's signals (a
    signal as measured, ``z_measured``, where the loop adds sensor noise to it)."""
    return np.column_stack([np.asarray(recorded.get(f"{s}_measured", recorded[s]), dtype=float)
                            for s in exported.inputs])


def controller_outputs(exported: ExportedController, recorded: dict) -> np.ndarray:
    """The controller's outputs (samples x outputs) as the loop recorded them."""
    return np.column_stack([np.asarray(recorded[_LOOP_NAMES.get(s, s)], dtype=float)
                            for s in exported.outputs])


def replay(ctrl: CController, recorded: dict) -> np.ndarray:
    """Open loop: the recorded controller inputs of a loop run through the C controller
    from its rest state (``init``); its outputs, one row per sample."""
    ctrl.init()
    return ctrl.run(controller_inputs(ctrl.exported, signals(recorded)))


# ----------------------------------------------------------------------------- closed loop
def c_system(ctrl: CController) -> ct.NonlinearIOSystem:
    """The C controller as a python-control discrete-time system, for :func:`closed_loop`.

    Parameters
    ----------
    ctrl : CController
        The loaded export.

    Returns
    -------
    NonlinearIOSystem
        ``dt`` the export's sample time; the inputs, outputs, states, name and ``settings``
        of the exported controller's ``system`` (so that ``closed_loop(c_system(ctrl))``
        has the Python digital loop's signals, state labels and actuator limits); no
        parameters (the C struct's ``ctrl.params`` are).  Its update and output call
        ``NAME_step`` with the struct's ``x`` and ``k`` set from the state and the time
        (``k = t / TS``), so that each is a function of ``(t, x, u)`` alone, as
        python-control asks (it evaluates the outputs several times per sample).  The
        calls share ``ctrl``'s struct: one simulation at a time per ``CController``.

    Examples
    --------
    >>> r = run(closed_loop(c_system(ctrl)), scenarios.step())   # doctest: +SKIP
    """
    e = ctrl.exported

    def step(t, x, u):
        ctrl.x[:] = x
        ctrl._k.value = round(t / e.sample_time)
        return ctrl.step(u)

    def update(t, x, u, params):
        step(t, x, u)
        return ctrl.x.copy()

    system = ct.nlsys(update, lambda t, x, u, params: step(t, x, u), inputs=list(e.inputs),
                      outputs=list(e.outputs), states=list(e.states), dt=e.sample_time,
                      name=e.system.name)
    system.settings = getattr(e.system, "settings", None)
    return system


# ----------------------------------------------------------------------------- agreement
def _relative(a: float, b: float, floor: float = 0.0) -> float:
    """|a - b| relative to max(|a|, |b|) + ``floor``; 0 where both are equal or NaN."""
    if (math.isnan(a) and math.isnan(b)) or a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / (max(abs(a), abs(b)) + floor)


@dataclasses.dataclass
class Agreement:
    """The C controller against the Python digital controller on one scenario.

    ``output_error[name]``: largest |C - Python| over the run's samples (open-loop
    replay of the Python loop's controller inputs), ``output_scale[name]`` the
    largest |Python| there; :meth:`metric_errors`: the relative differences of the
    closed-loop metrics (0 where both are equal or both NaN).
    """

    controller: str
    scenario: str
    sample_time: float
    samples: int
    output_error: dict
    output_scale: dict
    python: RunResult
    c: RunResult

    @property
    def max_output_error(self) -> float:
        """Largest output error relative to max(1, the output's scale)."""
        return max((err / max(1.0, self.output_scale[k]) for k, err in
                    self.output_error.items()), default=0.0)

    @property
    def max_metric_error(self) -> float:
        """Largest plain relative difference of the metrics (:meth:`metric_errors`, no floor)."""
        return max(self.metric_errors(1.0, 0.0).values(), default=0.0)

    def metric_errors(self, rtol: float = 1e-9, atol: float = 1e-12) -> dict:
        """Each metric's |C - Python| relative to max(|C|, |Python|) + ``atol / rtol``: the
        relative difference with the absolute floor ``atol`` (in the metric's unit) for
        criteria that are rounding noise on both sides (the chattering of a loop at rest is
        1e-11 rad/s).  A metric is within ``rtol`` (relative) or ``atol`` of Python's when
        its entry is at most ``rtol``; inf for all if the two runs' statuses differ."""
        if self.c.status != self.python.status:
            return dict.fromkeys(METRIC_KEYS, math.inf)
        return {k: _relative(float(self.c.metrics[k]), float(self.python.metrics[k]),
                             atol / rtol) for k in METRIC_KEYS}

    def metrics_agree(self, rtol: float = 1e-9, atol: float = 1e-12) -> bool:
        """Every metric within ``rtol`` (relative) or ``atol`` (in its unit) of Python's
        (:meth:`metric_errors`)."""
        return max(self.metric_errors(rtol, atol).values()) <= rtol


def verify(ctrl: CController, scenario: Scenario, *, python: RunResult | None = None,
           loop=None) -> Agreement:
    """The C controller against the Python digital loop on ``scenario``: open loop (the
    :func:`replay` of the Python loop's recorded controller inputs) and closed loop
    (:func:`~supercav_ctrl.runs.simulation.run` of both loops, every metric).

    Parameters
    ----------
    ctrl : CController
        The loaded export.
    scenario : Scenario
        The scenario both loops fly.
    python : RunResult, optional
        The Python digital loop's run on ``scenario`` (default: ``run(loop, scenario)``,
        python-control's path, with the parameter overrides the export was made with).
    loop : ClosedLoop, optional
        The Python digital loop (default ``closed_loop(exported.system)``); the C loop,
        ``closed_loop(c_system(ctrl))``, gets its plant, actuator limits, hardware, RK4 sub-steps
        and domain.

    Returns
    -------
    Agreement
        The C run's numerics record the exported code (``numerics["exported_c"]``).

    Raises
    ------
    ValueError
        If the Python digital loop does not complete ``scenario`` (the message says why).
    """
    e = ctrl.exported
    loop = loop if loop is not None else closed_loop(e.system)
    if python is None:
        python = run(loop, scenario, params=e.overrides or None)
    if python.status != "ok":
        raise ValueError(f"the Python digital loop did not complete {scenario.name!r}: "
                         f"{python.message}")
    sig = python.signals
    Yc = replay(ctrl, sig)
    Yp = controller_outputs(e, sig)
    err = {s: float(np.max(np.abs(Yc[:, i] - Yp[:, i]))) for i, s in enumerate(e.outputs)}
    scale = {s: float(np.max(np.abs(Yp[:, i]))) for i, s in enumerate(e.outputs)}
    c_loop = loop.rebuilt(c_system(ctrl))
    c = run(c_loop, scenario, label=f"{e.name} (C)/{scenario.name}")
    c.numerics["exported_c"] = {"step": f"{e.name}_step", "library": Path(ctrl.lib._name).name}
    return Agreement(e.name, scenario.name, e.sample_time, int(sig["time"].size), err, scale,
                     python, c)
