"""python-control's own simulation on the loop compiled into one NonlinearIOSystem."""

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.studies.metrics import compute_metrics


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
    b = sc.simulate(loop, scen, engine="python-control-compiled", rtol=1e-8, atol=1e-8)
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
