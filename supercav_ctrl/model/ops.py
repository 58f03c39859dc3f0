"""Math namespaces: one set of equations, two back ends.

Every equation of the toolbox (vehicle dynamics, planing force, control laws,
scenario signals) is written as plain arithmetic over a small namespace of
functions passed in as ``ops``.  :data:`NUMPY` evaluates the equations on
floats and numpy arrays (python-control systems, metrics, plotting);
:func:`casadi_ops` evaluates the *same code* on casadi symbols (the compiled
fast engine, automatic differentiation for linearization and shooting).

Only functions whose meaning is identical in both back ends belong here.
Comparisons (``a > b``) are written directly in the equations; they give
booleans in numpy and 0/1 expressions in casadi, and are only ever consumed by
:func:`if_else`.
"""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace

import numpy as np

__all__ = ["NUMPY", "SCALAR", "casadi_ops"]


#: The functions of every namespace, besides ``name`` and ``stack`` (a vector of items).
FUNCTIONS = ("sqrt", "fabs", "fmax", "fmin", "tanh", "sign", "exp", "log", "cos", "fmod",
             "if_else")


def _namespace(name, module, stack, **own):
    """A math namespace: each of :data:`FUNCTIONS` from ``own`` if given there, else the
    function of that name in ``module``."""
    return SimpleNamespace(name=name, stack=stack,
                           **{f: own[f] if f in own else getattr(module, f) for f in FUNCTIONS})


def _np_stack(items):
    return np.array(items, dtype=float)


#: numpy back end (floats and arrays, element-wise).
NUMPY = _namespace("numpy", np, _np_stack, fabs=np.abs, fmax=np.maximum, fmin=np.minimum,
                   if_else=np.where)


def _sc_sign(v):
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def _sc_if_else(cond, if_true, if_false):
    return if_true if cond else if_false


def _sc_fmax(a, b):
    return a if a >= b else b


def _sc_fmin(a, b):
    return a if a <= b else b


#: Scalar back end (Python floats): the same meaning as :data:`NUMPY` on scalars,
#: several times faster inside right-hand sides that python-control calls
#: thousands of times.  Not for arrays.
SCALAR = _namespace("scalar", math, _np_stack, fabs=abs, fmax=_sc_fmax, fmin=_sc_fmin,
                    sign=_sc_sign, if_else=_sc_if_else)


@functools.cache
def casadi_ops():
    """Return the casadi back end (imported lazily: casadi is heavy to load)."""
    import casadi as ca

    def sqrt(u):
        # u / sqrt(max(u, tiny)): sqrt(u) for u >= 0 to rounding (0 at 0), but with a
        # finite derivative at 0, so automatic differentiation of sqrt(|s|) sw(s)
        # (smooth at s = 0) gives 0 there instead of inf * 0 = NaN.  Non-negative
        # arguments only.
        return u / ca.sqrt(ca.fmax(u, 1e-300))

    return _namespace("casadi", ca, lambda items: ca.vertcat(*items), sqrt=sqrt)

