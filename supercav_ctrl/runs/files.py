"""Writing results: metadata (versions, git revision), tidy CSV tables, JSON.

Every command that writes results records with them what produced them:
``metadata(...)`` gathers the package and library versions, the platform, the
git revision of the checkout (if any) and whatever the caller adds
(parameters, numerics, the command line).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import datetime
import json
import math
import platform
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["require_pandas", "git_revision", "versions", "metadata", "write_json", "write_rows",
           "json_safe", "format_cell", "markdown_table", "number", "OPTIONAL_COLUMNS"]


def require_pandas():
    """pandas, or an ``ImportError`` that gives the command installing it (the
    ``analysis`` extra: ``to_pandas`` of the study results is its only use)."""
    try:
        import pandas
    except ImportError:
        raise ImportError('to_pandas() needs pandas: python3 -m pip install '
                          '"supercav_ctrl[analysis]" (or pip install pandas)') from None
    return pandas


def git_revision() -> dict:
    """``{"revision": sha or None, "dirty": bool or None, "source": ...}`` of the toolbox.

    A checkout or an editable install asks git (``source: "git"``); an installed
    wheel reports the revision it was built from (``source: "build"``, written by
    ``setup.py``); else (an sdist, or no git) both are None.
    """
    here = Path(__file__).resolve().parent.parent
    with contextlib.suppress(ImportError):  # only in a built (non-editable) install
        from .._build_info import DIRTY, REVISION

        return {"revision": REVISION, "dirty": DIRTY, "source": "build"}
    def git(*args) -> str:
        return subprocess.run(["git", "-C", str(here), *args], capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != here.parent:
            raise subprocess.SubprocessError  # a repository around, but not the toolbox's
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no") != ""
        return {"revision": rev, "dirty": dirty, "source": "git"}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None, "dirty": None, "source": None}


def versions() -> dict:
    """Versions of the toolbox, Python and the numerical libraries, and the platform."""
    import casadi
    import control
    import matplotlib
    import scipy

    from .._version import __version__

    return {
        "supercav_ctrl": __version__,
        "python": platform.python_version(),
        **{lib.__name__: lib.__version__ for lib in (control, np, scipy, casadi, matplotlib)},
        "platform": platform.platform(),
    }


def json_safe(value):
    """Convert numpy scalars/arrays, dataclasses and non-finite floats for ``json.dump``.

    NaN and infinities become the strings ``"nan"``, ``"inf"``, ``"-inf"`` -- the
    words the CSV tables use -- so that every file writes them the same way.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = value.as_dict() if hasattr(value, "as_dict") else dataclasses.asdict(value)
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def metadata(**extra) -> dict:
    """Versions, git revision, the time (UTC) and the caller's fields, ready for
    ``metadata.json``."""
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return json_safe({"versions": versions(), "git": git_revision(), "created_utc": now,
                      **extra})


def write_json(path, data) -> None:
    Path(path).write_text(json.dumps(json_safe(data), indent=2) + "\n")


#: Free-text columns a table leaves out when no row has anything to say in them.
OPTIONAL_COLUMNS = ("message", "error")


def write_rows(path, rows: list[dict], fieldnames=None, *,
               optional=OPTIONAL_COLUMNS) -> list[str]:
    """A tidy CSV: one dict per row; returns the columns written.

    Floats are written in their shortest round-trip form (``repr``), NaN as
    ``nan``, infinities as ``inf``/``-inf``; an ``optional`` column that is
    empty (or NaN) in every row is left out.
    """
    fieldnames = list(fieldnames or dict.fromkeys(k for r in rows for k in r))
    fieldnames = [k for k in fieldnames if k not in optional
                  or any(format_cell(r.get(k)) not in ("", "nan") for r in rows)]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fieldnames, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: format_cell(r.get(k)) for k in fieldnames})
    return fieldnames


def markdown_table(header, rows, cell=str) -> str:
    """A Markdown table: the ``header`` line, the rule, then a line per row of ``rows``, each
    value written by ``cell`` (default ``str``)."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def number(v, nd: int = 4, missing: str = "nan") -> str:
    """A table cell of a printed summary: ``v`` to ``nd`` significant digits, ``missing`` for
    anything but a finite float (None, nan, inf, a value that is not a float)."""
    return f"{v:.{nd}g}" if isinstance(v, float) and math.isfinite(v) else missing


def format_cell(value) -> str:
    """A CSV cell: integers as such, floats in their shortest round-trip form (``repr``:
    ``nan``, ``inf`` for non-finite ones), None empty."""
    if value is None:
        return ""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)
