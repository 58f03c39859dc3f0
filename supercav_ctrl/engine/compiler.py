"""A python-control system compiled to casadi functions: the one road from a loop to speed.

:func:`compile_system` reads a python-control system -- an interconnection
(its subsystems, connection, input and output maps), ``StateSpace`` blocks,
nonlinear blocks -- and builds its equations on casadi symbols:

=====================  ====================================================
block                  how it is compiled
=====================  ====================================================
``StateSpace``         by its matrices (their nonzero entries are run-time
                       parameters: a new beta is new numbers, not a new
                       compilation)
:class:`LawSystem`     its law over the casadi namespace (the plant, the
                       actuator, the built-in controllers)
other ``nlsys``        its own update and output functions *traced* with
                       casadi symbols (numpy code: ``K @ e``, ``np.tanh``,
                       ``params`` gains), then checked against the
                       functions themselves at seeded points
interconnection        its blocks in the order their direct feedthrough
                       needs (an algebraic loop is an error naming it)
``ScenarioSignals``    not compiled: its outputs are the function's
                       exogenous inputs ``r`` (the scenario's signals)
=====================  ====================================================

The result, :class:`CompiledSystem`, has two casadi functions,
``update(t, x, r, p)`` (the state derivative, or the next state of a discrete
system) and ``output(t, x, r, p)``, over the system's states ``x`` (its own
order), the exogenous signals ``r`` -- the system's own inputs, if it has any
(a controller compiled on its own), then the outputs of its
``ScenarioSignals`` blocks (a closed loop) -- and the parameter vector ``p``: every
number of every block's python-control ``params`` (after the block's
``numeric``), and every nonzero of every ``StateSpace`` matrix.
:meth:`CompiledSystem.pack` turns a system of the same structure, with
python-control parameter overrides, into that vector -- so a sweep changes
gains, vehicle parameters or filter matrices without compiling again.
:func:`structure_of` is the hashable description two systems must share to use
one compiled function.

A block that cannot be traced (Python branching on a value, ``float()`` of a
state, a call outside numpy) raises :class:`TraceError` naming the block and
why; such a block can be declared over the ``ops`` namespace with
:func:`~supercav_ctrl.lawsys` instead.
"""

from __future__ import annotations

import collections
import contextlib
import graphlib
import math
import warnings

import control as ct
import numpy as np

from ..loop.assembly import ScenarioSignals
from ..model.errors import InputError
from ..model.lawsys import LawSystem
from ..model.ops import casadi_ops

__all__ = ["CompiledSystem", "compile_system", "structure_of", "TraceError"]

#: How many compiled systems :func:`compile_system` keeps (least recently used go first), and
#: how many simulators :func:`~supercav_ctrl.engine.simulator.get_simulator` keeps.
CACHE_SIZE = 32


class TraceError(InputError, TypeError):
    """A block's functions cannot be evaluated on casadi symbols (the message names the
    block and why; a ``ValueError`` and a ``TypeError``)."""


# ----------------------------------------------------------------------------- parameters
def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool,
                                                                                      np.bool_))


def _flatten(value, name: str, leaf):
    """``(value, signature)``: ``value`` with each of its numbers replaced by ``leaf(name,
    number)`` -- numbers, numeric arrays, (named) tuples, lists and dicts of them are
    numbers; anything else is a constant, kept by value in the signature (so that it is
    part of the structure)."""
    if _is_number(value):
        return leaf(name, float(value)), "s"
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
        items = [leaf(f"{name}[{','.join(map(str, i))}]", float(value[i]))
                 for i in np.ndindex(value.shape)]
        return np.array(items, dtype=object).reshape(value.shape), ("a", value.shape)
    if isinstance(value, (tuple, list)):
        fields = getattr(value, "_fields", None)
        parts = [_flatten(v, f"{name}.{fields[i]}" if fields else f"{name}[{i}]", leaf)
                 for i, v in enumerate(value)]
        items = [item for item, _sig in parts]
        kind = type(value) if fields else type(value).__name__
        rebuilt = type(value)(*items) if hasattr(value, "_fields") else type(value)(items)
        return rebuilt, ("t", kind, tuple(sig for _item, sig in parts))
    if isinstance(value, dict):
        keys = sorted(value, key=str)
        parts = [_flatten(value[k], f"{name}.{k}" if name else str(k), leaf) for k in keys]
        return ({k: item for k, (item, _sig) in zip(keys, parts, strict=True)},
                ("d", tuple((k, sig) for k, (_item, sig) in zip(keys, parts, strict=True))))
    try:
        hash(value)
        return value, ("c", value)
    except TypeError:
        return value, ("c", id(value))


def _numbers(value) -> tuple[list, object]:
    """``(numbers, signature)`` of a parameter value (:func:`_flatten`)."""
    numbers = []

    def number(_name, v):
        numbers.append(v)
        return v

    return numbers, _flatten(value, "", number)[1]


def _own(sys, passed: dict) -> dict:
    """A block's parameters as python-control resolves them: its own defaults, then what is
    passed (to a block inside an interconnection: the interconnection's resolved ones)."""
    return {**sys.params, **passed}


def _law_numbers(block, eff):
    """The numbers a law system contributes to the parameter vector, before flattening."""
    try:
        return block.numeric(eff)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"block {block.name!r}: {exc}") from None


def _param_value(block, eff):
    """The same for a traced block: its own parameters (python-control passes every
    parameter of the loop; a traced function reads its own)."""
    return {k: eff[k] for k in block.params}


# ----------------------------------------------------------------------------- structure
def _blocks(sys, eff: dict, path: str, out: list) -> list:
    """``out`` with ``(path, structure, numbers)`` of ``sys`` and of every block inside it
    appended, in compile order: what is not a run-time parameter, and the numbers that are
    (the compiled parameter vector's entries of the block)."""
    head = (type(sys).__name__, sys.name, tuple(sys.input_labels), tuple(sys.output_labels),
            tuple(sys.state_labels), sys.dt)
    if isinstance(sys, ScenarioSignals):
        out.append((path, (*head, "source", sys.kind, sys.V), []))
    elif isinstance(sys, ct.StateSpace):  # the nonzero entries, column by column (casadi's)
        mats = [np.asarray(M, dtype=float).T for M in (sys.A, sys.B, sys.C, sys.D)]
        patterns = tuple((M.T.shape, (M.T != 0).tobytes()) for M in mats)
        numbers = [v for M in mats for v in M[M != 0].tolist()]
        out.append((path, (*head, "ss", patterns), numbers))
    elif isinstance(sys, ct.InterconnectedSystem):
        maps = tuple((M.shape, np.ascontiguousarray(M).tobytes())
                     for M in (sys.connect_map, sys.input_map, sys.output_map))
        out.append((path, (*head, "ic", maps, len(sys.syslist)), []))
        for sub in sys.syslist:
            _blocks(sub, _own(sub, eff), f"{path}.{sub.name}", out)
    elif isinstance(sys, LawSystem):
        numbers, sig = _numbers(_law_numbers(sys, eff))
        out.append((path, (*head, "law", sys.structure, sig), numbers))
    elif isinstance(sys, ct.NonlinearIOSystem):
        numbers, sig = _numbers(_param_value(sys, eff))
        out.append((path, (*head, "nl", sys.updfcn, sys.outfcn, sig), numbers))
    else:
        raise TypeError(f"cannot compile a {type(sys).__name__} ({sys.name!r})")
    return out


def structure_of(sys, params: dict | None = None) -> tuple:
    """Hashable description of everything in ``sys`` that is not a run-time parameter.

    Two systems with equal structures (with their parameter overrides
    ``params``) compile to the same functions.  It holds the block kinds and
    names, the signal names, the time base, the interconnection maps, the
    sparsity of every ``StateSpace`` matrix, each law system's declared
    ``structure`` and, for traced blocks, their functions themselves.
    """
    blocks = _blocks(sys, _own(sys, dict(params or {})), sys.name, [])
    return tuple((path, structure) for path, structure, _numbers in blocks)


# ----------------------------------------------------------------------------- tracing
@contextlib.contextmanager
def _numpy_legacy():
    """casadi's legacy numpy mode, silently, while user functions are traced: numpy
    functions on object arrays of symbols call casadi's element functions."""
    import casadi as ca

    get = getattr(ca.GlobalOptions, "getNumpyMode", None)
    if get is None:
        yield
        return
    old = get()
    ca.GlobalOptions.setNumpyMode(-1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        ca.GlobalOptions.setNumpyMode(old)


def _to_list(value, n: int, block, what: str) -> list:
    """The ``n`` values a traced function returned, as casadi SX scalars."""
    import casadi as ca

    if isinstance(value, (ca.SX, ca.DM, ca.MX)):
        if isinstance(value, ca.MX):
            raise TraceError(f"block {block.name!r}: its {what} function returned a casadi MX; "
                             f"the engine traces with SX")
        items = [value[i] for i in range(value.numel())]
    else:
        items = list(np.asarray(value, dtype=object).ravel())
    if len(items) != n:
        raise TraceError(f"block {block.name!r}: its {what} function returned {len(items)} "
                         f"values on casadi symbols, expected {n}")
    out = []
    for v in items:
        if isinstance(v, ca.SX):
            out.append(v)
        elif _is_number(v) or isinstance(v, ca.DM):
            f = float(v)
            if math.isnan(f):
                raise TraceError(f"block {block.name!r}: its {what} function gave NaN on casadi "
                                 f"symbols -- float() or a math.* call on a state or an input? "
                                 f"Use numpy functions, or declare the block with "
                                 f"supercav_ctrl.lawsys")
            out.append(ca.SX(f))
        else:
            raise TraceError(f"block {block.name!r}: its {what} function returned a "
                             f"{type(v).__name__} on casadi symbols")
    return out


def _trace_call(block, fn, what, *args):
    try:
        with _numpy_legacy():
            return fn(*args)
    except Exception as exc:
        raise TraceError(
            f"block {block.name!r}: its {what} function cannot be evaluated on casadi symbols "
            f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); Python "
            f"branching on a value, float() of a state or a call outside numpy cannot be "
            f"traced: write it with numpy arithmetic and functions (np.tanh, np.abs, "
            f"np.sign, ...) or declare it with supercav_ctrl.lawsys over the ops namespace "
            f"(ops.if_else, ops.fmax, ...)") from None


def _verify(block, fn_sym, value, nx, nu, rng_seed=20261215):
    """Compare a traced block with its own functions at seeded points (TraceError if not)."""
    rng = np.random.default_rng(rng_seed)
    points = [(0.0, np.zeros(nx), np.zeros(nu))]
    points += [(float(rng.uniform(0, 5)), rng.normal(0, 0.1, nx), rng.normal(0, 0.1, nu))
               for _ in range(3)]
    pvec = np.array(_numbers(value)[0], dtype=float)
    for t, x, u in points:
        try:
            ref_u = np.asarray(block.updfcn(t, x, u, value), dtype=float).ravel() \
                if block.nstates else np.zeros(0)
            ref_y = (np.asarray(block.outfcn(t, x, u, value), dtype=float).ravel()
                     if block.outfcn is not None else x[:block.noutputs])
        except Exception:  # outside the block's own domain: nothing to compare there
            continue
        got_u, got_y = (np.array(v, dtype=float).ravel() for v in fn_sym(t, x, u, pvec))
        for ref, got, what in ((ref_u, got_u, "update"), (ref_y, got_y, "output")):
            if ref.shape != got.shape:
                raise TraceError(f"block {block.name!r}: its {what} function returns "
                                 f"{ref.size} values, its trace {got.size}")
            ok = np.isclose(got, ref, rtol=1e-9, atol=1e-12, equal_nan=True)
            if not np.all(ok):
                i = int(np.flatnonzero(~ok)[0])
                raise TraceError(
                    f"block {block.name!r}: the casadi trace of its {what} function gives "
                    f"{got[i]!r} where the function gives {ref[i]!r} (at t = {t:g}); it "
                    f"depends on values the trace cannot see (float(), math.*, a Python "
                    f"branch): write it with numpy functions or declare it with "
                    f"supercav_ctrl.lawsys")


# ----------------------------------------------------------------------------- compiling
def _weighted(row, values, acc=0):
    """``acc`` plus ``row[j] * values[j]`` over the nonzero entries of a map's ``row``, in
    order (an interconnection's signals: what an input or an output is made of)."""
    for j in np.flatnonzero(row):
        acc = acc + float(row[j]) * values[j]
    return acc


class _Builder:
    """Walks a system, allocating parameter and exogenous symbols in traversal order."""

    def __init__(self, verify: bool):
        import casadi as ca

        self.ca = ca
        self.ops = casadi_ops()
        self.verify = verify
        self.t = ca.SX.sym("t")
        self.params = []  # (name, SX column)
        self.exogenous = []  # (path, kind, labels, SX column)

    # -- symbols
    def param(self, name: str, _value=None):
        """The SX symbol of the next parameter entry, ``name`` (a :func:`_flatten` leaf)."""
        sym = self.ca.SX.sym(name)
        self.params.append((name, sym))
        return sym

    # -- blocks
    def block(self, sys, path, x, u, eff):
        """``(update, output)`` of one block as lists of SX, in terms of ``x`` and ``u``."""
        ca = self.ca
        if isinstance(sys, ScenarioSignals):
            r = ca.SX.sym(path, sys.noutputs)
            self.exogenous.append((path, sys.kind, tuple(sys.output_labels), r))
            return [], [r[i] for i in range(sys.noutputs)]
        if isinstance(sys, ct.StateSpace):
            return self._ss(sys, path, x, u)
        if isinstance(sys, ct.InterconnectedSystem):
            return self._ic(sys, path, x, u, eff)
        if isinstance(sys, LawSystem):
            q, _sig = _flatten(_law_numbers(sys, eff), path, self.param)
            try:
                upd, out = sys.law(self.t, x, u, q, self.ops)
            except Exception as exc:
                raise TraceError(f"block {sys.name!r}: its law cannot be evaluated on casadi "
                                 f"symbols ({type(exc).__name__}: {exc})") from None
            return (_to_list(upd, sys.nstates, sys, "update"),
                    _to_list(out, sys.noutputs, sys, "output"))
        # any other block is a plain nlsys: structure_of, which CompiledSystem runs first,
        # refuses every other kind
        return self._traced(sys, path, x, u, eff)

    def _ss(self, sys, path, x, u):
        ca = self.ca
        mats = []
        for label, M in zip("ABCD", (sys.A, sys.B, sys.C, sys.D), strict=True):
            S = ca.SX(*np.shape(M))
            for c, r in zip(*np.nonzero(np.asarray(M).T), strict=True):  # column-major: casadi's
                S[r, c] = self.param(f"{path}.{label}[{r},{c}]")
            mats.append(S)
        A, B, C, D = mats
        xv = ca.vertcat(*x)
        uv = ca.vertcat(*u)
        # dense: an all-zero row of a matrix (a fin-only feed-forward D = [[k], [0]]) would
        # leave a structural zero that casadi cannot substitute into the blocks it feeds
        upd = ca.densify(A @ xv + B @ uv) if sys.nstates else ca.SX(0, 1)
        out = ca.densify(C @ xv + D @ uv)
        return ([upd[i] for i in range(sys.nstates)], [out[i] for i in range(sys.noutputs)])

    def _traced(self, sys, path, x, u, eff):
        ca = self.ca
        value = _param_value(sys, eff)
        first = len(self.params)
        q, _sig = _flatten(value, path, self.param)
        syms = [sym for _name, sym in self.params[first:]]
        xo = np.array(x, dtype=object)
        uo = np.array(u, dtype=object)
        upd = _to_list(_trace_call(sys, sys.updfcn, "update", self.t, xo, uo, q),
                       sys.nstates, sys, "update") if sys.nstates else []
        if sys.outfcn is None:
            out = list(x[:sys.noutputs])
        else:
            out = _to_list(_trace_call(sys, sys.outfcn, "output", self.t, xo, uo, q),
                           sys.noutputs, sys, "output")
        if self.verify:
            sub = ca.Function("trace", [self.t, ca.vertcat(*x), ca.vertcat(*u), ca.vertcat(*syms)],
                              [ca.vertcat(*upd), ca.vertcat(*out)])
            _verify(sys, sub, value, sys.nstates, sys.ninputs)
        return upd, out

    def _ic(self, sys, path, x, u, eff):
        """An interconnection: its blocks in feedthrough order, then its maps."""
        ca = self.ca
        subs = sys.syslist
        parts = []
        for i, sub in enumerate(subs):
            xo = sys.state_offset[i]
            xi = x[xo:xo + sub.nstates]
            ui_sym = ca.SX.sym(f"{path}.{sub.name}.u", sub.ninputs)
            ui = [ui_sym[k] for k in range(sub.ninputs)]
            upd, out = self.block(sub, f"{path}.{sub.name}" if path else sub.name, xi, ui,
                                  _own(sub, eff))
            feed = bool(sub.ninputs) and bool(out) and ca.depends_on(ca.vertcat(*out), ui_sym)
            parts.append({"u_sym": ui_sym, "upd": upd, "out": out, "feed": feed})
        owner = [i for i, s in enumerate(subs) for _ in range(s.noutputs)]
        cmap, imap = np.asarray(sys.connect_map), np.asarray(sys.input_map)
        Y = [None] * len(owner)

        def rows_of(i):
            """Block ``i``'s input signals: its rows of the connection and input maps."""
            return range(sys.input_offset[i], sys.input_offset[i] + subs[i].ninputs)

        def inputs_of(i):
            return [ca.densify(ca.SX(_weighted(imap[k], u, _weighted(cmap[k], Y))))
                    for k in rows_of(i)]

        def substituted(i, exprs, ui):
            """Block ``i``'s ``exprs`` with its input symbols replaced by its inputs ``ui``."""
            v = ca.substitute(ca.vertcat(*exprs), parts[i]["u_sym"], ca.vertcat(*ui))
            return [v[k] for k in range(len(exprs))]

        # a block with direct feedthrough needs the outputs of the blocks feeding it first
        needs = {i: {owner[j] for k in rows_of(i) for j in np.flatnonzero(cmap[k])}
                 if parts[i]["feed"] else set() for i in range(len(subs))}
        try:
            order = list(graphlib.TopologicalSorter(needs).static_order())
        except graphlib.CycleError as exc:  # its cycle runs from a block to what it feeds
            loop = " -> ".join(subs[j].name for j in reversed(exc.args[1]))
            raise InputError(f"{sys.name!r}: algebraic loop through direct feedthrough: "
                             f"{loop}") from None
        for i in order:
            out = parts[i]["out"]
            if parts[i]["feed"]:
                out = substituted(i, out, inputs_of(i))
            o = sys.output_offset[i]
            Y[o:o + len(out)] = out
        # every block's inputs, in the order of the interconnection's input signals
        U = [inputs_of(i) for i in range(len(subs))]
        upd_all = [v for i, ui in enumerate(U) for v in substituted(i, parts[i]["upd"], ui)]
        ylist = Y + [v for ui in U for v in ui]
        return upd_all, [ca.SX(_weighted(row, ylist)) for row in np.asarray(sys.output_map)]


class CompiledSystem:
    """A python-control system as casadi functions of (t, x, r, p); see the module docstring.

    Attributes
    ----------
    structure : tuple
        :func:`structure_of` the system compiled.
    dt : 0 or float
        The system's time base (``update`` is a derivative for 0, the next state else).
    nx, nr, np : int
        Numbers of states, exogenous signals and parameters.
    state_labels, output_labels : tuple of str
    exogenous : tuple of (path, kind, labels)
        What makes up ``r``, in order: the system's inputs (kind ``"input"``), then
        the outputs of its ``ScenarioSignals`` blocks (``"reference"``,
        ``"environment"``).
    param_names : tuple of str
        What each entry of ``p`` is (``block.key`` or ``block.A`` ...).
    update, output : casadi.Function
        ``update(t, x, r, p)`` and ``output(t, x, r, p)``.
    compile_time : float
        Seconds spent building it.
    """

    def __init__(self, sys, params: dict | None = None, *, verify: bool = True):
        import time

        import casadi as ca

        t0 = time.perf_counter()
        params = dict(params or {})
        self.structure = structure_of(sys, params)
        self.dt = sys.dt
        self.nx = sys.nstates
        self.state_labels = tuple(sys.state_labels)
        self.output_labels = tuple(sys.output_labels)
        b = _Builder(verify)
        x = ca.SX.sym("x", self.nx)
        xs = [x[i] for i in range(self.nx)]
        # The system's own inputs come first in r (an open system: a controller on its own).
        us = []
        if sys.ninputs:
            u = ca.SX.sym("u", sys.ninputs)
            us = [u[i] for i in range(sys.ninputs)]
            b.exogenous.append(("", "input", tuple(sys.input_labels), u))
        # the paths (and parameter names) of an interconnection start at its blocks' names
        ic = isinstance(sys, ct.InterconnectedSystem) and not isinstance(sys, ct.StateSpace)
        upd, out = b.block(sys, "" if ic else sys.name, xs, us, _own(sys, params))
        self.exogenous = tuple((path, kind, labels) for path, kind, labels, _ in b.exogenous)
        self.nr = sum(len(labels) for _, _, labels in self.exogenous)
        r = ca.vertcat(*[sym for *_, sym in b.exogenous])
        p = ca.vertcat(*[s for _, s in b.params])
        self.np = int(p.numel())
        self.param_names = tuple(name for name, _ in b.params)
        self.update = ca.Function("update", [b.t, x, r, p], [ca.vertcat(*upd)],
                                  ["t", "x", "r", "p"], ["x_next" if self.dt else "xdot"])
        self.output = ca.Function("output", [b.t, x, r, p], [ca.vertcat(*out)],
                                  ["t", "x", "r", "p"], ["y"])
        self.compile_time = time.perf_counter() - t0

    # ------------------------------------------------------------------ parameters
    def pack(self, sys, params: dict | None = None) -> np.ndarray:
        """The parameter vector of ``sys`` (of this structure) with python-control
        parameter overrides ``params`` (as ``input_output_response(params=...)``)."""
        blocks = _blocks(sys, _own(sys, dict(params or {})), sys.name, [])
        structure = tuple((path, what) for path, what, _numbers in blocks)
        if structure != self.structure:
            bad = next((path for (path, what), compiled in zip(structure, self.structure,
                                                              strict=False)
                        if (path, what) != compiled), None)
            where = f" (block {bad!r})" if bad else ""
            raise ValueError(f"pack: {sys.name!r} does not have the compiled structure{where} "
                             f"(another block, signal, switching, allocation, filter order "
                             f"...): compile it with compile_system")
        return np.array([v for *_, numbers in blocks for v in numbers], dtype=float)

    def positions(self, key: str) -> list[int]:
        """Indices in ``p`` of the scalar parameter ``key`` of any block (``block.key``)."""
        return [i for i, name in enumerate(self.param_names)
                if name == key or name.endswith("." + key)]


_CACHE: collections.OrderedDict = collections.OrderedDict()


def remembered(cache: collections.OrderedDict, key, build, size: int = CACHE_SIZE):
    """``cache[key]``, made by ``build()`` if absent; the ``size`` most recently used kept
    (the compiled systems here, the simulators of :func:`.get_simulator`)."""
    value = cache.get(key)
    if value is None:
        value = cache[key] = build()
        while len(cache) > size:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return value


def compile_system(sys, params: dict | None = None, *, verify: bool = True) -> CompiledSystem:
    """The :class:`CompiledSystem` of ``sys`` (compiled once per structure, then cached).

    Parameters
    ----------
    sys : control.InputOutputSystem
        A python-control system: a closed loop (:func:`~supercav_ctrl.closed_loop`),
        an interconnection or one block.
    params : dict, optional
        python-control parameter overrides the compiled structure must admit (their
        shapes; their values go to :meth:`CompiledSystem.pack`).
    verify : bool
        Check every traced block against its own functions at seeded points (default
        True).

    Returns
    -------
    CompiledSystem
        casadi functions ``update(t, x, r, p)`` and ``output(t, x, r, p)``; the same
        object for a system of the same structure (:func:`structure_of`).

    Raises
    ------
    TraceError
        If a block cannot be evaluated on casadi symbols, or its trace disagrees with
        it (the message names the block and why; a ``ValueError`` and a ``TypeError``).

    Examples
    --------
    >>> import supercav_ctrl as sc
    >>> cs = sc.compile_system(sc.closed_loop(sc.state_feedback()))
    >>> cs.nx
    4
    """
    return remembered(_CACHE, structure_of(sys, params),
                      lambda: CompiledSystem(sys, params, verify=verify))
