"""The casadi engine: the same equations as the python-control blocks, and the same answers."""

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import DivergenceBounds, SimulationDiverged, closed_loop, scenarios, simulate
from supercav_ctrl.engine import compile_system, get_simulator, structure_of
from supercav_ctrl.loop.scenarios import ENVIRONMENT_SIGNALS
from supercav_ctrl.runs.metrics import compute_metrics, signals


@pytest.fixture(scope="module")
def loops():
    return {"afosmc": closed_loop(sc.afosmc()), "stwsmc": closed_loop(sc.stwsmc()),
            "state-feedback": closed_loop(sc.state_feedback())}


# ----------------------------------------------------------------------------- equations
def _exogenous(loop, compiled, t, scen):
    """The compiled loop's exogenous signals r at t, from the loop's own source blocks."""
    blocks = {blk.name: blk for blk in loop.syslist}
    return np.concatenate([blocks[path].signals(t, scen) for path, _k, _l in
                           compiled.exogenous])


@pytest.mark.parametrize("kind", ["afosmc", "stwsmc", "state-feedback"])
def test_compiled_right_hand_side_is_the_python_control_one(loops, kind, rng):
    """update(t, x, r, p) and output(...) of the compiled loop equal loop.dynamics/loop.output."""
    loop = loops[kind]
    scen = scenarios.mass_change(3)
    compiled = compile_system(loop)
    p = compiled.pack(loop)
    for _ in range(20):
        x = rng.normal(scale=0.1, size=loop.nstates)
        t = float(rng.uniform(0.0, 10.0))
        r = _exogenous(loop, compiled, t, scen)
        ref = loop.dynamics(t, x, np.zeros(0), params={"scenario": scen})
        got = np.asarray(compiled.update(t, x, r, p), dtype=float).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9 * np.max(np.abs(ref)))
        y_ref = loop.output(t, x, np.zeros(0), params={"scenario": scen})
        y_got = np.asarray(compiled.output(t, x, r, p), dtype=float).ravel()
        np.testing.assert_allclose(y_got, y_ref, rtol=1e-12, atol=1e-12)


def test_a_new_beta_is_a_new_parameter_vector_not_a_new_loop():
    """A loop rebuilt with another beta, band and gain compiles to the same function; its
    parameter vector simulates exactly that loop."""
    base = closed_loop(sc.afosmc())
    other = closed_loop(sc.afosmc(beta=0.2, lambda1=8.0,
                                  oustaloup=sc.CONTROLLER_OUSTALOUP.replace(wb=1e-2)))
    assert structure_of(other) == structure_of(base)
    assert compile_system(other) is compile_system(base)
    scen = scenarios.step(duration=2.0)
    sim = get_simulator(base, scen)
    p = sim.pack(other)
    assert not np.array_equal(p, sim.pack(base))
    X, Y, _ = sim.trajectory(other.initial_state(), p, scen)
    ref = simulate(other, scen, engine="casadi", integrator="cvodes")
    np.testing.assert_allclose(Y[0], ref.outputs[0], rtol=0, atol=1e-12)
    for changed in (sc.afosmc(switching="tanh"),
                    sc.afosmc(oustaloup=sc.CONTROLLER_OUSTALOUP.replace(N=3))):
        assert structure_of(closed_loop(changed)) != structure_of(base)
        with pytest.raises(ValueError, match="compiled structure"):
            sim.compiled.pack(closed_loop(changed))


def test_parameters_change_without_recompiling():
    """A python-control parameter override is a new parameter vector of the same function,
    and the result is the loop built with that value."""
    loop = closed_loop(sc.stwsmc())
    scen = scenarios.step(duration=2.0)
    a = simulate(loop, scen, engine="casadi", params={"lambda1": 10.0})
    b = simulate(closed_loop(sc.stwsmc(lambda1=10.0)), scen, engine="casadi")
    assert a.numerics["compile_time"] == 0.0 or b.numerics["compile_time"] == 0.0
    np.testing.assert_array_equal(a.outputs, b.outputs)
    fast = simulate(loop, scen, engine="casadi",
                    params={"vehicle": sc.VehicleParams(V=80.0)})
    assert not np.array_equal(fast.outputs[0], a.outputs[0])
    assert fast.vehicle_params.V == 80.0


# ----------------------------------------------------------------------------- agreement
AGREEMENT = [scenarios.step(), scenarios.mass_change(0), scenarios.mass_change(7),
             scenarios.disturbance(200.0), scenarios.disturbance(-800.0)]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", AGREEMENT,
                         ids=lambda s: f"{s.name}-{s.seed}-{s.dist_force:g}")
@pytest.mark.parametrize("kind", ["afosmc", "stwsmc"])
def test_engines_agree(loops, kind, scenario):
    """Issue 5, item 2: IAE and ISE within 1 %, final depth within 1 mm."""
    loop = loops[kind]
    a = simulate(loop, scenario)
    b = simulate(loop, scenario, engine="casadi")
    assert b.output_labels == a.output_labels
    np.testing.assert_array_equal(b.time, a.time)
    ma, mb = compute_metrics(a), compute_metrics(b)
    assert mb["iae"] == pytest.approx(ma["iae"], rel=0.01)
    assert mb["ise"] == pytest.approx(ma["ise"], rel=0.01)
    assert abs(signals(b)["z"][-1] - signals(a)["z"][-1]) < 1e-3
    # In practice the agreement is far tighter than the issue asks.
    assert mb["iae"] == pytest.approx(ma["iae"], rel=1e-4)
    assert b.numerics["engine"] == "casadi"
    assert set(a.numerics) <= set(b.numerics)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", [scenarios.step(), scenarios.disturbance(-800.0)],
                         ids=["step", "disturbance"])
def test_engines_agree_state_feedback(loops, scenario):
    a = simulate(loops["state-feedback"], scenario)
    b = simulate(loops["state-feedback"], scenario, engine="casadi")
    assert compute_metrics(b)["iae"] == pytest.approx(compute_metrics(a)["iae"], rel=1e-4)
    assert abs(signals(b)["z"][-1] - signals(a)["z"][-1]) < 1e-3


def test_sampled_data_loop_is_the_same_discretization():
    """Fixed-step engine = closed_loop's discretization (RK4 plant, ZOH filters, Euler)."""
    loop = closed_loop(sc.afosmc(sample_time=1e-3))
    scen = scenarios.step(duration=1.0)
    a = simulate(loop, scen)
    b = simulate(loop, scen, engine="casadi")
    np.testing.assert_array_equal(b.time, a.time)
    for name in ("z", "theta", "delta_e", "delta_c_cmd", "s1", "alpha1"):
        np.testing.assert_allclose(signals(b)[name], signals(a)[name], rtol=1e-9, atol=1e-11,
                                   err_msg=name)
    assert b.numerics["solver"].startswith("fixed-step RK4")


def test_ideal_sign_is_simulated_sample_and_hold():
    """Continuous loop with sign(): held every `hold` s, identical to the digital loop."""
    scen = scenarios.step(duration=1.0)
    held = simulate(closed_loop(sc.stwsmc(switching="sign")), scen, engine="casadi", hold=1e-3)
    digital = simulate(closed_loop(sc.stwsmc(switching="sign", sample_time=1e-3)), scen,
                       engine="casadi")
    np.testing.assert_array_equal(signals(held)["z"], signals(digital)["z"])
    assert held.numerics["hold"] == 1e-3
    assert "sample-and-hold" in held.numerics["integration"]


# ----------------------------------------------------------------------------- errors
def test_divergence_is_raised_not_returned():
    bounds = DivergenceBounds(w=1.0)  # the raw step drives w to ~1.9 m/s
    loop = closed_loop(sc.afosmc(), bounds=bounds)
    scen = scenarios.step(duration=2.0)
    with pytest.raises(SimulationDiverged) as pc:
        simulate(loop, scen)
    with pytest.raises(SimulationDiverged) as cas:
        simulate(loop, scen, engine="casadi")
    with pytest.raises(SimulationDiverged) as comp:  # LSODA on the compiled system
        simulate(loop, scen, engine="python-control-compiled")
    assert abs(cas.value.time - pc.value.time) <= 2 * scen.output_dt
    assert abs(comp.value.time - pc.value.time) <= 2 * scen.output_dt
    assert "|w|" in comp.value.reason
    assert "|w|" in cas.value.reason
    partial = cas.value.response
    assert partial.time[-1] == cas.value.time
    assert abs(signals(partial)["w"][-1]) > 1.0 >= abs(signals(partial)["w"][-2])


def test_bad_inputs():
    loop = closed_loop(sc.stwsmc())
    scen = scenarios.step(duration=1.0)
    with pytest.raises(TypeError, match="unknown keyword"):
        simulate(loop, scen, engine="casadi", reltol=1e-3)
    with pytest.raises(ValueError, match="integrator = 'RK45' is unknown for engine 'casadi'"):
        simulate(loop, scen, engine="casadi", integrator="RK45")
    with pytest.raises(ValueError, match="mass"):
        simulate(loop, scen.replace(mass_schedule=((0.0, -1e3),)), engine="casadi")
    with pytest.raises(ValueError, match="initial_state"):
        simulate(loop, scen, engine="casadi", initial_state=np.zeros(3))


def test_response_is_a_time_response(loops):
    scen = scenarios.mass_change(0, duration=6.0)
    resp = simulate(loops["stwsmc"], scen, engine="casadi")
    assert resp.state_labels == list(loops["stwsmc"].state_labels)
    sig = signals(resp)
    env = scen.environment_signals(resp.time)
    for name, values in zip(ENVIRONMENT_SIGNALS, env, strict=True):
        np.testing.assert_array_equal(sig[name], np.broadcast_to(values, resp.time.shape))
    assert resp.scenario is scen
    assert resp.numerics["breakpoints"] == list(scen.breakpoints)
    m = compute_metrics(resp)
    assert np.isfinite(m["iae"]) and m["max_deflection"] <= 0.35 + 1e-12
