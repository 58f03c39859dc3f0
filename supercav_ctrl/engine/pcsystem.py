"""The loop compiled into one python-control ``NonlinearIOSystem``: python-control's API, fast.

:func:`compiled_system` turns a closed loop and a scenario into an ordinary
``ct.nlsys`` with the loop's states, outputs and time base, whose update and
output functions are compiled casadi functions of ``(t, x)`` -- the loop's
interconnection as :func:`~supercav_ctrl.engine.compiler.compile_system`
builds it, with the parameter vector and the scenario's signals (reference,
payload, disturbance) folded in.  ``ct.input_output_response`` integrates it
like the interconnection itself and returns the same response;
python-control's cost per right-hand side (every block's outputs evaluated
several times in Python) and per recorded output go.  The system also carries
the exact Jacobian of its right-hand side (``system.state_jacobian(t, x)``),
for the solvers that take one.

``simulate(loop, scenario, engine="python-control-compiled")`` integrates it
with LSODA at rtol = atol = 1e-8 and that Jacobian
(the defaults of :class:`~supercav_ctrl.runs.backends.PythonControlCompiled`: measured
faster than BDF at the interconnection's 1e-6 on every built-in controller,
and closer to the converged solution than the interconnection itself);
``method="BDF", rtol=1e-6, atol=1e-6`` repeats the interconnection's own
solver call.  The interconnection stays the reference the engines are checked
against.
"""

from __future__ import annotations

import functools

import control as ct
import numpy as np

from ..loop.scenarios import Scenario
from ..model.ops import casadi_ops
from .compiler import compile_system
from .runner import BufferedCall, jit_options

__all__ = ["compiled_system"]


class _Evaluator(BufferedCall):
    """``fn(t, x)`` of a casadi Function on numpy memory (no element-wise conversion): a
    :class:`~supercav_ctrl.engine.runner.BufferedCall` with the one fast call a solver makes
    at every step (the arguments' shapes known, nothing checked)."""

    def __init__(self, fn):
        super().__init__(fn)
        self.t = np.zeros(1)
        # a matrix result is column-major in casadi: filled as its transpose, returned
        # transposed (a vector's .T is a view of the same data)
        rows, cols = self.shape_out[0]
        self.shape = (rows,) if cols == 1 else (cols, rows)

    def __call__(self, t, x):
        self.t[0] = t
        x = np.ascontiguousarray(x, dtype=float)
        out = np.empty(self.shape)
        self.buf.set_arg(0, memoryview(self.t))
        self.buf.set_arg(1, memoryview(x))
        self.buf.set_res(0, memoryview(out))
        self.ev()
        return out.T


def scenario_signals(compiled, loop, scenario: Scenario, t):
    """The exogenous inputs of ``compiled`` (reference and environment, in its order) on
    ``scenario`` as a casadi expression of the time ``t``: the loop's source blocks' own."""
    import casadi as ca

    blocks = {blk.name: blk for blk in loop.syslist}
    ops = casadi_ops()
    return ca.vertcat(*[v for path, _kind, _labels in compiled.exogenous
                        for v in blocks[path].signals(t, scenario, ops)])


def compiled_system(loop, scenario: Scenario, params: dict | None = None, *,
                    jit: bool = False, name: str | None = None) -> ct.NonlinearIOSystem:
    """``loop`` on ``scenario`` as one ``NonlinearIOSystem`` with compiled functions.

    Parameters
    ----------
    loop : ClosedLoop
    scenario : Scenario
        Its reference, payload schedule and disturbance are folded into the
        system (it has no inputs, as the loop).
    params : dict, optional
        python-control parameter overrides, folded in as well (build another
        system for other values).
    jit : bool
        Compile the functions to C (needs a C compiler; a few seconds once).

    Returns
    -------
    control.NonlinearIOSystem
        The loop's states, outputs and ``dt``; no inputs.  Its ``params`` hold
        the ``scenario`` it was built for; ``state_jacobian(t, x)`` is the
        exact Jacobian of its right-hand side (a dense ``nx x nx`` array, for
        ``solve_ivp(..., jac=...)``).

    Examples
    --------
    >>> import control as ct
    >>> import supercav_ctrl as sc
    >>> loop = sc.closed_loop(sc.stwsmc())
    >>> scen = sc.scenarios.step(duration=1.0)
    >>> fast = sc.engine.compiled_system(loop, scen)
    >>> resp = ct.input_output_response(fast, scen.timepts, 0, 0, solve_ivp_method="LSODA",
    ...     solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-8, "jac": fast.state_jacobian})
    >>> resp.output_labels == loop.output_labels
    True
    """
    import casadi as ca

    prm = {k: v for k, v in (params or {}).items() if k != "scenario"}
    compiled = compile_system(loop, prm)
    p = ca.DM(compiled.pack(loop, prm))
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", compiled.nx)
    r = scenario_signals(compiled, loop, scenario, t)
    opts = jit_options() if jit else {}
    xdot = compiled.update(t, x, r, p)
    f = _Evaluator(ca.Function("loop_update", [t, x], [xdot], opts))
    # built on its first call: only a solver that asks for the Jacobian needs it (compiled
    # to C it is most of the system's compile time: AFOSMC 4.4 s of 4.8 s)
    jac = functools.cache(lambda: _Evaluator(ca.Function(
        "loop_jacobian", [t, x], [ca.densify(ca.jacobian(xdot, x))], opts)))
    y = _Evaluator(ca.Function("loop_output", [t, x], [compiled.output(t, x, r, p)], opts))
    sys = ct.nlsys(lambda t, x, u, _p: f(t, x), lambda t, x, u, _p: y(t, x),
                   states=list(loop.state_labels), outputs=list(loop.output_labels), inputs=0,
                   dt=loop.dt, name=name or f"{loop.name}_compiled",
                   params={"scenario": scenario})
    sys.compiled = compiled
    sys.state_jacobian = lambda t, x: jac()(t, x)
    return sys
