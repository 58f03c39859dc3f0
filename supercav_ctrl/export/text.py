"""The text of the exported files: ``NAME.h``, ``NAME.c`` around casadi's code, ``README.md``.

:func:`~.codegen.export_c` describes the export as an :class:`~.codegen.ExportedController`
and hands it here: :func:`header` writes the sizes, the index constants of the inputs,
outputs, states and parameters (their units and defaults in the comments), the parameter
and state structs and the interface; :func:`source` puts casadi's code of ``output`` and
``update`` before the parameter defaults, ``NAME_init`` and ``NAME_step``; :func:`readme`
names every signal with its unit, the parameters, the discretization (and the fractional
filters' error at the sample time), the build and the memory.  Every file opens with the
:func:`stamp` of the toolbox's version, git revision and day.  The C names come from
:func:`c_identifier` and :func:`unique_identifiers`.
"""

from __future__ import annotations

import datetime
import re
from collections import Counter
from typing import TYPE_CHECKING

from ..loop.assembly import SIGNAL_UNITS
from ..model.discretize import DISCRETIZATIONS, discretization_of
from ..runs.files import git_revision, markdown_table

if TYPE_CHECKING:
    from .codegen import ExportedController

__all__ = ["c_identifier", "unique_identifiers", "param_groups", "stamp", "header", "source",
           "readme"]


# ----------------------------------------------------------------------------- names
def c_identifier(text: str) -> str:
    """``text`` as the upper-case body of a C identifier: every run of characters other
    than letters and digits becomes one ``_`` (``afosmc_core.A[3,4]`` -> ``AFOSMC_CORE_A_3_4``)."""
    body = re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").upper()
    return body or "X"


def unique_identifiers(prefix: str, labels) -> list[str]:
    """``PREFIX_LABEL`` for each label, made unique by the label's index where two collide."""
    names = [f"{prefix}_{c_identifier(label)}" for label in labels]
    seen = Counter(names)
    return [f"{n}_{i}" if seen[n] > 1 else n for i, n in enumerate(names)]


# ----------------------------------------------------------------------------- text pieces
def _c_double(v: float) -> str:
    """The shortest decimal that reads back as the same double (Python's ``repr``, which
    always has a ``.`` or an exponent), C's macros for the non-finite ones."""
    text = repr(float(v))
    return {"nan": "NAN", "inf": "INFINITY", "-inf": "-INFINITY"}.get(text, text)


def _param_blocks(names) -> dict:
    """The indices of the parameters by base name (``A`` of ``A[3,4]``), in order."""
    blocks: dict = {}
    for i, n in enumerate(names):
        blocks.setdefault(n.split("[", 1)[0], []).append(i)
    return blocks


def param_groups(names) -> list[str]:
    """Parameter names with array entries grouped: ``A[...] (396 entries)``."""
    return [f"{b}[...] ({len(ix)} entries)" if len(ix) > 1 or b not in names else b
            for b, ix in _param_blocks(names).items()]


def _signal_table(constants, labels, outputs: bool = False) -> str:
    """README table of signals: index, constant, name, unit, meaning (an output deflection is
    the command)."""
    rows = []
    for i, (c, lab) in enumerate(zip(constants, labels, strict=True)):
        unit, meaning = _unit(lab)
        if outputs and lab in ("delta_e", "delta_c"):
            meaning += " commanded (the actuator's limits are not applied here)"
        rows.append((i, f"`{c}`", f"`{lab}`", unit, meaning))
    return markdown_table(("index", "constant", "signal", "unit", "meaning"), rows)


def _unit(label: str) -> tuple[str, str]:
    return SIGNAL_UNITS.get(label, ("(not known to the toolbox)", "an output of your controller"))


def stamp() -> str:
    """Who wrote the files: ``supercav_ctrl VERSION, git REVISION[ (modified)], DAY``."""
    from .._version import __version__

    rev = git_revision()
    where = f", git {rev['revision'][:12]}{' (modified)' if rev['dirty'] else ''}" \
        if rev["revision"] else ""
    day = datetime.date.today().isoformat()
    return f"supercav_ctrl {__version__}{where}, {day}"


# ----------------------------------------------------------------------------- the files
def _enum(constants, comments) -> str:
    """A C enum of the index constants, each with its comment (a ``*/`` in one broken up)."""
    rows = [f"    {c} = {i}, /* {text.replace('*/', '* /')} */"
            for i, (c, text) in enumerate(zip(constants, comments, strict=True))]
    return "enum {\n" + "\n".join(rows) + "\n};\n" if rows else ""


def header(e: ExportedController, stamp: str) -> str:
    """The text of ``NAME.h``: sizes, index constants, the structs, the interface."""
    up, n, w = e.name.upper(), e.name, e.work

    def signal(label):
        unit, meaning = _unit(label)
        return f"{label} [{unit}] {meaning}"

    states = params = ""
    if e.nx:
        states = (f"/* States: x[{up}_X_...] (zero at rest). */\n"
                  f"{_enum(e.state_constants, e.states)}\n")
    if e.nparams:
        defaults = [f"{p} = {_c_double(v)}" for p, v in zip(e.param_names, e.defaults, strict=True)]
        params = (f"/* Parameters: params.p[{up}_P_...] (defaults: {n}_params_default). */\n"
                  f"{_enum(e.param_constants, defaults)}\n")
    time_note = "reads t = k * TS" if e.depends_on_time else "does not depend on t"
    unused = " (one unused: none)"
    return f"""/* {n}.h -- the digital controller {e.system.name!r} at TS = {e.sample_time:g} s,
 * generated by {stamp}. Do not edit: export it again.
 * The interface, the signals with their units and the parameters: README.md. */
#ifndef {up}_H
#define {up}_H

#ifdef __cplusplus
extern "C" {{
#endif

#define {up}_SAMPLE_TIME {_c_double(e.sample_time)} /* TS [s] */
#define {up}_N_IN {e.nin} /* inputs, in[] */
#define {up}_N_OUT {e.nout} /* outputs, out[] */
#define {up}_NX {e.nx} /* controller states, x[] */
#define {up}_NP {e.nparams} /* run-time parameters, params.p[] */

/* Inputs: in[{up}_IN_...] (loop signals, SI units). */
{_enum(e.input_constants, map(signal, e.inputs))}
/* Outputs: out[{up}_OUT_...]. */
{_enum(e.output_constants, map(signal, e.outputs))}
{states}{params}/* The run-time parameters (gains, limits, filter matrices): change them between
   steps; the defaults are the design's. */
typedef struct {{
    double p[{max(e.nparams, 1)}]; /* {up}_NP entries{"" if e.nparams else unused} */
}} {n}_params;

/* Everything the controller needs between steps: no heap, no globals. */
typedef struct {{
    {n}_params params; /* run-time parameters */
    double x[{max(e.nx, 1)}]; /* controller state, {up}_NX entries{"" if e.nx else unused} */
    double x_next[{max(e.nx, 1)}]; /* work: the next state */
    double t; /* time of the current sample [s]: k * {up}_SAMPLE_TIME ({time_note}) */
    unsigned long long k; /* samples since init */
    const double *arg[{w['sz_arg']}]; /* casadi work arrays (sizes from casadi) */
    double *res[{w['sz_res']}];
    long long int iw[{max(w['sz_iw'], 1)}];
    double w[{max(w['sz_w'], 1)}];
}} {n}_state;

/* The design's parameters into *params. */
void {n}_params_default({n}_params *params);
/* Rest state (x = 0, k = 0) and the default parameters. */
void {n}_init({n}_state *state);
/* One sample: out = output(t, x, in, p), then x = update(t, x, in, p), k += 1.
   Returns 0 (casadi's status of the generated functions). */
int {n}_step({n}_state *state, const double in[{up}_N_IN], double out[{up}_N_OUT]);

#ifdef __cplusplus
}}
#endif

#endif /* {up}_H */
"""


def source(e: ExportedController, stamp: str, casadi_code: str) -> str:
    """The text of ``NAME.c``: ``casadi_code`` (the generated functions), then the
    parameter defaults, ``NAME_init`` and ``NAME_step``."""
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
    defaults = ["    params->p[0] = 0.0;"]  # the one unused entry
    if e.nparams:
        rows = [f"    {_c_double(float(v))}, /* {c} */"
                for v, c in zip(e.defaults, e.param_constants, strict=True)]
        parts += [f"static const double {n}_param_defaults[{up}_NP] = {{", *rows, "};", ""]
        defaults = ["    int i;",
                    f"    for (i = 0; i < {up}_NP; ++i) params->p[i] = {n}_param_defaults[i];"]
    parts += [f"void {n}_params_default({n}_params *params) {{", *defaults, "}",
              "",
              f"void {n}_init({n}_state *state) {{"]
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
    parts += ["    int i, flag;" if e.nx else "    int flag;",
              f"    state->t = (double)state->k * {up}_SAMPLE_TIME;",
              "    state->arg[0] = &state->t;",
              "    state->arg[1] = state->x;",
              "    state->arg[2] = in;",
              "    state->arg[3] = state->params.p;"]
    for res, f in [("out", "output"), ("state->x_next", "update")][:2 if e.nx else 1]:
        parts += [f"    state->res[0] = {res};",
                  f"    flag = {n}_casadi_{f}(state->arg, state->res, state->iw, state->w, 0);",
                  "    if (flag) return flag;"]
    if e.nx:
        parts += [f"    for (i = 0; i < {up}_NX; ++i) state->x[i] = state->x_next[i];"]
    parts += ["    state->k += 1;", "    return 0;", "}", ""]
    return "\n".join(parts)


def readme(e: ExportedController, stamp: str, errors: list[dict]) -> str:
    """The text of ``README.md``: build, use, every signal and parameter, discretization,
    memory.  ``errors`` are the fractional filters' errors at the sample time
    (:func:`~.codegen.fractional_errors`; none: no paragraph on them)."""
    up, n = e.name.upper(), e.name
    src = e.continuous if e.continuous is not None else e.system
    par_rows, c = [], e.param_constants
    arrays = any("[" in p for p in e.param_names)
    for base, ix in _param_blocks(e.param_names).items():
        if "[" in e.param_names[ix[0]]:  # an array, entry by entry
            par_rows.append((f"{ix[0]}–{ix[-1]}", f"`{c[ix[0]]}` … `{c[ix[-1]]}`",
                             f"`{base}[...]`", f"{len(ix)} entries"))
        else:
            par_rows.append((ix[0], f"`{c[ix[0]]}`", f"`{base}`",
                             _c_double(float(e.defaults[ix[0]]))))
    disc_rows = [(f"`{b}`", DISCRETIZATIONS[m]) for b, m in discretization_of(src)]
    sizes = e.struct_bytes()
    fractional = ""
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
            + markdown_table(("order", "band [rad/s]", "largest relative error", "dB", "deg"), rows)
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

{_signal_table(e.input_constants, e.inputs)}

## Outputs `out[]`

{_signal_table(e.output_constants, e.outputs, outputs=True)}

## Parameters `params.p[]`

{markdown_table(("index", "constant", "python-control name", "default"), par_rows)}

{("Arrays (filter matrices, gain matrices) are stored entry by entry; their names are "
  "`NAME[i,j]`, the constants `..._I_J`. They follow from the design (a new beta, band or "
  "sample time means new matrices): export again rather than edit them.") if arrays else ""}

## States `x[]`

{e.nx} states{(": " + ", ".join(f"`{s}`" for s in e.states[:8])
               + (", ..." if e.nx > 8 else "")) if e.nx else ""}.

## Discretization

The C code is casadi's code generation of the toolbox's digital controller
`discretize(controller, {e.sample_time:g})`, compiled by `compile_system` -- the same controller
`closed_loop(discretize(controller, TS))` simulates in Python. Block by block:

{markdown_table(("block", "discrete-time form"), disc_rows)}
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
        if block.count("```") % 2:  # a fence opens or closes: the block as it is
            fenced = not fenced
        elif not fenced and not block.lstrip().startswith(("|", "#", "```", "-")):
            words = re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", "\0"),
                           " ".join(block.split()))
            block = textwrap.fill(words, width, break_on_hyphens=False,
                                  break_long_words=False).replace("\0", " ")
        out.append(block)
    return "\n\n".join(out)
