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
import datetime
import math
import os
import re
from pathlib import Path

import numpy as np

from ..controllers.registry import describe, resolve_controller
from ..engine.compiler import compile_system
from ..loop.assembly import SIGNAL_UNITS
from ..model.discretize import METHODS, check_sample_time, discretization_of, discretize
from ..model.errors import InputError
from ..report.files import git_revision, metadata, write_json

__all__ = ["export_c", "ExportedController", "MAX_SAMPLE_TIME", "check_export_sample_time",
           "check_out_dir", "check_c_name", "c_identifier", "void_unused_parameters",
           "declare_functions", "generate_c"]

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
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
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


def c_identifier(text: str) -> str:
    """``text`` as the upper-case body of a C identifier: every run of characters other
    than letters and digits becomes one ``_`` (``afosmc_core.A[3,4]`` -> ``AFOSMC_CORE_A_3_4``)."""
    body = re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").upper()
    return body or "X"


def _unique_identifiers(prefix: str, labels) -> list[str]:
    """``PREFIX_LABEL`` for each label, made unique by the label's index where two collide."""
    names = [f"{prefix}_{c_identifier(label)}" for label in labels]
    seen: dict = {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
    return [f"{n}_{i}" if seen[n] > 1 else n for i, n in enumerate(names)]


# ----------------------------------------------------------------------------- casadi part
_FUNCTION_HEAD = re.compile(
    r"^(?!\s)(?:static\s+)?[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\(([^()]*)\)\s*\{", re.M)


_COMMENTS_AND_LITERALS = re.compile(r"/\*.*?\*/|//[^\n]*|\"(?:\\.|[^\"\\])*\"|'(?:\\.|[^'\\])*'",
                                    re.S)


def _body_end(src: str, start: int) -> int:
    """Index just past the ``}`` that closes the block opened before ``start``."""
    depth, i = 1, start
    while depth:
        c = src[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif c in "\"'":
            i += 1
            while src[i] != c:
                i += 2 if src[i] == "\\" else 1
        elif src.startswith("/*", i):
            i = src.index("*/", i) + 1
        i += 1
    return i


def void_unused_parameters(src: str) -> str:
    """C source with ``(void)name;`` added at the top of every top-level function for each
    of its parameters that its body never names (``-Wunused-parameter`` of ``-Wextra``)."""
    out, pos = [], 0
    for m in _FUNCTION_HEAD.finditer(src):
        if m.start() < pos:
            continue
        end = _body_end(src, m.end())
        body = _COMMENTS_AND_LITERALS.sub(" ", src[m.end():end - 1])
        unused = []
        for decl in m.group(2).split(","):
            decl = decl.strip()
            if decl in ("", "void"):
                continue
            name = re.findall(r"[A-Za-z_]\w*", decl)[-1]
            if not re.search(rf"\b{name}\b", body):
                unused.append(name)
        if unused:
            out.append(src[pos:m.end()])
            out.append(" " + " ".join(f"(void){n};" for n in unused))
            pos = m.end()
    out.append(src[pos:])
    return "".join(out)


def declare_functions(src: str) -> str:
    """C source with a prototype of each of its external top-level functions placed before
    the first function (casadi's code has none: ``-Wmissing-prototypes`` reports them)."""
    heads = [m for m in _FUNCTION_HEAD.finditer(src)]
    if not heads:
        return src
    protos = [re.sub(r"\s*\{$", ";", m.group(0)) for m in heads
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


def _renamed(f, name: str):
    """The casadi function ``f`` under another name (its public symbol in the C code)."""
    import casadi as ca

    args = f.sx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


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
        ``afosmc_core.lambda1``); ``ValueError`` if none or several match."""
        hits = [i for i, n in enumerate(self.param_names) if n == key or n.endswith("." + key)]
        if len(hits) != 1:
            raise InputError(f"parameter {key!r}: {len(hits)} entries match; parameters: "
                             + ", ".join(_param_groups(self.param_names)))
        return hits[0]

    def struct_bytes(self) -> dict:
        """Bytes of the structs on an LP64 target (8-byte doubles, pointers, long long)."""
        w = self.work
        params = 8 * max(self.nparams, 1)
        state = params + 8 * (2 * max(self.nx, 1) + 2 + w["sz_arg"] + w["sz_res"]
                              + max(w["sz_iw"], 1) + max(w["sz_w"], 1))
        return {"params": params, "state": state}


def _depends_on_t(compiled) -> bool:
    deps = False
    for f in (compiled.update, compiled.output):
        if f.numel_out(0) and f.numel_in(0):
            deps = deps or any(f.which_depends("t", [f.name_out(0)], 1, False))
    return deps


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
    """
    Ts = check_export_sample_time(sample_time)
    directory = check_out_dir(out)
    if name is not None:
        check_c_name(name)
    ctrl, _spec, _factory = resolve_controller(controller, settings=settings)
    continuous = ctrl if ctrl.dt in (0, None) else None
    system = discretize(ctrl, Ts)
    unknown = sorted(set(params or {}) - set(system.params))
    if unknown:
        raise InputError(f"params: {', '.join(map(repr, unknown))} is not a parameter of "
                         f"{system.name!r}; parameters: {', '.join(sorted(system.params))}")
    if name is None:
        name = c_identifier(ctrl.name).lower()
        name = name if re.match(r"[a-z_]", name) and name not in _C_KEYWORDS else f"c_{name}"
        name = name[:40]
    cname = check_c_name(name)
    compiled = compile_system(system, params)
    files = generate_c(system, compiled, cname, Ts, params=params, continuous=continuous)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {}
    for key, fname in (("source", f"{cname}.c"), ("header", f"{cname}.h"),
                       ("readme", "README.md")):
        paths[key] = directory / fname
        paths[key].write_text(files[key])
    exported = files["exported"]
    exported.directory = directory
    exported.source, exported.header, exported.readme = (paths["source"], paths["header"],
                                                         paths["readme"])
    exported.metadata = directory / "metadata.json"
    write_json(exported.metadata, metadata(
        command=command, export={"name": cname, "sample_time": Ts,
                                 "files": [p.name for p in paths.values()]},
        controller=describe(system), discretization=[
            {"block": b, "method": m, "how": METHODS[m]}
            for b, m in discretization_of(continuous if continuous is not None else system)],
        settings=getattr(getattr(system, "settings", None), "as_dict", dict)(),
        parameter_overrides=params or {},
        inputs=list(exported.inputs), outputs=list(exported.outputs),
        states=list(exported.states),
        parameters={n: float(v) for n, v in zip(exported.param_names, exported.defaults,
                                                strict=True)},
        depends_on_time=exported.depends_on_time, work=exported.work,
        fractional_filter_errors=fractional_errors(system, Ts),
        struct_bytes_lp64=exported.struct_bytes()))
    return exported


# ----------------------------------------------------------------------------- generation
def _c_double(v: float) -> str:
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    text = repr(float(v))  # the shortest decimal that reads back as the same double
    return text if any(c in text for c in ".e") else text + ".0"


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


def _param_groups(names) -> list[str]:
    """Parameter names with array entries grouped: ``A[...] (396 entries)``."""
    groups: dict = {}
    for n in names:
        base = n.split("[", 1)[0]
        groups[base] = groups.get(base, 0) + 1
    return [f"{b}[...] ({k} entries)" if k > 1 or b not in names else b
            for b, k in groups.items()]


def _unit(label: str) -> tuple[str, str]:
    return SIGNAL_UNITS.get(label, ("(not known to the toolbox)", "an output of your controller"))


def generate_c(system, compiled, name: str, sample_time: float, *, params=None,
               continuous=None) -> dict:
    """The text of ``NAME.c``, ``NAME.h`` and ``README.md``, and the
    :class:`ExportedController` description (paths not set)."""
    check_c_name(name)
    up = name.upper()
    inputs = tuple(system.input_labels)
    outputs = tuple(compiled.output_labels)
    states = tuple(compiled.state_labels)
    names = tuple(compiled.param_names)
    defaults = np.asarray(compiled.pack(system, params), dtype=float)
    nx, nin = len(states), len(inputs)
    if compiled.nr != nin:
        raise ValueError(f"{system.name!r}: the compiled controller reads {compiled.nr} "
                         f"exogenous signals, not its {nin} inputs")
    fn_out = _renamed(compiled.output, f"{name}_casadi_output")
    functions = [fn_out]
    fn_upd = None
    if nx:
        fn_upd = _renamed(compiled.update, f"{name}_casadi_update")
        functions.append(fn_upd)
    code = _casadi_source(functions, f"{name}_casadi")
    work = {k: max(_work_size(code, f, k) for f in functions)
            for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    exported = ExportedController(
        name=name, sample_time=sample_time, directory=None, source=None, header=None,
        readme=None, metadata=None, system=system, continuous=continuous, compiled=compiled,
        inputs=inputs, outputs=outputs, states=states, param_names=names,
        input_constants=tuple(_unique_identifiers(f"{up}_IN", inputs)),
        output_constants=tuple(_unique_identifiers(f"{up}_OUT", outputs)),
        state_constants=tuple(_unique_identifiers(f"{up}_X", states)),
        param_constants=tuple(_unique_identifiers(f"{up}_P", names)),
        defaults=defaults, depends_on_time=_depends_on_t(compiled), work=work,
        overrides=dict(params or {}))
    stamp = _stamp()
    header = _header(exported, stamp)
    source = _source(exported, stamp, code)
    readme = _readme(exported, stamp)
    return {"header": header, "source": source, "readme": readme, "exported": exported}


def _stamp() -> str:
    from .._version import __version__

    rev = git_revision()
    where = f", git {rev['revision'][:12]}{' (modified)' if rev['dirty'] else ''}" \
        if rev["revision"] else ""
    day = datetime.date.today().isoformat()
    return f"supercav_ctrl {__version__}{where}, {day}"


def _enum(constants, labels, describe_row) -> str:
    rows = [f"    {c} = {i}, /* {_comment(describe_row(lab))} */"
            for i, (c, lab) in enumerate(zip(constants, labels, strict=True))]
    return "enum {\n" + "\n".join(rows) + "\n};\n" if rows else ""


def _header(e: ExportedController, stamp: str) -> str:
    up, n = e.name.upper(), e.name
    w = e.work
    guard = f"{up}_H"

    def signal(label):
        unit, meaning = _unit(label)
        return f"{label} [{unit}] {meaning}"

    time_note = ("reads t = k * TS" if e.depends_on_time
                 else "does not depend on t")
    lines = [
        f"/* {n}.h -- the digital controller {e.system.name!r} at TS = {e.sample_time:g} s,",
        f" * generated by {stamp}. Do not edit: export it again.",
        " * The interface, the signals with their units and the parameters: README.md. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"#define {up}_SAMPLE_TIME {_c_double(e.sample_time)} /* TS [s] */",
        f"#define {up}_N_IN {e.nin} /* inputs, in[] */",
        f"#define {up}_N_OUT {e.nout} /* outputs, out[] */",
        f"#define {up}_NX {e.nx} /* controller states, x[] */",
        f"#define {up}_NP {e.nparams} /* run-time parameters, params.p[] */",
        "",
        "/* Inputs: in[" + up + "_IN_...] (loop signals, SI units). */",
        _enum(e.input_constants, e.inputs, signal),
        "/* Outputs: out[" + up + "_OUT_...]. */",
        _enum(e.output_constants, e.outputs, signal),
    ]
    if e.nx:
        lines += ["/* States: x[" + up + "_X_...] (zero at rest). */",
                  _enum(e.state_constants, e.states, lambda s: s)]
    if e.nparams:
        lines += ["/* Parameters: params.p[" + up + "_P_...] (defaults: "
                  f"{n}_params_default). */",
                  _enum(e.param_constants, [f"{p} = {_c_double(float(v))}" for p, v in
                                            zip(e.param_names, e.defaults, strict=True)],
                        str)]
    lines += [
        "/* The run-time parameters (gains, limits, filter matrices): change them between",
        "   steps; the defaults are the design's. */",
        "typedef struct {",
        f"    double p[{max(e.nparams, 1)}]; /* {up}_NP entries"
        + (" (one unused: none)" if not e.nparams else "") + " */",
        f"}} {n}_params;",
        "",
        "/* Everything the controller needs between steps: no heap, no globals. */",
        "typedef struct {",
        f"    {n}_params params; /* run-time parameters */",
        f"    double x[{max(e.nx, 1)}]; /* controller state, {up}_NX entries"
        + (" (one unused: none)" if not e.nx else "") + " */",
        f"    double x_next[{max(e.nx, 1)}]; /* work: the next state */",
        f"    double t; /* time of the current sample [s]: k * {up}_SAMPLE_TIME ({time_note}) */",
        "    unsigned long long k; /* samples since init */",
        f"    const double *arg[{w['sz_arg']}]; /* casadi work arrays (sizes from casadi) */",
        f"    double *res[{w['sz_res']}];",
        f"    long long int iw[{max(w['sz_iw'], 1)}];",
        f"    double w[{max(w['sz_w'], 1)}];",
        f"}} {n}_state;",
        "",
        "/* The design's parameters into *params. */",
        f"void {n}_params_default({n}_params *params);",
        "/* Rest state (x = 0, k = 0) and the default parameters. */",
        f"void {n}_init({n}_state *state);",
        "/* One sample: out = output(t, x, in, p), then x = update(t, x, in, p), k += 1.",
        "   Returns 0 (casadi's status of the generated functions). */",
        f"int {n}_step({n}_state *state, const double in[{up}_N_IN], "
        f"double out[{up}_N_OUT]);",
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        f"#endif /* {guard} */",
        "",
    ]
    return "\n".join(lines)


def _source(e: ExportedController, stamp: str, casadi_code: str) -> str:
    up, n = e.name.upper(), e.name
    parts = [
        f"/* {n}.c -- the digital controller {e.system.name!r} at TS = {e.sample_time:g} s,",
        f" * generated by {stamp}. Do not edit: export it again.",
        " * Below: casadi's code of the compiled controller's output and update functions,",
        " * then the parameter defaults, init and step. C99, libm only, no heap. */",
        f'#include "{n}.h"',
        "",
        casadi_code.rstrip(),
        "",
        "/* ---------------------------------------------------------------- interface */",
    ]
    if e.nparams:
        rows = [f"    {_c_double(float(v))}, /* {c} */"
                for v, c in zip(e.defaults, e.param_constants, strict=True)]
        parts += [f"static const double {n}_param_defaults[{up}_NP] = {{", *rows, "};", "",
                  f"void {n}_params_default({n}_params *params) {{",
                  "    int i;",
                  f"    for (i = 0; i < {up}_NP; ++i) params->p[i] = {n}_param_defaults[i];",
                  "}"]
    else:
        parts += [f"void {n}_params_default({n}_params *params) {{",
                  "    params->p[0] = 0.0;",
                  "}"]
    parts += ["", f"void {n}_init({n}_state *state) {{"]
    if e.nx:
        parts += ["    int i;",
                  f"    for (i = 0; i < {up}_NX; ++i) {{",
                  "        state->x[i] = 0.0;",
                  "        state->x_next[i] = 0.0;",
                  "    }"]
    else:
        parts += ["    state->x[0] = 0.0;", "    state->x_next[0] = 0.0;"]
    parts += [f"    {n}_params_default(&state->params);",
              "    state->t = 0.0;",
              "    state->k = 0;",
              "}",
              "",
              f"int {n}_step({n}_state *state, const double in[{up}_N_IN], "
              f"double out[{up}_N_OUT]) {{"]
    if e.nx:
        parts += ["    int i, flag;"]
    else:
        parts += ["    int flag;"]
    parts += [f"    state->t = (double)state->k * {up}_SAMPLE_TIME;",
              "    state->arg[0] = &state->t;",
              "    state->arg[1] = state->x;",
              "    state->arg[2] = in;",
              "    state->arg[3] = state->params.p;",
              "    state->res[0] = out;",
              f"    flag = {n}_casadi_output(state->arg, state->res, state->iw, state->w, 0);",
              "    if (flag) return flag;"]
    if e.nx:
        parts += ["    state->res[0] = state->x_next;",
                  f"    flag = {n}_casadi_update(state->arg, state->res, state->iw, state->w, "
                  "0);",
                  "    if (flag) return flag;",
                  f"    for (i = 0; i < {up}_NX; ++i) state->x[i] = state->x_next[i];"]
    parts += ["    state->k += 1;", "    return 0;", "}", ""]
    return "\n".join(parts)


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


def _table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _readme(e: ExportedController, stamp: str) -> str:
    up, n = e.name.upper(), e.name
    src = e.continuous if e.continuous is not None else e.system
    sig_rows = []
    for i, (c, lab) in enumerate(zip(e.input_constants, e.inputs, strict=True)):
        unit, meaning = _unit(lab)
        sig_rows.append((i, f"`{c}`", f"`{lab}`", unit, meaning))
    out_rows = []
    for i, (c, lab) in enumerate(zip(e.output_constants, e.outputs, strict=True)):
        unit, meaning = _unit(lab)
        if lab in ("delta_e", "delta_c"):
            meaning += " commanded (the actuator's limits are not applied here)"
        out_rows.append((i, f"`{c}`", f"`{lab}`", unit, meaning))
    par_rows = []
    seen = set()
    for i, (c, pname) in enumerate(zip(e.param_constants, e.param_names, strict=True)):
        base = pname.split("[", 1)[0]
        if "[" in pname:
            if base in seen:
                continue
            seen.add(base)
            idx = [k for k, p in enumerate(e.param_names) if p.split("[", 1)[0] == base]
            par_rows.append((f"{idx[0]}–{idx[-1]}", f"`{c}` … `{e.param_constants[idx[-1]]}`",
                             f"`{base}[...]`", f"{len(idx)} entries"))
        else:
            par_rows.append((i, f"`{c}`", f"`{pname}`", _c_double(float(e.defaults[i]))))
    disc_rows = [(f"`{b}`", METHODS[m]) for b, m in discretization_of(src)]
    sizes = e.struct_bytes()
    fractional = ""
    errors = fractional_errors(e.system, e.sample_time)
    if errors:
        osets = e.system.settings.oustaloup
        rows = [(f"{r['alpha']:g}", f"[{r['band'][0]:g}, {r['band'][1]:.4g}]",
                 f"{r['relative']:.2g}", f"{r['dB']:.2g}", f"{r['deg']:.2g}") for r in errors]
        fractional = (
            f"\nThe fractional operators are Oustaloup filters, band [{osets.wb:g}, {osets.wh:g}]"
            f" rad/s, N = {osets.N} ({osets.method}, {osets.form} form), discretized by "
            f"zero-order hold; each filter's direct term acts on the current sample. Against the "
            f"continuous filters at TS = {e.sample_time:g} s (the discrete filter at "
            f"z = exp(j w TS) against the exact one):\n\n"
            + _table(("order", "band [rad/s]", "largest relative error", "dB", "deg"), rows)
            + "\n\nThe differentiator's large error in band is its direct term, which the "
            "hold does not delay while it delays the rest; `docs/export.md` of supercav_ctrl "
            "measures what it does to the closed loop.\n")
    time_text = ("The generated functions read the time `t`; `step` passes "
                 f"`t = k * {up}_SAMPLE_TIME`, `k` the samples since `{n}_init`."
                 if e.depends_on_time else
                 "The generated functions do not depend on the time `t` (`step` still "
                 f"keeps `t = k * {up}_SAMPLE_TIME` in the state).")
    text = f"""# `{n}`: the digital controller `{e.system.name}` at TS = {e.sample_time:g} s

Generated by {stamp} with `supercav_ctrl.export_c` (or `supercav-ctrl export`). Do not edit the
code: export it again. `{n}.c` and `{n}.h` are C99, use no heap and no library but `libm`, and
compile warning-free with `cc -std=c99 -Wall -Wextra -Werror`.

## Build

```sh
cc -std=c99 -Wall -Wextra -Werror -O2 -c {n}.c      # then link your program with -lm
```

Keep floating-point contraction off (`-std=c99` does for gcc; no `-ffast-math`): compiled that
way, the toolbox's tests find it equal to its Python digital controller to 1e-12.

## Use

```c
#include "{n}.h"

static {n}_state ctrl;                    /* {sizes['state']} bytes on LP64; no heap */

void setup(void) {{
    {n}_init(&ctrl);                      /* rest state, the design's parameters */
}}

void every_sample(const double in[{up}_N_IN], double out[{up}_N_OUT]) {{
    /* call once every {up}_SAMPLE_TIME = {e.sample_time:g} s, in[] sampled now */
    {n}_step(&ctrl, in, out);             /* returns 0 */
    /* out[{e.output_constants[0]}] ... go to the actuators (clip them there) */
}}
```

`{n}_step` computes `out = output(t, x, in, p)` and then `x = update(t, x, in, p)`: the output of
sample k uses the inputs of sample k, the state moves on to sample k + 1. Parameters are
`ctrl.params.p[{up}_P_...]`: change them between two steps (a gain, a limit) and the next step uses
them. The state starts at zero, the controller's rest state (`{n}_init`); set `ctrl.x[...]` after
init for another one. {time_text}

## Inputs `in[]`

{_table(("index", "constant", "signal", "unit", "meaning"), sig_rows)}

## Outputs `out[]`

{_table(("index", "constant", "signal", "unit", "meaning"), out_rows)}

## Parameters `params.p[]`

{_table(("index", "constant", "python-control name", "default"), par_rows)}

{("Arrays (filter matrices, gain matrices) are stored entry by entry; their names are "
  "`NAME[i,j]`, the constants `..._I_J`. They follow from the design (a new beta, band or "
  "sample time means new matrices): export again rather than edit them.") if seen else ""}

## States `x[]`

{e.nx} states{(": " + ", ".join(f"`{s}`" for s in e.states[:8])
               + (", ..." if e.nx > 8 else "")) if e.nx else ""}.

## Discretization

The C code is casadi's code generation of the toolbox's digital controller
`discretize(controller, {e.sample_time:g})`, compiled by `compile_system` -- the same controller
`closed_loop(discretize(controller, TS))` simulates in Python. Block by block:

{_table(("block", "discrete-time form"), disc_rows)}
{fractional}
## Memory

`{n}_state` holds everything: {sizes['params']} bytes of parameters and {sizes['state']} bytes in
all on an LP64 target ({e.nx} states, casadi work arrays arg[{e.work['sz_arg']}],
res[{e.work['sz_res']}], iw[{e.work['sz_iw']}], w[{e.work['sz_w']}]). The parameter defaults are
a constant table of {8 * e.nparams} bytes.
"""
    return _reflow(re.sub(r"\n{3,}", "\n\n", text))


def _reflow(text: str, width: int = 100) -> str:
    """Markdown with its plain paragraphs filled to ``width`` (tables, code, headings kept)."""
    import textwrap

    out, fenced = [], False
    for block in text.split("\n\n"):
        if block.count("```") % 2:
            fenced = not fenced
            out.append(block)
            continue
        if fenced or block.lstrip().startswith(("|", "#", "```", "-")):
            out.append(block)
        else:
            text = re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", "\0"),
                          " ".join(block.split()))
            out.append(textwrap.fill(text, width, break_on_hyphens=False,
                                     break_long_words=False).replace("\0", " "))
    return "\n\n".join(out)
