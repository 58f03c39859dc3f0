"""Systems whose equations are written once over a math namespace (``ops``).

A :class:`LawSystem` is an ordinary python-control ``NonlinearIOSystem``
whose update and output functions come from one *law*,

    law(t, x, u, p, ops) -> (update, output),

plain arithmetic over a math namespace (:mod:`supercav_ctrl.model.ops`).
python-control evaluates it with floats (``SCALAR``); the casadi engine
(:mod:`supercav_ctrl.engine.compiler`) evaluates the *same* law on casadi
symbols.  ``update`` is the state derivative (continuous time) or the next
state (discrete time); ``output`` the outputs.

``p`` are the numbers the law reads, computed from the system's python-control
``params`` by ``numeric(params)``: a dict whose values are numbers, numeric
arrays or (named) tuples of numbers.  The engine turns every one of them into
a run-time parameter of the compiled loop, so changing a parameter -- a gain,
the vehicle's speed -- needs no recompilation.  Whatever else the law depends
on (a switching function, a model variant) is fixed when the system is built
and named in ``structure``, a hashable description the engine uses to decide
whether two systems compile to the same function.

The plant, the actuator and the built-in controllers are law systems.  A
controller written as a plain ``ct.nlsys`` over numpy needs none of this:
the engine traces its own functions (see the compiler); a block that cannot be
traced (Python branching on values, ``float()`` of a state) can be declared
with :func:`lawsys` instead.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .ops import SCALAR

__all__ = ["LawSystem", "lawsys"]


class LawSystem(ct.NonlinearIOSystem):
    """A ``NonlinearIOSystem`` built from one law over a math namespace.

    Parameters
    ----------
    law : callable ``law(t, x, u, p, ops) -> (update, output)``
        ``x`` and ``u`` are sequences (floats or casadi symbols), ``p`` the
        dict ``numeric(params)``; ``update`` has ``nstates`` entries, ``output``
        ``noutputs``.
    inputs, outputs, states : list of str
        Signal names (``states`` may be empty).
    params : dict, optional
        python-control parameters (defaults; ``simulate(..., params=...)`` overrides).
    numeric : callable ``numeric(params) -> dict``, optional
        The numbers the law reads, from the parameters (default: the parameters).
        It may validate them and raise ``ValueError`` naming the parameter.
    structure : hashable
        Everything the law depends on besides ``p`` (default: the law itself).
    guard : callable ``guard(t, x, u, p)``, optional
        Checked before each evaluation by python-control only (it may raise,
        e.g. for a mass that left the model's domain); never traced.
    dt : 0 or float
        0 for continuous time, the sample time for a discrete-time system.
    name : str
    output_law : callable ``output_law(t, x, u, p, ops) -> output``, optional
        The outputs alone, equal to ``law(...)[1]``, for python-control to call
        where it asks for outputs only (it does several times per step, with
        trial inputs) and the update is costly -- a discretized plant's whole
        RK4 sample.  The compiled engine reads ``law`` only.
    """

    def __init__(self, law, *, inputs, outputs, states=(), params=None, numeric=None,
                 structure=None, guard=None, dt=0, name=None, output_law=None):
        self.law = law
        self.output_law = output_law
        self.numeric = numeric or dict  # default: the parameters as they are
        self.structure = ("law", law) if structure is None else structure
        self.guard = guard
        states = list(states)
        cache = {"key": None, "value": None, "params": None, "p": None,
                 "out_key": None, "out": None}

        def numbers(params):
            if params is not cache["params"]:  # python-control keeps one dict per run
                cache["params"], cache["p"] = params, self.numeric(params)
                cache["key"] = cache["out_key"] = None
            return cache["p"]

        def evaluate(t, x, u, params):
            p = numbers(params)
            key = (t, x.tobytes(), u.tobytes())
            if cache["key"] != key:
                xl, ul = x.tolist(), u.tolist()
                if self.guard is not None:
                    self.guard(t, xl, ul, p)
                upd, out = self.law(t, xl, ul, p, SCALAR)
                cache["value"] = (np.array(upd, dtype=float), np.array(out, dtype=float))
                cache["key"] = key
            return cache["value"]

        def updfcn(t, x, u, params):
            return evaluate(t, x, u, params)[0]

        def outfcn(t, x, u, params):
            if self.output_law is None:
                return evaluate(t, x, u, params)[1]
            p = numbers(params)
            key = (t, x.tobytes(), u.tobytes())
            if cache["key"] == key:
                return cache["value"][1]
            if cache["out_key"] != key:
                cache["out"] = np.array(self.output_law(t, x.tolist(), u.tolist(), p, SCALAR),
                                        dtype=float)
                cache["out_key"] = key
            return cache["out"]

        super().__init__(updfcn if states else None, outfcn, inputs=list(inputs),
                         outputs=list(outputs), states=states or None, params=params, dt=dt,
                         name=name)

    def evaluate(self, t, x, u, params=None, ops=SCALAR):
        """``(update, output)`` of the law at ``(t, x, u)`` with ``params`` over ``ops``."""
        merged = {**self.params, **(params or {})}
        return self.law(t, list(x), list(u), self.numeric(merged), ops)


def lawsys(law, *, inputs, outputs, states=(), params=None, numeric=None, structure=None,
           dt=0, name=None) -> LawSystem:
    """Build a :class:`LawSystem` (see there), python-control style.

    Parameters
    ----------
    law : callable ``law(t, x, u, p, ops) -> (update, output)``
        The system's one law, written over the math namespace ``ops`` (``ops.if_else``,
        ``ops.fmax``, ...) so that python-control evaluates it with floats and the
        casadi engine with symbols; ``p`` is ``numeric(params)``.
    inputs, outputs, states : list of str
        Signal names (``states`` may be empty: a static system).
    params : dict, optional
        python-control parameters (defaults; ``simulate(..., params=...)`` overrides
        them, and the engine makes every number in them a run-time parameter).
    numeric : callable ``numeric(params) -> dict``, optional
        The numbers the law reads, from the parameters (default: the parameters).
    structure : hashable, optional
        Everything the law depends on besides ``p`` (default: the law itself).
    dt : 0 or float
        0 (default) for continuous time, the sample time [s] for discrete time.
    name : str, optional
        System name.

    Returns
    -------
    LawSystem

    Examples
    --------
    A saturating gain, traced by the engine with the gain as a run-time
    parameter:

    >>> import supercav_ctrl as sc
    >>> def law(t, x, u, p, ops):
    ...     return (), [ops.fmax(-1.0, ops.fmin(1.0, p["k"] * u[0]))]
    >>> sat = sc.lawsys(law, inputs=["e"], outputs=["v"], params={"k": 2.0}, name="sat")
    >>> float(sat.output(0.0, [], [0.3])[0])
    0.6
    """
    return LawSystem(law, inputs=inputs, outputs=outputs, states=states, params=params,
                     numeric=numeric, structure=structure, dt=dt, name=name)
