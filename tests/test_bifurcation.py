"""Bifurcation analysis: the generic tools on known answers, the vehicle loop, the command."""

import csv
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.cli.main import main
from supercav_ctrl.controllers.state_feedback import lqr_gain
from supercav_ctrl.model.ops import SCALAR, casadi_ops
from supercav_ctrl.studies.bifurcation import (
    BIFURCATION_GAIN_SETS,
    BifurcationSettings,
    _domain_stop,
    closed_loop_flow,
    parse_mass_range,
)
from supercav_ctrl.studies.bifurcation import bifurcation as run_bifurcation
from supercav_ctrl.studies.dynamics import Flow, classify_motion, simulate_flow
from supercav_ctrl.studies.invariant_sets import find_equilibrium, orbit_samples, periodic_orbit

#: Period of the Van der Pol limit cycle for mu = 1 and its amplitude (literature values).
VDP_PERIOD = 6.663286859323130
VDP_AMPLITUDE = 2.008619860


def vdp_rhs(x, p, ops):
    return x[1], p[0] * (1.0 - x[0] ** 2) * x[1] - x[0]


VDP = Flow(vdp_rhs, 2, 1, state_names=("x", "v"))
#: The same cycle in reverse time: an unstable limit cycle.
VDP_REVERSED = Flow(lambda x, p, ops: tuple(-v for v in vdp_rhs(x, p, ops)), 2, 1)


def vdp_cycle():
    traj = simulate_flow(VDP, [2.0, 0.0], 80.0, [1.0], output_dt=1e-2, rtol=1e-10, atol=1e-12)
    late = traj.t >= 40.0
    return traj.t[late], traj.x[:, late]


def test_a_flow_pickles_for_worker_processes():
    """A flow of a module-level right-hand side travels to a spawned process (pickle) and
    integrates there as here."""
    import pickle

    fresh = Flow(vdp_rhs, 2, 1)
    copy = pickle.loads(pickle.dumps(fresh))
    a = simulate_flow(copy, [2.0, 0.0], 2.0, [1.0])
    b = simulate_flow(fresh, [2.0, 0.0], 2.0, [1.0])
    np.testing.assert_array_equal(a.x, b.x)


# ----------------------------------------------------------------------------- classifier
def test_damped_oscillator_is_an_equilibrium():
    damped = Flow(lambda x, p, ops: (x[1], -2 * 0.1 * x[1] - x[0]), 2)
    traj = simulate_flow(damped, [1.0, 0.0], 200.0, output_dt=1e-2)
    late = traj.t >= 150.0  # amplitude ~ exp(-15) ~ 3e-7: below the tolerance
    m = classify_motion(traj.t[late], traj.x[0, late])
    assert m.kind == "equilibrium" and m.trend == "steady" and math.isnan(m.period)
    assert m.n_extrema == 1 and abs(m.extrema[0]) < 1e-6
    early = (traj.t >= 20.0) & (traj.t <= 60.0)  # still oscillating, but decaying
    m = classify_motion(traj.t[early], traj.x[0, early])
    assert m.kind == "equilibrium" and m.trend == "decaying"
    eq = find_equilibrium(damped, [0.3, -0.2])
    assert eq.converged and np.allclose(eq.state, 0.0)
    np.testing.assert_allclose(sorted(eq.eigenvalues.imag), [-math.sqrt(0.99), math.sqrt(0.99)])
    assert eq.max_real == pytest.approx(-0.1) and eq.stable


def test_van_der_pol_is_periodic_with_the_known_period_and_amplitude():
    t, x = vdp_cycle()
    m = classify_motion(t, x[0])
    assert m.kind == "periodic" and m.maxima_per_period == 1
    assert m.period == pytest.approx(VDP_PERIOD, rel=1e-4)
    np.testing.assert_allclose(m.extrema, [-VDP_AMPLITUDE, VDP_AMPLITUDE], rtol=1e-5)


def test_period_two_quasi_periodic_and_growing_signals():
    t = np.arange(0.0, 60.0, 1e-3)
    m = classify_motion(t, np.cos(2 * t) + 0.5 * np.cos(t))  # maxima 1.5 and 0.5 alternate
    assert m.kind == "periodic" and m.maxima_per_period == 2
    assert m.period == pytest.approx(2 * math.pi, rel=1e-4)
    np.testing.assert_allclose(m.extrema, [-1.03125, 0.5, 1.5], atol=1e-5)
    m = classify_motion(t, np.sin(t) + np.sin(math.sqrt(2.0) * t))
    assert m.kind == "other" and math.isnan(m.period) and m.n_extrema > 10
    m = classify_motion(t, np.exp(0.05 * t) * np.sin(t))
    assert m.kind == "other" and m.trend == "growing"


def test_classifier_rejects_bad_input():
    with pytest.raises(ValueError, match="same length"):
        classify_motion(np.arange(10.0), np.zeros(9))
    with pytest.raises(ValueError, match="not finite"):
        classify_motion(np.arange(10.0), np.full(10, np.nan))


# ----------------------------------------------------------------------------- shooting
def test_shooting_on_van_der_pol_gives_period_and_floquet_multipliers():
    t, x = vdp_cycle()
    m = classify_motion(t, x[0])
    orbit = periodic_orbit(VDP, x[:, int(np.argmax(x[0]))], m.period, [1.0])
    assert orbit.converged and orbit.residual < 2e-8
    assert orbit.period == pytest.approx(VDP_PERIOD, rel=1e-8)
    mu = orbit.multipliers
    assert mu[orbit.trivial_index] == pytest.approx(1.0, abs=1e-6)  # the phase direction
    # Liouville: det(monodromy) = exp(integral of div f over one period), computed here
    # independently by integrating div f = mu (1 - x^2) along the orbit.
    aug = solve_ivp(lambda t, y: [y[1], (1 - y[0] ** 2) * y[1] - y[0], 1 - y[0] ** 2],
                    (0.0, orbit.period), [*orbit.state, 0.0], rtol=1e-12, atol=1e-12)
    expected = math.exp(aug.y[2, -1])
    assert abs(orbit.nontrivial[0]) == pytest.approx(expected, rel=1e-4)
    assert 0 < orbit.max_nontrivial_modulus < 1e-3 and orbit.stable


def test_shooting_finds_an_unstable_cycle_and_says_so():
    t, x = vdp_cycle()
    # Brute force never finds it; shooting from a point near it does.
    orbit = periodic_orbit(VDP_REVERSED, x[:, 0] + [1e-4, -1e-4], 6.66, [1.0])
    assert orbit.converged and orbit.period == pytest.approx(VDP_PERIOD, rel=1e-8)
    assert orbit.max_nontrivial_modulus > 1e3 and not orbit.stable


def test_shooting_refuses_an_equilibrium():
    with pytest.raises(ValueError, match="equilibrium"):
        periodic_orbit(VDP, [0.0, 0.0], 6.0, [1.0])
    with pytest.raises(ValueError, match="period"):
        periodic_orbit(VDP, [2.0, 0.0], -1.0, [1.0])


# ----------------------------------------------------------------------------- vehicle loop
@pytest.mark.parametrize("delta_max", ["default", None])
def test_closed_loop_flow_is_the_python_control_loop(rng, delta_max):
    """The flow is the one loop compiled: its right-hand side is the interconnection's, and
    both of its back ends (casadi symbols, floats) give it."""
    flow = closed_loop_flow(delta_max=delta_max)
    import casadi as ca

    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 1)
    f = ca.Function("f", [x, p], [ca.vertcat(*flow.rhs([x[i] for i in range(4)], [p[0]],
                                                       casadi_ops()))])
    loop = flow.loop
    for _ in range(20):  # inside and beyond the planing onset, saturating and not
        xs = rng.uniform([-1, -4, -0.05, -3], [1, 4, 0.05, 3])
        dm = rng.uniform(-8, 12)
        hold = scenarios.step(depth=0.0, mass_schedule=((0.0, dm),))
        ref = loop.dynamics(0.0, xs, [], params={"scenario": hold})
        np.testing.assert_allclose(np.array(f(xs, dm)).ravel(), ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.array(flow.rhs(list(xs), [dm], SCALAR)), ref,
                                   rtol=1e-12, atol=1e-9)


def test_equilibrium_at_the_nominal_mass_is_the_trim_with_the_lqr_eigenvalues():
    flow = closed_loop_flow()
    eq = find_equilibrium(flow, [0.1, 0.1, 0.0, 0.0], [0.0])
    assert eq.converged and np.allclose(eq.state, 0.0, atol=1e-12)
    lin = sc.linearize(planing=False)
    K = lqr_gain()
    expected = np.linalg.eigvals(lin.A - lin.B[:, :2] @ K)
    np.testing.assert_allclose(np.sort_complex(eq.eigenvalues), np.sort_complex(expected),
                               rtol=1e-8)
    np.testing.assert_array_equal(flow.gain, K)


def test_scipy_path_matches_the_python_control_loop():
    """Same equations, two paths: solve_ivp on the flat RHS vs the interconnected loop."""
    mass = 27.0
    dm = mass - sc.VehicleParams().mass
    x0 = np.array([0.1, 2.2, 0.01, -0.5])  # the tail starts planing (|w_c| > 1.64 m/s)
    flow = closed_loop_flow(gain_set="soft")
    traj = simulate_flow(flow, x0, 1.5, [dm], output_dt=1e-3, rtol=1e-10, atol=1e-12)
    loop = sc.closed_loop(sc.state_feedback(settings=BIFURCATION_GAIN_SETS["soft"]))
    scen = scenarios.step(depth=0.0, duration=1.5, mass_schedule=((0.0, dm),))
    init = loop.initial_state()
    init[loop.plant_states] = x0
    resp = sc.simulate(loop, scen, initial_state=init, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(resp.outputs[1] - 0.0)) > 1.64  # planing was exercised
    np.testing.assert_allclose(resp.time, traj.t, atol=1e-12)
    np.testing.assert_allclose(traj.x, resp.states[loop.plant_states], atol=2e-6)


def test_solver_and_step_size_do_not_change_the_trajectory():
    """cvodes (the default), LSODA and a much tighter Radau agree through the planing kink."""
    flow = closed_loop_flow()
    x0 = [0.1, 2.5, 0.0, -0.5]  # w_c = 3.05 m/s: the tail starts planing
    a = simulate_flow(flow, x0, 3.0, [4.0])
    b = simulate_flow(flow, x0, 3.0, [4.0], integrator="LSODA")
    c = simulate_flow(flow, x0, 3.0, [4.0], integrator="Radau", rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(a.x - c.x)) < 1e-5 and np.max(np.abs(b.x - c.x)) < 1e-5


def test_cvodes_stops_a_diverging_run_at_the_first_sample_outside_the_bounds():
    flow = closed_loop_flow()
    bounds = BifurcationSettings().bounds
    x0 = [0.0, 6.0, 0.0, 0.0]  # beyond the edge of the basin with +-0.35 rad limits
    a = simulate_flow(flow, x0, 2.0, [0.0], stop=_domain_stop(bounds))
    b = simulate_flow(flow, x0, 2.0, [0.0], integrator="LSODA", stop=_domain_stop(bounds))
    assert not a.completed and not b.completed
    assert b.t_stop <= a.t_stop < b.t_stop + 1e-3 + 1e-9  # sample resolution
    assert bounds.violation(a.x[:, -1], 0.0) is not None
    assert bounds.violation(a.x[:, -2], 0.0) is None


def test_a_stop_is_called_on_one_state_or_on_a_chunk_of_samples():
    """The generic ``stop(t, x)``: solve_ivp's terminal event (one state) and cvodes' check of
    each chunk (the samples as columns) end the run at the same crossing."""
    def stop(t, x):
        return 1.5 - np.abs(x[0])

    a = simulate_flow(VDP, [0.1, 0.0], 20.0, [1.0], output_dt=1e-2, stop=stop)
    b = simulate_flow(VDP, [0.1, 0.0], 20.0, [1.0], output_dt=1e-2, integrator="LSODA",
                      stop=stop)
    assert not a.completed and not b.completed and 0 < b.t_stop < 20
    assert b.t_stop - 1e-6 <= a.t_stop < b.t_stop + 1e-2 + 1e-6  # sample resolution
    assert a.t[-1] == a.t_stop and abs(a.x[0, -1]) > 1.5 >= np.max(np.abs(a.x[0, :-1]))


def test_tail_slap_orbit_on_the_basin_edge_is_unstable():
    """With +-0.35 rad limits the basin's edge holds a tail-slap cycle: a saddle."""
    res = run_bifurcation([23.0, 25.0], seeds=1, duration=6.0, transient=4.0)
    first, second = res.orbits
    assert first["orbit_method"] == "edge" and second["orbit_method"] == "continuation"
    for o in res.orbits:
        assert o["orbit_found"] and o["tail_slap"] and not o["stable"]
        assert 0.04 < o["period_s"] < 0.06 and o["w_max"] > 3 and o["w_min"] < -3
        assert o["trivial_multiplier"] == pytest.approx(1.0, abs=1e-6)
        assert 5 < o["floquet_max_nontrivial"] < 12  # one unstable direction
        assert 3 < o["edge_w0"] < 4.5
    assert second["edge_w0"] > first["edge_w0"]  # the heavier vehicle tolerates more
    # Liouville through the kinks: det(monodromy) = exp(integral of trace(df/dx)).
    flow = closed_loop_flow()
    dm = 23.0 - sc.VehicleParams().mass
    orbit = periodic_orbit(flow, [first[k] for k in ("z0", "w0", "theta0", "q0")],
                           first["period_s"], [dm])
    assert orbit.converged and orbit.period == pytest.approx(first["period_s"], rel=1e-8)
    t, x = orbit_samples(flow, orbit, [dm], samples=20000)
    trace = [np.trace(flow.jacobian(xi, [dm])) for xi in x.T]
    det = np.prod(orbit.multipliers).real
    assert det == pytest.approx(math.exp(np.trapezoid(trace, t)), rel=2e-3)


def test_bifurcation_default_gains_give_a_stable_equilibrium_in_the_cavity():
    res = run_bifurcation([18.0, 27.0], seeds=3, duration=8.0, transient=6.0,
                          edge_tracking=False)
    assert res.orbits == []
    np.testing.assert_array_equal(res.gain, lqr_gain())
    assert len(res.runs) == 6 and len(res.equilibria) == 2
    for row in res.runs:
        assert row["classification"] == "equilibrium"
        assert row["distance_to_equilibrium"] < 1e-6
    assert any(row["planed_in_transient"] for row in res.runs)  # the draws do plane
    for eq in res.equilibria:
        assert eq["stable"] and eq["tail_in_cavity"] and eq["kink_margin"] > 1.5
    heavy = res.equilibria[1]
    assert heavy["w_eq"] > 0 and heavy["z_eq"] > 0  # the heavier vehicle sinks a little
    s = res.summary()
    assert [r["n_equilibrium"] for r in s] == [3, 3]


def test_weak_gains_lose_the_vehicle_when_the_equilibrium_reaches_planing():
    res = run_bifurcation([30.0, 42.0], gain_set="weak", seeds=1, duration=8.0,
                          transient=6.0, edge_tracking=False)
    light, heavy = res.equilibria
    assert light["stable"] and light["tail_in_cavity"]
    assert not heavy["tail_in_cavity"] and not heavy["stable"] and heavy["max_real_eig"] > 50
    runs = {r["mass_kg"]: r for r in res.runs}
    assert runs[30.0]["classification"] == "equilibrium"
    assert runs[42.0]["classification"] == "diverged" and 0 < runs[42.0]["diverged_at_s"] < 8
    assert "(bound " in runs[42.0]["diverged_reason"]


def test_heavy_vehicle_rides_the_planing_onset_in_a_stable_limit_cycle():
    """Past ~85 kg the fin saturates and the equilibrium sits at the planing onset,
    unstable; the vehicle settles on a stable one-sided planing cycle instead."""
    res = run_bifurcation([90.0], seeds=1, duration=16.0, transient=12.0, edge_tracking=False)
    (eq,) = res.equilibria
    assert eq["at_limit"] and not eq["tail_in_cavity"] and eq["max_real_eig"] > 0
    (run,) = res.runs
    assert run["classification"] == "periodic" and run["maxima_per_period"] == 1
    assert run["orbit_converged"] and run["limit_cycle_stable"] is True
    assert run["orbit_period_s"] == pytest.approx(run["period_s"], rel=1e-3)
    assert 0.07 < run["orbit_period_s"] < 0.08
    w = [float(v) for v in run["w_extrema"].split(";")]
    onset = sc.VehicleParams().planing_onset_speed
    assert len(w) == 2 and w[0] < onset < w[1]  # the tail dips into the cavity wall
    assert run["floquet_max_nontrivial"] < 0.9


def test_settings_and_mass_range_validation():
    np.testing.assert_allclose(parse_mass_range("15:35:41")[[0, 1, -1]], [15.0, 15.5, 35.0])
    np.testing.assert_allclose(parse_mass_range("23"), [23.0])
    for bad in ("35:15:3", "0:10:3", "a:b:c", "15:35", "15:35:0"):
        with pytest.raises(ValueError, match="mass range"):
            parse_mass_range(bad)
    with pytest.raises(ValueError, match="transient"):
        BifurcationSettings(duration=10.0, transient=10.0)
    with pytest.raises(ValueError, match="ic_box"):
        BifurcationSettings(ic_box=(1.0, 2.0))
    for field, value in (("seeds", 3.0), ("edge_bisections", 2.0), ("edge_horizon", math.inf),
                         ("rtol", 0.0)):
        with pytest.raises(ValueError, match=f"BifurcationSettings.{field} = {value!r}"):
            BifurcationSettings(**{field: value})
    with pytest.raises(ValueError, match="gain_set"):
        closed_loop_flow(gain_set="paper")
    with pytest.raises(TypeError, match="unknown keyword"):
        run_bifurcation([23.0], durations=3.0)
    ics = BifurcationSettings(seeds=4).initial_conditions()
    assert ics.shape == (4, 4) and np.all(ics[0] == 0.0)
    np.testing.assert_array_equal(ics, BifurcationSettings(seeds=4).initial_conditions())


# ----------------------------------------------------------------------------- command line
def _cli(out, *extra, mass="20:26:2"):
    return main(["bifurcation", "--mass", mass, "--seeds", "2", "--duration", "6",
                 "--transient", "4", "--out", str(out), "--quiet", *extra])


def test_cli_writes_tables_figure_and_metadata(tmp_path):
    assert _cli(tmp_path / "edge", "--gain-set", "soft", mass="23") == 0
    for name in ("bifurcation.csv", "extrema.csv", "eigenvalues.csv", "orbits.csv",
                 "bifurcation.png", "metadata.json"):
        assert (tmp_path / "edge" / name).stat().st_size > 0
    (orbit,) = csv.DictReader(open(tmp_path / "edge" / "orbits.csv"))
    assert orbit["tail_slap"] == "True" and orbit["stable"] == "False"
    assert _cli(tmp_path / "a", "--gain-set", "default", "soft", "--no-edge-tracking") == 0
    out = tmp_path / "a"
    assert not (out / "orbits.csv").exists()
    runs = list(csv.DictReader(open(out / "bifurcation.csv")))
    assert len(runs) == 2 * 2 * 2
    assert {r["gain_set"] for r in runs} == {"default", "soft"}
    assert {r["classification"] for r in runs} == {"equilibrium"}
    eig = list(csv.DictReader(open(out / "eigenvalues.csv")))
    assert len(eig) == 4 and all(float(r["max_real_eig"]) < 0 for r in eig)
    meta = json.loads((out / "metadata.json").read_text())
    K = np.array(meta["gain_sets"]["soft"]["gain_K"])
    np.testing.assert_allclose(K, lqr_gain(settings=BIFURCATION_GAIN_SETS["soft"]))
    assert meta["numerics"]["rtol"] == 1e-8 and meta["versions"]["casadi"]
    assert meta["command_line"].startswith("supercav-ctrl bifurcation --mass 20:26:2")
    # Reproducible from the command: the same inputs give byte-identical tables.
    assert _cli(tmp_path / "b", "--gain-set", "default", "soft", "--no-edge-tracking") == 0
    for name in ("bifurcation.csv", "extrema.csv", "eigenvalues.csv"):
        assert (out / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize("extra, text", [
    (["--mass", "35:15:3"], "mass range"),
    (["--param", "mass=3"], "--param"),
    (["--delta-max", "wide"], "--delta-max"),
    (["--transient", "7"], "transient"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, extra, text):
    args = ["bifurcation", "--mass", "23", "--out", str(tmp_path / "x"), "--quiet",
            "--duration", "6", "--no-edge-tracking", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and text in err
    assert not (tmp_path / "x").exists()
