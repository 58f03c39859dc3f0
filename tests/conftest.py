import os

import matplotlib
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


@pytest.fixture(autouse=True, scope="session")
def _compiled_loop_cache(tmp_path_factory):
    """Loops compiled to C are cached in the session's own directory: the suite neither
    reads nor fills the user's cache (``SUPERCAV_CTRL_CACHE``, engine/cache.py)."""
    os.environ["SUPERCAV_CTRL_CACHE"] = str(tmp_path_factory.mktemp("compiled"))


@pytest.fixture
def rng():
    """Seeded random generator: every test is deterministic."""
    import numpy as np

    return np.random.default_rng(20221)


def _check_tidy_outputs(out) -> dict:
    """What every command's output directory must satisfy (docs/outputs.md): each CSV is
    declared (:data:`~supercav_ctrl.runs.columns.TABLES`) and described in metadata.json
    (every column with a stated unit and a meaning), no column is empty in every row (but
    a declared sparse one), numbers are in shortest round-trip form with non-finite values
    written nan/inf, and the JSON files hold no bare NaN/Infinity.  Returns the tables."""
    import csv
    import json
    from pathlib import Path

    import supercav_ctrl.report.outputs  # noqa: F401 -- imports every table's declaration
    from supercav_ctrl.runs.columns import TABLES, UNSTATED

    out = Path(out)

    def no_constants(text):
        raise AssertionError(f"bare {text} in a JSON file")

    for path in out.glob("*.json"):
        json.loads(path.read_text(), parse_constant=no_constants)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["git"]["revision"] is None or len(meta["git"]["revision"]) == 40
    assert meta["versions"]["supercav_ctrl"]
    tables = {}
    for path in sorted(out.glob("*.csv")):
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        header, body = rows[0], rows[1:]
        entry = meta["files"][path.name]
        assert list(entry["columns"]) == header, path.name
        table = TABLES[(meta["command"], path.name)]  # the file's declaration
        assert entry["rows"] == table.row
        named = [c for c in table.columns if "<" not in c]  # all but the families
        assert [c for c in header if c in named] == [c for c in named if c in header]
        assert set(named) - set(header) <= set(table.optional), path.name
        assert entry["rows"]
        for name, col in entry["columns"].items():
            assert col["unit"] and col["unit"] != UNSTATED, (path.name, name, col)
            assert col["meaning"] and "not a built-in name" not in col["meaning"], \
                (path.name, name)
        for j, name in enumerate(header):
            cells = [r[j] for r in body]
            assert not body or name in table.sparse or any(c != "" for c in cells), \
                f"{path.name}: {name} is empty in every row"
            for c in cells:
                try:
                    v = float(c)
                except ValueError:
                    continue
                if c in ("nan", "inf", "-inf"):
                    continue
                assert c.lower() not in ("nan", "inf", "-inf", "infinity"), (path.name, c)
                # shortest round trip, and no residue of grid arithmetic in times
                assert c == repr(v) or c == str(int(v)), (path.name, name, c)
                if col_is_time(name):
                    assert len(c.replace("-", "").replace(".", "").lstrip("0")) <= 13, c
        tables[path.name] = (header, body)
    return tables


def col_is_time(name: str) -> bool:
    return name in ("rise_time", "settling_time", "time_saturated")


@pytest.fixture
def tidy_outputs():
    """The checker of an output directory (see :func:`_check_tidy_outputs`)."""
    return _check_tidy_outputs
