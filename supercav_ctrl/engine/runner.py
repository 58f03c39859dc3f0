"""Compiled runs of many parameter points at once: what sweeps, tuning and robust studies call.

:meth:`Simulator.runner <supercav_ctrl.engine.simulator.Simulator.runner>`
builds a :class:`Runner` from a compiled simulator: one casadi function of
the initial state, the parameter vector and the scenario's numbers, mapped
over ``n`` points (and threads).  A :class:`Runner` pickles (its casadi
function travels serialized and compressed, a compiled-to-C binary embedded)
so processes and Dask workers run it without compiling again.

* :class:`Runner` -- ``n`` points through one compiled function;
* :class:`BufferedCall` -- a casadi function evaluated on numpy memory
  (no element-wise conversion);
* :func:`jit_options` -- the casadi options that compile a function to C
  (:data:`_JIT_INTEGRATOR_FLAGS`: cvodes' functions), :data:`JIT_KEY` what of them
  keys the disk cache;
* :func:`_scenario_inputs` -- a scenario's numbers in the compiled order.
"""

from __future__ import annotations

import numpy as np

from ..loop.reference import REFERENCE_SIGNALS, reference_signals
from ..loop.scenarios import ENVIRONMENT_SIGNALS, Scenario
from ..model.ops import NUMPY
from .cache import compile_directory, compress, decompress

__all__ = ["Runner", "BufferedCall"]

#: Compiler flags of the functions compiled to C (``jit_options "flags"``).
_JIT_FLAGS = ("-O2",)

#: The same for cvodes' right-hand side and Jacobian (about 9,900 straight-line operations,
#: 80 % of the generated C, almost all of it the Jacobian): gcc's -Og compiles them in
#: 1.1 s instead of 2.2 s at -O1 (3.0-3.7 s at -O2), and the AFOSMC run is as fast
#: (measured side by side, 40 alternating repeats: 11.37 / 11.03 ms against 11.39 / 11.25
#: ms at -O1, results bit-identical); -O0 compiles in 0.6 s but runs 5-9 % slower.  The
#: run's output map, a fifth of its time, stays at -O2 (-Og and -O1 neither faster to
#: build nor to run; at -O0 the run is 36 % slower).
_JIT_INTEGRATOR_FLAGS = ("-Og",)


def jit_options(flags=_JIT_FLAGS) -> dict:
    """casadi options that compile a function to C with the system compiler, in the user's
    private directory (:func:`~supercav_ctrl.engine.cache.compile_directory`); the binary
    travels with a serialized function (worker processes and Dask do not compile again)."""
    return {"jit": True, "compiler": "shell",
            "jit_options": {"flags": list(flags), "directory": compile_directory()},
            "jit_serialize": "embed"}


#: What of the compilation keys the disk cache (:func:`jit_options` without the directory,
#: which differs between users and machines).
JIT_KEY = (("compiler", "shell"), ("jit_serialize", "embed"), ("flags", _JIT_FLAGS),
           ("integrator_flags", _JIT_INTEGRATOR_FLAGS))


def _jitted(fn):
    """The same SX function compiled to C."""
    import casadi as ca

    sx_in = fn.sx_in()
    return ca.Function(fn.name(), sx_in, fn.call(sx_in), fn.name_in(), fn.name_out(),
                       jit_options())


def local_times(times, t0: float) -> np.ndarray:
    """``times`` from ``t0`` (a segment's own time), rounded to 1e-12 s so that segments
    with the same grid get the same integrator."""
    return np.round(np.asarray(times, dtype=float) - t0, 12)


def _exogenous(exogenous, ref, env) -> list:
    """The exogenous vector r in the compiled order (``exogenous``: a
    :class:`~supercav_ctrl.engine.compiler.CompiledSystem`'s), from the reference and
    environment signals."""
    return [v for _path, kind, _labels in exogenous for v in (ref if kind == "reference" else env)]


def _scenario_inputs(spec, scenario: Scenario) -> list[np.ndarray]:
    if spec[0] == "segments":
        ref = scenario.reference
        cols = [[ref.depth, ref.time, *scenario.environment_signals(t, NUMPY)] for t in spec[1]]
        return [np.array(cols, dtype=float).T]
    _, ts, V, exogenous = spec
    ref = np.broadcast_to(np.array(reference_signals(ts, scenario.reference, V, NUMPY),
                                   dtype=float), (len(REFERENCE_SIGNALS), ts.size))
    env = np.broadcast_to(np.array(scenario.environment_signals(ts, NUMPY), dtype=float),
                          (len(ENVIRONMENT_SIGNALS), ts.size))
    return [np.vstack([ts[None, :], *_exogenous(exogenous, ref, env)])]


class Runner:
    """Compiled runs of many parameter points at once; picklable (for processes and Dask).

    :meth:`run` evaluates ``n`` points of ``fn``, mapped over ``threads``
    threads by casadi (``Function.map``).  The casadi functions travel as their
    serialized form.
    :class:`~supercav_ctrl.engine.ndf.NDFRunner` is the same interface over
    the engine's own integrator.
    """

    def __init__(self, fn, rows, states, input_spec, time, blob=None):
        self.fn = fn
        self._blob = blob  # compressed serialization, if known (a loaded binary cannot be
        # serialized again by casadi)
        self.rows = tuple(rows)
        self.states = bool(states)
        self.input_spec = input_spec
        self.time = time
        self._maps = {}

    def __getstate__(self):  # the function travels as its compressed serialization
        state = {k: v for k, v in self.__dict__.items() if k not in ("fn", "_maps")}
        state["_blob"] = self._blob if self._blob is not None else compress(self.fn)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.fn = decompress(self._blob)
        self._maps = {}

    def inputs(self, scenario: Scenario) -> list[np.ndarray]:
        """The scenario inputs of one point (see :meth:`.Simulator.inputs`)."""
        return _scenario_inputs(self.input_spec, scenario)

    def _mapped(self, n: int, threads: int) -> BufferedCall:
        if (n, threads) not in self._maps:
            fn = self.fn if n == 1 else (self.fn.map(n, "thread", threads) if threads > 1
                                         else self.fn.map(n))
            self._maps[n, threads] = BufferedCall(fn)
        return self._maps[n, threads]

    def run(self, x0s, ps, inputs, threads: int = 1):
        """Outputs of ``n`` points: ``Y`` (n x rows x time), and ``X`` (n x nx x time) first
        if the runner returns states.

        ``x0s`` (n x nx), ``ps`` (n x np); ``inputs[i]`` is the list of
        :meth:`inputs` of point i.  Raises ``RuntimeError`` if the
        solver fails on any point.
        """
        x0s = np.asarray(x0s, dtype=float)
        ps = np.asarray(ps, dtype=float)
        n = x0s.shape[0]
        call = self._mapped(n, max(1, min(int(threads), n)))
        extra = [np.hstack([inp[k] for inp in inputs]) for k in range(len(inputs[0]))]
        res = call(x0s.T, ps.T, *extra)
        return self._split(res, n)

    def _split(self, res, n):
        """(rows x n*time) matrices -> arrays (n x rows x time), views of them: a point's
        columns are contiguous in casadi's column-major result, so no copy is needed."""
        return [r.T.reshape(n, r.shape[1] // n, r.shape[0]).transpose(0, 2, 1) for r in res]


class BufferedCall:
    """Evaluate a casadi Function on numpy arrays without element-wise conversion.

    casadi converts numpy arrays to and from its matrices at about 100 ns per
    element, which for a 72-state trajectory on a 10,001-point grid costs more
    than the simulation; ``Function.buffer()`` reads and writes numpy memory
    directly.  Outputs must be dense (``ca.densify``).  One instance per thread.
    """

    def __init__(self, fn):
        self.fn = fn
        self.buf, self.ev = fn.buffer()
        self.shape_in = [(fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
        self.shape_out = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]

    def __call__(self, *args):
        keep = []
        for i, (a, (r, c)) in enumerate(zip(args, self.shape_in, strict=True)):
            a = np.asarray(a, dtype=float)
            if a.size != r * c:
                raise ValueError(f"{self.fn.name()}: input {i} has {a.size} elements, "
                                 f"expected {r} x {c}")
            a = np.ascontiguousarray(a.reshape(r, c, order="F").T)  # casadi: column-major
            keep.append(a)
            self.buf.set_arg(i, memoryview(a))
        outs = []
        for j, (r, c) in enumerate(self.shape_out):
            o = np.empty((c, r))
            outs.append(o)
            self.buf.set_res(j, memoryview(o))
        self.ev()
        # A threaded map reports a failed evaluation through the flag instead of raising.
        if self.buf.ret():
            raise RuntimeError(f"{self.fn.name()}: the evaluation failed (the solver gave up "
                               f"on at least one point)")
        return [o.T for o in outs]
