"""Discrete-time versions of continuous python-control systems (one definition each).

A digital controller and a sampled-data loop need their blocks in discrete
time.  :func:`discretize` does it by the kind of block:

=======================  ===================================================
block                    discrete version at sample time ``Ts``
=======================  ===================================================
``StateSpace``           zero-order hold (``ct.sample_system``, exact for
                         inputs held over the sample)
:class:`LawSystem`       forward Euler of its law, ``x+ = x + Ts f(t, x, u)``
other ``nlsys``          forward Euler of its update function
interconnection          the same interconnection of the discretized blocks
static block             the same block, evaluated at the samples
=======================  ===================================================

:func:`rk4_discretize` is the plant's: classical RK4 with the input held over
the sample, in ``substeps`` steps.  Both discretizations of a law system are
law systems again, so the casadi engine compiles a digital loop from the same
equations as python-control steps it.
"""

from __future__ import annotations

import copy
import math

import control as ct
import numpy as np

from .errors import InputError, check_number
from .lawsys import LawSystem

__all__ = ["discretize", "discretization_of", "rk4_discretize", "rk4", "check_sample_time",
           "DISCRETIZATIONS"]

#: What :func:`discretize` does to a block, by :func:`_rule` (the record of a result).
DISCRETIZATIONS = {
    "zoh": "zero-order hold of its matrices (ct.sample_system, method 'zoh')",
    "euler": "forward Euler of its update function, x+ = x + Ts f(t, x, u)",
    "static": "no states: the same outputs, evaluated at the samples",
    "discrete": "already discrete at this sample time: as it is",
}


def check_sample_time(sample_time, name: str = "sample_time") -> float:
    """``sample_time`` as a float > 0, else ``ValueError`` naming it."""
    try:
        Ts = float(sample_time)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {sample_time!r} s is invalid: must be a number > 0") from None
    return check_number(name, Ts, 0, open_low=True, unit="s")


def _is_continuous(sys) -> bool:
    return sys.dt == 0 or sys.dt is None


def _rule(sys) -> str:
    """The key of :data:`DISCRETIZATIONS` for a block that is not an interconnection."""
    if not _is_continuous(sys):
        return "discrete"
    if isinstance(sys, ct.StateSpace):
        return "zoh" if sys.nstates else "static"
    return "euler" if sys.nstates else "static"


def discretization_of(sys) -> list[tuple[str, str]]:
    """``[(block name, key of DISCRETIZATIONS)]``: how :func:`discretize` treats each block of
    ``sys`` (an interconnection block by block, its blocks in order)."""
    if isinstance(sys, ct.InterconnectedSystem) and not isinstance(sys, ct.StateSpace):
        return [row for s in sys.syslist for row in discretization_of(s)]
    return [(sys.name, _rule(sys))]


def discretize(sys, sample_time: float):
    """The discrete-time version of ``sys`` at ``sample_time`` [s] (see the module table).

    Signal names, parameters and the system name are kept.  A system that is
    already discrete at ``sample_time`` is returned as it is; another sample
    time is an error.

    Parameters
    ----------
    sys : control.InputOutputSystem
        A ``StateSpace``, a :class:`LawSystem`, another ``nlsys`` or an
        interconnection of them.
    sample_time : float
        Sample time Ts [s], finite and > 0.

    Returns
    -------
    control.InputOutputSystem
        The same kind of system with ``dt = sample_time``.

    Raises
    ------
    ValueError
        For a sample time that is not finite and > 0, or a system already discrete at
        another one.

    Examples
    --------
    >>> import control as ct
    >>> discretize(ct.ss(-1.0, 1.0, 1.0, 0.0), 0.01).dt
    0.01
    """
    Ts = check_sample_time(sample_time)
    if not _is_continuous(sys):
        if sys.dt is True or not math.isclose(float(sys.dt), Ts, rel_tol=1e-12):
            raise InputError(f"{sys.name} is discrete with dt = {sys.dt!r}, not {Ts!r} s")
        return sys
    if isinstance(sys, ct.InterconnectedSystem) and not isinstance(sys, ct.StateSpace):
        out = copy.copy(sys)  # python-control's own way to copy a system
        out.syslist = [discretize(s, Ts) for s in sys.syslist]
        out.dt = Ts

        def updfcn(t, x, u, params):
            out._update_params(params)
            return out._rhs(t, x, u)

        def outfcn(t, x, u, params):
            out._update_params(params)
            return out._out(t, x, u)

        out.updfcn, out.outfcn = updfcn, outfcn  # (the copy keeps settings, nominal, ...)
        return out
    if isinstance(sys, ct.NonlinearIOSystem) and _rule(sys) == "static":  # any IO block: the
        # same outputs, at the samples (a TransferFunction has no states to ask: refused below)
        out = copy.copy(sys)
        out.dt = Ts
        return out
    if isinstance(sys, ct.StateSpace):
        return ct.sample_system(sys, Ts, method="zoh", name=sys.name)
    if isinstance(sys, LawSystem):  # forward Euler of its law: a law system again
        inner = sys.law

        def law(t, x, u, p, ops):
            rates, out = inner(t, x, u, p, ops)
            return [x[i] + Ts * rates[i] for i in range(len(x))], out

        return _copy_law(sys, law, ("euler", Ts, sys.structure), Ts)
    if isinstance(sys, ct.NonlinearIOSystem):  # forward Euler of its update function
        f, g = sys.updfcn, sys.outfcn

        def euler(t, x, u, params):
            return x + Ts * np.asarray(f(t, x, u, params))

        return ct.nlsys(euler, g, inputs=sys.input_labels,
                        outputs=sys.output_labels, states=sys.state_labels or None,
                        params=sys.params, dt=Ts, name=sys.name)
    raise TypeError(f"cannot discretize {type(sys).__name__} {getattr(sys, 'name', '')!r}")


def _copy_law(sys: LawSystem, law, structure, Ts, guard=None) -> LawSystem:
    """``sys`` with the discrete-time ``law`` at ``Ts``; its outputs stay the continuous
    law's at the sample instant, so python-control asks for them without the update."""
    inner = sys.law
    output_law = sys.output_law or (lambda t, x, u, p, ops: inner(t, x, u, p, ops)[1])
    out = LawSystem(law, inputs=sys.input_labels, outputs=sys.output_labels,
                    states=sys.state_labels, params=sys.params, numeric=sys.numeric,
                    structure=structure, guard=guard or sys.guard, dt=Ts, name=sys.name,
                    output_law=output_law)
    for attr in ("settings", "nominal", "gain", "trim"):
        if hasattr(sys, attr):
            setattr(out, attr, getattr(sys, attr))
    return out


def _axpy(a, x, k):
    return [xi + a * ki for xi, ki in zip(x, k, strict=True)]


def _combine(h, x, k1, k2, k3, k4):
    return [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)]


def rk4(f, t, x, h, steps: int, *, k1=None, vector: bool = False):
    """``steps`` classical RK4 steps of length ``h`` of ``x' = f(t, x)`` from ``(t, x)``.

    ``x`` is a list of numbers or casadi symbols (``f`` returns a list), or --
    with ``vector=True`` -- a vector with ``+`` and scalar ``*`` (a casadi
    ``MX``).  ``k1``, if given, is ``f(t, x)`` already evaluated.  The one RK4
    of the toolbox: the sampled-data plant and the optimal-control transcription
    use it.
    """
    axpy = (lambda a, x, k: x + a * k) if vector else _axpy
    combine = (lambda h, x, a, b, c, d: x + h / 6 * (a + 2 * b + 2 * c + d)) if vector \
        else _combine
    for i in range(steps):
        ti = t + i * h
        if i or k1 is None:
            k1 = f(ti, x)
        k2 = f(ti + h / 2, axpy(h / 2, x, k1))
        k3 = f(ti + h / 2, axpy(h / 2, x, k2))
        k4 = f(ti + h, axpy(h, x, k3))
        x = combine(h, x, k1, k2, k3, k4)
    return x


def rk4_discretize(sys: LawSystem, dt: float, substeps: int = 10, check=None) -> LawSystem:
    """Discrete-time version of a continuous :class:`LawSystem` by classical RK4.

    The input is held over each sample period ``dt``, which is integrated in
    ``substeps`` RK4 steps; the outputs are the continuous system's at the
    sample instants.  ``check(t, x)`` (python-control only) may raise to stop
    a diverging run; it sees the state at the start of each sample.
    """
    dt = check_sample_time(dt, "dt")
    n = check_number("substeps", substeps, 1, integer=True)
    if not isinstance(sys, LawSystem):
        raise TypeError(f"rk4_discretize needs a LawSystem, got {type(sys).__name__}")
    h = dt / n
    inner = sys.law

    def law(t, x, u, p, ops):
        k1, out = inner(t, x, u, p, ops)
        return rk4(lambda ti, xi: inner(ti, xi, u, p, ops)[0], t, x, h, n, k1=k1), out

    guard = sys.guard
    if check is not None:
        def guard(t, x, u, p, _inner=sys.guard):
            if _inner is not None:
                _inner(t, x, u, p)
            check(t, x)

    return _copy_law(sys, law, ("rk4", dt, n, sys.structure), dt, guard=guard)
