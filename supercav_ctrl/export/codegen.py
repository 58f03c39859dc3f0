"""A digital controller as dependency-free C99: casadi code generation of the compiled system.

:func:`export_c` takes a controller (a built-in name, ``FILE.py:FACTORY``, a
factory or a python-control system), discretizes it at the sample time with
:func:`~supercav_ctrl.model.discretize.discretize` -- the same discrete
controller ``closed_loop(discretize(ctrl, Ts))`` simulates -- compiles it with
:func:`~supercav_ctrl.engine.compile_system` and writes

===============  ============================================================
file             content
===============  ============================================================
``NAME.h``       sizes, index constants of the inputs, outputs, states and
                 parameters, the parameter and state structs, the interface
``NAME.c``       casadi's code of ``output`` and ``update`` (the compiled
                 controller's), the parameter defaults, ``NAME_init``,
                 ``NAME_step``
``README.md``    the interface with every signal's name and unit, the
                 parameters, the discretization, how to build it
``metadata.json`` versions, git revision, controller, numerics, signals
===============  ============================================================

This module checks the inputs, generates casadi's code and describes the export
(:class:`ExportedController`); :mod:`.text` writes the text of the files from it.

The C interface (``NAME`` is the export's name)::

    NAME_state s;
    NAME_init(&s);                              /* rest state, default parameters */
    s.params.p[NAME_P_..._LAMBDA1] = 20.0;      /* any time between steps */
    NAME_step(&s, in, out);                     /* once per sample */

``NAME_step`` computes ``out = output(t, x, in, p)``, then ``x = update(t, x,
in, p)`` with ``t = k Ts`` (``k`` samples since ``NAME_init``): python-control's
discrete-time semantics.  The state struct holds the controller state and
casadi's work arrays (sizes known when generating), so nothing is allocated;
the code needs ``libm`` only and compiles with ``-std=c99 -Wall -Wextra
-Werror``.

casadi 3.8 writes functions whose work-array and memory arguments are unused
for the scalar (SX) functions the engine compiles (``-Wextra`` reports 4-8 of
them) and no prototypes for its external functions (``-Wmissing-prototypes``).
:func:`void_unused_parameters` adds the usual ``(void)name;`` to those
functions and :func:`declare_functions` their prototypes -- no change to what
they compute -- and the tests compile the result with ``-Werror``.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np

from ..controllers.registry import describe, resolve_controller
from ..engine.compiler import compile_system
from ..model.discretize import DISCRETIZATIONS, check_sample_time, discretization_of, discretize
from ..model.errors import InputError
from ..runs.backends import check_params
from ..runs.files import metadata, write_json
from . import text
from .text import c_identifier, param_groups, unique_identifiers

__all__ = ["export_c", "ExportedController", "MAX_SAMPLE_TIME", "STRICT_FLAGS",
           "check_export_sample_time",
           "check_out_dir", "check_c_name", "void_unused_parameters", "declare_functions"]

#: The largest sample time :func:`export_c` accepts [s].  Every controller of the
#: toolbox loses the vehicle at 10 ms on the default step (measured,
#: ``docs/export.md``): beyond it a sample time is taken for a mistake in units.
MAX_SAMPLE_TIME = 0.01

#: Flags the exported code is checked with (``tests/test_export.py``).
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror")

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while _Bool _Complex _Imaginary".split())


# ----------------------------------------------------------------------------- checks
def check_export_sample_time(sample_time) -> float:
    """``sample_time`` [s] as a float in (0, :data:`MAX_SAMPLE_TIME`], else ``ValueError``."""
    Ts = check_sample_time(sample_time, "sample_time")
    if Ts > MAX_SAMPLE_TIME:
        raise InputError(f"sample_time = {sample_time!r} s is too large: at most "
                         f"{MAX_SAMPLE_TIME:g} s (every controller of the toolbox loses the "
                         f"vehicle beyond; a value in ms?)")
    return Ts


def check_out_dir(out) -> Path:
    """``out`` as a ``Path`` to a directory that exists or can be created and written,
    else ``ValueError`` (nothing is created here)."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(f"out = {str(path)!r} is an existing file, not a directory")
    probe = next(p for p in (path, *path.parents) if p.exists())  # the nearest that exists
    if not probe.is_dir():
        raise InputError(f"out = {str(path)!r} cannot be created: {str(probe)!r} is a file")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"out = {str(path)!r} is not writable ({str(probe)!r})")
    return path


def check_c_name(name: str) -> str:
    """``name`` if it is a C identifier that can prefix the exported symbols."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,39}", name) \
            or name in _C_KEYWORDS or name.startswith("__"):
        raise InputError(f"name = {name!r} is invalid: must be a C identifier (letters, digits, "
                         f"_; at most 40 characters; not a C keyword)")
    return name


# ----------------------------------------------------------------------------- casadi part
_FUNCTION_HEAD = re.compile(
    r"^(?!\s)(?:static\s+)?[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\(([^()]*)\)\s*\{", re.M)


_COMMENTS_AND_LITERALS = re.compile(r"/\*.*?\*/|//[^\n]*|\"(?:\\.|[^\"\\])*\"|'(?:\\.|[^'\\])*'",
                                    re.S)


def _function_heads(src: str):
    """The top-level C functions of ``src``: ``(head, body)`` pairs, ``head`` the match of
    :data:`_FUNCTION_HEAD` (the name, the parameters; it ends with the opening ``{``),
    ``body`` the text up to the closing ``}``.  Both are read with the comments and the
    string and character literals blanked (offsets kept), so that their braces and words
    do not count."""
    blank = _COMMENTS_AND_LITERALS.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), src)
    for head in _FUNCTION_HEAD.finditer(blank):
        depth, end = 1, head.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(blank[end], 0)
            end += 1
        yield head, blank[head.end():end - 1]


def void_unused_parameters(src: str) -> str:
    """C source with ``(void)name;`` added at the top of every top-level function for each
    of its parameters that its body never names (``-Wunused-parameter`` of ``-Wextra``)."""
    out, pos = [], 0
    for head, body in _function_heads(src):
        names = [re.findall(r"[A-Za-z_]\w*", decl)[-1] for decl in head.group(2).split(",")
                 if decl.strip() not in ("", "void")]
        unused = [n for n in names if not re.search(rf"\b{n}\b", body)]
        if unused:
            out += [src[pos:head.end()], " " + " ".join(f"(void){n};" for n in unused)]
            pos = head.end()
    return "".join(out) + src[pos:]


def declare_functions(src: str) -> str:
    """C source with a prototype of each of its external top-level functions placed before
    the first function (casadi's code has none: ``-Wmissing-prototypes`` reports them)."""
    heads = [m for m, _ in _function_heads(src)]
    if not heads:
        return src
    protos = [re.sub(r"\s*\{$", ";", src[m.start():m.end()]) for m in heads
              if not m.group(0).startswith("static")]
    at = heads[0].start()
    return src[:at] + "/* Prototypes of the functions below. */\n" + "\n".join(protos) \
        + "\n\n" + src[at:]


def _casadi_source(functions, prefix: str) -> str:
    """casadi's C code of ``functions`` (one translation unit, internal symbols prefixed)."""
    import casadi as ca

    cg = ca.CodeGenerator(f"{prefix}.c", {"with_header": False, "with_export": False,
                                          "prefix": prefix, "casadi_real": "double",
                                          "casadi_int": "long long int", "main": False,
                                          "mex": False, "verbose": False})
    for f in functions:
        cg.add(f)
    return declare_functions(void_unused_parameters(cg.dump()))


def _work_size(code: str, f, key: str) -> int:
    """A work-array size of ``f`` as its generated code declares it (``NAME_work``), which
    for SX functions is smaller than the Function's (casadi keeps the scalars in locals);
    the Function's own size if the code does not say."""
    m = re.search(rf"^int {re.escape(f.name())}_work\([^)]*\)\s*\{{(.*?)^\}}", code,
                  re.S | re.M)
    hit = re.search(rf"\*{key} = (\d+);", m.group(1)) if m else None
    return int(hit.group(1)) if hit else int(getattr(f, key)())


# ----------------------------------------------------------------------------- the export
@dataclasses.dataclass
class ExportedController:
    """What :func:`export_c` wrote and what the C code is.

    Attributes
    ----------
    name : str
        Prefix of every exported C symbol (``NAME_step``, ``NAME_state``, ...).
    sample_time : float
        TS [s].
    directory, source, header, readme, metadata : Path
        The output directory and the files in it.
    system : python-control system
        The discrete controller (``discretize(controller, sample_time)``), the one the
        C code computes.
    continuous : python-control system or None
        The controller before discretization (None if it was given discrete).
    compiled : CompiledSystem
        ``compile_system(system)``: the functions generated.
    inputs, outputs, states : tuple of str
        Signal names in the order of ``in[]``, ``out[]`` and ``x[]``.
    param_names : tuple of str
        ``param_names`` of the compiled system, in the order of ``params.p[]``.
    input_constants, output_constants, state_constants, param_constants : tuple of str
        The C index constants of each.
    defaults : ndarray
        The default parameter vector (``compiled.pack(system, params)``).
    depends_on_time : bool
        Whether the generated functions read ``t`` (``t = k TS`` in C).
    work : dict
        casadi's work sizes ``sz_arg, sz_res, sz_iw, sz_w`` (the struct's arrays).
    overrides : dict
        The python-control parameter overrides the defaults were packed with (``params=``).
    """

    name: str
    sample_time: float
    directory: Path
    source: Path
    header: Path
    readme: Path
    metadata: Path
    system: object
    continuous: object
    compiled: object
    inputs: tuple
    outputs: tuple
    states: tuple
    param_names: tuple
    input_constants: tuple
    output_constants: tuple
    state_constants: tuple
    param_constants: tuple
    defaults: np.ndarray
    depends_on_time: bool
    work: dict
    overrides: dict = dataclasses.field(default_factory=dict)

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nin(self) -> int:
        return len(self.inputs)

    @property
    def nout(self) -> int:
        return len(self.outputs)

    @property
    def nparams(self) -> int:
        return len(self.param_names)

    def param_index(self, key: str) -> int:
        """Index in ``params.p[]`` of the scalar parameter ``key`` (``lambda1`` or
        ``afosmc_core.lambda1``, as ``compiled.positions`` finds it); ``ValueError`` if none
        or several match."""
        hits = self.compiled.positions(key)
        if len(hits) != 1:
            raise InputError(f"parameter {key!r}: {len(hits)} entries match; parameters: "
                             + ", ".join(param_groups(self.param_names)))
        return hits[0]

    def struct_bytes(self) -> dict:
        """Bytes of the structs on an LP64 target (8-byte doubles, pointers, long long)."""
        w = self.work
        params = 8 * max(self.nparams, 1)
        state = params + 8 * (2 * max(self.nx, 1) + 2 + w["sz_arg"] + w["sz_res"]
                              + max(w["sz_iw"], 1) + max(w["sz_w"], 1))
        return {"params": params, "state": state}


def export_c(controller, sample_time: float, out, *, name: str | None = None,
             settings: dict | None = None, params: dict | None = None,
             command: list | None = None) -> ExportedController:
    """Write the digital controller at ``sample_time`` as C99 source, header and README.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in controller (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``),
        ``"FILE.py:FACTORY"``, a factory or a python-control system (continuous,
        or already discrete at ``sample_time``).
    sample_time : float
        TS [s], 0 < TS <= :data:`MAX_SAMPLE_TIME`.
    out : path
        Directory to write into (created if missing; the export's files in it are
        replaced).
    name : str, optional
        Prefix of the C symbols (default: the controller's name as a C identifier).
    settings : dict, optional
        Settings of a built-in controller (``{"lambda1": 20.0}``, ``switching``, ...).
    params : dict, optional
        python-control parameter overrides: the defaults of the parameter struct.
    command : list of str, optional
        The command line, recorded in ``metadata.json``.

    Returns
    -------
    ExportedController

    Raises
    ------
    ValueError
        Unknown controller or setting, sample time out of range, ``out`` not a
        writable directory, a name that is not a C identifier -- all before
        anything is generated or written.
    TypeError
        ``params`` not a dict.
    """
    Ts = check_export_sample_time(sample_time)
    directory = check_out_dir(out)
    if name is not None:
        check_c_name(name)
    ctrl, _spec, _factory = resolve_controller(controller, settings=settings)
    continuous = ctrl if ctrl.dt in (0, None) else None
    system = discretize(ctrl, Ts)
    check_params(params, system, repr(system.name))
    if name is None:
        name = c_identifier(ctrl.name).lower()
        name = name if re.match(r"[a-z_]", name) and name not in _C_KEYWORDS else f"c_{name}"
        name = check_c_name(name[:40])
    compiled = compile_system(system, params)
    if compiled.nr != system.ninputs:
        raise ValueError(f"{system.name!r}: the compiled controller reads {compiled.nr} "
                         f"exogenous signals, not its {system.ninputs} inputs")
    functions = [compiled.output.expand(f"{name}_casadi_output")]
    if compiled.state_labels:
        functions.append(compiled.update.expand(f"{name}_casadi_update"))
    code = _casadi_source(functions, f"{name}_casadi")
    up = name.upper()
    e = ExportedController(
        name=name, sample_time=Ts, directory=directory, source=directory / f"{name}.c",
        header=directory / f"{name}.h", readme=directory / "README.md",
        metadata=directory / "metadata.json", system=system, continuous=continuous,
        compiled=compiled, inputs=tuple(system.input_labels),
        outputs=tuple(compiled.output_labels), states=tuple(compiled.state_labels),
        param_names=tuple(compiled.param_names),
        input_constants=tuple(unique_identifiers(f"{up}_IN", system.input_labels)),
        output_constants=tuple(unique_identifiers(f"{up}_OUT", compiled.output_labels)),
        state_constants=tuple(unique_identifiers(f"{up}_X", compiled.state_labels)),
        param_constants=tuple(unique_identifiers(f"{up}_P", compiled.param_names)),
        defaults=np.asarray(compiled.pack(system, params), dtype=float),
        depends_on_time=any(any(f.which_depends("t", [f.name_out(0)], 1, False))
                            for f in functions), overrides=dict(params or {}),
        work={k: max(_work_size(code, f, k) for f in functions)
              for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")})
    errors = fractional_errors(system, Ts)
    stamp = text.stamp()
    files = {e.source: text.source(e, stamp, code), e.header: text.header(e, stamp),
             e.readme: text.readme(e, stamp, errors)}
    directory.mkdir(parents=True, exist_ok=True)
    for path, content in files.items():
        path.write_text(content)
    write_json(e.metadata, metadata(
        command=command, export={"name": name, "sample_time": Ts,
                                 "files": [p.name for p in files]},
        controller=describe(system), discretization=[
            {"block": b, "method": m, "how": DISCRETIZATIONS[m]}
            for b, m in discretization_of(continuous if continuous is not None else system)],
        settings=getattr(getattr(system, "settings", None), "as_dict", dict)(),
        parameter_overrides=params or {}, inputs=list(e.inputs), outputs=list(e.outputs),
        states=list(e.states),
        parameters={n: float(v) for n, v in zip(e.param_names, e.defaults, strict=True)},
        depends_on_time=e.depends_on_time, work=e.work, fractional_filter_errors=errors,
        struct_bytes_lp64=e.struct_bytes()))
    return e


def fractional_errors(system, sample_time: float) -> list[dict]:
    """The zero-order-hold error of a controller's Oustaloup filters at the sample time
    (:func:`~supercav_ctrl.fractional.sampled_filter_error`, in band [0.1, 10] rad/s and over
    the filters' band): for a controller whose settings name a fractional order ``beta`` and
    its ``oustaloup`` settings, the orders 1 - beta (unless D^(1-beta) is the derivative of
    the D^-beta filter, ``derivative="consistent"``) and -beta; else none."""
    from ..fractional import sampled_filter_error

    s = getattr(system, "settings", None)
    osets, beta = getattr(s, "oustaloup", None), getattr(s, "beta", None)
    if osets is None or beta is None:
        return []
    orders = [-beta] if getattr(s, "derivative", "oustaloup") == "consistent" \
        else [1.0 - beta, -beta]
    return [sampled_filter_error(alpha, sample_time, osets, band=band)
            for alpha in orders for band in ((0.1, 10.0), (osets.wb, osets.wh))]
