"""The text tables of the toolbox: the Markdown tables the commands print (``tune``,
``robust``, ``fractional``, ``bifurcation``, ``reproduce``) and the reports carry
(``report.md``, ``docs/reproduction.md``), and the number format of their cells."""

from __future__ import annotations

import math

__all__ = ["number", "markdown_table"]


def number(v, nd: int = 4, missing: str = "nan") -> str:
    """``v`` to ``nd`` significant digits, ``missing`` for anything but a finite float
    (None, nan, inf, a value that is not a float)."""
    return f"{v:.{nd}g}" if isinstance(v, float) and math.isfinite(v) else missing


def markdown_table(header, rows, cell=str) -> str:
    """A Markdown table: the titles of ``header``, then one line per row of ``rows``, each
    cell written by ``cell``."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
