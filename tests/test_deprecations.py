"""0.2's names keep working for one release, each with a DeprecationWarning naming the new one,
and give what the new name gives."""

import re

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.runs.metrics import compute_metrics

SHORT = scenarios.step(duration=0.3)


def _old(new, fn, *args, **kwargs):
    with pytest.warns(DeprecationWarning, match=re.escape(f"0.4; use {new}")):
        return fn(*args, **kwargs)


def test_a_vehicle_is_vehicle_not_params():
    vp = sc.VehicleParams(V=80.0)
    assert _old("vehicle=", sc.supercav_plant, params=vp).vehicle_params == vp
    assert _old("vehicle=", sc.afosmc, params=vp).nominal.vehicle == vp
    assert _old("vehicle=", sc.trim, params=vp).inputs == pytest.approx(sc.trim(vp).inputs)
    resp = sc.simulate(sc.closed_loop(sc.state_feedback()), SHORT, engine="casadi")
    np.testing.assert_equal(_old("vehicle=", compute_metrics, resp, params=sc.VehicleParams()),
                            compute_metrics(resp))
    with pytest.raises(TypeError, match="both params= .* and vehicle="):
        sc.trim(params=vp, vehicle=vp)


def test_a_deflection_limit_is_delta_max():
    ctrl = _old("delta_max=", sc.afosmc, limits=0.5)
    assert ctrl.settings.delta_max == sc.ActuatorLimits(0.5, 0.5)
    assert _old("delta_max=", sc.AFOSMCSettings, limits=0.4).delta_max.delta_e_max == 0.4
    loop = _old("delta_max=", sc.closed_loop, sc.state_feedback(), limits=0.2)
    assert _old("ClosedLoop.delta_max", getattr, loop, "limits") == loop.delta_max
    assert loop.params["actuator_delta_e_max"] == 0.2
    assert "allocation_delta_e_max" in sc.afosmc().params


def test_method_is_integrator_of_simulate():
    loop = sc.closed_loop(sc.state_feedback())
    a = _old("integrator=", sc.simulate, loop, SHORT, engine="casadi", method="BDF")
    b = sc.simulate(loop, SHORT, engine="casadi", integrator="cvodes")
    assert a.numerics["integrator"] == "cvodes"
    np.testing.assert_array_equal(a.outputs, b.outputs)
    # run() hands it to simulate too (it was taken for a controller setting)
    r = _old("integrator=", sc.run, "state-feedback", SHORT, engine="casadi", method="BDF")
    assert r.status == "ok" and r.numerics["integrator"] == "cvodes"


def test_run_loop_is_run_of_a_loop_and_settings_are_settings():
    loop = sc.closed_loop(sc.state_feedback())
    a = _old("run(loop, ...)", sc.runs.simulation.run_loop, loop, SHORT, engine="casadi")
    np.testing.assert_equal(a.metrics, sc.run(loop, SHORT, engine="casadi").metrics)
    b = _old("run(..., settings={...})", sc.run, "afosmc", SHORT, engine="casadi", lambda1=20.0)
    c = sc.run("afosmc", SHORT, engine="casadi", settings={"lambda1": 20.0})
    np.testing.assert_equal(b.metrics, c.metrics)


def test_a_factory_taking_params_still_gets_the_design_vehicle():
    seen = []

    def factory(params=None):
        seen.append(params)
        return sc.state_feedback(params)

    table = _old("vehicle=", sc.sweep, factory, SHORT, {"nominal.V": [75.0]}, progress=False)
    assert table.rows[0]["status"] == "ok" and seen[-1].V == 75.0
