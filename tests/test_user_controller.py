"""A controller written by a user as a plain python-control system, through every study.

The controller is defined here, in this file only: an LQR on the linearized
vehicle (``ct.lqr`` on ``sc.linearize()``, Bryson weights) with the trim as
feed-forward, a tanh limiter at 0.35 rad and a gain in python-control
``params`` -- numpy only.  Nothing in the package knows it.
"""

import csv
import json
from pathlib import Path

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.cli.main import main
from supercav_ctrl.engine import TraceError, compile_system
from supercav_ctrl.runs.metrics import compute_metrics, signals

DESIGNED = scenarios.step(shape="septic", time=1.0, pitch="flight-path")
INPUTS = ["z", "w", "theta", "q", "z_ref", "z_ref_dot", "theta_ref", "theta_ref_dot"]


def lqr_controller(vehicle=None, gain=1.0):
    """An LQR with trim feed-forward and a tanh limiter; ``gain`` scales the feedback."""
    vp = vehicle or sc.VehicleParams()
    lin = sc.linearize(vp, planing=False)
    Q = np.diag([1 / 0.1**2, 1 / 0.5**2, 1 / 0.02**2, 1 / 0.5**2])
    K, _, _ = ct.lqr(lin.A, lin.B[:, :2], Q, np.eye(2) / 0.1**2)
    u_trim = lin.trim.inputs[:2]
    V = vp.V

    def output(t, x, u, params):
        z, w, theta, q, z_ref, z_ref_dot, theta_ref, theta_ref_dot = u
        x_ref = np.array([z_ref, z_ref_dot + V * theta_ref, theta_ref, theta_ref_dot])
        delta = u_trim - params["gain"] * (K @ (np.array([z, w, theta, q]) - x_ref))
        return 0.35 * np.tanh(delta / 0.35)

    return ct.nlsys(None, output, inputs=INPUTS, outputs=["delta_e", "delta_c"],
                    params={"gain": gain}, name="lqr")


@pytest.fixture(scope="module")
def runs():
    loop = sc.closed_loop(lqr_controller())
    return loop, sc.simulate(loop, DESIGNED), sc.simulate(loop, DESIGNED, engine="casadi")


def test_a_plain_nlsys_closes_the_loop_and_holds_3m_on_both_engines(runs):
    loop, pc, cas = runs
    assert [b.name for b in loop.syslist] == ["reference", "environment", "lqr", "actuator",
                                              "vehicle"]
    for resp in (pc, cas):
        sig = signals(resp)
        assert abs(sig["z"][-1] - 3.0) < 5e-3  # no integral action: a few mm
        assert np.max(np.abs(sig["theta"])) < 0.1
        assert np.max(np.abs(sig["delta_e"])) <= 0.35
    iae_pc, iae_cas = compute_metrics(pc)["iae"], compute_metrics(cas)["iae"]
    assert iae_cas == pytest.approx(iae_pc, rel=1e-3)
    assert cas.numerics["controller"] == "lqr" and cas.numerics["engine"] == "casadi"


def test_the_users_params_are_run_time_parameters_of_the_compiled_loop(runs):
    loop, _, cas = runs
    compiled = compile_system(loop)
    assert "lqr.gain" in compiled.param_names
    base = compiled.pack(loop)
    doubled = compiled.pack(loop, {"gain": 2.0})
    (i,) = [k for k, n in enumerate(compiled.param_names) if n == "lqr.gain"]
    assert base[i] == 1.0 and doubled[i] == 2.0
    np.testing.assert_array_equal(np.delete(base, i), np.delete(doubled, i))


def test_sweep_of_the_users_gain_changes_the_result_and_matches_a_single_run(runs):
    _, _, cas = runs
    table = sc.sweep(lqr_controller, DESIGNED, {"gain": [0.5, 1.0, 2.0]}, progress=False)
    assert list(table["status"]) == ["ok"] * 3
    iae = table["iae"]
    assert len(set(np.round(iae, 9))) == 3  # the gain matters
    m = compute_metrics(cas)
    for key in ("iae", "ise", "overshoot", "final_error", "peak_planing_force"):
        assert table.rows[1][key] == pytest.approx(m[key], rel=1e-9, abs=1e-12), key


def test_a_system_object_sweeps_too_and_vehicle_fields_are_axes():
    ctrl = lqr_controller()
    short = DESIGNED.replace(duration=3.0)
    table = sc.sweep(ctrl, short, {"vehicle.V": [70.0, 75.0, 80.0]}, progress=False)
    assert list(table["status"]) == ["ok"] * 3
    assert len(set(np.round(table["iae"], 9))) == 3
    # the point at the default speed is the default loop
    base = compute_metrics(sc.simulate(sc.closed_loop(ctrl), short, engine="casadi"))
    assert table.rows[1]["iae"] == pytest.approx(base["iae"], rel=1e-9)
    with pytest.raises(ValueError, match=r"unknown parameter 'vehicle.nosuch'.*vehicle\.V"):
        sc.sweep(ctrl, short, {"vehicle.nosuch": [1.0]}, progress=False)
    # the design model: the factory rebuilds the controller for it
    nominal = sc.sweep(lqr_controller, short, {"nominal.V": [70.0, 75.0]}, progress=False)
    assert nominal.rows[1]["iae"] == pytest.approx(base["iae"], rel=1e-9)
    assert nominal.rows[0]["iae"] != pytest.approx(base["iae"], rel=1e-6)


def test_the_command_line_takes_a_controller_from_a_file(tmp_path, runs):
    _, _, cas = runs
    spec = f"{Path(__file__).resolve()}:lqr_controller"
    out = tmp_path / "sweep"
    rc = main(["sweep", "--controller", spec, "--scenario", "step", "--reference-shape",
               "septic", "--pitch", "flight-path", "--grid", "gain=1,2", "--quiet",
               "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert float(rows[0]["iae"]) == pytest.approx(compute_metrics(cas)["iae"], rel=1e-9)
    assert float(rows[1]["iae"]) != pytest.approx(float(rows[0]["iae"]), rel=1e-6)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["sweep"]["controller"] == spec and meta["controller"] == "lqr"
    sim = tmp_path / "simulate"
    assert main(["simulate", "--controller", spec, "--reference-shape", "septic", "--pitch",
                 "flight-path", "--engine", "casadi", "--quiet", "--out", str(sim)]) == 0
    assert json.loads((sim / "metrics.json").read_text())["iae"] == pytest.approx(
        compute_metrics(cas)["iae"], rel=1e-9)


def test_a_module_exporting_its_factory_lazily_is_read_like_any_module(tmp_path,
                                                                        monkeypatch):
    """``module:FACTORY`` reads the factory as an attribute, so a module-level
    ``__getattr__`` (a package exporting lazily) is honoured."""
    from supercav_ctrl.controllers.registry import load_factory

    (tmp_path / "lazy_user_controllers.py").write_text(
        "import supercav_ctrl as sc\n"
        "def __getattr__(name):\n"
        "    if name == 'make':\n"
        "        return sc.stwsmc\n"
        "    raise AttributeError(name)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_factory("lazy_user_controllers:make") is sc.stwsmc


def test_a_controller_file_may_declare_its_settings_as_a_dataclass(tmp_path):
    """A user's file written like the toolbox's own (postponed annotations, a settings
    dataclass) loads: the file runs as a module, so the dataclass finds it."""
    from supercav_ctrl.controllers.registry import load_factory

    file = tmp_path / "dataclass_user_controller.py"
    file.write_text(
        "from __future__ import annotations\n"
        "import dataclasses\n"
        "import supercav_ctrl as sc\n"
        "@dataclasses.dataclass(frozen=True)\n"
        "class Gains:\n"
        "    k1: float = 150.0\n"
        "def make(vehicle=None):\n"
        "    return sc.stwsmc(vehicle, k1=Gains().k1)\n")
    assert load_factory(f"{file}:make")().params["k1"] == 150.0


@pytest.mark.parametrize("argv, text", [
    (["--grid", "vehicle.nosuch=1"], "unknown parameter 'vehicle.nosuch'"),
    (["--grid", "gain=1", "--controller", "nofile.py:make"], "no file 'nofile.py'"),
    (["--grid", "gain=1", "--controller", "lqr"], "--controller 'lqr' is unknown"),
])
def test_bad_controller_or_axis_exits_2(tmp_path, capsys, argv, text):
    spec = f"{Path(__file__).resolve()}:lqr_controller"
    args = ["sweep", "--controller", spec, "--out", str(tmp_path / "x"), *argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and text in err, err
    assert not (tmp_path / "x").exists()


def test_tune_takes_the_users_gain():
    res = sc.tune(lqr_controller, DESIGNED.replace(duration=3.0), free=("gain",),
                  bounds={"gain": (0.5, 2.0)}, maxiter=2, popsize=3, polish=False,
                  verify=False, report_scenarios=(), progress=False)
    assert res.settings is None and 0.5 <= res.best["gain"] <= 2.0
    assert res.params["gain"] == res.best["gain"]
    assert res.metrics["iae"] <= min(h[1] for h in res.history) + 1e-12


def test_python_controls_zero_initial_state_is_the_rest_state():
    """X0 = 0, python-control's default, is level flight with every controller at rest."""
    scen = DESIGNED.replace(duration=1.0)
    for ctrl in (sc.afosmc(), sc.stwsmc(), lqr_controller()):
        loop = sc.closed_loop(ctrl)
        T = scen.timepts
        raw = ct.input_output_response(loop, T, 0.0, 0.0, params={"scenario": scen},
                                       solve_ivp_method="BDF",
                                       solve_ivp_kwargs={"rtol": 1e-6, "atol": 1e-6},
                                       evaluation_times=T)
        ours = sc.simulate(loop, scen)
        np.testing.assert_allclose(raw.outputs, ours.outputs, rtol=1e-12, atol=1e-12)
        if ctrl.name == "afosmc":
            sig = signals(ours)
            assert sig["alpha1"][0] == 1.0 and sig["alpha2"][0] == 1.0
    loop = sc.closed_loop(sc.afosmc())
    x0 = loop.initial_state({"afosmc_dalpha1": 0.1})
    assert x0[loop.state_index["afosmc_dalpha1"]] == 0.1 and np.count_nonzero(x0) == 1
    with pytest.raises(ValueError, match="'alpha1' is not a state of the loop"):
        loop.initial_state({"alpha1": 1.1})


def test_loop_errors_name_the_signal():
    def out(t, x, u, params):
        return np.zeros(2)

    bad_in = ct.nlsys(None, out, inputs=["z", "sonar"], outputs=["delta_e", "delta_c"],
                      name="c")
    with pytest.raises(ValueError, match="no block provides the controller input.*sonar"):
        sc.closed_loop(bad_in)
    bad_out = ct.nlsys(None, out, inputs=["z"], outputs=["delta_e", "fin"], name="c")
    with pytest.raises(ValueError, match="no output delta_c"):
        sc.closed_loop(bad_out)


def test_untraceable_blocks_are_named_and_a_lawsys_declares_them():
    def branching(t, x, u, params):  # Python branching on a value
        return np.array([0.1, 0.0]) if u[0] > 1.0 else np.array([0.0, 0.1])

    def floating(t, x, u, params):  # float() of an input
        return np.array([0.01 * float(u[0]), 0.0])

    for fn in (branching, floating):
        ctrl = ct.nlsys(None, fn, inputs=["z"], outputs=["delta_e", "delta_c"], name="bang")
        with pytest.raises(TraceError, match="block 'bang'.*lawsys"):
            compile_system(sc.closed_loop(ctrl))

    def law(t, x, u, p, ops):  # the same switch, declared over the ops namespace
        return (), (ops.if_else(u[0] > 1.0, 0.1, 0.0), ops.if_else(u[0] > 1.0, 0.0, 0.1))

    ctrl = sc.lawsys(law, inputs=["z"], outputs=["delta_e", "delta_c"], name="bang")
    loop = sc.closed_loop(ctrl)
    compiled = compile_system(loop)
    p = compiled.pack(loop)
    scen = scenarios.step()
    rng = np.random.default_rng(3)
    for _ in range(10):  # both sides of the switch
        x = rng.normal(scale=[2, 0.1, 0.01, 0.1], size=4)
        r = np.concatenate([blk.signals(0.5, scen) for blk in loop.syslist[:2]])
        np.testing.assert_allclose(np.array(compiled.update(0.5, x, r, p)).ravel(),
                                   loop.dynamics(0.5, x, [], params={"scenario": scen}),
                                   rtol=1e-12)
