"""Tuning: the optimum is no worse than the start, and both engines report the same numbers."""

import json
import math

import pytest

from supercav_ctrl import scenarios
from supercav_ctrl.cli.main import main
from supercav_ctrl.report.tune import write_result
from supercav_ctrl.studies.tune import parse_bounds, parse_constraint, tune, tuning_problem

SHORT = scenarios.step(duration=2.0)


def test_constraint_and_bounds_syntax():
    assert parse_constraint("overshoot<=0") == ("overshoot", "<=", 0.0)
    assert parse_constraint(" disturbance_attenuation >= 70") == (
        "disturbance_attenuation", ">=", 70.0)
    assert parse_bounds("beta=0.01:0.4") == ("beta", (0.01, 0.4))
    for bad in ("overshoot<0", "overshot<=1", "iae<=x"):
        with pytest.raises(ValueError):
            parse_constraint(bad)
    for bad in ("beta=0.4:0.1", "beta=0.1", "beta=a:b"):
        with pytest.raises(ValueError):
            parse_bounds(bad)
    for lo, hi, message in ((math.nan, 1.0, "LO = nan"), (-math.inf, 0.4, "LO = -inf"),
                            (0.4, 0.1, "HI = 0.1")):  # a bounds mapping: the same checks
        with pytest.raises(ValueError, match=message):
            tuning_problem("afosmc", SHORT, free=("beta",), bounds={"beta": (lo, hi)})


@pytest.mark.parametrize("argv, message", [
    (["--free", "bta"], "not a tunable parameter"),
    (["--free", "beta", "--constraint", "overshot<=1"], "unknown metric"),
    (["--free", "beta", "--bounds", "beta=0:0.5"], "beta = 0.0 is invalid"),
    (["--free", "beta", "--bounds", "lambda1=1:2"], "not a free parameter"),
    (["--free", "beta", "--report", "stepp"], "unknown scenario"),
])
def test_bad_tune_input_is_exit_code_2(tmp_path, capsys, argv, message):
    assert main(["tune", *argv, "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err


@pytest.mark.parametrize("argv, message", [
    (["--free", "lambda1", "--constraint", "iae<=1"], "only overshoot<=VALUE"),
    (["--free", "beta"], "cannot differentiate with respect to 'beta'"),
])
def test_bad_ipopt_request_fails_before_the_output_directory(tmp_path, capsys, argv, message):
    out = tmp_path / "t"
    assert main(["tune", *argv, "--search", "ipopt", "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_tuned_gains_beat_the_start_and_are_reverified(tmp_path):
    result = tune("afosmc", SHORT, free=("beta",), constraints=["overshoot<=3"], maxiter=3,
                  popsize=4, jobs=2, report_scenarios=[SHORT], progress=False)
    start = [r for r in result.report if r["gains"] == "start" and r["engine"] == "casadi"][0]
    assert result.feasible and result.metrics["overshoot"] <= 3.0
    assert result.metrics["iae"] <= start["iae"] + 1e-12
    lo, hi = result.bounds["beta"]
    assert lo <= result.best["beta"] <= hi
    # The optimum, re-simulated by python-control, is what the engine said.
    assert result.verified["iae"] == pytest.approx(result.metrics["iae"], rel=0.01)
    assert result.verified["overshoot"] == pytest.approx(result.metrics["overshoot"], abs=0.05)
    assert {(r["gains"], r["engine"]) for r in result.report} == {
        ("start", "casadi"), ("start", "python-control"), ("tuned", "casadi"),
        ("tuned", "python-control")}
    paths = write_result(result, tmp_path)
    assert {p.name for p in paths} >= {"tune.json", "report.csv", "history.csv",
                                       "metadata.json", "response.png"}
    data = json.loads((tmp_path / "tune.json").read_text())
    assert data["best"]["beta"] == result.best["beta"]
    assert data["evaluations"] == len(result.history) > 10


def test_tune_command_line(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["tune", "--controller", "stwsmc", "--free", "k1", "--maxiter", "1",
               "--popsize", "3", "--report", "step", "--no-verify", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "tuned: k1 = " in printed and "| step | tuned | casadi |" in printed
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["command"] == "tune" and "supercav-ctrl tune" in meta["command_line"]


@pytest.mark.slow
def test_ipopt_through_cvodes_sensitivities():
    scen = scenarios.step(duration=1.0)
    result = tune("afosmc", scen, objective="ise", free=("lambda1",), search="ipopt",
                  maxiter=3, settings={"switching": "tanh"}, verify=False,
                  report_scenarios=(), progress=False)
    assert result.message.startswith("ipopt")
    assert math.isfinite(result.metrics["ise"])
    lo, hi = result.bounds["lambda1"]
    assert lo <= result.best["lambda1"] <= hi
