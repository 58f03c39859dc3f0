"""Sweeps: grids, the same numbers as single runs, failures kept, resume, processes and Dask."""

import csv
import json
import math

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import closed_loop, scenarios, simulate
from supercav_ctrl.cli.main import main
from supercav_ctrl.runs.metrics import METRIC_KEYS, compute_metrics
from supercav_ctrl.studies.sweep import axis_names, parse_grid, sweep

SHORT = scenarios.step(duration=2.0)


# ----------------------------------------------------------------------------- grids
def test_grid_specs():
    assert parse_grid("beta=0.01:0.5:3") == ("beta", [0.01, 0.255, 0.5])
    assert parse_grid("lambda1=8,16,32") == ("lambda1", [8.0, 16.0, 32.0])
    assert parse_grid(" k1 = 5 ") == ("k1", [5.0])
    assert parse_grid("N=3,5,7", "afosmc") == ("N", [3, 5, 7])
    assert parse_grid("ki2=1e3:2e3:2", "stwsmc") == ("ki2", [1000.0, 2000.0])
    assert "ki1" in axis_names("stwsmc") and "beta" not in axis_names("stwsmc")
    assert {"z_scale", "delta_max", "mass_change"} <= set(axis_names("state-feedback"))


@pytest.mark.parametrize("spec, message", [
    ("gama1=1,2", "unknown parameter 'gama1'"),
    ("beta=0.1:0.2:0", "empty range"),
    ("beta=", "empty range"),
    ("beta=0.1,,0.2", "empty value"),
    ("beta=a,b", "'a' is not a number"),
    ("beta=0.1:x:3", "'x' is not a number"),
    ("beta=0.1:0.2:2.5", "must be an integer"),
    ("beta0.1", "NAME=LO:HI:N"),
    ("N=3.5", "integer values"),
    ("beta=1.5", "beta = 1.5 is invalid"),
])
def test_bad_grid_specs_are_one_line_errors_with_exit_code_2(tmp_path, capsys, spec, message):
    rc = main(["sweep", "--grid", spec, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_repeated_axis_and_unknown_setting_are_errors(tmp_path, capsys):
    assert main(["sweep", "--grid", "k1=1", "--grid", "k1=2", "--out", str(tmp_path)]) == 2
    assert "given twice" in capsys.readouterr().err
    assert main(["sweep", "--grid", "k1=1", "--set", "kk=2", "--out", str(tmp_path)]) == 2
    assert "kk" in capsys.readouterr().err


# ----------------------------------------------------------------------------- numbers
def test_sweep_points_are_the_single_runs():
    """Each row equals a casadi run of the loop built with that point's settings."""
    grid = {"beta": [0.05, 0.3], "lambda1": [8.0, 16.0]}
    table = sweep("afosmc", SHORT, grid, progress=False, jobs=2)
    assert len(table) == 4 and table.axes == ("beta", "lambda1")
    assert list(table["status"]) == ["ok"] * 4
    for row in table:
        loop = closed_loop(sc.afosmc(beta=row["beta"], lambda1=row["lambda1"]))
        m = compute_metrics(simulate(loop, SHORT, engine="casadi"))
        for key in METRIC_KEYS:
            if math.isnan(m[key]):
                assert math.isnan(row[key])
            else:
                assert row[key] == pytest.approx(m[key], rel=1e-9, abs=1e-12), key


def test_scenario_axes_and_disturbance_attenuation():
    table = sweep("stwsmc", scenarios.step(duration=5.0),
                  {"disturbance": [0.0, 300.0], "mass_change": [0.0, -3.0]}, progress=False)
    att = table["disturbance_attenuation"]
    assert np.isnan(att[:2]).all() and np.isfinite(att[2:]).all()
    scen = scenarios.step(duration=5.0).replace(dist_force=300.0,
                                                 mass_schedule=((0.0, -3.0),))
    resp = simulate(closed_loop(sc.stwsmc()), scen, engine="casadi")
    assert table.rows[3]["iae"] == pytest.approx(compute_metrics(resp)["iae"], rel=1e-9)


def test_diverged_and_failed_points_do_not_stop_the_sweep():
    table = sweep("afosmc", SHORT, {"delta_max": [0.02, 0.35]}, progress=False)
    assert list(table["status"]) == ["diverged", "ok"]
    assert table.rows[0]["error"].startswith("diverged at t = ")
    assert math.isnan(table.rows[0]["iae"]) and table.rows[1]["iae"] > 0
    failed = sweep("stwsmc", SHORT, {"k1": [50.0, 100.0]}, progress=False, max_num_steps=2,
                   integrator="cvodes")
    assert list(failed["status"]) == ["failed", "failed"]
    assert "CV_TOO_MUCH_WORK" in failed.rows[0]["error"]


# ----------------------------------------------------------------------------- files, resume
def _csv(path):
    return path.read_bytes()


def test_interrupted_sweep_resumes_to_the_same_file(tmp_path):
    grid = {"k1": [50.0, 100.0, 200.0], "ki1": [500.0, 1000.0]}
    full = tmp_path / "full"
    sweep("stwsmc", SHORT, grid, out=full, progress=False, chunk=2, jobs=1)

    part = tmp_path / "part"

    def stop_after_two(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep("stwsmc", SHORT, grid, out=part, progress=False, chunk=2, jobs=1,
              callback=stop_after_two)
    with open(part / "sweep.csv", newline="") as fh:
        kept = list(csv.DictReader(fh))
    assert len(kept) == 2 and {r["status"] for r in kept} == {"ok"}
    assert json.loads((part / "metadata.json").read_text())["status"] == "interrupted"
    with pytest.raises(ValueError, match="--resume"):
        sweep("stwsmc", SHORT, grid, out=part, progress=False)

    seen = []
    table = sweep("stwsmc", SHORT, grid, out=part, progress=False, chunk=2, jobs=1,
                  resume=True, callback=lambda done, total: seen.append(done))
    assert seen[0] == 4  # the two kept points were not simulated again
    assert _csv(part / "sweep.csv") == _csv(full / "sweep.csv")
    assert len(table) == 6
    meta = json.loads((part / "metadata.json").read_text())
    assert meta["status"] == "complete" and meta["simulated"] == 4
    with pytest.raises(ValueError, match="another sweep"):
        sweep("stwsmc", SHORT, {"k1": [50.0]}, out=part, progress=False, resume=True)


def test_cli_writes_table_metadata_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["sweep", "--controller", "afosmc", "--scenario", "step", "--grid",
               "beta=0.05,0.2", "--grid", "lambda1=8,16", "--set", "switching=tanh",
               "--jobs", "2", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "4 points" in printed and "lowest IAE" in printed
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:2] == ["beta", "lambda1"] and "status" in rows[0]
    assert [(r["beta"], r["lambda1"]) for r in rows] == [
        ("0.05", "8.0"), ("0.05", "16.0"), ("0.2", "8.0"), ("0.2", "16.0")]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "complete" and meta["points"] == 4
    assert meta["space"]["settings"]["switching"] == "tanh"
    assert meta["numerics"][0]["integrator"] == "ndf" and "git" in meta and "versions" in meta
    assert "supercav-ctrl sweep" in meta["command_line"]
    for name in ("iae", "ise", "overshoot"):
        assert (out / f"heatmap_{name}.png").stat().st_size > 1000
    one = tmp_path / "one"
    assert main(["sweep", "--grid", "k1=50,100", "--controller", "stwsmc", "--quiet",
                 "--out", str(one)]) == 0
    assert (one / "sweep_k1.png").exists()


def test_cli_tolerances_reach_the_runs_and_the_signature(tmp_path, capsys):
    """--atol 1e-5: the runs use it (metadata numerics, a different IAE than the default's,
    1e-8), and a resume with the default tolerances is refused: the rows would mix
    numerics."""
    args = ["sweep", "--controller", "stwsmc", "--duration", "1", "--grid", "k1=50,100",
            "--quiet"]
    assert main([*args, "--atol", "1e-5", "--out", str(tmp_path / "tight")]) == 0
    assert main([*args, "--out", str(tmp_path / "default")]) == 0
    meta = json.loads((tmp_path / "tight" / "metadata.json").read_text())
    assert [n["atol"] for n in meta["numerics"]] == [1e-5]
    assert meta["sweep"]["engine"] == {"atol": "1e-05"}
    tight = list(csv.DictReader(open(tmp_path / "tight" / "sweep.csv")))
    default = list(csv.DictReader(open(tmp_path / "default" / "sweep.csv")))
    assert [r["iae"] for r in tight] != [r["iae"] for r in default]
    for a, b in zip(tight, default, strict=True):  # the same physics to the tolerance
        assert float(a["iae"]) == pytest.approx(float(b["iae"]), rel=1e-4)
    capsys.readouterr()
    assert main([*args, "--resume", "--out", str(tmp_path / "tight")]) == 2
    assert "describes another sweep" in capsys.readouterr().err


# ----------------------------------------------------------------------------- scale out
def test_parallel_auto_runs_processes_for_a_large_study_where_the_platform_forks(monkeypatch):
    import multiprocessing

    from supercav_ctrl.model.errors import InputError
    from supercav_ctrl.runs.batch import PROCESS_POINTS, local_mode

    fork = "fork" in multiprocessing.get_all_start_methods()
    assert local_mode("auto", "local", 2, PROCESS_POINTS) == \
        ("processes" if fork else "threads", 16 if fork else 8)
    assert local_mode("auto", "local", 2, PROCESS_POINTS - 1) == ("threads", 8)
    assert local_mode("auto", "local", 1, 10_000) == ("threads", 4)
    assert local_mode("threads", "local", 2, 10_000) == ("threads", 8)
    assert local_mode("processes", "local", 2, 3) == ("processes", 16)
    assert local_mode("auto", "dask", 2, 10_000) == (None, 16)
    assert local_mode("threads", "local", 2, 10_000, chunk=5) == ("threads", 5)
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    assert local_mode("auto", "local", 2, 10_000) == ("threads", 8)
    with pytest.raises(InputError, match="parallel = 'gpu' is unknown; valid: 'auto', "
                                         "'threads', 'processes'"):
        local_mode("gpu", "local", 2, 10)


def test_auto_sweep_records_the_mode_it_ran_and_equals_threads(tmp_path):
    """100 points: auto runs worker processes (where the platform forks) and says so in
    metadata.json; the numbers are the threads' numbers, bit for bit."""
    import multiprocessing

    grid = {"beta": [0.05 + 0.04 * i for i in range(10)], "lambda1": [8.0 + i for i in range(10)]}
    scen = scenarios.step(duration=0.5)
    auto = sweep("afosmc", scen, grid, progress=False, jobs=2, out=tmp_path / "auto")
    threads = sweep("afosmc", scen, grid, progress=False, jobs=2, parallel="threads")
    meta = json.loads((tmp_path / "auto" / "metadata.json").read_text())
    fork = "fork" in multiprocessing.get_all_start_methods()
    assert meta["parallel"] == ("processes" if fork else "threads")
    assert list(auto["status"]) == ["ok"] * 100
    np.testing.assert_array_equal(auto["iae"], threads["iae"])
    np.testing.assert_array_equal(auto["chattering"], threads["chattering"])


@pytest.mark.slow
def test_processes_and_dask_give_the_same_table():
    from distributed import Client, LocalCluster

    grid = {"beta": [0.05, 0.2], "delta_max": [0.02, 0.35]}
    threads = sweep("afosmc", SHORT, grid, progress=False, jobs=2)
    procs = sweep("afosmc", SHORT, grid, progress=False, jobs=2, parallel="processes")
    local = sweep("afosmc", SHORT, grid, progress=False, jobs=2, executor="dask")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster):
        remote = sweep("afosmc", SHORT, grid, progress=False, executor="dask",
                       scheduler=cluster.scheduler_address)
    for other in (procs, local, remote):
        assert list(other["status"]) == list(threads["status"])
        np.testing.assert_array_equal(other["iae"], threads["iae"])


@pytest.mark.slow
def test_killed_command_resumes_to_the_same_file(tmp_path):
    """SIGKILL part-way (no clean-up at all), then --resume: the uninterrupted file."""
    import signal
    import subprocess
    import sys
    import time

    args = ["--controller", "stwsmc", "--grid", "k1=50:150:4", "--grid", "ki1=500:1500:6",
            "--jobs", "1", "--quiet"]
    cmd = [sys.executable, "-c", "import sys; from supercav_ctrl.cli.main import main; "
           "sys.exit(main(sys.argv[1:]))", "sweep", *args]
    assert main(["sweep", *args, "--out", str(tmp_path / "full")]) == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen([*cmd, "--out", str(out)])
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        csv_path = out / "sweep.csv"
        if csv_path.exists() and csv_path.read_text().count("\n") >= 5:  # header + 4 rows
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.01)
    proc.wait(timeout=60)
    assert main(["sweep", *args, "--resume", "--out", str(out)]) == 0
    assert _csv(out / "sweep.csv") == _csv(tmp_path / "full" / "sweep.csv")


def test_vehicle_fields_are_axes_from_the_shell(tmp_path, capsys):
    """sweep --grid vehicle.V=70:80:3: the vehicle flown changes, the design model does not."""
    out = tmp_path / "v"
    assert main(["sweep", "--controller", "stwsmc", "--duration", "2", "--grid",
                 "vehicle.V=70:80:3", "--quiet", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [float(r["vehicle.V"]) for r in rows] == [70.0, 75.0, 80.0]
    assert len({r["iae"] for r in rows}) == 3 and {r["status"] for r in rows} == {"ok"}
    base = compute_metrics(simulate(closed_loop(sc.stwsmc()), SHORT, engine="casadi"))
    assert float(rows[1]["iae"]) == pytest.approx(base["iae"], rel=1e-9)
    assert main(["sweep", "--controller", "stwsmc", "--grid", "vehicle.nosuch=1",
                 "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'vehicle.nosuch'" in err and "vehicle.sigma" in err
