"""Output files people read: described (units, meanings), tidy, and the docs generated from
the same description."""

import csv
import json
import math
import shlex
from pathlib import Path

import pytest

from supercav_ctrl.cli.main import main
from supercav_ctrl.loop.signals import SIGNALS
from supercav_ctrl.report import outputs
from supercav_ctrl.runs import columns
from supercav_ctrl.runs.files import json_safe, write_rows
from supercav_ctrl.runs.metrics import METRIC_KEYS

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_docs_outputs_md_is_generated_from_the_table_declarations():
    assert (DOCS / "outputs.md").read_text() == outputs.outputs_markdown(), \
        "regenerate: python -m supercav_ctrl.report.outputs"


def test_every_column_of_every_declared_table_has_a_unit_and_a_meaning():
    from supercav_ctrl.cli.main import SUBCOMMANDS

    assert {t.command for t in columns.TABLES.values()} <= set(SUBCOMMANDS)
    assert len(columns.TABLES) == 20  # every CSV a command writes
    for (command, name), table in columns.TABLES.items():
        assert table.row and table.columns, (command, name)
        for column, unit, meaning in outputs.columns_of(table):
            assert unit and unit != columns.UNSTATED and meaning, (command, name, column)
            assert "not a built-in name" not in meaning, (command, name, column)


def test_a_table_is_written_with_its_declared_columns_only(tmp_path):
    table = columns.Table("test", "t.csv", "one test row", ["status", "<every metric>"])
    try:
        entry = table.write(tmp_path, [{"status": "ok", "iae": 1.5}])
        header, row = list(csv.reader(open(tmp_path / "t.csv")))
        assert header == ["status", *METRIC_KEYS] == list(entry["columns"])
        assert row[:3] == ["ok", "1.5", "nan"]  # a missing number is nan
        assert entry["columns"]["iae"] == {"unit": "m s", "meaning": columns.describe("iae")[
            "meaning"]}
        with pytest.raises(ValueError, match="surprise"):
            table.write(tmp_path, [{"status": "ok", "surprise": 1.0}])
    finally:
        del columns.TABLES[("test", "t.csv")]


def test_the_signal_table_covers_the_loop_and_shows_angles_in_degrees():
    from supercav_ctrl.controllers.registry import CONTROLLERS
    from supercav_ctrl.loop.assembly import LOOP_SIGNALS, SIGNAL_UNITS

    assert set(LOOP_SIGNALS) <= set(SIGNAL_UNITS) and "time" not in SIGNAL_UNITS
    for spec in CONTROLLERS.values():
        assert set(spec.factory().output_labels) <= set(SIGNALS), spec.name
    assert list(SIGNALS)[0] == "time"
    assert SIGNAL_UNITS["theta"] == ("rad", SIGNALS["theta"].meaning)
    assert (SIGNALS["theta"].axis, SIGNALS["q"].axis) == ("pitch θ [deg]", "pitch rate q [deg/s]")
    assert SIGNALS["theta"].scale == pytest.approx(180 / math.pi) and SIGNALS["z"].scale == 1


def test_families_and_shared_names_are_described():
    from supercav_ctrl.report.reproduce import AUTHORITY, AUTHORITY_BETA
    from supercav_ctrl.studies.bifurcation import EQUILIBRIA_TABLE, EXTREMA_TABLE
    from supercav_ctrl.studies.robust import TABLE as SAMPLES

    assert AUTHORITY.describe("iae_python_control")["unit"] == "m s"
    assert AUTHORITY.describe("paper_iae")["unit"] == "m s"  # table1.csv's, same command
    assert AUTHORITY_BETA.describe("overshoot_beta=0.05") == {
        "unit": "%", "meaning": AUTHORITY_BETA.own["<metric>_beta=<beta>"][1]
        .replace("<metric>", "overshoot").replace("<beta>", "0.05")}
    assert AUTHORITY_BETA.describe("rise_time_beta=0.3")["unit"] == "s"
    assert EQUILIBRIA_TABLE.describe("eig2_imag")["unit"] == "1/s"
    assert "imag part of eigenvalue 2" in EQUILIBRIA_TABLE.describe("eig2_imag")["meaning"]
    assert SAMPLES.describe("pass_settling")["meaning"].startswith("requirement settling:")
    assert SAMPLES.describe("pass_all")["meaning"].startswith("all requirements")
    assert EXTREMA_TABLE.describe("mass_kg")["unit"] == "kg"  # bifurcation.csv's
    assert EXTREMA_TABLE.describe("w")["meaning"] != columns.describe("w")["meaning"]
    for name in ("vehicle.V", "status", "k1", "z"):
        assert SAMPLES.describe(name) == columns.describe(name)


def test_every_built_in_gain_states_its_unit():
    from supercav_ctrl.controllers.registry import CONTROLLERS

    for name, spec in CONTROLLERS.items():
        for f in spec.numeric():
            unit = columns.describe(f, settings=spec.settings)["unit"]
            assert unit != columns.UNSTATED, f"{name}: the documentation of {f} has no [unit]"


def test_the_same_gain_name_is_described_per_controller():
    from supercav_ctrl import AFOSMCSettings, STWSMCSettings

    assert columns.describe("k1", settings=AFOSMCSettings)["unit"] == "m/s^2"
    assert columns.describe("k1", settings=STWSMCSettings)["unit"] != "m/s^2"
    assert columns.describe("vehicle.V")["unit"] == "m/s"
    with pytest.raises(KeyError):
        columns.describe("no_such_column")
    with pytest.raises(KeyError):  # a table's own column is not a shared name
        columns.describe("iae_python_control")


def test_cells_nan_inf_and_optional_columns(tmp_path):
    rows = [{"a": 0.1 + 0.2, "b": math.nan, "c": math.inf, "message": ""},
            {"a": 1.0, "b": -math.inf, "c": 2, "message": ""}]
    written = write_rows(tmp_path / "t.csv", rows)
    assert written == ["a", "b", "c"]  # an always-empty message column is left out
    body = list(csv.reader(open(tmp_path / "t.csv")))
    assert body == [["a", "b", "c"], ["0.30000000000000004", "nan", "inf"],
                    ["1.0", "-inf", "2"]]
    assert json_safe({"x": math.nan, "y": -math.inf}) == {"x": "nan", "y": "-inf"}
    rows[1]["message"] = "stopped"
    assert write_rows(tmp_path / "t.csv", rows)[-1] == "message"


def test_simulate_outputs_are_tidy(tmp_path, tidy_outputs):
    out = tmp_path / "sim"
    assert main(["simulate", "--engine", "casadi", "--duration", "2", "--quiet",
                 "--out", str(out)]) == 0
    header, body = tidy_outputs(out)["response.csv"]
    assert header[0] == "time" and {"z", "delta_e", "alpha1"} <= set(header)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["files"]["response.csv"]["columns"]["z"] == {
        "unit": "m", "meaning": SIGNALS["z"].meaning}
    assert meta["command"] == "simulate"
    assert meta["command_line"] == shlex.join(["supercav-ctrl", "simulate", "--engine",
                                               "casadi", "--duration", "2", "--quiet",
                                               "--out", str(out)])


def test_sweep_outputs_are_tidy_and_attenuation_is_a_percentage(tmp_path, tidy_outputs):
    out = tmp_path / "sw"
    assert main(["sweep", "--controller", "stwsmc", "--scenario", "disturbance",
                 "--duration", "5", "--grid", "k1=50,100", "--quiet", "--out", str(out)]) == 0
    header, body = tidy_outputs(out)["sweep.csv"]
    assert "error" not in header  # every point finished
    att = [float(r[header.index("disturbance_attenuation")]) for r in body]
    assert all(70 < a <= 100 for a in att), att
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["files"]["sweep.csv"]["columns"]["k1"]["unit"] == "m^(1/2)/s^(3/2)"
    # a finished table without its error column still resumes
    assert main(["sweep", "--controller", "stwsmc", "--scenario", "disturbance",
                 "--duration", "5", "--grid", "k1=50,100,150", "--quiet", "--resume",
                 "--out", str(out)]) == 2  # another grid: refused, named
    assert main(["sweep", "--controller", "stwsmc", "--scenario", "disturbance",
                 "--duration", "5", "--grid", "k1=50,100", "--quiet", "--resume",
                 "--out", str(out)]) == 0
    assert tidy_outputs(out)["sweep.csv"] == (header, body)


def test_tune_and_fractional_outputs_are_tidy(tmp_path, tidy_outputs):
    out = tmp_path / "tu"
    assert main(["tune", "--controller", "stwsmc", "--duration", "2", "--free", "k1",
                 "--maxiter", "2", "--popsize", "3", "--no-verify", "--report", "step",
                 "--quiet", "--out", str(out)]) == 0
    tables = tidy_outputs(out)
    assert set(tables) == {"report.csv", "history.csv"}
    frac = tmp_path / "frac"
    assert main(["fractional", "--alpha", "0.5", "--quiet", "--out", str(frac)]) == 0
    tidy_outputs(frac)


def test_spec_threshold_is_a_number_with_its_test_beside_it():
    from supercav_ctrl.studies.experiments import REQUIREMENTS, spec_table

    rows = spec_table([])  # no runs: every controller fails every requirement
    assert [(r["test"], r["threshold"]) for r in rows] == [(q[4], q[5]) for q in REQUIREMENTS]
    assert all(isinstance(r["threshold"], float) and r["unit"] for r in rows)
    assert {r["afosmc_pass"] for r in rows} == {"fail"}


def test_margins_and_chattering_outputs_are_tidy(tmp_path, tidy_outputs):
    out = tmp_path / "m"
    assert main(["margins", "--controller", "state-feedback", "--duration", "2", "--quiet",
                 "--out", str(out)]) == 0
    header, body = tidy_outputs(out)["margins.csv"]
    assert header[:3] == ["controller", "loop", "operator"] and "delay_ratio" not in header
    out = tmp_path / "c"
    assert main(["chattering", "--controllers", "afosmc", "--bandwidths", "50", "--set",
                 "k1=5", "--set", "k2=20", "--reference-shape", "septic", "--pitch",
                 "flight-path", "--duration", "2", "--quiet", "--out", str(out)]) == 0
    header, body = tidy_outputs(out)["chattering.csv"]
    assert len(body) == 1 and header[-1] == "ratio_fin_amplitude"


def test_robust_and_bifurcation_outputs_are_tidy(tmp_path, tidy_outputs):
    rob = tmp_path / "rob"
    assert main(["robust", "--controller", "stwsmc", "--duration", "2", "--uncertain",
                 "vehicle.V=70:80", "--samples", "4", "--no-verify", "--quiet",
                 "--out", str(rob)]) == 0
    header, _ = tidy_outputs(rob)["samples.csv"]
    assert header[:2] == ["sample", "vehicle.V"] and "pass_all" in header
    summary = json.loads((rob / "summary.json").read_text())
    req = summary["requirements"][0]
    assert req["test"] == "<" and req["threshold"] == 0.4 and req["unit"] == "s"
    bif = tmp_path / "bif"
    assert main(["bifurcation", "--mass", "23", "--seeds", "1", "--duration", "4",
                 "--transient", "2", "--no-edge-tracking", "--quiet", "--out", str(bif)]) == 0
    assert {"bifurcation.csv", "extrema.csv", "eigenvalues.csv"} <= set(tidy_outputs(bif))


def test_a_built_package_records_the_revision_it_was_built_from(tmp_path, monkeypatch):
    """metadata.json's git entry for a non-editable install: setup.py writes the revision
    into the built package, and git_revision() prefers it to asking git."""
    import subprocess
    import sys
    import types

    from supercav_ctrl.runs.files import git_revision

    root = Path(__file__).resolve().parent.parent
    subprocess.run([sys.executable, "setup.py", "-q", "build_py", "--build-lib",
                    str(tmp_path)], cwd=root, check=True, capture_output=True)
    info = (tmp_path / "supercav_ctrl" / "_build_info.py").read_text()
    here = git_revision()
    built = types.ModuleType("supercav_ctrl._build_info")
    exec(info, built.__dict__)
    if here["source"] == "git":  # tested from a checkout: the build saw the same revision
        assert built.REVISION == here["revision"] and len(built.REVISION) == 40
    monkeypatch.setitem(sys.modules, "supercav_ctrl._build_info", built)
    assert git_revision() == {"revision": built.REVISION, "dirty": built.DIRTY,
                              "source": "build"}


def test_to_pandas_names_the_extra_that_installs_pandas(monkeypatch):
    import sys

    from supercav_ctrl.loop import scenarios
    from supercav_ctrl.studies.sweep import sweep

    table = sweep("stwsmc", scenarios.step(duration=1.0), {"k1": [50.0, 100.0]},
                  progress=False)
    frame = table.to_pandas()
    assert list(frame["k1"]) == [50.0, 100.0]
    assert frame["iae"].tolist() == [r["iae"] for r in table.rows]
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if not installed
    with pytest.raises(ImportError, match=r"supercav_ctrl\[analysis\]"):
        table.to_pandas()


def test_tune_result_to_pandas():
    from supercav_ctrl.loop import scenarios
    from supercav_ctrl.studies.tune import tune

    result = tune("stwsmc", scenarios.step(duration=1.0), free=["k1"], maxiter=1, popsize=2,
                  polish=False, verify=False, report_scenarios=(), progress=False)
    history = result.to_pandas()
    assert list(history.columns) == ["k1", "iae", "cost", "status"]
    assert len(history) == result.evaluations
    assert history["cost"].min() == pytest.approx(result.cost)
