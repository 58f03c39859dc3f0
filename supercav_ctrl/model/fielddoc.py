"""Field docstrings that ``help()`` shows: each field's meaning written once, beside it.

The toolbox's dataclasses document every field where it is defined -- a string
literal right below it (an attribute docstring, the convention Sphinx reads)
or, for a short one, a ``#:`` comment on its line.  Python
keeps neither at run time, so ``help()`` and :func:`inspect.getdoc` would not
show them.  :func:`document_fields` reads them from the class's source once, at
import, and adds them to the class docstring as a numpydoc section::

    beta : float, default 0.05
        Fractional order beta, 0 < beta < 1 (paper: 0.05).

Without the source (a byte-code-only install) the docstring is left as it is.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import linecache
import re

from .errors import check_choice

__all__ = ["document_fields", "field_docs", "Replaceable"]

#: Sections numpydoc places after "Parameters" and "Attributes" (the new section
#: goes before the first of them that the docstring already has).
_AFTER = {
    "Parameters": ("Attributes", "Returns", "Raises", "Methods", "See Also", "Notes",
                   "References", "Examples"),
    "Attributes": ("Methods", "See Also", "Notes", "References", "Examples"),
}

_SIMPLE = (int, float, str, bool, type(None))


def _class_node(cls):
    """``(ClassDef, source, lines)`` of a top-level class, parsing only its own block (a
    few lines, not the module: this runs at import), or None without the source."""
    try:
        filename = inspect.getsourcefile(cls)
    except (TypeError, OSError):  # a built-in or a class made at run time
        return None
    if not filename or "." in cls.__qualname__:
        return None
    lines = linecache.getlines(filename)
    head = re.compile(rf"class {re.escape(cls.__name__)}\b")
    first = next((i for i, line in enumerate(lines) if head.match(line)), None)
    if first is None:
        return None
    last = next((j for j in range(first + 1, len(lines))
                 if lines[j].strip() and not lines[j][0].isspace()
                 and not lines[j].startswith("#")), len(lines))
    block = lines[first:last]
    source = "".join(block)
    try:
        node = ast.parse(source).body[0]
    except SyntaxError:
        return None
    return node, source, block


def field_docs(cls) -> dict[str, tuple[str, str | None, str | None]]:
    """``{name: (type, default, doc)}`` of the annotated fields of ``cls`` and its bases,
    read from their source (``{}`` where there is none); ``default`` is None for a field
    without one, ``doc`` None for an undocumented field."""
    out: dict = {}
    for klass in reversed(cls.__mro__):
        found = _class_node(klass) if klass.__module__ != "builtins" else None
        if found is None:
            continue
        node, source, lines = found
        for item, nxt in zip(node.body, [*node.body[1:], None], strict=True):
            if not (isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)):
                continue
            if (isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                    and isinstance(nxt.value.value, str)):
                doc = inspect.cleandoc(nxt.value.value)
            else:  # the ``#:`` comment on the field's last line, if any
                m = re.search(r"#:\s?(.*)$", lines[item.end_lineno - 1].rstrip("\n"))
                doc = m.group(1).strip() if m else None
            default = None
            if item.value is not None:
                default = _default_text(klass, item.target.id, item.value, source)
            out[item.target.id] = (ast.unparse(item.annotation), default, doc)
    return out


def _default_text(cls, name, value, source) -> str:
    """A field's default as the reader should see it: the value for a number, a string or
    a short tuple of them, what a dataclass field's ``default_factory`` makes (``{}``,
    ``DivergenceBounds()``), else the expression as written (``ActuatorLimits()``)."""
    # The plain default: typing.NamedTuple keeps it in _field_defaults, a dataclass as the
    # class attribute (a factory's it deletes: MISSING, not simple).
    runtime = getattr(cls, "_field_defaults", vars(cls)).get(name, dataclasses.MISSING)
    if isinstance(runtime, _SIMPLE) or (isinstance(runtime, tuple) and len(runtime) <= 6
                                        and all(isinstance(v, _SIMPLE) for v in runtime)):
        return repr(runtime)
    field = getattr(cls, "__dataclass_fields__", {}).get(name)
    if field is not None and field.default_factory is not dataclasses.MISSING:
        factory = field.default_factory.__name__
        return {"dict": "{}", "list": "[]", "tuple": "()"}.get(factory, f"{factory}()")
    return ast.get_source_segment(source, value) or ast.unparse(value)


def document_fields(cls=None, *, section: str = "Parameters"):
    """Class decorator: add the fields' docstrings to the class docstring (numpydoc).

    Parameters
    ----------
    cls : type
        A dataclass or a ``typing.NamedTuple`` whose fields are documented in its source.
    section : {"Parameters", "Attributes"}
        The section's title: "Parameters" for what users build (settings), "Attributes"
        for what the toolbox returns (results).

    Returns
    -------
    type
        ``cls``, its ``__doc__`` extended (the class is not otherwise changed): every
        annotated field of :func:`field_docs`, in its order (the bases' first, as dataclasses
        and ``NamedTuple`` order their fields).
    """
    check_choice("section", section, _AFTER)

    def decorate(klass):
        docs = field_docs(klass)
        if not docs:
            return klass
        entries = []
        for name, (typ, default, doc) in docs.items():
            head = f"{name} : {typ}" + (f", default {default}" if default is not None else "")
            body = "\n".join("    " + line if line else "" for line in (doc or "").splitlines())
            entries.append(head + ("\n" + body if body else ""))
        text = inspect.cleandoc(klass.__doc__ or "")
        block = f"{section}\n{'-' * len(section)}\n" + "\n".join(entries)
        headings = [m for m in re.finditer(r"^(\S[^\n]*)\n-{3,}[ \t]*$", text, re.M)
                    if m.group(1).strip() in _AFTER[section]]
        if headings:
            at = headings[0].start()
            text = text[:at] + block + "\n\n" + text[at:]
        else:
            text = (text + "\n\n" if text else "") + block
        klass.__doc__ = text
        return klass

    return decorate if cls is None else decorate(cls)


class Replaceable:
    """Mixin of the toolbox's frozen dataclasses (settings, vehicle, scenario): :meth:`replace`."""

    def replace(self, **changes):
        """Return a copy with some fields changed (validated again by ``__post_init__``)."""
        return dataclasses.replace(self, **changes)
