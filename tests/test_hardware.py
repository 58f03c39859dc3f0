"""The hardware between the controller and the vehicle: servos against their formula, the
rate limit, the Padé and sampled delays, the engines' agreement, the command line."""

import csv
import math

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl.cli.main import main
from supercav_ctrl.engine import compile_system
from supercav_ctrl.loop.hardware import Hardware, actuator_block, delay_block, noise_block
from supercav_ctrl.model.discretize import discretize
from supercav_ctrl.model.errors import InputError

DESIGNED = sc.scenarios.step(shape="septic", time=1.0, pitch="flight-path", duration=2.0)
LIMITS = sc.ActuatorLimits(0.35, 0.35)


@pytest.mark.parametrize("field, value, text", [
    ("bandwidth", 0.0, "(0, 1000] Hz"), ("bandwidth", 2000.0, "(0, 1000] Hz"),
    ("damping", 0.0, "[0.05, 5] -"), ("rate", -1.0, "(0, 1000] rad/s"),
    ("delay", math.nan, "[0, 0.5] s"), ("pade_order", 2.5, "an integer"),
    ("gain", 0.0, "(0, 100] -")])
def test_hardware_is_validated_naming_field_value_and_range(field, value, text):
    changes = {field: value, **({"bandwidth": 20.0} if field == "rate" else {})}
    with pytest.raises(InputError, match=f"Hardware.{field} = .* must be") as exc:
        Hardware(**changes)
    assert text in str(exc.value)
    with pytest.raises(InputError, match="needs a servo"):
        Hardware(rate=5.0)
    assert Hardware().ideal and not Hardware(gain=1.1).ideal
    assert Hardware(bandwidth=20.0).replace(rate=5.0).omega == pytest.approx(40 * math.pi)


def test_ideal_hardware_builds_the_loop_of_earlier_versions():
    ctrl = sc.state_feedback()
    plain, ideal = sc.closed_loop(ctrl), sc.closed_loop(ctrl, hardware=Hardware())
    assert ideal.state_labels == plain.state_labels
    from supercav_ctrl.engine.compiler import structure_of

    assert structure_of(ideal) == structure_of(plain)
    a, b = (sc.simulate(loop, DESIGNED, engine="casadi") for loop in (plain, ideal))
    assert np.array_equal(a.outputs, b.outputs)


def _servo_step(hw, step, T=0.2):
    act = actuator_block(hw, LIMITS)
    t = np.linspace(0.0, T, 2001)
    u = np.vstack([np.full(t.size, step), np.zeros(t.size)])
    r = ct.input_output_response(act, t, u, solve_ivp_method="LSODA",
                                 solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    return t, r


def test_servo_step_response_is_the_second_order_formula():
    hw = Hardware(bandwidth=20.0, damping=0.7)
    t, r = _servo_step(hw, 0.01)  # within the rate limit: linear
    w, z = hw.omega, hw.damping
    wd = w * math.sqrt(1 - z * z)
    exact = 0.01 * (1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z)
                                              * np.sin(wd * t)))
    assert np.max(np.abs(r.outputs[0] - exact)) < 1e-9
    assert np.max(np.abs(r.outputs[1])) == 0.0


def test_the_rate_limit_holds_exactly_and_the_command_is_clipped():
    hw = Hardware(bandwidth=20.0, rate=5.0)
    _t, r = _servo_step(hw, 1.0)  # clipped at 0.35 rad, rate-limited
    rate = r.states[1]
    assert np.max(rate) <= 5.0 + 1e-9 and np.max(rate) > 4.99
    assert r.outputs[0, -1] == pytest.approx(0.35, abs=1e-6)


def test_pade_delay_phase_is_minus_omega_tau():
    tau = 0.004
    for n, tol in ((5, 0.0014), (7, 1e-6)):
        block = delay_block(Hardware(delay=tau, pade_order=n))
        w = np.linspace(1.0, math.pi / tau, 300)
        H = block.frequency_response(w).complex[0, 0]
        assert np.max(np.abs(np.abs(H) - 1)) < 1e-12
        assert np.max(np.abs(np.degrees(np.unwrap(np.angle(H)) + w * tau))) < tol
    # the same pattern of nonzeros for every delay: no recompilation
    patterns = {tuple((M != 0).tobytes() for M in (b.A, b.B, b.C, b.D)) for b in
                (delay_block(Hardware(delay=d)) for d in (0.001, 0.01, 0.1))}
    assert len(patterns) == 1


def test_sampled_delay_is_an_exact_shift_register():
    block = delay_block(Hardware(delay=0.003), dt=0.001)
    t = np.arange(10) * 0.001
    u = np.zeros((2, 10))
    u[0, 2] = 1.0
    y = ct.input_output_response(block, t, u).outputs
    assert np.flatnonzero(y[0]).tolist() == [5] and not y[1].any()
    with pytest.raises(InputError, match="whole number of samples"):
        delay_block(Hardware(delay=0.0015), dt=0.001)


def test_engines_agree_with_servos_and_delay():
    hw = Hardware(bandwidth=80.0, rate=5.0, delay=0.001)
    loop = sc.closed_loop(sc.state_feedback(), hardware=hw)
    assert loop.state_labels[:2] == ["delay_delta_e[0]", "delay_delta_e[1]"]
    assert "actuator_delta_e_rate" in loop.state_labels and loop.controller_states.stop == 0
    scen = DESIGNED.replace(duration=1.5)
    a = sc.run(loop, scen, engine="casadi")
    b = sc.run(loop, scen, engine="python-control")
    assert a.status == b.status == "ok"
    assert a.metrics["iae"] == pytest.approx(b.metrics["iae"], rel=1e-4)
    fin = a.signals["delta_e"]
    assert np.max(np.abs(np.diff(fin) / np.diff(a.signals["time"]))) <= 5.0 + 1e-6
    # a digital controller behind the same servo: its shift register, the servo by RK4
    digital = sc.closed_loop(discretize(sc.state_feedback(), 0.001), hardware=hw)
    c = sc.run(digital, scen, engine="casadi")
    d = sc.run(digital, scen, engine="python-control")
    assert c.status == d.status == "ok"
    assert c.metrics["iae"] == pytest.approx(d.metrics["iae"], rel=1e-9)
    # the servo's frequency is a run-time parameter: one compiled loop for both
    cs = compile_system(loop)
    assert cs.pack(loop, {"actuator_bandwidth": 80.0}).size == cs.np


def test_a_sweep_varies_the_hardware(tmp_path):
    table = sc.sweep("state-feedback", DESIGNED, {"actuator.bandwidth": [30.0, 80.0]},
                     settings={"hardware": Hardware(bandwidth=50.0)}, progress=False)
    assert [r["status"] for r in table.rows] == ["diverged", "ok"]


def test_cli_rate_limit_the_fin_never_moves_faster_than_its_rate(tmp_path):
    out = tmp_path / "s"
    rc = main(["simulate", "--controller", "state-feedback", "--actuator-bandwidth", "20",
               "--actuator-rate", "5", "--reference-shape", "septic", "--pitch", "flight-path",
               "--duration", "1", "--engine", "casadi", "--quiet", "--out", str(out)])
    assert rc == 1  # lost: a 20 Hz servo lags more than the loop's 5.6 ms delay margin
    rows = list(csv.DictReader(open(out / "response.csv")))
    t, fin, cmd = (np.array([float(r[k]) for r in rows]) for k in ("time", "delta_e",
                                                                    "delta_e_cmd"))
    assert np.max(np.abs(np.diff(fin) / np.diff(t))) <= 5.0 + 1e-6
    assert np.max(np.abs(np.diff(cmd) / np.diff(t))) > 50.0  # the command moves faster
    assert np.max(np.abs(fin - cmd)) > 0.05  # and the fin lags it


def test_the_noise_generator_is_the_minimal_standard_and_white():
    """Park and Miller's generator from state 1 reaches 399,268,537 after 10,000 steps (the
    check value of C++'s ``std::minstd_rand``); its Box-Muller numbers have mean 0,
    standard deviation 1 and no correlation from one sample to the next."""
    from supercav_ctrl.model.ops import SCALAR

    hw = Hardware(noise={"z": 1.0, "theta": 1.0}, seed=11)
    blk = noise_block(hw, 1e-3)
    p = {"sd": (1.0, 1.0), "first": (1.0, 1.0)}
    x = [0.0, 0.0]
    for _ in range(5000):  # two steps of the generator per sample
        x, _out = blk.law(0.0, x, [0.0, 0.0], p, SCALAR)
    assert math.fmod(x[0] + 1.0, 2147483647.0) == 399268537.0
    p = blk.numeric(blk.params)
    x, draws = [0.0, 0.0], []
    for _ in range(20000):
        x, out = blk.law(0.0, x, [0.0, 0.0], p, SCALAR)
        draws.append(out)
    n = np.array(draws)
    assert np.all(np.abs(n.mean(axis=0)) < 4 / math.sqrt(len(n)))
    assert np.allclose(n.std(axis=0), 1.0, atol=0.025)
    assert abs(np.corrcoef(n[:-1, 0], n[1:, 0])[0, 1]) < 0.03
    assert abs(np.corrcoef(n[:, 0], n[:, 1])[0, 1]) < 0.03  # one stream per signal


def test_sensor_noise_is_the_same_on_every_engine_and_changes_with_the_seed():
    hw = Hardware(noise={"z": 0.01, "theta": 0.002}, seed=7)
    loop = sc.closed_loop(discretize(sc.state_feedback(), 0.001), hardware=hw)
    scen = DESIGNED.replace(duration=0.3)
    a = sc.simulate(loop, scen, engine="casadi")
    b = sc.simulate(loop, scen)
    assert a.numerics["hardware"]["noise"] == {"theta": 0.002, "z": 0.01}
    for sig in ("z_measured", "theta_measured", "delta_e"):
        ya, yb = (r.outputs[r.output_labels.index(sig)] for r in (a, b))
        assert np.max(np.abs(ya - yb)) < 1e-12
    noise = a.outputs[a.output_labels.index("z_measured")] - a.outputs[a.output_labels.index("z")]
    assert 0.007 < noise.std() < 0.013 and np.all(noise != 0)
    other = sc.simulate(loop, scen, engine="casadi", params={"noise_seed": 8})
    moved = other.outputs[other.output_labels.index("z_measured")] - other.outputs[0]
    assert not np.allclose(moved, noise)
    with pytest.raises(InputError, match="needs a sampled controller"):
        sc.closed_loop(sc.state_feedback(), hardware=hw)
    with pytest.raises(InputError, match="no sensed signal 'x'"):
        Hardware(noise={"x": 0.1})
    with pytest.raises(InputError, match=r"noise\['z'\] = -1 is invalid"):
        Hardware(noise={"z": -1})
