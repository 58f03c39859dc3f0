"""Faults and rough edges: a dying worker, a full disk, degenerate blocks, bad numerics --
nothing finished is lost, and every failure is one clear line."""

import csv
import math
import os
import signal
import subprocess
import sys
import time

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.runs.batch import run_batch
from supercav_ctrl.runs.metrics import compute_metrics

SHORT = scenarios.step(duration=0.5)


# ----------------------------------------------------------------------------- lost workers
def _square_or_die(marks, items, _threads):
    """Squares; item 7 kills its worker (the first time only if ``marks`` names a file)."""
    for _key, v in items:
        if v == 7 and (marks is None or not os.path.exists(marks)):
            if marks is not None:
                open(marks, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
    return [(key, v * v) for key, v in items]


def _chunks(n=24, size=3):
    items = [(i, i) for i in range(n)]
    return [items[i:i + size] for i in range(0, n, size)]


def test_a_killed_worker_costs_a_retry_not_the_batch(tmp_path):
    """The chunk a worker died in runs again in a fresh worker: every result is there."""
    out = run_batch(_chunks(), _square_or_die, str(tmp_path / "killed-once"),
                    parallel="processes", jobs=2)
    assert out == {i: i * i for i in range(24)}
    assert (tmp_path / "killed-once").exists()  # the worker did die once


def test_a_point_that_kills_its_worker_every_time_is_lost_alone():
    """Run again alone, then point by point: only the culprit is lost, with the reason."""
    lost = []
    out = run_batch(_chunks(), _square_or_die, None, parallel="processes", jobs=2,
                    lost=lambda key, why: lost.append((key, why)) or "lost")
    assert lost == [(7, "worker died: signal 9")]
    assert out == {i: ("lost" if i == 7 else i * i) for i in range(24)}


def _children(pid):
    with open(f"/proc/{pid}/task/{pid}/children") as fh:
        return [int(c) for c in fh.read().split()]


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="needs Linux /proc")
def test_a_sweep_whose_worker_is_killed_completes_to_the_clean_table(tmp_path):
    """kill -9 of a worker in the middle of a 2-process sweep: exit 0, the clean table."""
    args = [sys.executable, "-m", "supercav_ctrl", "sweep", "--controller", "state-feedback",
            "--duration", "0.5", "--grid", "vehicle.V=70:80:400", "--jobs", "2",
            "--parallel", "processes", "--quiet"]
    clean = tmp_path / "clean"
    subprocess.run([*args, "--out", str(clean)], check=True, timeout=600)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*args, "--out", str(killed)])
    victim = None
    for _ in range(6000):  # until rows are written and a worker runs
        time.sleep(0.01)
        workers = [c for c in _children(proc.pid)
                   if "supercav_ctrl" in open(f"/proc/{c}/cmdline").read()]
        if workers and (killed / "sweep.csv").exists() and \
                (killed / "sweep.csv").read_text().count("\n") > 20:
            victim = workers[0]
            os.kill(victim, signal.SIGKILL)
            break
    assert proc.wait(timeout=600) == 0 and victim is not None
    assert (killed / "sweep.csv").read_text() == (clean / "sweep.csv").read_text()


# ----------------------------------------------------------------------------- degenerate blocks
def _feedforward_controller():
    """An LQR plus a fin-only depth feed-forward, D = [[k], [0]]: an all-zero output row;
    and a block with an all-zero input column."""
    lin = sc.linearize(planing=False)
    K, _, _ = ct.lqr(lin.A, lin.B[:, :2], np.diag([100, 4, 2500, 4]), 100 * np.eye(2))
    inputs = ["z", "w", "theta", "q", "z_ref", "z_ref_dot", "theta_ref", "theta_ref_dot"]

    def law(t, x, u, params):
        x_ref = np.array([u[4], u[5] + 75.0 * u[6], u[6], u[7]])
        return 0.35 * np.tanh((lin.trim.inputs[:2] - K @ (u[:4] - x_ref)) / 0.35)

    fb = ct.nlsys(None, law, inputs=inputs, outputs=["fb_e", "fb_c"], name="fb")
    ff = ct.ss([], [], [], [[0.05, 0.0], [0.0, 0.0]], inputs=["z_ref", "q"],
               outputs=["ff_e", "ff_c"], name="ff")
    lag = ct.ss([[-50.0]], [[50.0, 0.0]], [[1.0], [0.0]], [[0.0, 0.0], [0.0, 0.0]],
                inputs=["ff_e", "ff_c"], outputs=["lag_e", "lag_c"], name="lag")
    se = ct.summing_junction(inputs=["fb_e", "lag_e"], output="delta_e", name="se")
    sc_ = ct.summing_junction(inputs=["fb_c", "lag_c"], output="delta_c", name="sc_")
    return ct.interconnect([fb, ff, lag, se, sc_], inputs=inputs,
                           outputs=["delta_e", "delta_c"], name="ffctrl")


def test_all_zero_rows_and_columns_compile_and_every_engine_agrees():
    loop = sc.closed_loop(_feedforward_controller())
    scn = scenarios.step(shape="septic", time=1.0, pitch="flight-path", duration=2.0)
    ref = compute_metrics(sc.simulate(loop, scn, rtol=1e-9, atol=1e-9))
    for engine, opts in (("python-control-compiled", {}), ("casadi", {"integrator": "ndf"}),
                         ("casadi", {"integrator": "cvodes"})):
        m = compute_metrics(sc.simulate(loop, scn, engine=engine, **opts))
        assert m["iae"] == pytest.approx(ref["iae"], rel=1e-5), (engine, opts)
        assert m["max_deflection"] == pytest.approx(ref["max_deflection"], rel=1e-5)
    table = sc.sweep(_feedforward_controller(), scn, {"vehicle.V": [75.0]}, progress=False)
    assert table.rows[0]["iae"] == pytest.approx(ref["iae"], rel=1e-5)


# ----------------------------------------------------------------------------- bad numerics
@pytest.mark.parametrize("options, name", [
    ({"atol": -1}, "atol = -1"), ({"rtol": 0.0}, "rtol = 0.0"), ({"atol": math.nan}, "atol"),
    ({"hold": -1e-3}, "hold"), ({"max_num_steps": 0}, "max_num_steps"),
    ({"substeps": 2.5}, "substeps")])
def test_numerics_options_are_checked_naming_them(options, name):
    loop = sc.closed_loop(sc.state_feedback())
    with pytest.raises(ValueError, match=name):
        sc.simulate(loop, SHORT, engine="casadi", **options)


def test_a_bad_seed_names_seed():
    for bad in (-1, 0.5):
        with pytest.raises(ValueError, match=f"seed = {bad!r} is invalid"):
            scenarios.mass_change(seed=bad)


def test_a_divergence_is_worded_the_same_on_every_engine():
    """python-control locates the crossing exactly, the engine on the grid: the numbers
    differ, the words do not."""
    loop = sc.closed_loop(sc.stwsmc())
    lost = scenarios.disturbance(4000.0, duration=4.0)
    reasons = []
    for engine in ("python-control", "casadi"):
        with pytest.raises(sc.SimulationDiverged) as exc:
            sc.simulate(loop, lost, engine=engine)
        reasons.append(exc.value.reason)
        assert str(exc.value).startswith("diverged at t = ")
    words = [r.split(" = ")[0] + " (bound" + r.split("(bound")[1] for r in reasons]
    assert words[0] == words[1] and "(bound " in reasons[0]


# ----------------------------------------------------------------------------- a full disk
def test_a_full_disk_stops_the_sweep_keeping_what_finished_and_resume_completes(tmp_path,
                                                                                  monkeypatch):
    import errno

    from supercav_ctrl.model.errors import OutputError
    from supercav_ctrl.runs.store import TableStore

    grid = {"vehicle.V": list(np.linspace(70.0, 80.0, 24))}
    clean = sc.sweep("state-feedback", SHORT, grid, out=tmp_path / "clean", progress=False,
                     parallel="threads", jobs=1, chunk=4)
    real, calls = TableStore.append, []

    def append(self, chunk):
        calls.append(len(chunk))
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, chunk)

    monkeypatch.setattr(TableStore, "append", append)
    out = tmp_path / "full"
    with pytest.raises(OutputError) as exc:
        sc.sweep("state-feedback", SHORT, grid, out=out, progress=False, parallel="threads",
                 jobs=1, chunk=4)
    message = str(exc.value)
    assert str(out / "sweep.csv") in message and "No space left on device" in message
    assert "8 points are saved" in message and "--resume" in message
    with open(out / "sweep.csv", newline="") as fh:
        assert len(list(csv.reader(fh))) == 1 + 8  # what finished is on disk
    monkeypatch.setattr(TableStore, "append", real)
    sc.sweep("state-feedback", SHORT, grid, out=out, progress=False, resume=True)
    assert (out / "sweep.csv").read_text() == (tmp_path / "clean" / "sweep.csv").read_text()
    assert len(clean) == 24


def test_a_run_that_ends_before_its_disturbance_has_no_attenuation():
    r = sc.run("state-feedback", scenarios.disturbance(200.0, duration=0.5), engine="casadi")
    assert r.status == "ok" and math.isnan(r.metrics["disturbance_attenuation"])


def test_a_full_disk_on_the_command_line_is_one_line_and_exit_1(tmp_path, monkeypatch, capsys):
    import errno

    from supercav_ctrl.cli.main import main
    from supercav_ctrl.runs.store import TableStore

    args = ["sweep", "--controller", "state-feedback", "--duration", "0.5", "--grid",
            "vehicle.V=70:80:24", "--parallel", "threads", "--jobs", "1", "--quiet",
            "--out", str(tmp_path / "full")]
    real = TableStore.append

    def append(self, chunk):
        if self.fh.tell() > 300:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, chunk)

    monkeypatch.setattr(TableStore, "append", append)
    assert main(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "No space left on device" in err and "--resume" in err and "sweep.csv" in err
    monkeypatch.setattr(TableStore, "append", real)
    assert main([*args, "--resume"]) == 0
    with open(tmp_path / "full" / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 24 and all(r["status"] == "ok" for r in rows)


def test_a_closed_loop_where_a_controller_is_expected_says_so():
    loop = sc.closed_loop(sc.state_feedback())
    with pytest.raises(ValueError, match="is a closed loop already, given where a controller"):
        sc.closed_loop(loop)
    assert sc.run(loop, SHORT, engine="casadi").status == "ok"  # run() takes it as it is


CTRL_FILE = """
import control as ct
import numpy as np
import supercav_ctrl as sc

def make(gain=1.0):
    lin = sc.linearize(planing=False)
    K, _, _ = ct.lqr(lin.A, lin.B[:, :2], np.diag([100, 4, 2500, 4]), 100 * np.eye(2))

    def law(t, x, u, params):
        x_ref = np.array([u[4], u[5] + 75.0 * u[6], u[6], u[7]])
        delta = lin.trim.inputs[:2] - params["gain"] * (K @ (u[:4] - x_ref))
        return 0.35 * np.tanh(delta / 0.35)

    return ct.nlsys(None, law, outputs=["delta_e", "delta_c"], params={"gain": gain},
                    inputs=["z", "w", "theta", "q", "z_ref", "z_ref_dot", "theta_ref",
                            "theta_ref_dot"], name="lqr")
"""


def test_a_tuned_value_on_its_bound_is_flagged(tmp_path, capsys):
    """A user's gain (its factory takes no vehicle: issue 23, 4) tuned in a box whose upper
    side is too low: the optimum sits on it, and the result and the command line say so."""
    from supercav_ctrl.cli.main import main

    (tmp_path / "my_ctrl.py").write_text(CTRL_FILE)
    scn = scenarios.step(shape="septic", time=1.0, pitch="flight-path", duration=2.0)
    result = sc.tune(f"{tmp_path / 'my_ctrl.py'}:make", scn, free=("gain",),
                     bounds={"gain": (0.2, 0.5)}, maxiter=3, popsize=4, verify=False,
                     report_scenarios=(), progress=False, jobs=1)
    assert result.best["gain"] == pytest.approx(0.5, abs=3e-4)
    assert result.active_bounds == {"gain": "upper"}
    assert result.as_dict()["active_bounds"] == {"gain": "upper"}
    assert main(["tune", "--controller", f"{tmp_path / 'my_ctrl.py'}:make", "--free", "gain",
                 "--bounds", "gain=0.2:0.5", "--maxiter", "3", "--popsize", "4",
                 "--no-verify", "--duration", "2", "--reference-shape", "septic", "--pitch",
                 "flight-path", "--out", str(tmp_path / "tuned")]) in (0, 1)
    assert "gain = 0.5 sits on its upper bound (0.2, 0.5)" in capsys.readouterr().out
    tuned = (tmp_path / "tuned" / "tune.json").read_text()
    assert '"active_bounds": {\n    "gain": "upper"' in tuned


def test_a_requirement_that_does_not_apply_is_na_whatever_the_runs_did(tmp_path):
    """The README's LQR on the raw step: every sample diverges (at t = 0.08 s).  The settling
    requirement fails; the attenuation of a disturbance the scenario does not have is n/a."""
    (tmp_path / "my_ctrl.py").write_text(CTRL_FILE)
    res = sc.robust(f"{tmp_path / 'my_ctrl.py'}:make", SHORT, {"vehicle.V": (74.0, 76.0)},
                    samples=4, progress=False, verify=False, jobs=1)
    assert set(res["status"]) <= {"diverged", "failed"}
    assert set(res["pass_attenuation"]) == {"n/a"} and set(res["pass_settling"]) == {"fail"}
    assert math.isnan(res.probability("attenuation")[0])  # n/a: no probability
    assert res.probability("settling")[0] == 0.0


def test_the_robust_scatter_names_units_and_both_outcomes():
    res = sc.robust("state-feedback", SHORT, {"delta_max": (0.01, 0.35)}, samples=8, seed=1,
                    verify=False, progress=False, jobs=1)
    ax = sc.plotting.plot_robust_scatter(res, "overshoot", "delta_max")
    assert ax.get_xlabel() == "delta_max [rad]" and ax.get_ylabel() == "overshoot [%]"
    labels = ax.get_legend_handles_labels()[1]  # the requirement, its outcome and count
    finished = int(sum(res["status"] == "ok"))
    assert f"overshoot: fail ({finished})" in labels
    assert "<= 0.1 %" in labels and "not finished / infinite" in labels


@pytest.mark.skipif(sc.engine.c_compiler() is None, reason="needs a C compiler")
def test_all_zero_rows_and_columns_export_to_c_equal_to_python(tmp_path):
    from supercav_ctrl.export import CController, compile_library, verify

    e = sc.export_c(_feedforward_controller(), 1e-3, tmp_path / "c", name="ffctrl")
    ctrl = CController(e, compile_library(e))
    scn = scenarios.step(shape="septic", time=1.0, pitch="flight-path", duration=1.5)
    agreement = verify(ctrl, scn)
    assert agreement.max_output_error < 1e-12 and agreement.metrics_agree(1e-9, 1e-12)


def test_a_factory_without_arguments_is_called_with_none(tmp_path):
    """sweep --controller FILE.py:FACTORY whose factory takes no vehicle (issue 23, 4)."""
    from supercav_ctrl.cli.main import main

    (tmp_path / "my_ctrl.py").write_text(CTRL_FILE)
    assert main(["sweep", "--controller", f"{tmp_path / 'my_ctrl.py'}:make", "--grid",
                 "gain=0.5,1", "--duration", "0.5", "--reference-shape", "septic",
                 "--pitch", "flight-path", "--quiet", "--out", str(tmp_path / "s")]) == 0
    assert main(["sweep", "--controller", f"{tmp_path / 'my_ctrl.py'}:make", "--grid",
                 "nominal.V=70,80", "--quiet", "--out", str(tmp_path / "n")]) == 2
