"""Closed loops through python-control: the experiments hold, and the numerics are right."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import supercav_ctrl as sc
from supercav_ctrl import SimulationDiverged, closed_loop, scenarios, simulate
from supercav_ctrl.runs.metrics import compute_metrics, signals

M = sc.VehicleParams().mass
CASES = [scenarios.step()] + [scenarios.mass_change(s) for s in (0, 7, 42)] + \
    [scenarios.disturbance(f) for f in (200.0, 400.0, -800.0)]


@pytest.fixture(scope="module")
def loops():
    return {"afosmc": closed_loop(sc.afosmc()), "stwsmc": closed_loop(sc.stwsmc())}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", CASES, ids=lambda s: f"{s.name}-{s.seed}-{s.dist_force:g}")
@pytest.mark.parametrize("name", ["afosmc", "stwsmc"])
def test_default_controllers_reach_and_hold_3m(loops, name, scenario):
    """On the engine, which tests/test_engine.py holds to python-control on these scenarios
    (IAE within 1e-4): the same physics in a hundredth of the time."""
    resp = simulate(loops[name], scenario, engine="casadi")
    sig = signals(resp)
    last = sig["time"] >= 8.0
    assert abs(sig["z"][-1] - 3.0) < 0.03  # within 1 % at the end
    assert np.max(np.abs(sig["z"][last] - 3.0)) < 0.15  # held within 5 % over the last 2 s
    assert np.max(np.abs(sig["delta_e"])) <= 0.35 + 1e-12  # actuator limits on
    assert np.max(np.abs(sig["delta_c"])) <= 0.35 + 1e-12
    assert loops[name].plant.planing
    if scenario.name == "step":  # the level dive makes the tail plane
        assert np.max(np.abs(sig["planing_force"])) > 100.0


def _reaching_error(derivative):
    """Sliding variables of the simulated loop against an independent integration."""
    ctrl = sc.afosmc(gamma1=0.0, gamma2=0.0, delta_max=None, derivative=derivative)
    loop = closed_loop(ctrl, sc.supercav_plant(planing=False))
    scen = scenarios.step(depth=0.0, duration=1.0)
    x0 = loop.initial_state()
    x0[loop.plant_states] = [0.0, 0.5, 0.0, 0.3]  # s(0) = (0.5, 0.3), e(0) = 0
    resp = simulate(loop, scen, initial_state=x0, rtol=1e-10, atol=1e-12)
    sig = signals(resp)
    st = ctrl.settings
    F = st.oustaloup.filter(-st.beta)  # D^-beta, the same block the controller uses
    A, B, C, D = F.A, F.B[:, 0], F.C[0], F.D[0, 0]
    errors = []
    for s_sim, eta, k, phi in ((sig["s1"], st.eta1, st.k1, st.phi1),
                               (sig["s2"], st.eta2, st.k2, st.phi2)):
        def rhs(t, y, eta=eta, k=k, phi=phi):
            s, xf = y[0], y[1:]
            return np.concatenate([[-eta * (C @ xf + D * s) - k * np.clip(s / phi, -1, 1)],
                                   A @ xf + B * s])
        sol = solve_ivp(rhs, (0, 1.0), np.r_[s_sim[0], np.zeros(A.shape[0])], method="Radau",
                        rtol=1e-11, atol=1e-13, t_eval=sig["time"])
        errors.append(np.max(np.abs(sol.y[0] - s_sim)) / np.max(np.abs(s_sim)))
    return errors


def test_sliding_variables_obey_the_reaching_law_exactly():
    """Consistent derivative: s' = -eta D^-beta s - k sat(s/phi) to solver accuracy.

    Evidence that the equivalent control, the filters and the wiring are right.
    """
    assert max(_reaching_error("consistent")) < 1e-6


def test_sliding_variables_with_separate_oustaloup_filters():
    """The paper's D^(1-beta) filter is not exactly d/dt of the D^-beta filter: ~1 % of peak."""
    err = _reaching_error("oustaloup")
    assert max(err) < 0.02
    assert max(err) > 1e-4  # the mismatch is real, not a wiring accident


@pytest.mark.slow
def test_second_method_agrees_on_iae():
    loop = closed_loop(sc.afosmc())
    base = compute_metrics(simulate(loop, scenarios.step()))
    tight = compute_metrics(simulate(loop, scenarios.step(), integrator="LSODA", rtol=1e-9,
                                     atol=1e-11))
    digital = compute_metrics(simulate(closed_loop(sc.afosmc(sample_time=1e-3)),
                                       scenarios.step()))
    assert tight["iae"] == pytest.approx(base["iae"], rel=0.01)
    assert digital["iae"] == pytest.approx(base["iae"], rel=0.01)
    assert tight["ise"] == pytest.approx(base["ise"], rel=0.01)


@pytest.mark.slow
def test_adaptation_reduces_the_steady_state_error_under_a_payload_change():
    scen = scenarios.step(shape="septic", time=1.0, pitch="flight-path").replace(
        mass_schedule=((0.0, 0.25 * M),))
    runs = {}
    for label, gam in (("off", (0.0, 0.0)), ("paper", (0.01, 0.005))):
        resp = simulate(closed_loop(sc.afosmc(gamma1=gam[0], gamma2=gam[1])), scen)
        runs[label] = (compute_metrics(resp), signals(resp))
    assert runs["paper"][0]["steady_state_error"] < 0.6 * runs["off"][0]["steady_state_error"]
    alpha1 = runs["paper"][1]["alpha1"]
    assert 1.05 < alpha1[-1] < 1.25 + 1e-9  # moves toward the true ratio M'/M = 1.25
    assert np.all(runs["off"][1]["alpha1"] == 1.0)


def test_the_adaptation_satisfies_its_lyapunov_function():
    """Along the code's adaptation law (regressor alpha (u_w - psi)), the function

        V = sum_i s_i^2/2 + (alpha_i/a* - 1 - ln(alpha_i/a*)) / gamma_i

    has dV/dt = sum_i s_i u_w,i exactly -- with eta = 0, -k s sat(s/phi) <= 0 --
    under the assumptions of docs/controllers.md (payload a common factor a* = M'/M,
    no planing or disturbance, actuators within their limits, consistent fractional
    filters, projection inactive).  The quadratic (alpha - a*)^2/(2 gamma alpha a*)
    the docstring used to state misses the cross term by 12 % of dV/dt here."""
    dm = 0.3 * M
    a_star = (M + dm) / M
    gam, k, phi = (0.5, 0.5), (100.0, 400.0), (0.2, 0.8)
    ctrl = sc.afosmc(eta1=0.0, eta2=0.0, gamma1=gam[0], gamma2=gam[1],
                     derivative="consistent", delta_max=None)
    loop = closed_loop(ctrl, sc.supercav_plant(planing=False))
    scen = scenarios.step(shape="septic", time=1.0, pitch="flight-path",
                          duration=4.0).replace(mass_schedule=((0.0, dm),))
    sig = signals(simulate(loop, scen, engine="casadi", rtol=1e-10, atol=1e-10))
    t = sig["time"]
    V = quad = predicted = 0.0
    for i in range(2):
        s, a = sig[f"s{i + 1}"], sig[f"alpha{i + 1}"]
        V = V + 0.5 * s**2 + (a / a_star - 1.0 - np.log(a / a_star)) / gam[i]
        quad = quad + 0.5 * s**2 + (a - a_star) ** 2 / (2.0 * gam[i] * a * a_star)
        predicted = predicted - k[i] * s * np.clip(s / phi[i], -1.0, 1.0)
    assert sig["alpha1"][-1] > 1.1  # the adaptation moved toward a* = 1.3
    late = t > 0.01
    scale = np.abs(predicted[late]).max()
    assert np.abs(np.gradient(V, t) - predicted)[late].max() < 1e-3 * scale
    assert np.all(np.diff(V) <= 1e-12)  # non-increasing
    assert np.abs(np.gradient(quad, t) - predicted)[late].max() > 0.05 * scale


def test_diverging_loop_is_reported_with_its_time():
    loop = closed_loop(sc.state_feedback(gain=np.zeros((2, 4))))  # trim held: open loop
    x0 = loop.initial_state({"vehicle_q": 0.05})  # excite the unstable mode
    with pytest.raises(SimulationDiverged) as exc:
        simulate(loop, scenarios.step(duration=10.0), initial_state=x0)
    err = exc.value
    assert 0 < err.time < 10.0 and err.response is not None
    # the event locates the crossing between the last recorded sample and the next one
    assert err.response.time[-1] <= err.time < err.response.time[-1] + 1e-3
    assert "diverged at t =" in str(err)


def test_response_records_its_numerics():
    resp = simulate(closed_loop(sc.state_feedback()), scenarios.step(duration=1.0))
    n = resp.numerics
    assert n["solver"] == "BDF" and n["rtol"] == 1e-6 and n["atol"] == 1e-6
    assert n["actuator_delta_max"] == [0.35, 0.35] and n["rhs_calls"] > 0
    resp = simulate(closed_loop(sc.afosmc(sample_time=1e-3)), scenarios.step(duration=0.5))
    n = resp.numerics
    assert n["sample_time"] == 1e-3 and n["substeps"] == 10 and n["switching"] == "sat"
    assert n["boundary_layer"] == [0.2, 0.8]
    assert n["oustaloup"]["N"] == 5 and n["oustaloup"]["wb"] == 1e-3


def test_loop_signals_by_name():
    loop = closed_loop(sc.afosmc())
    for name in ("z", "w", "theta", "q", "planing_force", "delta_e", "delta_c_cmd", "s1",
                 "alpha2", "z_ref", "theta_ref_ddot", "mass_change", "dist_force"):
        assert name in loop.output_labels
    assert loop.ninputs == 0
    assert [s.name for s in loop.syslist] == ["reference", "environment", "afosmc_core",
                                              "afosmc_fractional", "actuator", "vehicle"]


@pytest.mark.parametrize("make", [sc.afosmc, sc.stwsmc, sc.state_feedback,
                                  lambda: sc.afosmc(sample_time=1e-3)],
                         ids=["afosmc", "stwsmc", "state-feedback", "afosmc-digital"])
def test_state_names_carry_one_prefix_and_are_unique(make):
    """A loop names a state {block}_{state}, the controller counting as one block, as
    python-control names the states of an interconnection -- never the controller's name
    twice (it was afosmc_afosmc_fractional_De1_sp[0] inside an enclosing interconnection)."""
    import control as ct

    ctrl = make()
    loop = closed_loop(ctrl)
    labels = loop.state_labels
    assert len(set(labels)) == len(labels) == loop.nstates
    assert labels[-4:] == ["vehicle_z", "vehicle_w", "vehicle_theta", "vehicle_q"]
    for label in labels:
        head, _, rest = label.partition("_")
        assert head in (ctrl.name, "vehicle") and not rest.startswith(f"{head}_"), label
    assert labels[:len(ctrl.state_labels)] == [f"{ctrl.name}_{s}" for s in ctrl.state_labels]
    if ctrl.name == "afosmc" and ctrl.dt == 0:
        assert ctrl.state_labels[:3] == ["dalpha1", "dalpha2", "De1_sp[0]"]
        assert "afosmc_De1_sp[0]" in labels and "afosmc_dalpha1" in labels
        # the controller inside someone else's interconnection: one prefix, as in the loop
        outer = ct.interconnect([ctrl, sc.supercav_plant()], inputs=list(ctrl.input_labels[4:]),
                                outputs=["z"], name="outer", check_unused=False)
        assert "afosmc_De1_sp[0]" in outer.state_labels
        assert not any("afosmc_afosmc" in s for s in outer.state_labels)


def test_state_feedback_baseline_leaves_a_payload_error():
    resp = simulate(closed_loop(sc.state_feedback()), scenarios.mass_change(0))
    m = compute_metrics(resp)
    assert abs(signals(resp)["z"][-1] - 3.0) < 0.5
    assert m["steady_state_error"] > 0.3  # no integral action: the heavier vehicle sinks


def test_a_controller_named_like_the_sensor_block_is_refused():
    """"sensor" is the loop's noise block: a controller of that name would be renamed
    sensor_1 by python-control, silently."""
    from supercav_ctrl.model.errors import InputError

    ctrl = sc.state_feedback()
    ctrl.name = "sensor"
    with pytest.raises(InputError, match="rename the controller: 'sensor'"):
        closed_loop(ctrl, hardware=sc.Hardware(noise={"z": 0.01}))
