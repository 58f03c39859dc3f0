"""The tables the toolbox writes, each declared once, and the names their columns share.

A table is declared by the code that writes it (or makes its rows): a class decorated
by :func:`table` whose fields are its columns (or families of columns), in order, each
documented ``[unit] meaning``, or a :class:`Table` listing them, for one whose columns
are mostly shared names or another table's.  Every declaration registers in
:data:`TABLES`; ``metadata.json`` records each CSV a command wrote with its columns'
units and meanings (:meth:`Table.write`, :meth:`Table.entry`), and ``docs/outputs.md``
is generated from :data:`TABLES` (:mod:`supercav_ctrl.report.outputs`).

A column a declaration does not document is one of the shared names
(:func:`describe`): the status and error words, the metrics of
:mod:`~supercav_ctrl.runs.metrics`, the loop's signals
(:mod:`~supercav_ctrl.loop.signals`), and the names a study varies --
``vehicle.FIELD`` and ``nominal.FIELD`` (the field documentation of
:class:`~supercav_ctrl.VehicleParams`), a built-in controller's settings (its
settings dataclass), ``mass_change``, ``disturbance``, ``depth``, ``delta_max``, ...
-- or a column another table of the same command documents.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

from ..controllers.registry import CONTROLLERS
from ..loop.hardware import Hardware
from ..loop.signals import SIGNALS
from ..model.fielddoc import field_docs as _read_field_docs
from ..model.params import VehicleParams
from .files import OPTIONAL_COLUMNS, write_rows
from .metrics import METRIC_DEFINITIONS, METRIC_KEYS, METRIC_UNITS

__all__ = ["CONVENTIONS", "AXES", "FIXED", "FAMILIES", "TABLES", "Table", "table", "describe",
           "field_docs", "UNSTATED"]

#: How every table writes its units and cells (``docs/outputs.md`` states it).
CONVENTIONS = (
    "Units: SI (m, s, rad, kg, N), `-` for a dimensionless number, `%` for a percentage, "
    "`text` for words (names, statuses, messages), `bool` for True/False.  Cells: numbers in "
    "their shortest round-trip form; `nan` for a quantity undefined on that row, `inf` for "
    "one that was never reached (a settling time of a run that never settles); an empty "
    "cell only in a text column.")

#: Names of the study axes that are not parameters of a block (docs of DesignSpace).
AXES = {
    "disturbance": ("N", "vertical disturbance force from the scenario's dist_start"),
    "depth": ("m", "depth command of the step"),
    "delta_max": ("rad", "deflection limit of both surfaces (actuators and allocation)"),
    "delta_e_max": ("rad", "fin deflection limit"),
    "delta_c_max": ("rad", "cavitator deflection limit"),
    "wb": ("rad/s", "lower edge of the Oustaloup band"),
    "wh": ("rad/s", "upper edge of the Oustaloup band"),
    "N": ("-", "Oustaloup order (2N + 1 poles and zeros)"),
}

#: The words every command's tables share.
FIXED = {
    "status": ("text", "ok (finished), diverged (left the model's domain: see error) or "
                       "failed (the solver gave up: see error)"),
    "error": ("text", "why a point did not finish (empty when ok; the column is left out "
                      "when every point finished)"),
    "message": ("text", "why a run did not finish (left out when every run finished)"),
    "scenario": ("text", "scenario name (step, mass_change, disturbance, ...)"),
    "controller": ("text", "controller name"),
    "engine": ("text", "simulation engine (casadi or python-control)"),
}

#: Families of columns any table may have, expanded by :meth:`Table.names`.
FAMILIES = {
    "<every metric>": ("each metric's", "the metrics below"),
    "<every loop output>": ("each signal's", "the closed loop's outputs: the signals below "
                                             "that the controller has"),
}

#: The unit of a field whose documentation states none.
UNSTATED = "not stated"


@functools.cache
def field_docs(cls) -> dict:
    """``{field: documentation}`` of a dataclass (the strings under its fields, read by
    :func:`supercav_ctrl.model.fielddoc.field_docs`), spaces collapsed."""
    return {name: " ".join(doc.split()) for name, (_t, _d, doc) in _read_field_docs(cls).items()
            if doc}


def _unit_and_meaning(doc: str) -> tuple[str, str]:
    """The unit in the first ``[...]`` of a field's documentation and the documentation
    without it."""
    m = re.search(r"\[([^\]]+)\]", doc)
    unit = m.group(1) if m else UNSTATED
    text = (doc[:m.start()].rstrip() + doc[m.end():]) if m else doc
    return unit, " ".join(text.replace("``", "").split()).rstrip(".")


def _entry(unit: str, meaning: str) -> dict:
    return {"unit": unit, "meaning": meaning}


def describe(name: str, *, settings=None) -> dict:
    """``{"unit": ..., "meaning": ...}`` of a shared column name.

    Parameters
    ----------
    name : str
        The column name.
    settings : type, optional
        The settings dataclass of the controller of the study, for its gains
        (default: looked up among the built-in controllers).

    Raises
    ------
    KeyError
        For a name that is not shared (a table's own column, or unknown).
    """
    for known in (FIXED, METRIC_DEFINITIONS, AXES):
        if name in known:
            return _entry(*known[name])
    if name in SIGNALS:
        return _entry(SIGNALS[name].unit, SIGNALS[name].meaning)
    head, dot, field = name.partition(".")
    if dot and head == "actuator" and field in field_docs(Hardware):
        return _entry(*_unit_and_meaning(field_docs(Hardware)[field]))
    if name.startswith("noise_"):
        unit = "-" if name == "noise_seed" else SIGNALS[name[6:]].unit
        return _entry(unit, "seed of the sensor noise" if name == "noise_seed" else
                      f"standard deviation of the sensor noise on {name[6:]}")
    if dot and head in ("vehicle", "nominal"):
        doc = field_docs(VehicleParams).get(field)
        if doc is None:
            raise KeyError(name)
        unit, meaning = _unit_and_meaning(doc)
        who = "the vehicle flown" if head == "vehicle" else "the controller's design model"
        return _entry(unit, f"{meaning} ({who})")
    for cls in [*([settings] if settings is not None else []),
                *(spec.settings for spec in CONTROLLERS.values())]:
        if (doc := field_docs(cls).get(name)) is not None:
            unit, meaning = _unit_and_meaning(doc)
            return _entry(unit, f"controller setting: {meaning}")
    raise KeyError(name)


def _pattern(column: str):
    """A family written with literal text (``pass_<requirement>``) as a regular expression
    naming its parts; None for a bare family (``<each grid name>``: shared names)."""
    parts = re.split(r"<(\w+)>", column)
    if len(parts) == 1 or not "".join(parts[::2]):
        return None
    return re.compile("".join(re.escape(p) if i % 2 == 0 else f"(?P<{p}>.+?)"
                              for i, p in enumerate(parts)) + "$")


#: Every declared table, by ``(command, file name)``, in declaration order.
TABLES: dict = {}


class Table:
    """A table a command writes, declared once by the code that writes it.

    Parameters
    ----------
    command : str
        The command that writes it (``metadata.json`` and ``docs/outputs.md`` group by it).
    name : str
        Its file name.
    row : str
        What a row is.
    columns : list of str
        Its columns in order: names, or families in angle brackets -- ``"<every
        metric>"`` (:data:`~.metrics.METRIC_KEYS`), or one the writer gives to
        :meth:`names` (``"<each grid name>"``, ``"pass_<requirement>"``) -- or, for one
        written with literal text, leaves to the rows' columns it matches.
    own : dict, optional
        ``{column: (unit, meaning)}`` of the columns and families only this command's
        tables have; a family's parts (``<requirement>``) are replaced by a column's in
        its meaning, and a ``<metric>`` part gives the column that metric's unit.
    optional : tuple of str
        Columns left out of the file when no row has anything in them.
    sparse : tuple of str
        Columns kept although they may be empty on every row of a small study (they do
        not apply there), so that the table's columns do not depend on what it found.
    types : dict, optional
        ``{column: type}``, as written (``"float"``, ``"str | None"``, ...): the field
        types of a table declared by :func:`table` (empty for one declared here).
    """

    def __init__(self, command: str, name: str, row: str, columns, own=None, *,
                 optional=OPTIONAL_COLUMNS, sparse=(), types=None):
        self.command, self.name, self.row = command, name, row
        self.columns, self.own = list(columns), dict(own or {})
        self.optional, self.sparse = tuple(optional), tuple(sparse)
        self.types = dict(types or {})
        TABLES[(command, name)] = self

    def names(self, *families, rows=()) -> list[str]:
        """The column names: ``<every metric>`` expanded, and each other family, in
        order, replaced by the next of ``families`` -- one written with literal text
        (``eig<k>_<part>``) past those given by the columns of ``rows`` it matches, in
        their order."""
        given, out = iter(families), []
        for c in self.columns:
            if c == "<every metric>":
                out += METRIC_KEYS
            elif "<" not in c:
                out.append(c)
            elif (part := next(given, None)) is not None:  # a family, given its names
                out += list(part)
            else:  # written with literal text: the columns of rows it matches
                if (pattern := _pattern(c)) is None:
                    raise ValueError(f"{self.name}: the family {c!r} needs its names")
                out += dict.fromkeys(k for r in rows for k in r if pattern.match(k))
        return out

    def describe(self, column: str, *, settings=None) -> dict:
        """``{"unit", "meaning"}`` of one of its columns: its own, a family's, another
        table's of the command, or a shared name's (:func:`describe`)."""
        if column in self.own:
            return _entry(*self.own[column])
        for family, (unit, meaning) in self.own.items():
            if (regex := _pattern(family)) and (m := regex.match(column)):
                for part, value in m.groupdict().items():
                    meaning = meaning.replace(f"<{part}>", value)
                return _entry(METRIC_UNITS.get(m.groupdict().get("metric"), unit), meaning)
        for other in TABLES.values():
            if other.command == self.command and column in other.own:
                return _entry(*other.own[column])
        try:
            return describe(column, settings=settings)
        except KeyError:  # a python-control parameter of a user's controller
            return _entry("as defined by the controller",
                          f"parameter {column!r} of the controller (not a built-in name)")

    def entry(self, columns, *, settings=None) -> dict:
        """Its ``metadata.json`` entry: what a row is and each of ``columns`` (a built-in
        controller's gains those of ``settings``, a name of one)."""
        spec = CONTROLLERS.get(settings) if isinstance(settings, str) else None
        cls = spec.settings if spec else None
        return {"rows": self.row, "columns": {c: self.describe(c, settings=cls)
                                              for c in columns}}

    def write(self, out, rows, *families, settings=None) -> dict:
        """Write ``out/NAME``: the declared columns (``families`` as for :meth:`names`),
        a missing cell ``nan`` (empty in a text column), an optional column no row has
        anything in left out.  Returns its :meth:`entry`.

        Raises
        ------
        ValueError
            For a row with a column the declaration does not have.
        """
        names = self.names(*families, rows=rows)
        extra = sorted({k for r in rows for k in r} - set(names))
        if extra:
            raise ValueError(f"{self.name}: the rows have columns {extra} that its "
                             f"declaration ({self.command}) does not")
        described = self.entry(names, settings=settings)["columns"]
        blank = {c: "" if described[c]["unit"] == "text" else math.nan for c in names}
        cells = [{c: blank[c] if r.get(c) is None else r[c] for c in names} for r in rows]
        written = write_rows(Path(out) / self.name, cells, names, optional=self.optional)
        return {"rows": self.row, "columns": {c: described[c] for c in written}}


def table(command: str, name: str, row: str, *, sparse=()):
    """Class decorator: the :class:`Table` whose columns are the class's fields, in order.

    Each field's documentation (a string below it, as for
    :class:`~supercav_ctrl.VehicleParams`) gives its ``[unit]`` and meaning; a field
    without one is a shared name (:func:`describe`) or another table's of the command.
    A field whose value is a string is the family of columns it names (``eig: float =
    "eig<k>_<part>"``, documented as a family of :class:`Table`).  A field typed
    ``... | None`` is optional: left out of the file when no row has anything in it.
    The class is replaced by its table (it is only the declaration), which keeps the
    fields' types (:attr:`Table.types`: a blank row by type, for one).
    """
    def declare(cls) -> Table:
        column = {f: vars(cls).get(f, f) for f in cls.__annotations__}
        types = {column[f]: str(ann) for f, ann in cls.__annotations__.items()}
        optional = [c for c, t in types.items() if "None" in t]
        return Table(command, name, row, types,
                     {column[f]: _unit_and_meaning(doc) for f, doc in field_docs(cls).items()},
                     optional=(*OPTIONAL_COLUMNS, *optional), sparse=sparse, types=types)
    return declare
