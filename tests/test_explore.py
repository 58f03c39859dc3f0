"""The Jupyter explorer, headless: sliders moved through the widgets run the compiled engine,
and the response, the figure's lines, the metrics and the snippets are those of the engine's
own run for those values (``sc.explore``, supercav_ctrl/interactive)."""

import html
import json
import math
import shlex
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("ipywidgets")

import supercav_ctrl as sc  # noqa: E402
from supercav_ctrl.cli.main import main  # noqa: E402
from supercav_ctrl.interactive import explore  # noqa: E402
from supercav_ctrl.interactive.latest import LatestWins  # noqa: E402
from supercav_ctrl.runs.metrics import compute_metrics  # noqa: E402

DEG = 180.0 / math.pi
STEP = sc.scenarios.step()
DESIGNED = sc.scenarios.step(shape="septic", time=1.0, pitch="flight-path")

#: A user's controller, as notebook 06 writes it: an LQR whose feedback a parameter scales.
USER_CONTROLLER = '''
import control as ct
import numpy as np
import supercav_ctrl as sc


def lqr_controller(vehicle=None, gain=1.0):
    vp = vehicle or sc.VehicleParams()
    lin = sc.linearize(vp, planing=False)
    Q = np.diag([1 / 0.1**2, 1 / 0.5**2, 1 / 0.02**2, 1 / 0.5**2])
    K, _, _ = ct.lqr(lin.A, lin.B[:, :2], Q, np.eye(2) / 0.1**2)
    u_trim, V = lin.trim.inputs[:2], vp.V

    def output(t, x, u, params):
        z, w, theta, q, z_ref, z_ref_dot, theta_ref, theta_ref_dot = u
        x_ref = np.array([z_ref, z_ref_dot + V * theta_ref, theta_ref, theta_ref_dot])
        delta = u_trim - params["gain"] * (K @ (np.array([z, w, theta, q]) - x_ref))
        return 0.35 * np.tanh(delta / 0.35)

    return ct.nlsys(None, output, name="lqr", params={"gain": gain},
                    inputs=["z", "w", "theta", "q", "z_ref", "z_ref_dot", "theta_ref",
                            "theta_ref_dot"], outputs=["delta_e", "delta_c"])
'''


@pytest.fixture(scope="module")
def user_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("user") / "my_controller.py"
    path.write_text(USER_CONTROLLER)
    return path


@pytest.fixture(scope="module")
def lqr(user_file):
    namespace = {}
    exec(compile(USER_CONTROLLER, str(user_file), "exec"), namespace)
    return namespace["lqr_controller"]


@pytest.fixture(scope="module")
def afosmc_explorer():
    return explore("afosmc", "step")


def line(figure, gid):
    """``(x, y)`` of the line with ``gid`` in ``figure``."""
    found = [ln for ax in figure.axes for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, gid
    return tuple(np.asarray(v, dtype=float) for v in found[0].get_data())


def snippets(ex) -> tuple[str, str]:
    """The Python and the command line the page shows, as the user copies them."""
    text = html.unescape(ex._code.value).removeprefix("<pre>").removesuffix("</pre>")
    python, cli = text.split("\n\n")
    return python, cli


def assert_drawn(figure, resp):
    """Every panel's line is the response's signal (degrees for angles), on its time grid."""
    for name, scale in (("z", 1.0), ("z_ref", 1.0), ("theta", DEG), ("delta_e", DEG),
                        ("delta_e_cmd", DEG), ("delta_c", DEG), ("planing_force", 1.0)):
        x, y = line(figure, name)
        assert np.array_equal(x, resp.time)
        assert np.array_equal(y, resp.outputs[resp.output_labels.index(name)] * scale), name


def test_beta_moved_through_the_widget_runs_the_engine_and_redraws(afosmc_explorer):
    ex = afosmc_explorer
    assert list(ex.sliders)[:3] == ["beta", "lambda1", "lambda2"]  # the design space's names
    assert ex.sliders["beta"].min == 0.01 and ex.sliders["beta"].max == 0.6  # tuner's box
    assert type(ex.sliders["N"]).__name__ == "IntSlider"
    assert type(ex.sliders["wh"]).__name__ == "FloatLogSlider"
    png, table = ex._image.value, ex._metrics.value
    ex.sliders["beta"].value = 0.3  # what the page does: a trait change, on the kernel thread
    resp = ex.wait()
    ref = sc.simulate(sc.closed_loop(sc.afosmc(beta=0.3)), STEP, engine="casadi")
    assert abs(compute_metrics(resp)["iae"] - compute_metrics(ref)["iae"]) <= 1e-6
    assert np.allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-9)
    assert resp.numerics["compile_time"] == 0.0  # the compiled simulator reused
    assert_drawn(ex.figure, resp)
    assert ex._image.value != png and ex._image.value[:4] == b"\x89PNG"
    assert ex._metrics.value != table
    assert f"{ex.metrics['iae']:.4g}" in ex._metrics.value
    assert ex.metrics["iae"] == pytest.approx(compute_metrics(ref)["iae"], abs=1e-6)
    python, cli = snippets(ex)
    assert "sc.afosmc(beta=0.3)" in python
    assert cli == "supercav-ctrl simulate --controller afosmc --scenario step --engine casadi " \
                  "--set beta=0.3"
    assert set(ex.timing) == {"simulate", "draw"}
    ex.set(beta=0.05)
    assert "base design" in ex.figure.texts[0].get_text()


def test_set_is_what_the_sliders_do_and_its_python_reproduces_the_run(afosmc_explorer):
    ex = afosmc_explorer
    resp = ex.set(beta=0.2, lambda1=20.0)
    assert ex.sliders["beta"].value == 0.2 and ex.sliders["lambda1"].value == 20.0
    ref = sc.simulate(sc.closed_loop(sc.afosmc(beta=0.2)), STEP, engine="casadi",
                      params={"lambda1": 20.0})
    assert abs(compute_metrics(resp)["iae"] - compute_metrics(ref)["iae"]) <= 1e-6
    assert_drawn(ex.figure, resp)
    code = snippets(ex)[0]
    namespace = {}
    exec(code, namespace)  # the Python shown, as the user copies it
    assert "params={\"lambda1\": 20}" in code
    assert compute_metrics(namespace["resp"])["iae"] == pytest.approx(ex.metrics["iae"],
                                                                      abs=1e-9)
    ex.set(beta=0.05, lambda1=16.0)


def test_fixed_settings_are_in_both_snippets():
    ex = explore("afosmc", "step", params=["beta"], settings={"switching": "tanh"},
                 threaded=False)
    resp = ex.set(beta=0.3)
    ref = sc.simulate(sc.closed_loop(sc.afosmc(switching="tanh", beta=0.3)), STEP,
                      engine="casadi")
    assert abs(compute_metrics(resp)["iae"] - compute_metrics(ref)["iae"]) <= 1e-6
    python, cli = snippets(ex)
    assert "sc.afosmc(switching='tanh', beta=0.3)" in python
    assert cli.endswith("--set switching=tanh --engine casadi --set beta=0.3")
    assert resp.numerics["switching"] == "tanh"


def test_the_command_line_shown_reproduces_the_run(afosmc_explorer, tmp_path):
    ex = afosmc_explorer
    ex.set(beta=0.3)
    cli = snippets(ex)[1]
    out = tmp_path / "run"
    assert main([*shlex.split(cli)[1:], "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["iae"] == pytest.approx(ex.metrics["iae"], abs=1e-6)
    ex.set(beta=0.05)


def test_moves_during_a_run_do_not_queue_up(afosmc_explorer):
    ex = afosmc_explorer
    gate, started = threading.Event(), threading.Event()
    work = ex._scheduler.work

    def slow(state):
        started.set()
        assert gate.wait(30)
        work(state)

    ex._scheduler.work = slow
    try:
        before = len(ex._scheduler.ran)
        ex.sliders["beta"].value = 0.1  # starts a run, held by the gate
        assert started.wait(30)
        for v in (0.15, 0.2, 0.25, 0.3):  # come faster than the run finishes
            ex.sliders["beta"].value = v
        gate.set()
        resp = ex.wait()
    finally:
        ex._scheduler.work = work
    assert [s[1]["beta"] for s in ex._scheduler.ran[before:]] == [0.1, 0.3]
    ref = sc.simulate(sc.closed_loop(sc.afosmc(beta=0.3)), STEP, engine="casadi")
    assert abs(compute_metrics(resp)["iae"] - compute_metrics(ref)["iae"]) <= 1e-6
    ex.set(beta=0.05)


def test_latest_wins_inline_runs_only_the_newest_pending_values():
    done = []
    sched = LatestWins(None, threaded=False)

    def work(v):
        done.append(v)
        if v == 1:  # three moves arrive while the first run is in progress
            for nxt in (2, 3, 4):
                sched.submit(nxt)

    sched.work = work
    sched.submit(1)
    assert done == [1, 4] and sched.ran == [1, 4] and sched.wait(0)
    sched.submit(5)
    assert done == [1, 4, 5]


def test_latest_wins_threaded_returns_at_once_and_coalesces():
    gate, started, done = threading.Event(), threading.Event(), []

    def work(v):
        started.set()
        assert gate.wait(30)
        done.append(v)

    sched = LatestWins(work)
    sched.submit("a")
    assert started.wait(30) and not sched.wait(0)
    for v in "bcd":
        sched.submit(v)
    gate.set()
    assert sched.wait(30)
    assert done == ["a", "d"]


def test_a_users_controller_gets_its_own_params_and_the_vehicle(lqr):
    ex = explore(lqr, DESIGNED, threaded=False)
    assert list(ex.sliders) == ["gain"]
    assert (ex.sliders["gain"].min, ex.sliders["gain"].max) == (0.25, 4.0)
    ex = explore(lqr, DESIGNED, params=["gain", "vehicle.V"])
    assert list(ex.sliders) == ["gain", "vehicle.V"]
    resp = ex.set(gain=1.5, **{"vehicle.V": 80.0})
    ref = sc.simulate(sc.closed_loop(lqr()), DESIGNED, engine="casadi",
                      params={"gain": 1.5, "vehicle": sc.VehicleParams(V=80.0)})
    assert abs(compute_metrics(resp)["iae"] - compute_metrics(ref)["iae"]) <= 1e-6
    assert resp.vehicle_params.V == 80.0
    assert_drawn(ex.figure, resp)
    gids = {ln.get_gid() for ax in ex.figure.axes for ln in ax.get_lines()}
    assert "s1" not in gids  # no sliding variables in an LQR: no panel
    python, cli = snippets(ex)
    assert "sc.closed_loop(lqr_controller())" in python
    assert 'params={"gain": 1.5, "vehicle": sc.VehicleParams(V=80)}' in python
    assert cli == ("supercav-ctrl sweep --controller FILE.py:FACTORY --scenario step "
                   "--reference-shape septic --reference-time 1 --pitch flight-path "
                   "--duration 10 --grid gain=1.5 --grid vehicle.V=80 --out explored")


def test_a_factory_file_runs_as_its_command_line_says(user_file, tmp_path):
    ex = explore(f"{user_file}:lqr_controller", DESIGNED, params={"gain": (0.5, 2.0)})
    ex.set(gain=1.5)
    python, cli = snippets(ex)
    assert f'sc.DesignSpace("{user_file}:lqr_controller", scenario)' in python
    namespace = {"scenario": DESIGNED}
    exec(python, namespace)  # the Python shown
    assert compute_metrics(namespace["resp"])["iae"] == pytest.approx(ex.metrics["iae"],
                                                                      abs=1e-9)
    assert cli.startswith(f"supercav-ctrl sweep --controller {user_file}:lqr_controller")
    argv = shlex.split(cli)[1:]
    argv[argv.index("--out") + 1] = str(tmp_path / "sweep")
    assert main([*argv, "--quiet", "--jobs", "1"]) == 0
    row = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    header, values = row[0].split(","), row[1].split(",")
    assert float(values[header.index("iae")]) == pytest.approx(ex.metrics["iae"], abs=1e-6)


def test_scenario_choice_flies_the_undisturbed_twin(afosmc_explorer):
    ex = afosmc_explorer
    assert list(ex.scenario.options) == ["step", "mass_change", "disturbance"]
    resp = ex.set(scenario="disturbance")
    ref = sc.run("afosmc", sc.scenarios.make_scenario("disturbance"), engine="casadi")
    assert resp.scenario.name == "disturbance"
    for k in ("iae", "disturbance_attenuation"):
        assert ex.metrics[k] == pytest.approx(ref.metrics[k], abs=1e-6)
    assert "&#10004; pass</td><td style='padding:0 .5em'>(paper: disturbance)" \
        in ex._metrics.value
    ex.set(scenario="step")
    assert "n/a</td><td style='padding:0 .5em'>(paper: disturbance)" in ex._metrics.value


def test_pin_keeps_the_run_grey_under_the_next(afosmc_explorer):
    ex = afosmc_explorer
    first = ex.set(beta=0.3)
    ex.pin()
    ex.set(beta=0.05)
    x, y = line(ex.figure, "pin:z")
    assert np.array_equal(x, first.time) and np.array_equal(y, first.outputs[0])
    assert not np.array_equal(line(ex.figure, "z")[1], y)
    ex.unpin()
    with pytest.raises(AssertionError):
        line(ex.figure, "pin:z")


def test_a_diverged_run_is_drawn_as_far_as_it_went_and_fails_the_requirements(lqr):
    ex = explore(lqr, "step", params={"gain": (-1.0, 4.0)}, threaded=False)
    resp = ex.set(gain=-1.0)  # positive feedback
    assert resp is not None and resp.time[-1] < 10.0
    assert ex._status.value.startswith("<b>diverged")
    assert math.isnan(ex.metrics["iae"]) and "&#10004;" not in ex._metrics.value
    assert np.array_equal(line(ex.figure, "z")[0], resp.time)


def test_bad_names_are_refused_with_the_valid_ones(afosmc_explorer):
    with pytest.raises(ValueError, match="unknown parameter 'bogus'.*valid: beta"):
        explore("afosmc", params=["bogus"])
    with pytest.raises(ValueError, match="not a slider; sliders: beta"):
        afosmc_explorer.set(bogus=1.0)


def test_it_displays_itself_as_its_widget(afosmc_explorer):
    bundle = afosmc_explorer._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle


def test_without_ipywidgets_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ipywidgets", None)
    with pytest.raises(ImportError, match=r'pip install "supercav_ctrl\[interactive\]"'):
        explore("afosmc")
