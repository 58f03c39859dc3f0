"""The exported C controller, compiled and loaded, in the loop against the plant.

:func:`compile_library` compiles an export (with the system's C compiler and
the flags the code is checked with, ``-std=c99 -Wall -Wextra -Werror``) into a
shared library together with a small glue file (the struct layout, a replay
loop); :class:`CController` loads it with ``ctypes``:

>>> lib = CController(exported, compile_library(exported))     # doctest: +SKIP
>>> lib.init(); y = lib.step(u); lib.params[lib.index("lambda1")] = 20.0

Two ways to check it against the Python digital controller, the one
``closed_loop(discretize(ctrl, Ts))`` simulates:

* :func:`replay` -- open loop: the Python loop's recorded controller inputs fed
  to ``NAME_step``; its outputs compared sample by sample (no feedback to
  amplify rounding);
* :func:`simulate_c` -- closed loop: the C controller flies the plant on a
  scenario.  The loop's own blocks are used: the reference and environment
  (the scenario's signals at each sample), the actuator limits, and the plant
  discretized by RK4 at the sample time (``rk4_discretize``, compiled by the
  engine); the result is a ``TimeResponseData`` with the Python loop's output
  labels, so :func:`~supercav_ctrl.metrics.compute_metrics` takes it as it is.

:func:`verify` does both on one scenario and returns the :class:`Agreement`.
:func:`timing_program` writes a C ``main`` that times every step (the
benchmark's).
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import math
import os
import shutil
import subprocess
import time as _time
from pathlib import Path

import control as ct
import numpy as np

from ..engine.compiler import compile_system
from ..loop.assembly import closed_loop
from ..loop.scenarios import Scenario
from ..model.domain import SimulationDiverged
from ..model.ops import SCALAR
from ..model.vehicle import OUTPUTS as PLANT_OUTPUTS
from ..runs.backends import record
from ..runs.metrics import METRIC_KEYS, compute_metrics, signals
from ..runs.simulation import RunResult, run
from .codegen import STRICT_FLAGS, ExportedController

__all__ = ["find_compiler", "compile_library", "CompileError", "CController", "replay",
           "simulate_c", "run_c", "verify", "Agreement", "timing_program", "OPT_FLAGS"]

#: Optimization flags of the harness's builds (contraction stays off under -std=c99).
OPT_FLAGS = ("-O2",)


class CompileError(RuntimeError):
    """The C compiler refused the exported code (the message holds its output)."""


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH (None if none)."""
    cc = os.environ.get("CC")
    if cc and shutil.which(cc):
        return shutil.which(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _glue(e: ExportedController) -> str:
    n, up = e.name, e.name.upper()
    return f"""/* Harness glue for {n}: struct layout and a replay loop (not part of the export). */
#include <stddef.h>
#include "{n}.h"

size_t {n}_harness_sizeof_state(void) {{ return sizeof({n}_state); }}

size_t {n}_harness_offset(int field) {{
    switch (field) {{
    case 0: return offsetof({n}_state, params);
    case 1: return offsetof({n}_state, x);
    case 2: return offsetof({n}_state, t);
    case 3: return offsetof({n}_state, k);
    case 4: return offsetof({n}_state, w);
    default: return (size_t)-1;
    }}
}}

int {n}_harness_run({n}_state *state, long n, const double *in, double *out) {{
    long i;
    int flag;
    for (i = 0; i < n; ++i) {{
        flag = {n}_step(state, in + i * {up}_N_IN, out + i * {up}_N_OUT);
        if (flag) return flag;
    }}
    return 0;
}}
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
    cc = cc or find_compiler()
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

    ``params`` and ``x`` are numpy views of the struct's arrays (writing to
    ``params`` changes the parameters of the next step, as a C caller would).
    """

    def __init__(self, exported: ExportedController, library):
        self.exported = e = exported
        self.lib = ctypes.CDLL(str(library))
        w = e.work

        class Params(ctypes.Structure):
            _fields_ = [("p", ctypes.c_double * max(e.nparams, 1))]

        class State(ctypes.Structure):
            _fields_ = [("params", Params),
                        ("x", ctypes.c_double * max(e.nx, 1)),
                        ("x_next", ctypes.c_double * max(e.nx, 1)),
                        ("t", ctypes.c_double),
                        ("k", ctypes.c_ulonglong),
                        ("arg", ctypes.POINTER(ctypes.c_double) * w["sz_arg"]),
                        ("res", ctypes.POINTER(ctypes.c_double) * w["sz_res"]),
                        ("iw", ctypes.c_longlong * max(w["sz_iw"], 1)),
                        ("w", ctypes.c_double * max(w["sz_w"], 1))]

        n = e.name
        sizeof = getattr(self.lib, f"{n}_harness_sizeof_state")
        sizeof.restype = ctypes.c_size_t
        offset = getattr(self.lib, f"{n}_harness_offset")
        offset.restype, offset.argtypes = ctypes.c_size_t, [ctypes.c_int]
        ours = [State.params.offset, State.x.offset, State.t.offset, State.k.offset,
                State.w.offset]
        theirs = [offset(i) for i in range(5)]
        if sizeof() != ctypes.sizeof(State) or ours != theirs:
            raise RuntimeError(f"{n}: the C struct layout ({sizeof()} bytes, offsets {theirs}) "
                               f"is not the harness's ({ctypes.sizeof(State)}, {ours})")
        self.state = State()
        self._init = getattr(self.lib, f"{n}_init")
        self._init.restype, self._init.argtypes = None, [ctypes.POINTER(State)]
        self._step = getattr(self.lib, f"{n}_step")
        dp = ctypes.POINTER(ctypes.c_double)
        self._step.restype, self._step.argtypes = ctypes.c_int, [ctypes.POINTER(State), dp, dp]
        self._run = getattr(self.lib, f"{n}_harness_run")
        self._run.restype = ctypes.c_int
        self._run.argtypes = [ctypes.POINTER(State), ctypes.c_long, dp, dp]
        self._ref = ctypes.byref(self.state)
        self.params = np.ctypeslib.as_array(self.state.params.p)[:e.nparams]
        self.x = np.ctypeslib.as_array(self.state.x)[:e.nx]
        self._in = np.zeros(max(e.nin, 1))
        self._out = np.zeros(max(e.nout, 1))
        self._in_p = self._in.ctypes.data_as(dp)
        self._out_p = self._out.ctypes.data_as(dp)
        self.init()

    @property
    def k(self) -> int:
        """Samples since :meth:`init`."""
        return int(self.state.k)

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
        """``NAME_step`` on every row of ``U`` (samples x inputs), in C; the outputs."""
        e = self.exported
        U = np.ascontiguousarray(U, dtype=float).reshape(-1, e.nin) if e.nin else \
            np.zeros((len(U), 1))
        Y = np.zeros((U.shape[0], max(e.nout, 1)))
        dp = ctypes.POINTER(ctypes.c_double)
        flag = self._run(self._ref, U.shape[0], U.ctypes.data_as(dp), Y.ctypes.data_as(dp))
        if flag:
            raise RuntimeError(f"{e.name}_step returned {flag}")
        return Y[:, :e.nout]


# ----------------------------------------------------------------------------- signals
def _loop_name(output: str) -> str:
    """The loop's name of a controller output (the deflections are the commands there)."""
    return {"delta_e": "delta_e_cmd", "delta_c": "delta_c_cmd"}.get(output, output)


def controller_inputs(exported: ExportedController, recorded: dict) -> np.ndarray:
    """The controller's inputs (samples x inputs) from a recorded loop run's signals."""
    return np.column_stack([np.asarray(recorded[s], dtype=float) for s in exported.inputs])


def controller_outputs(exported: ExportedController, recorded: dict) -> np.ndarray:
    """The controller's outputs (samples x outputs) as the loop recorded them."""
    return np.column_stack([np.asarray(recorded[_loop_name(s)], dtype=float)
                            for s in exported.outputs])


def replay(ctrl: CController, recorded: dict) -> np.ndarray:
    """Open loop: the recorded controller inputs of a loop run through the C controller
    from its rest state (``init``); its outputs, one row per sample."""
    ctrl.init()
    return ctrl.run(controller_inputs(ctrl.exported, signals(recorded)))


# ----------------------------------------------------------------------------- closed loop
def _plant_functions(loop):
    """The loop's discretized plant compiled, with its parameter vector."""
    plant = loop.syslist[-1]
    compiled = compile_system(plant)
    p = compiled.pack(plant)
    deflections = [plant.input_labels.index(s) for s in ("delta_e", "delta_c")]
    dep = np.asarray(compiled.output.which_depends("r", ["y"], 1, False), dtype=bool).ravel()
    if dep[deflections].any():
        raise ValueError("the plant's outputs depend on the deflections: the harness needs a "
                         "plant without direct feedthrough")
    return plant, compiled, p


def simulate_c(ctrl: CController, scenario: Scenario | None = None, *, loop=None):
    """The C controller in closed loop with the plant on ``scenario``.

    ``loop`` (default ``closed_loop(ctrl.exported.system)``, the Python digital
    loop) supplies the blocks: reference, environment, actuator limits, the RK4
    plant and the domain of validity.  Returns a ``TimeResponseData`` recorded
    at every sample with the loop's output labels, ``numerics``, ``scenario``,
    ``vehicle_params`` and ``variant``; raises ``SimulationDiverged`` as
    :func:`~supercav_ctrl.simulate` does.
    """
    from ..loop.scenarios import step as step_scenario

    e = ctrl.exported
    scenario = scenario if scenario is not None else step_scenario()
    loop = loop if loop is not None else closed_loop(e.system)
    if loop.sample_time is None or not math.isclose(loop.sample_time, e.sample_time,
                                                    rel_tol=1e-12):
        raise ValueError(f"the loop's sample time {loop.sample_time!r} s is not the export's "
                         f"{e.sample_time!r} s")
    T = loop.recording_grid(scenario)
    ref_block, env_block, act = loop.syslist[0], loop.syslist[1], loop.syslist[-2]
    plant, pc, p = _plant_functions(loop)
    u_labels = list(plant.input_labels)
    env_into_plant = [(u_labels.index(s), k) for k, s in enumerate(env_block.output_labels)
                      if s in u_labels]
    i_de, i_dc = (u_labels.index("delta_e"), u_labels.index("delta_c"))
    o_de, o_dc = e.outputs.index("delta_e"), e.outputs.index("delta_c")
    labels = list(loop.output_labels)
    col = {name: i for i, name in enumerate(labels)}
    Y = np.full((len(labels), T.size), np.nan)
    X = np.zeros((plant.nstates, T.size))
    xp = np.zeros(plant.nstates)
    up = np.zeros(len(u_labels))
    signal = {}
    no_state = np.zeros(0)
    in_index = list(e.inputs)
    out_cols = [col[_loop_name(s)] for s in e.outputs]
    t_start = _time.perf_counter()
    ctrl.init()
    reached = T.size
    for k, t in enumerate(T):
        ref = ref_block.signals(float(t), scenario, SCALAR)
        env = env_block.signals(float(t), scenario, SCALAR)
        up[:] = 0.0
        for i, j in env_into_plant:
            up[i] = env[j]
        yp = np.asarray(pc.output(t, xp, up, p)).ravel()
        signal.update(zip(PLANT_OUTPUTS, yp.tolist(), strict=True))
        signal.update(zip(ref_block.output_labels, ref, strict=True))
        signal.update(zip(env_block.output_labels, env, strict=True))
        yc = ctrl.step([signal[s] for s in in_index])
        applied = act.outfcn(t, no_state, np.array([yc[o_de], yc[o_dc]]), act.params)
        signal["delta_e"], signal["delta_c"] = float(applied[0]), float(applied[1])
        for c, v in zip(out_cols, yc, strict=True):
            Y[c, k] = v
        for name in (*PLANT_OUTPUTS, *ref_block.output_labels, *env_block.output_labels,
                     "delta_e", "delta_c"):
            Y[col[name], k] = signal[name]
        X[:, k] = xp
        if k + 1 < T.size:
            up[i_de], up[i_dc] = signal["delta_e"], signal["delta_c"]
            xp = np.asarray(pc.update(t, xp, up, p)).ravel()
            reason = loop.bounds.violation((0.0, *xp[1:4]), 0.0)
            if reason is not None:
                reached = k + 1
                break
    wall = _time.perf_counter() - t_start
    resp = ct.TimeResponseData(T[:reached], Y[:, :reached], X[:, :reached],
                               output_labels=labels, state_labels=list(plant.state_labels),
                               issiso=False, sysname=f"{e.name} (C)")
    numerics = record(loop, scenario)
    numerics.update(solver=f"fixed-step RK4, {loop.substeps} sub-steps per sample (plant "
                           f"compiled by the engine); controller: exported C",
                    rtol=None, atol=None, max_step=None, engine="c", wall_time=wall,
                    library=str(Path(ctrl.lib._name).name))
    resp.numerics = numerics
    resp.scenario = scenario
    resp.vehicle_params = loop.params.get("vehicle", loop.vehicle_params)
    resp.variant = loop.plant.variant
    if reached < T.size:
        raise SimulationDiverged(float(T[reached]), reason, resp)
    bad = loop.bounds.verdict(resp.time, X, scenario.reference.depth, complete=True)
    if bad is not None:
        raise SimulationDiverged(bad[1], bad[2], resp)
    return resp


def run_c(ctrl: CController, scenario: Scenario, *, loop=None) -> RunResult:
    """:func:`simulate_c` with every metric (and the undisturbed twin a disturbance needs),
    as :func:`~supercav_ctrl.runs.simulation.run_loop` gives for the Python loop; never raises
    for a diverged run."""
    name = ctrl.exported.name
    try:
        resp = simulate_c(ctrl, scenario, loop=loop)
    except SimulationDiverged as exc:
        part = signals(exc.response) if exc.response is not None else {}
        return RunResult(f"{name} (C)/{scenario.name}", name, scenario, "diverged",
                         dict.fromkeys(METRIC_KEYS, math.nan),
                         getattr(exc.response, "numerics", {}), part, str(exc), exc.time)
    twin = scenario.undisturbed()
    undisturbed = None
    if twin is not None:
        try:
            undisturbed = simulate_c(ctrl, twin, loop=loop)
        except SimulationDiverged:
            undisturbed = None
    return RunResult(f"{name} (C)/{scenario.name}", name, scenario, "ok",
                     compute_metrics(resp, undisturbed=undisturbed), resp.numerics,
                     signals(resp), "", float(resp.time[-1]))


# ----------------------------------------------------------------------------- agreement
def _relative(a: float, b: float) -> float:
    if (math.isnan(a) and math.isnan(b)) or a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


@dataclasses.dataclass
class Agreement:
    """The C controller against the Python digital controller on one scenario.

    ``output_error[name]``: largest |C - Python| over the run's samples (open-loop
    replay of the Python loop's controller inputs), ``output_scale[name]`` the
    largest |Python| there; ``metric_error[key]``: relative difference of the
    closed-loop metrics (0 where both are equal or both NaN).
    """

    controller: str
    scenario: str
    sample_time: float
    samples: int
    output_error: dict
    output_scale: dict
    metric_error: dict
    python: RunResult
    c: RunResult

    @property
    def max_output_error(self) -> float:
        """Largest output error relative to max(1, the output's scale)."""
        return max((err / max(1.0, self.output_scale[k]) for k, err in
                    self.output_error.items()), default=0.0)

    @property
    def max_metric_error(self) -> float:
        return max(self.metric_error.values(), default=0.0)

    def metrics_agree(self, rtol: float = 1e-9, atol: float = 1e-12) -> bool:
        """Every metric within ``rtol`` (relative) or ``atol`` (in its unit) of Python's:
        the absolute floor is for criteria that are rounding noise on both sides (the
        chattering of a loop at rest is 1e-11 rad/s)."""
        if self.c.status != self.python.status:
            return False
        for k in METRIC_KEYS:
            a, b = float(self.c.metrics[k]), float(self.python.metrics[k])
            if (math.isnan(a) and math.isnan(b)) or a == b:
                continue
            if not abs(a - b) <= rtol * max(abs(a), abs(b)) + atol:
                return False
        return True


def verify(ctrl: CController, scenario: Scenario, *, python: RunResult | None = None,
           loop=None) -> Agreement:
    """Replay and closed loop on ``scenario`` against the Python digital loop.

    ``python`` is the Python loop's :class:`RunResult` on the scenario (default:
    ``run_loop(closed_loop(exported.system), scenario)``, python-control's path, with the
    parameter overrides the export was made with).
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
    c = run_c(ctrl, scenario, loop=loop)
    metric_error = {k: _relative(float(c.metrics[k]), float(python.metrics[k]))
                    for k in METRIC_KEYS} if c.status == "ok" else dict.fromkeys(METRIC_KEYS,
                                                                                 math.inf)
    return Agreement(e.name, scenario.name, e.sample_time, int(sig["time"].size), err, scale,
                     metric_error, python, c)


# ----------------------------------------------------------------------------- timing
def timing_program(e: ExportedController, path) -> Path:
    """Write a C ``main`` that runs ``NAME_step`` on recorded inputs and times every step.

    Usage: ``prog INPUTS OUTPUTS TIMES`` -- ``INPUTS`` raw doubles (samples x
    ``NAME_N_IN``), ``OUTPUTS`` receives the outputs, ``TIMES`` the wall time of
    each step [ns] as doubles; it prints the struct sizes and the mean step over
    an untimed second pass.
    """
    n, up = e.name, e.name.upper()
    text = f"""/* Timing of {n}_step on recorded inputs (benchmark; not part of the export). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{n}.h"

static {n}_state state;

static double now_ns(void) {{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}}

int main(int argc, char **argv) {{
    FILE *f;
    long n, i;
    double *in, *out, *dt, t0, t1;
    if (argc != 4) {{ fprintf(stderr, "usage: %s INPUTS OUTPUTS TIMES\\n", argv[0]); return 2; }}
    f = fopen(argv[1], "rb");
    if (!f) return 2;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / (long)(sizeof(double) * {up}_N_IN);
    fseek(f, 0, SEEK_SET);
    in = malloc(sizeof(double) * (size_t)(n * {up}_N_IN + 1));
    out = malloc(sizeof(double) * (size_t)(n * {up}_N_OUT + 1));
    dt = malloc(sizeof(double) * (size_t)(n + 1));
    if (!in || !out || !dt) return 2;
    if (fread(in, sizeof(double), (size_t)(n * {up}_N_IN), f) != (size_t)(n * {up}_N_IN))
        return 2;
    fclose(f);
    {n}_init(&state);
    for (i = 0; i < n; ++i) {{
        t0 = now_ns();
        if ({n}_step(&state, in + i * {up}_N_IN, out + i * {up}_N_OUT)) return 1;
        t1 = now_ns();
        dt[i] = t1 - t0;
    }}
    f = fopen(argv[2], "wb");
    if (!f) return 2;
    fwrite(out, sizeof(double), (size_t)(n * {up}_N_OUT), f);
    fclose(f);
    f = fopen(argv[3], "wb");
    if (!f) return 2;
    fwrite(dt, sizeof(double), (size_t)n, f);
    fclose(f);
    {n}_init(&state);
    t0 = now_ns();
    for (i = 0; i < n; ++i) {n}_step(&state, in + i * {up}_N_IN, out + i * {up}_N_OUT);
    t1 = now_ns();
    t0 = (t1 - t0) / (double)n;
    t1 = now_ns() - now_ns();
    printf("samples %ld\\nsizeof_state %lu\\nsizeof_params %lu\\nmean_untimed_ns %.1f\\n"
           "clock_overhead_ns %.1f\\n", n, (unsigned long)sizeof({n}_state),
           (unsigned long)sizeof({n}_params), t0, -t1);
    free(in); free(out); free(dt);
    return 0;
}}
"""
    path = Path(path)
    path.write_text(text)
    return path
