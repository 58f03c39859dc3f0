"""``supercav-ctrl simulate`` and ``reproduce``: outputs, errors, exit codes."""

import csv
import json
import re
from pathlib import Path

import pytest

from supercav_ctrl.cli.main import main
from supercav_ctrl.runs.metrics import METRIC_KEYS

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_simulate_writes_response_metrics_and_figure(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "state-feedback", "--scenario", "disturbance",
                 "--duration", "4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "iae" in text and "disturbance_attenuation" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok"
    assert set(METRIC_KEYS) <= set(metrics)
    assert 0 < metrics["disturbance_attenuation"] <= 100
    with open(out / "response.csv") as fh:
        header = next(csv.reader(fh))
    for col in ("time", "z", "w", "theta", "q", "delta_e", "delta_c", "z_ref", "theta_ref",
                "planing_force", "dist_force"):
        assert col in header
    assert (out / "response.png").stat().st_size > 10_000
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["numerics"]["solver"] == "BDF" and "versions" in meta


def test_simulate_sliding_mode_columns(tmp_path):
    out = tmp_path / "afosmc"
    assert main(["simulate", "--scenario", "step", "--duration", "1", "--sample-time", "1e-3",
                 "--out", str(out), "--quiet"]) == 0
    with open(out / "response.csv") as fh:
        header = next(csv.reader(fh))
    for col in ("s1", "s2", "alpha1", "alpha2", "e1"):
        assert col in header


def test_simulate_reports_divergence_with_exit_1(tmp_path, capsys):
    # 0.01 rad of deflection cannot hold the trim (0.099 rad): the vehicle falls away
    out = tmp_path / "lost"
    code = main(["simulate", "--controller", "state-feedback", "--delta-max", "0.01",
                 "--out", str(out)])
    assert code == 1
    err = capsys.readouterr().err
    assert "diverged at t =" in err and len(err.strip().splitlines()) == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and 0 < metrics["time_reached"] < 10
    assert metrics["iae"] == "nan"  # no metrics for a lost run (nan, as in the CSV tables)


@pytest.mark.parametrize("argv,match", [
    (["simulate", "--controller", "stwsmc", "--beta", "0.1"], "--beta applies"),
    (["simulate", "--beta", "1.5"], r"beta = 1\.5"),
    (["simulate", "--delta-max", "-1"], "delta_e_max"),
    (["simulate", "--reference-shape", "septic", "--reference-time", "0"],
     "--reference-time: 0 is invalid"),
])
def test_simulate_bad_input_is_one_line_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(match, err)


def _table1(text):
    """{(scenario, controller): (IAE, ISE, settling, overshoot)} from a report's Table 1."""
    start = text.index("### Table 1")
    lines = text[start:text.index("### The five", start)].splitlines()
    out = {}
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) > 8 and cells[0] in ("step", "mass_change", "disturbance"):
            out[(cells[0], cells[1])] = tuple(
                float("inf") if c == "not settled" else float(c)
                for c in (cells[2], cells[4], cells[6], cells[7]))
    return out


@pytest.mark.slow
def test_reproduce_outputs_and_the_docs_numbers(tmp_path):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--no-designed", "--quiet"]) == 0
    for name in ("table1.csv", "spec.csv", "report.md", "metadata.json",
                 *(f"fig{i}.png" for i in range(3, 12))):
        assert (out / name).exists(), name
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert {(r["scenario"], r["controller"]) for r in rows} >= {
        (s, c) for s in ("step", "mass_change", "disturbance") for c in ("afosmc", "stwsmc")}
    spec = list(csv.DictReader(open(out / "spec.csv")))
    assert len(spec) == 5
    # docs/reproduction.md carries generated numbers: the Table 1 it shows is this run's
    ours = _table1((out / "report.md").read_text())
    theirs = _table1((DOCS / "reproduction.md").read_text())
    assert set(ours) == set(theirs) and len(ours) == 9
    for key, values in ours.items():
        for a, b in zip(values, theirs[key], strict=True):
            assert a == pytest.approx(b, rel=0.01, abs=0.01), key
