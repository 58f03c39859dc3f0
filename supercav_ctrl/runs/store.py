"""Where a batch keeps what it finished: a study's table, or a set of runs, resumable.

* :class:`TableStore` -- ``DIR/TABLE.csv`` written row by row as chunks finish, with its
  ``metadata.json`` (``running``, ``interrupted``, ``complete``): an interrupted study
  keeps every finished point, and ``resume`` skips them (a last row cut by a kill is
  dropped and run again); at the end the table is rewritten in the study's order -- the
  file an uninterrupted run writes;
* :class:`RunStore` -- finished runs (:class:`~.simulation.RunResult`, signals included)
  kept one file each, taken back only for the same job;
* :class:`TableRows` -- the row access every study result shares.

Both stores have the interface :func:`~.batch.run_batch` writes to: ``append(chunk)``
and ``interrupted(finished, **meta)``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import pickle
from pathlib import Path

import numpy as np

from ..engine.cache import write_atomic
from ..model.errors import InputError
from .files import format_cell, json_safe, metadata, require_pandas, write_json, write_rows

__all__ = ["STATUSES", "TableStore", "RunStore", "TableRows", "format_cell", "parse_cell",
           "read_table", "text_columns"]

#: Status of a point: finished, left the model's domain, or the solver gave up.
STATUSES = ("ok", "diverged", "failed")


def text_columns(table, columns) -> tuple[str, ...]:
    """Those of ``columns`` that ``table`` (a :class:`~.columns.Table`) declares in unit
    ``text``: words, kept as they are (the others hold numbers)."""
    return tuple(c for c in columns if table.describe(c)["unit"] == "text")


def parse_cell(column: str, text, textual=("status", "error")):
    """A cell as a row holds it: the words of a ``textual`` column as they are, else a float
    -- of a CSV cell read back (empty: NaN) or of a value a point's row was made with."""
    if column in textual:
        return text
    if text == "":
        return math.nan
    return float(text)


def read_table(path: Path, *, check: bool = False,
               text=("status", "error")) -> tuple[list[str], list[dict]]:
    """Header and rows of a study's CSV table; a last line cut by a kill is dropped.

    With ``check``, a finished row whose cell cannot be read back (a number
    column -- any but the ``text`` columns -- that holds no number) raises
    ``InputError`` naming the file, the row and the column -- so a damaged
    file is refused before any work.
    """
    body = path.read_text()
    if body and not body.endswith("\n"):
        body = body[:body.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(body, newline=""))
    header = next(reader, [])  # an empty file: no header, no rows
    rows = []
    for number, rec in enumerate(reader, start=1):
        row = dict(zip(header, rec, strict=False))
        if len(rec) == len(header) and row.get("status") in STATUSES:
            for column, cell in row.items() if check else ():
                try:
                    parse_cell(column, cell, text)
                except ValueError:
                    raise InputError(f"resume: {path}, row {number}, column {column!r}: "
                                     f"{cell!r} is not a number; repair or delete the "
                                     f"row (it is then simulated again)") from None
            rows.append(row)
    return header, rows


class TableRows:
    """Row access a study's result shares: ``len``, iteration over the row dicts, a column
    as an array (``result["iae"]``), the count of each status, and ``to_pandas()``.  The
    class sets ``table`` (its declaration, :class:`~.columns.Table`), ``rows`` and
    ``columns``; the text columns (:meth:`is_text`) are those the table declares in unit
    ``text``."""

    def is_text(self, column: str) -> bool:
        """Whether ``column`` holds words (declared in unit ``text`` by ``table``)."""
        return self.table.describe(column)["unit"] == "text"

    def counts(self) -> dict[str, int]:
        """How many rows have each status of :data:`STATUSES`: ``{status: count}``."""
        return {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}

    def counts_text(self) -> str:
        """The counts in words, as results and the command line print them: ``"7 ok, 1
        diverged, 0 failed"``."""
        return ", ".join(f"{v} {k}" for k, v in self.counts().items())

    def __len__(self):
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        """A column as an array: floats, or objects for a text column."""
        if column not in self.columns:
            raise KeyError(f"{column!r} is not a column; columns: {', '.join(self.columns)}")
        return np.array([r[column] for r in self.rows],
                        dtype=object if self.is_text(column) else float)

    def to_pandas(self):
        """A ``pandas.DataFrame`` of the rows; needs pandas (the ``analysis`` extra:
        ``pip install "supercav_ctrl[analysis]"``)."""
        return require_pandas().DataFrame(self.rows, columns=list(self.columns))


class TableStore:
    """``DIR/TABLE`` and ``DIR/metadata.json`` of a study: resume, append, finish.

    Parameters
    ----------
    out : path
        The study's directory.
    table : Table
        The table's declaration (:class:`~.columns.Table`): its file name and its
        command (``metadata.json`` records them with every column's unit and meaning).
    signature : dict
        What defines the study (``metadata.json`` records it under the command's name;
        ``resume`` refuses a file of another study).
    columns : list of str
        The table's columns, in order.
    names : tuple of str
        The columns that identify a point.
    resume : bool
        Continue the study in ``out``.
    row : callable ``row(key, result) -> dict``
        A point's table row from its result.

    The columns ``table`` declares in unit ``text`` hold words (:func:`text_columns`); the
    others must hold numbers for a resume to accept the file.
    """

    def __init__(self, out, table, signature: dict, columns: list, names: tuple,
                 resume: bool, row):
        self.out = Path(out)
        self.table, self.row = table, row
        self.signature, self.columns, self.names = signature, list(columns), names
        self.text = text_columns(table, self.columns)
        self.command = table.command
        self.path = self.out / table.name
        self.meta = self.out / "metadata.json"
        self.resume = resume
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"out = {str(self.out)!r} exists and is not a directory")
        if self.path.exists() and not resume:
            raise InputError(f"{self.path} exists: pass --resume to continue that "
                             f"{self.command}, or choose another --out")
        self.fh = None
        self.written = self.columns

    def done(self, keys) -> dict:
        """Rows an earlier run finished, by point key (validated against this study)."""
        if not (self.resume and self.path.exists()):
            return {}
        import json

        if self.meta.exists():
            try:
                old = json.loads(self.meta.read_text()).get(self.command)
            except (ValueError, AttributeError):
                raise InputError(f"resume: {self.meta} is not a readable metadata.json") \
                    from None
            if old is not None and old != json_safe(self.signature):
                raise InputError(f"resume: {self.meta} describes another {self.command} "
                                 f"(controller, scenario, grid, settings or numerics differ)")
        header, old_rows = read_table(self.path, check=True, text=self.text)
        if header != self.columns and header != [c for c in self.columns if c != "error"]:
            raise InputError(f"resume: {self.path} has other columns than this {self.command}")
        wanted = set(keys)
        for r in old_rows:  # a finished table leaves out an error column nobody wrote in
            r.setdefault("error", "")
        return {k: r for r in old_rows if (k := tuple(r[n] for n in self.names)) in wanted}

    def start(self, keys, done: dict, **meta) -> None:
        """The table with the rows ``done`` before, and ``metadata.json`` (running)."""
        self.out.mkdir(parents=True, exist_ok=True)
        write_rows(self.path, [done[k] for k in keys if k in done], self.columns, optional=())
        self.fh = open(self.path, "a", newline="")
        self.metadata(status="running", **meta)

    def append(self, chunk) -> None:
        """The rows of a finished chunk ``[(key, result), ...]``, flushed."""
        w = csv.writer(self.fh)
        for key, result in chunk:
            row = self.row(key, result)
            w.writerow([format_cell(row[c]) for c in self.columns])
        self.fh.flush()

    def interrupted(self, finished: int, **meta) -> None:
        """``metadata.json`` of a study that stopped (its table keeps what finished)."""
        self.close()
        with contextlib.suppress(OSError):  # a full disk: the table keeps what finished
            self.metadata(status="interrupted", finished=finished, **meta)

    def close(self) -> None:
        if self.fh is not None:
            with contextlib.suppress(OSError):
                self.fh.close()
            self.fh = None

    def finish(self, rows_in_order) -> None:
        """Rewrite the table in the study's order (the file an uninterrupted run writes)
        from its rows (dicts by column: the values of the points run now, the cells read
        back of those an earlier run finished), without the ``error`` column if every
        point finished."""
        self.close()
        self.written = write_rows(self.path, rows_in_order, self.columns, optional=("error",))

    def metadata(self, **fields) -> dict:
        """Write ``metadata.json``: the study's signature, ``fields`` and the table's
        columns with their units and meanings."""
        files = {self.path.name: self.table.entry(self.written,
                                                  settings=self.signature.get("controller"))}
        meta = metadata(command=self.command, **{self.command: self.signature}, **fields,
                        files=files)
        write_json(self.meta, meta)
        return meta


class RunStore:
    """Finished runs kept on disk as they finish (``DIR/NNN.pkl``), so an interrupted batch
    loses nothing: a run is taken back only if its file describes the same job."""

    def __init__(self, path):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def _file(self, i: int) -> Path:
        return self.path / f"{i:03d}.pkl"

    def load(self, i: int, job):
        """The run of job ``i`` if its file describes ``job``, else None."""
        try:
            with open(self._file(i), "rb") as fh:
                key, result = pickle.load(fh)
        except Exception:  # noqa: BLE001 -- none yet, or a file cut by a kill: run that job
            return None
        return result if key == repr(job) else None

    def append(self, chunk) -> None:
        """Keep each ``(index, (job, result))`` of a finished chunk, whole or not at all."""
        for i, (job, result) in chunk:
            write_atomic(self._file(i), pickle.dumps((repr(job), result)))

    def interrupted(self, finished: int, **meta) -> None:
        """Nothing to add: every finished run is already on disk."""

    def count(self) -> int:
        return len(list(self.path.glob("*.pkl")))
