"""Writing results: metadata (versions, git revision), tidy CSV tables, JSON.

Every command that writes results records with them what produced them:
``metadata(...)`` gathers the package and library versions, the platform, the
git revision of the checkout (if any) and whatever the caller adds
(parameters, numerics, the command line).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import platform
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["git_revision", "versions", "metadata", "write_json", "write_rows",
           "response_table", "write_response_csv", "json_safe"]


def git_revision() -> dict:
    """``{"revision": sha or None, "dirty": bool or None}`` of the package's checkout."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain"],
                               capture_output=True, text=True, timeout=5,
                               check=True).stdout.strip() != ""
        return {"revision": rev, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"revision": None, "dirty": None}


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
        "control": control.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
    }


def json_safe(value):
    """Convert numpy scalars/arrays, dataclasses and non-finite floats for ``json.dump``."""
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
        return v if math.isfinite(v) else (None if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def metadata(**extra) -> dict:
    """Versions, git revision and the caller's fields, ready for ``metadata.json``."""
    return json_safe({"versions": versions(), "git": git_revision(), **extra})


def write_json(path, data) -> None:
    Path(path).write_text(json.dumps(json_safe(data), indent=2) + "\n")


def write_rows(path, rows: list[dict], fieldnames=None) -> None:
    """A tidy CSV: one dict per row (floats written with repr precision)."""
    fieldnames = fieldnames or list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fieldnames)
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k)) for k in fieldnames})


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


def response_table(resp) -> tuple[list[str], np.ndarray]:
    """Column names (``time`` first, then every output) and the data matrix of a response."""
    names = ["time", *resp.output_labels]
    data = np.column_stack([resp.time, *(resp.outputs[i] for i in range(len(names) - 1))])
    return names, data


def write_response_csv(path, resp, every: int = 1) -> None:
    """Write a response as CSV (every ``every``-th sample; units in ``docs/``)."""
    names, data = response_table(resp)
    np.savetxt(path, data[::every], delimiter=",", header=",".join(names), comments="",
               fmt="%.10g")
