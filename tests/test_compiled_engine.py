"""python-control's own simulation on the loop compiled into one NonlinearIOSystem."""

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.runs.metrics import compute_metrics


def test_compiled_system_is_a_python_control_system_with_the_loops_signals():
    loop = sc.closed_loop(sc.afosmc())
    scen = scenarios.mass_change(2)
    fast = sc.engine.compiled_system(loop, scen)
    assert isinstance(fast, ct.NonlinearIOSystem) and fast.ninputs == 0
    assert fast.state_labels == loop.state_labels and fast.output_labels == loop.output_labels
    rng = np.random.default_rng(11)
    for _ in range(10):
        x, t = rng.normal(scale=0.1, size=loop.nstates), float(rng.uniform(0, 10))
        ref = loop.dynamics(t, x, [], params={"scenario": scen})
        np.testing.assert_allclose(fast.dynamics(t, x, []), ref, rtol=1e-12,
                                   atol=1e-9 * np.max(np.abs(ref)))
        np.testing.assert_allclose(fast.output(t, x, []),
                                   loop.output(t, x, [], params={"scenario": scen}),
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("ctrl", [sc.afosmc(), sc.state_feedback()], ids=["afosmc", "sf"])
def test_same_solver_same_results(ctrl):
    """The same BDF call on the same equations: the metrics agree to 1e-6 and the states
    to the solver's tolerance (its step sequence follows rounding differences, so the two
    trajectories differ by the integration error: tightened here to show it is that)."""
    loop = sc.closed_loop(ctrl)
    scen = scenarios.step(duration=3.0)
    a = sc.simulate(loop, scen, rtol=1e-8, atol=1e-8)
    b = sc.simulate(loop, scen, engine="python-control-compiled", integrator="BDF", rtol=1e-8,
                    atol=1e-8)
    assert b.numerics["engine"] == "python-control-compiled"
    assert b.output_labels == a.output_labels and b.state_labels == a.state_labels
    np.testing.assert_array_equal(a.time, b.time)
    ma, mb = compute_metrics(a), compute_metrics(b)
    for key in ("iae", "ise", "itae", "peak_planing_force"):
        assert mb[key] == pytest.approx(ma[key], rel=1e-6), key
    assert np.max(np.abs(a.states[loop.plant_states] - b.states[loop.plant_states])) < 1e-4


def test_a_digital_loop_is_equal_to_rounding():
    loop = sc.closed_loop(sc.stwsmc(sample_time=1e-3))
    scen = scenarios.step(duration=1.0)
    a = sc.simulate(loop, scen)
    b = sc.simulate(loop, scen, engine="python-control-compiled")
    np.testing.assert_allclose(b.outputs, a.outputs, rtol=1e-9, atol=1e-11)


def test_the_compiled_systems_jacobian_is_its_right_hand_sides(monkeypatch):
    """state_jacobian is the exact Jacobian: central differences of the compiled dynamics
    agree to their truncation error at seeded points.  It is built only for a solver that
    asks for it."""
    from supercav_ctrl.engine import pcsystem

    built = []
    evaluator = pcsystem._Evaluator

    def counted(fn):
        built.append(fn.name())
        return evaluator(fn)

    monkeypatch.setattr(pcsystem, "_Evaluator", counted)
    loop = sc.closed_loop(sc.stwsmc())
    scen = scenarios.disturbance()
    short = scenarios.step(duration=0.2)
    quick = sc.engine.compiled_system(loop, short)
    ct.input_output_response(quick, short.timepts, 0, 0, solve_ivp_method="BDF")
    assert built == ["loop_update", "loop_output"]
    fast = sc.engine.compiled_system(loop, scen)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x, t = rng.normal(scale=0.05, size=loop.nstates), float(rng.uniform(0, 10))
        J = fast.state_jacobian(t, x)
        assert J.shape == (loop.nstates, loop.nstates)
        h = 1e-6
        fd = np.column_stack([(fast.dynamics(t, x + h * e, []) - fast.dynamics(t, x - h * e, []))
                              / (2 * h) for e in np.eye(loop.nstates)])
        np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(J)))
    assert built.count("loop_jacobian") == 1  # built once, on the first call


def _user_lqr():
    from test_user_controller import lqr_controller

    return lqr_controller()


@pytest.mark.parametrize("make, shaped", [(sc.afosmc, False), (sc.stwsmc, False),
                                           (sc.state_feedback, False), (_user_lqr, True)],
                         ids=["afosmc", "stwsmc", "sf", "user-lqr"])
def test_the_default_call_is_lsoda_at_1e8_and_converged(make, shaped):
    """The compiled engine's default (LSODA, 1e-8, exact Jacobian) against cvodes at
    1e-10/1e-12, an independent integrator, on the disturbance (a user's LQR on the shaped
    reference it was designed for): the integral criteria and the peak planing force
    to 1e-6 (the interconnection at its 1e-6 is 3e-6 and 5e-5 off on the AFOSMC,
    benchmarks/results/compiled_solver.md) and the chattering index to 2 % (LSODA at 1e-6
    is 2-3 % off on the STWSMC: the reason for 1e-8)."""
    loop = sc.closed_loop(make())
    shape = {"shape": "septic", "time": 1.0, "pitch": "flight-path"} if shaped else {}
    scen = scenarios.disturbance(duration=6.0, **shape)  # the steady window: 4-6 s
    b = sc.simulate(loop, scen, engine="python-control-compiled")
    assert (b.numerics["solver"], b.numerics["rtol"], b.numerics["atol"]) == ("LSODA", 1e-8, 1e-8)
    assert b.numerics["jacobian"] == "exact (compiled)"
    tight = compute_metrics(sc.simulate(loop, scen, engine="casadi", rtol=1e-10, atol=1e-12))
    m = compute_metrics(b)
    for key in ("iae", "ise", "itae", "peak_planing_force"):
        assert m[key] == pytest.approx(tight[key], rel=1e-6), key
    assert m["chattering"] == pytest.approx(tight["chattering"], rel=0.02, abs=1e-3)


def test_bdf_repeats_the_interconnections_call_and_radau_gets_the_jacobian():
    loop = sc.closed_loop(sc.state_feedback())
    scen = scenarios.step(duration=1.0)
    b = sc.simulate(loop, scen, engine="python-control-compiled", integrator="BDF", rtol=1e-6,
                    atol=1e-6)
    assert (b.numerics["solver"], b.numerics["jacobian"]) == ("BDF", "finite differences")
    r = sc.simulate(loop, scen, engine="python-control-compiled", integrator="Radau")
    assert (r.numerics["solver"], r.numerics["jacobian"]) == ("Radau", "exact (compiled)")
    assert compute_metrics(r)["iae"] == pytest.approx(compute_metrics(b)["iae"], rel=1e-5)
