"""References, scenarios and performance criteria against hand-computed values."""

import math

import casadi as ca
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import metrics, scenarios
from supercav_ctrl.loop.reference import ReferenceSpec, reference_signals
from supercav_ctrl.model.ops import SCALAR, casadi_ops

V = 75.0


@pytest.mark.parametrize("shape", ["septic", "min-jerk"])
def test_shaped_reference_derivatives_and_ends(shape):
    spec = ReferenceSpec(shape=shape, time=1.2, pitch="flight-path")
    t = np.linspace(0.0, 2.0, 200001)
    z_cmd, z, zd, zdd, th, thd, thdd = (np.asarray(v) for v in reference_signals(t, spec, V))
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(z, h)[1:-1], zd[1:-1], atol=1e-6)
    # (the min-jerk jerk jumps at the ends: a central difference there errs by ~h jerk/4)
    np.testing.assert_allclose(np.gradient(zd, h)[1:-1], zdd[1:-1], atol=1e-3)
    assert z[0] == 0 and z[-1] == pytest.approx(3.0) and np.all(z_cmd == 3.0)
    np.testing.assert_allclose(th, -zd / V)
    assert zd.max() == pytest.approx((1.875 if shape == "min-jerk" else 2.1875) * 3 / 1.2,
                                     rel=1e-6)
    assert abs(thdd[-1]) == 0 and abs(zd[-1]) < 1e-12


def test_raw_step_and_level_pitch_are_the_defaults():
    spec = ReferenceSpec()
    assert (spec.shape, spec.pitch, spec.depth) == ("step", "level", 3.0)
    vals = reference_signals(0.5, spec, V, SCALAR)
    assert vals == (3.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_reference_casadi_agrees():
    spec = ReferenceSpec(shape="septic", time=0.8, pitch="flight-path")
    t = ca.SX.sym("t")
    f = ca.Function("ref", [t], [ca.vertcat(*reference_signals(t, spec, V, casadi_ops()))])
    for tv in np.linspace(-0.1, 1.5, 37):
        np.testing.assert_allclose(np.array(f(tv)).ravel(),
                                   reference_signals(float(tv), spec, V, SCALAR), atol=1e-12)


def test_mass_change_scenario_is_seeded_and_has_the_large_changes():
    a, b, c = scenarios.mass_change(3), scenarios.mass_change(3), scenarios.mass_change(4)
    assert a.mass_schedule == b.mass_schedule != c.mass_schedule
    sched = dict(a.mass_schedule)
    M = sc.VehicleParams().mass
    before = [v for t, v in a.mass_schedule if t < 5.0]
    between = [v for t, v in a.mass_schedule if 5.0 <= t < 7.0]
    after = [v for t, v in a.mass_schedule if t >= 7.0]
    assert max(abs(v) for v in before) <= 0.05 * M  # small changes around the nominal mass
    # the large changes hold from 5 s and from 7 s, of opposite signs, 15-30 % of M
    assert all(0.15 * M <= abs(v) <= 0.30 * M for v in between + after)
    assert np.sign(between[0]) == -np.sign(after[0])
    assert len({np.sign(v) for v in between}) == 1 and len({np.sign(v) for v in after}) == 1
    dm, f, m = a.environment_signals(5.2, SCALAR)
    assert dm == pytest.approx(sched[5.0]) and f == 0 and m == 0
    assert a.environment_signals(0.2, SCALAR)[0] == 0.0


def test_disturbance_scenario_signals():
    s = scenarios.disturbance(350.0, moment=-20.0, hold=2.0)
    assert s.duration == 10.0 and scenarios.disturbance(duration=5.0).duration == 5.0
    assert scenarios.make_scenario("disturbance", duration=4.0).duration == 4.0
    assert s.environment_signals(2.999, SCALAR) == (0.0, 0.0, 0.0)
    assert s.environment_signals(3.0, SCALAR) == (0.0, 350.0, -20.0)
    assert s.environment_signals(5.5, SCALAR) == (0.0, 0.0, 0.0)
    assert 3.0 in s.breakpoints and 5.0 in s.breakpoints


def test_environment_casadi_agrees():
    s = scenarios.mass_change(1).replace(dist_force=100.0, dist_start=3.0)
    t = ca.SX.sym("t")
    f = ca.Function("env", [t], [ca.vertcat(*s.environment_signals(t, casadi_ops()))])
    for tv in np.linspace(0, 10, 101):
        np.testing.assert_allclose(np.array(f(tv)).ravel(), s.environment_signals(tv, SCALAR),
                                   atol=1e-12)


@pytest.mark.parametrize("kw,match", [
    ({"duration": -1.0}, "duration"),
    ({"output_dt": 5.0}, "output_dt"),
    ({"mass_schedule": ((3.0, 1.0), (2.0, 1.0))}, "mass_schedule"),
])
def test_bad_scenarios(kw, match):
    with pytest.raises(ValueError, match=match):
        scenarios.step(**kw)


def test_bad_reference_and_scenario_names():
    with pytest.raises(ValueError, match="reference shape = 'ramp'"):
        ReferenceSpec(shape="ramp")
    with pytest.raises(ValueError, match="reference time"):
        ReferenceSpec(shape="septic", time=0.0)
    with pytest.raises(ValueError, match="scenario = 'storm'"):
        scenarios.make_scenario("storm")
    with pytest.raises(ValueError, match="betas"):
        scenarios.beta_sweep([0.0, 0.5])


# ----------------------------------------------------------------------------- metrics
P = sc.VehicleParams()


def _first_order(tau=0.2, T=10.0, n=200001, depth=3.0):
    t = np.linspace(0.0, T, n)
    z = depth * (1 - np.exp(-t / tau))
    zeros = np.zeros_like(t)
    return {"time": t, "z": z, "w": zeros, "q": zeros, "z_cmd": np.full_like(t, depth),
            "z_ref": np.full_like(t, depth), "delta_e": zeros, "delta_c": zeros,
            "planing_force": zeros}


def test_metrics_of_a_first_order_response_by_hand():
    tau, T = 0.2, 10.0
    m = metrics.compute_metrics(_first_order(tau, T), scenario=scenarios.step(), vehicle=P)
    assert m["iae"] == pytest.approx(3 * tau, rel=1e-6)
    assert m["ise"] == pytest.approx(9 * tau / 2, rel=1e-6)
    assert m["itae"] == pytest.approx(3 * tau**2, rel=1e-6)
    assert m["settling_time"] == pytest.approx(tau * math.log(50), abs=1e-4)
    assert m["rise_time"] == pytest.approx(tau * math.log(9), abs=1e-4)
    assert m["overshoot"] == 0.0
    assert m["steady_state_error"] == pytest.approx(100 * math.exp(-4 / tau), rel=1e-3)
    assert m["chattering"] == 0.0 and math.isnan(m["disturbance_attenuation"])
    assert set(m) == set(metrics.METRIC_KEYS)


def test_overshoot_and_chattering_by_hand():
    d = _first_order()
    t = d["time"]
    sig, wd = 1.5, 5.0 * math.sqrt(1 - 0.3**2)  # second order, zeta = 0.3, omega_n = 5
    d["z"] = 3 * (1 - np.exp(-sig * t) * (np.cos(wd * t) + sig / wd * np.sin(wd * t)))
    d["delta_e"] = 0.01 * np.sign(np.sin(2 * np.pi * 10 * t))  # 10 Hz square wave
    m = metrics.compute_metrics(d, scenario=scenarios.step(), vehicle=P)
    assert m["overshoot"] == pytest.approx(100 * math.exp(-math.pi * sig / wd), rel=1e-6)
    # total variation 2 x 0.01 per half period, 20 half periods per second
    assert m["chattering"] == pytest.approx(0.4, rel=1e-2)


def test_disturbance_attenuation_definition():
    t = np.linspace(0, 10, 10001)
    z0 = np.full_like(t, 3.0)
    M = sc.VehicleParams().mass
    drift = 200.0 * 1.0**2 / (2 * M)
    z = z0 + np.where(t >= 3, 0.25 * drift * np.sin(np.pi * np.clip(t - 3, 0, 1) / 2), 0.0)
    att = metrics.disturbance_attenuation(t, z, z0, 200.0, 3.0, M, window=1.0)
    assert att == pytest.approx(75.0, rel=1e-9)  # percent, like overshoot
    assert math.isnan(metrics.disturbance_attenuation(t, z, z0, 0.0, 3.0, M))


def test_settling_never_reached_is_inf():
    d = _first_order(tau=5.0, T=2.0, n=2001)
    assert math.isinf(metrics.compute_metrics(d, scenario=scenarios.step(),
                                              vehicle=P)["settling_time"])


def test_metrics_of_signals_need_the_vehicle_and_use_its_immersion_speed():
    """No vehicle is assumed behind the caller's back; w_c is the model variant's."""
    d = _first_order()
    d["w"], d["q"] = np.full_like(d["time"], 1.0), np.full_like(d["time"], 2.0)
    with pytest.raises(TypeError, match="vehicle=VehicleParams"):
        metrics.compute_metrics(d, scenario=scenarios.step())
    dk = metrics.compute_metrics(d, scenario=scenarios.step(), vehicle=P)
    assert dk["peak_immersion_speed"] == pytest.approx(abs(1.0 - P.Lc * 2.0), rel=1e-12)
    printed = metrics.compute_metrics(d, scenario=scenarios.step(), vehicle=P,
                                      variant="appendix-a")
    assert printed["peak_immersion_speed"] == pytest.approx(1.0, rel=1e-12)  # w_c = w there


def test_a_scenario_given_its_schedule_as_lists_is_the_same_hashable_scenario():
    # studies key their runs by scenario (tune's cache): a list-given schedule must hash
    a = sc.Scenario(mass_schedule=[[0.0, 0.5], [2.0, -1.0]])
    b = sc.Scenario(mass_schedule=((0.0, 0.5), (2.0, -1.0)))
    assert a == b and hash(a) == hash(b) and a.mass_schedule == ((0.0, 0.5), (2.0, -1.0))
    assert a.as_dict()["mass_schedule"] == [[0.0, 0.5], [2.0, -1.0]]


def test_mass_change_with_an_infinite_interval_keeps_the_paper_steps_only():
    """interval = inf: no random changes, only the paper's two (5 s and 7 s)."""
    s = scenarios.mass_change(interval=math.inf)
    assert [t for t, _ in s.mass_schedule] == [5.0, 7.0]
    with pytest.raises(ValueError, match="interval"):
        scenarios.mass_change(interval=0.0)
