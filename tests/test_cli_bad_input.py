"""Bad input on the command line: refused before any work, one line naming the flag, exit 2."""

import json
import time
from pathlib import Path

import pytest

from supercav_ctrl.cli.main import main


@pytest.fixture()
def paths(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a directory\n")
    return {"file": str(a_file), "under_file": str(a_file / "out"),
            "proc": "/proc/supercav_out", "new": str(tmp_path / "new")}


#: (argv, text the one line must contain); "{file}", "{under_file}", "{proc}", "{new}" are
#: replaced by the fixture's paths.  Each must fail in well under the time any computing takes.
CASES = [
    # output paths, checked before computing
    (["reproduce", "--out", "{file}"], "--out"),
    (["simulate", "--out", "{file}"], "--out"),
    (["tune", "--free", "lambda1", "--out", "{file}"], "--out"),
    (["sweep", "--grid", "k1=50", "--controller", "stwsmc", "--out", "{file}"], "--out"),
    (["fractional", "--alpha", "0.5", "--out", "{file}"], "--out"),
    (["bifurcation", "--mass", "23", "--out", "{file}"], "--out"),
    (["simulate", "--out", "{proc}"], "--out"),
    (["reproduce", "--out", "{under_file}"], "--out"),
    (["sweep", "--grid", "k1=50", "--controller", "stwsmc", "--out", "{under_file}"], "--out"),
    # sizes a user types have a stated bound, with the count in the message
    (["sweep", "--grid", "beta=0.1:0.5:1000000000", "--out", "{new}"], "1000000000"),
    (["sweep", "--grid", "beta=0.1:0.5:1000", "--grid", "lambda1=1:50:1000", "--out", "{new}"],
     "1000000"),
    (["fractional", "--alpha", "0.5", "--order", "1000", "--out", "{new}"], "--order"),
    (["fractional", "--alpha", "0.5", "--band", "1e-300", "1e300", "--out", "{new}"], "--band"),
    (["bifurcation", "--mass", "15:35:100000", "--out", "{new}"], "--mass"),
    (["bifurcation", "--mass", "23", "--seeds", "100000", "--out", "{new}"], "--seeds"),
    (["tune", "--free", "lambda1", "--maxiter", "100000", "--popsize", "1000", "--out", "{new}"],
     "--maxiter"),
    # values the flag names
    (["simulate", "--sample-time", "5", "--duration", "1"], "--sample-time"),
    (["simulate", "--sample-time", "0"], "--sample-time"),
    (["model", "--mass-change", "inf"], "--mass-change"),
    (["model", "--mass-change", "-30"], "--mass-change"),
    (["simulate", "--seed", "-1"], "--seed"),
    (["sweep", "--grid", "k1=50", "--seed", "-1", "--out", "{new}"], "--seed"),
    (["sweep", "--grid", "lambda1=1e308", "--out", "{new}"], "lambda1"),
    (["sweep", "--grid", "lambda1=1", "--jobs", "0", "--out", "{new}"], "--jobs"),
    (["sweep", "--grid", "lambda1=1", "--atol", "0", "--out", "{new}"], "--atol"),
    (["sweep", "--grid", "lambda1=1", "--rtol", "1", "--out", "{new}"], "--rtol"),
    (["robust", "--uncertain", "vehicle.V=70:80", "--atol", "nan", "--out", "{new}"], "--atol"),
    (["sweep", "--grid", "lambda1=1", "--parallel", "gpu", "--out", "{new}"], "--parallel"),
    (["reproduce", "--jobs", "-1", "--out", "{new}"], "--jobs"),
    (["reproduce", "--jobs", "0", "--out", "{new}"], "--jobs"),
    (["tune", "--free", "lambda1", "--jobs", "0", "--out", "{new}"], "--jobs"),
    (["simulate", "--duration", "-1"], "--duration"),
    (["simulate", "--duration", "1e9"], "--duration"),
    (["simulate", "--disturbance", "nan", "--scenario", "disturbance"], "--disturbance"),
    (["simulate", "--reference-time", "0", "--reference-shape", "septic"], "--reference-time"),
    (["simulate", "--controller", "nosuch"], "--controller"),
    (["simulate", "--controller", "nofile.py:make"], "--controller"),
    (["simulate", "--beta", "1.5"], "beta"),
    (["simulate", "--controller", "stwsmc", "--beta", "0.1"], "--beta"),
    (["simulate", "--set", "lamda1=3"], "lamda1"),
    (["simulate", "--delta-max", "-0.1"], "delta"),
    (["simulate", "--fallback", "0"], "--fallback"),
    (["sweep", "--grid", "vehicle.nosuch=1", "--out", "{new}"], "vehicle.nosuch"),
    (["sweep", "--grid", "vehicle.V=-5", "--out", "{new}"], "V"),
    (["sweep", "--grid", "k1=1", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1",
      "--controller", "stwsmc", "--out", "{new}"], "--scheduler"),
    (["tune", "--free", "nosuch", "--out", "{new}"], "nosuch"),
    (["tune", "--free", "lambda1", "--constraint", "overshoot<<1", "--out", "{new}"],
     "constraint"),
    (["tune", "--free", "lambda1", "--bounds", "lambda1=5:1", "--out", "{new}"], "bounds"),
    (["fractional", "--alpha", "1.5", "--out", "{new}"], "alpha"),
    (["bifurcation", "--mass", "35:15:3", "--out", "{new}"], "mass"),
    (["simulate", "--scenario", "storm"], "--scenario"),
    (["export", "--sample-time", "0.001", "--out", "{file}"], "--out"),
    (["export", "--sample-time", "0.5", "--out", "{new}"], "--sample-time"),
    (["export", "--sample-time", "0", "--out", "{new}"], "--sample-time"),
    (["export", "--sample-time", "0.001", "--name", "1bad", "--out", "{new}"], "--name"),
    (["export", "--sample-time", "0.001", "--param", "nosuch=1", "--out", "{new}"], "nosuch"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--out", "{file}"], "--out"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--samples", "0", "--out", "{new}"],
     "--samples"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--samples", "10000000", "--out", "{new}"],
     "--samples"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--jobs", "0", "--out", "{new}"], "--jobs"),
    (["robust", "--uncertain", "vehicle.nosuch=1:2", "--out", "{new}"], "vehicle.nosuch"),
    (["robust", "--uncertain", "vehicle.m=26:20", "--out", "{new}"], "uncertain"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--seed", "-3", "--out", "{new}"], "--seed"),
    # the hardware between the controller and the vehicle
    (["simulate", "--actuator-bandwidth", "0"], "--actuator-bandwidth"),
    (["simulate", "--actuator-bandwidth", "20", "--actuator-damping", "0"],
     "--actuator-damping"),
    (["simulate", "--actuator-bandwidth", "20", "--actuator-rate", "-5"], "--actuator-rate"),
    (["simulate", "--actuator-rate", "5"], "--actuator-rate"),
    (["simulate", "--actuator-delay", "1"], "--actuator-delay"),
    (["simulate", "--sample-time", "0.001", "--actuator-delay", "0.0015"], "--actuator-delay"),
    (["simulate", "--actuator-delay", "0.01", "--pade-order", "0"], "--pade-order"),
    (["simulate", "--sample-time", "0.001", "--sensor-noise", "x=0.1"], "--sensor-noise"),
    (["simulate", "--sample-time", "0.001", "--sensor-noise", "z=-1"], "--sensor-noise"),
    (["simulate", "--sample-time", "0.001", "--sensor-noise", "z"], "--sensor-noise"),
    (["simulate", "--sensor-noise", "z=0.01"], "needs a sampled controller"),
    (["simulate", "--noise-seed", "-1"], "--noise-seed"),
    (["sweep", "--grid", "k1=50", "--actuator-bandwidth", "nan", "--out", "{new}"],
     "--actuator-bandwidth"),
    (["tune", "--free", "lambda1", "--actuator-rate", "5", "--out", "{new}"], "--actuator-rate"),
    (["robust", "--uncertain", "vehicle.m=20:26", "--actuator-delay", "-1", "--out", "{new}"],
     "--actuator-delay"),
    (["reproduce", "--actuator-bandwidth", "5000", "--out", "{new}"], "--actuator-bandwidth"),
    (["margins", "--out", "{file}"], "--out"),
    (["margins", "--controller", "nosuch", "--out", "{new}"], "--controller"),
    (["margins", "--actuator-bandwidth", "-1", "--out", "{new}"], "--actuator-bandwidth"),
    (["chattering", "--controllers", "lqr", "--out", "{new}"], "--controllers"),
    (["chattering", "--bandwidths", "10,0", "--out", "{new}"], "--bandwidths"),
    (["chattering", "--out", "{file}"], "--out"),
]


@pytest.mark.parametrize("argv, text", CASES, ids=lambda v: " ".join(v) if isinstance(v, list)
                         else None)
def test_bad_input_is_one_line_exit_2_before_any_work(paths, capsys, argv, text):
    argv = [a.format(**paths) for a in argv]
    t0 = time.perf_counter()
    rc = main(argv)
    wall = time.perf_counter() - t0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert len(lines) == 1 and text in lines[0], err
    assert "Traceback" not in err
    assert wall < 8.0, f"{wall:.1f} s: work was done before the input was checked"
    assert not Path(paths["new"]).exists()


def test_a_damaged_resume_file_is_named_before_any_work(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", "--controller", "stwsmc", "--duration", "2", "--grid", "k1=50,100",
            "--quiet", "--out", str(out)]
    assert main(args) == 0
    csv_path = out / "sweep.csv"
    lines = csv_path.read_text().splitlines()
    cells = lines[2].split(",")
    cells[lines[0].split(",").index("iae")] = "not-a-number"  # the iae of the second row
    lines[2] = ",".join(cells)
    csv_path.write_text("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "sweep.csv" in err and "row 2" in err and "iae" in err, err
    assert time.perf_counter() - t0 < 8.0
    assert json.loads((out / "metadata.json").read_text())["status"] == "complete"
    (out / "metadata.json").write_text("{ not json")
    assert main([*args, "--resume"]) == 2
    assert "metadata.json" in capsys.readouterr().err


def test_a_bug_keeps_its_traceback(monkeypatch):
    """Only input errors read as usage errors: anything else propagates."""
    import supercav_ctrl.cli.model as model

    def broken(*_a, **_k):
        raise ValueError("a bug, not an input")

    monkeypatch.setattr(model, "format_report", broken)
    with pytest.raises(ValueError, match="a bug"):
        main(["model"])


def test_reproduce_keeps_earlier_runs_unless_resumed(tmp_path, capsys):
    out = tmp_path / "repro"
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "000.pkl").write_bytes(b"")
    assert main(["reproduce", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--resume" in err, err
    assert (out / "runs" / "000.pkl").exists()
