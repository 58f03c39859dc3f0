"""Runs the integrator used to lose where the physics holds: payloads and disturbances
inside the actuators' authority, for every controller, on the compiled engine."""

import warnings

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.runs.metrics import compute_metrics

PAYLOADS = list(np.arange(-10.0, 13.0, 1.0))  # kg, every 1 kg
FORCES = list(np.arange(-1000.0, 561.0, 40.0))  # N, inside -1008 ... +562 N of authority


@pytest.mark.parametrize("controller", ["afosmc", "stwsmc", "state-feedback"])
def test_no_run_is_lost_over_payloads_and_disturbances(controller):
    payload = sc.sweep(controller, scenarios.step(), {"mass_change": PAYLOADS}, progress=False)
    force = sc.sweep(controller, "disturbance", {"disturbance": FORCES}, progress=False)
    lost = [(r["mass_change"], r["error"]) for r in payload if r["status"] != "ok"]
    lost += [(r["disturbance"], r["error"]) for r in force if r["status"] != "ok"]
    assert not lost, lost


def test_back_calculation_still_prevents_the_windup():
    """Without anti-windup the saturated dive winds nu up: 58.5 % overshoot; with it 0."""
    step = scenarios.step()
    for aw, low, high in (("back-calculation", 0.0, 0.1), ("conditional", 0.0, 0.1),
                          ("off", 50.0, 70.0)):
        m = sc.run(sc.stwsmc(anti_windup=aw), step, engine="casadi").metrics
        assert low <= m["overshoot"] <= high, (aw, m["overshoot"])
    # the continuous scheme keeps the conditional scheme's numbers to 4 digits
    a = sc.run(sc.stwsmc(), step, engine="casadi").metrics
    b = sc.run(sc.stwsmc(anti_windup="conditional"), step, engine="casadi").metrics
    assert a["iae"] == pytest.approx(b["iae"], rel=2e-4)
    with pytest.raises(ValueError, match="anti_windup = 'maybe' is unknown"):
        sc.stwsmc(anti_windup="maybe")
    with pytest.raises(ValueError, match="kaw = -1.0"):
        sc.stwsmc(kaw=-1.0)


def test_continuous_and_digital_loops_agree_where_both_run():
    """The continuous loop against the 1-ms sampled-data loop: IAE within 1 %."""
    for scen in (scenarios.step().replace(mass_schedule=((0.0, 3.0),)),
                 scenarios.disturbance(-1000.0), scenarios.disturbance(560.0)):
        cont = sc.run(sc.stwsmc(), scen, engine="casadi")
        digital = sc.run(sc.stwsmc(sample_time=1e-3), scen, engine="casadi")
        assert cont.status == digital.status == "ok"
        assert cont.metrics["iae"] == pytest.approx(digital.metrics["iae"], rel=0.01)


def test_a_solver_failure_says_why_and_the_fallback_is_recorded(capfd):
    """The discontinuous (conditional) anti-windup stalls cvodes at t = 1.55 s with +3 kg:
    the failure says the state was inside the domain; the opt-in fallback runs the
    sampled-data loop and says so; casadi's dump of the failed call stays off stderr."""
    scen = scenarios.step().replace(mass_schedule=((0.0, 3.0),))
    loop = sc.closed_loop(sc.stwsmc(anti_windup="conditional"))
    with pytest.raises(sc.SimulationFailed, match="inside the model's domain") as exc:
        sc.simulate(loop, scen, engine="casadi")
    assert 1.5 < exc.value.time < 1.6 and "non-smooth" in str(exc.value)
    assert capfd.readouterr().err == ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resp = sc.simulate(loop, scen, engine="casadi", fallback=1e-3)
    assert any("sampled-data loop" in str(w.message) for w in caught)
    fb = resp.numerics["fallback"]
    assert fb["sample_time"] == 1e-3 and 1.5 < fb["failed_at"] < 1.6
    assert resp.numerics["hold"] == 1e-3 and resp.time[-1] == pytest.approx(10.0)
    assert compute_metrics(resp)["iae"] == pytest.approx(2.3935, abs=5e-4)
    run = sc.run(sc.stwsmc(anti_windup="conditional"), scen, engine="casadi")
    assert run.status == "failed" and "inside the model's domain" in run.message


def test_a_run_that_leaves_the_domain_is_diverged_not_failed():
    """Beyond the actuators' authority the vehicle is lost: that is a divergence, with the
    physical reason, whichever way the solver ends."""
    lost = sc.run("stwsmc", scenarios.disturbance(4000.0), engine="casadi")
    assert lost.status == "diverged" and "diverged at t =" in lost.message


@pytest.mark.slow
def test_python_control_runs_them_too():
    scen = scenarios.step().replace(mass_schedule=((0.0, 3.0),))
    pc = sc.run("stwsmc", scen)
    cas = sc.run("stwsmc", scen, engine="casadi")
    assert pc.status == "ok"
    assert cas.metrics["iae"] == pytest.approx(pc.metrics["iae"], rel=1e-4)
    # The conditional anti-windup switches its integrator off and on (a non-smooth right-hand
    # side): scipy's BDF either gives up inside the model's domain, saying so, or -- scipy
    # 1.17 does -- steps across; then its answer is checked against the sampled-data loop at
    # 1e-4 s (an independent method: a solver that reports success is not evidence).
    loop = sc.closed_loop(sc.stwsmc(anti_windup="conditional"))
    try:
        iae = compute_metrics(sc.simulate(loop, scen))["iae"]
    except sc.SimulationFailed as exc:
        assert "inside the model's domain" in str(exc)
    else:
        held = sc.simulate(loop, scen, engine="casadi", integrator="hold", hold=1e-4)
        assert iae == pytest.approx(compute_metrics(held)["iae"], rel=1e-3)
