"""The vehicle model against the equations and numbers of model.md, by hand."""

import math

import casadi as ca
import control as ct
import numpy as np
import pytest

from supercav_ctrl import (
    INPUTS,
    OUTPUTS,
    STATES,
    VehicleParams,
    linearize,
    planing_force,
    supercav_plant,
    trim,
)
from supercav_ctrl.model.ops import NUMPY, SCALAR, casadi_ops
from supercav_ctrl.model.vehicle import planing_force_prime, vehicle_outputs, vehicle_rhs

P = VehicleParams()
M, I, Lc, Le, V, g = P.mass, P.Iyy, P.Lc, P.Le, P.V, P.g
C1, C2, Cp = P.C1, P.C2, P.Cp


def f(x, u=(0, 0, 0, 0, 0), variant="dk"):
    return supercav_plant(variant=variant).dynamics(0.0, np.asarray(x, float), np.asarray(u, float))


# ----------------------------------------------------------------------------- planing force
@pytest.mark.parametrize("w_c,expected", [(1.7, -202.91), (2.0, -919.85), (3.0, -1929.13),
                                           (-2.0, 919.85)])
def test_planing_force_values_of_model_md(w_c, expected):
    # model.md gives 5 significant figures (2 decimals)
    assert planing_force(w_c) == pytest.approx(expected, abs=0.005)


def test_planing_force_by_hand_at_two_metres_per_second():
    r_p = (P.Rc - P.R) / P.R
    h = P.L * 2.0 / (P.R * P.V) - r_p
    alpha = (2.0 - P.Rc_dot) / P.V
    fp = -(V**2) * (1 - (r_p / (h + r_p)) ** 2) * (1 + h) / (1 + 2 * h) * alpha
    assert planing_force(2.0) == pytest.approx(Cp * fp, rel=1e-14)


def test_planing_force_is_odd_and_zero_below_onset(rng):
    w = rng.uniform(-8, 8, 500)
    np.testing.assert_allclose(planing_force(-w), -planing_force(w), rtol=1e-14, atol=0)
    onset = P.planing_onset_speed
    inside = np.linspace(-onset, onset, 201) * (1 - 1e-12)
    assert np.all(planing_force(inside) == 0.0)
    past = np.linspace(onset * 1.001, 10, 50)
    outside = np.concatenate([past, -past])
    assert np.all(np.sign(planing_force(outside)) == -np.sign(outside))  # restoring on the tail


def test_planing_force_is_continuous_at_onset_and_stiff_past_it():
    onset = P.planing_onset_speed
    assert abs(planing_force(onset * (1 + 1e-9))) < 1e-3
    slope = (planing_force(onset + 1e-7) - planing_force(onset)) / 1e-7
    # by hand: dF/dw_c at h' = 0+ is -Cp V^2 (2/R') (L/(R V)) (onset - Rc_dot)/V
    r_p = (P.Rc - P.R) / P.R
    expected = -Cp * V**2 * (2 / r_p) * (P.L / (P.R * V)) * (onset - P.Rc_dot) / V
    assert slope == pytest.approx(expected, rel=1e-5)
    assert slope == pytest.approx(-3659.6, rel=1e-4)  # model.md: "about 3.4 kN per m/s"


def test_planing_force_vectorized_shape():
    out = planing_force(np.zeros((3, 2)))
    assert out.shape == (3, 2)
    assert isinstance(planing_force(0.5), float)


# ----------------------------------------------------------------------------- dynamics by hand
def test_pure_heave_velocity():
    w = 1.0  # below planing onset
    d = f([0.0, w, 0.0, 0.0])
    assert d[0] == pytest.approx(w)
    assert d[1] == pytest.approx((C1 - C2) * w / (M * V) + g, rel=1e-14)
    assert d[2] == 0.0
    assert d[3] == pytest.approx(-(C1 * Lc + C2 * Le) * w / (I * V), rel=1e-14)


def test_pure_pitch_rate():
    q = 0.5  # w_c = -Lc q = -0.55 m/s, no planing
    d = f([0.0, 0.0, 0.0, q])
    assert d[0] == 0.0
    assert d[1] == pytest.approx(V * q - (C1 * Lc + C2 * Le) * q / (M * V) + g, rel=1e-14)
    assert d[2] == q
    assert d[3] == pytest.approx((C1 * Lc**2 - C2 * Le**2) * q / (I * V), rel=1e-14)


def test_pure_fin_and_cavitator_deflections():
    d = f([0, 0, 0, 0], [0.1, 0, 0, 0, 0])
    assert d[1] == pytest.approx(-C2 * 0.1 / M + g, rel=1e-14)
    assert d[3] == pytest.approx(-C2 * Le * 0.1 / I, rel=1e-14)
    d = f([0, 0, 0, 0], [0, 0.1, 0, 0, 0])
    assert d[1] == pytest.approx(C1 * 0.1 / M + g, rel=1e-14)
    assert d[3] == pytest.approx(-C1 * Lc * 0.1 / I, rel=1e-14)


def test_pitch_angle_only_enters_the_depth_rate():
    d = f([5.0, 0.0, 0.02, 0.0])
    np.testing.assert_allclose(d, [-V * 0.02, g, 0.0, 0.0], rtol=1e-14)


def test_planing_state_uses_the_cavitator_point_velocity():
    d = f([0.0, 2.0, 0.0, 0.0])  # w_c = 2 m/s
    fp = -919.85
    assert d[1] == pytest.approx((C1 - C2) * 2 / (M * V) + g + fp / M, abs=1e-3)
    assert d[3] == pytest.approx(-(C1 * Lc + C2 * Le) * 2 / (I * V) + Le * fp / I, abs=2e-3)
    # w = 2.5, q = 0.5: w_c = 2.5 - 0.546 = 1.954 m/s -> planing on the transom
    d = f([0.0, 2.5, 0.0, 0.5])
    d_np = f([0.0, 2.5, 0.0, 0.5], variant="dk")
    assert d == pytest.approx(d_np)


def test_disturbance_force_and_moment():
    d0 = f([0, 0, 0, 0])
    d = f([0, 0, 0, 0], [0, 0, 100.0, 10.0, 0])
    assert d[1] - d0[1] == pytest.approx(100.0 / M, rel=1e-13)
    assert d[3] - d0[3] == pytest.approx(10.0 / I, rel=1e-13)


def test_mass_change_scales_mass_and_inertia():
    dm = 5.0
    d = f([0, 0, 0, 0], [0.1, 0, 0, 0, dm])
    assert d[1] == pytest.approx(-C2 * 0.1 / (M + dm) + g, rel=1e-14)
    assert d[3] == pytest.approx(-C2 * Le * 0.1 / (I * (M + dm) / M), rel=1e-14)


def test_matrix_form_of_model_md(rng):
    """x' = A x + B u + G + F of model.md equals the force/moment form, in and out of planing."""
    a22 = (C1 - C2) / (M * V)
    a24 = V - (C1 * Lc + C2 * Le) / (M * V)
    a42 = -(C1 * Lc + C2 * Le) / (I * V)
    a44 = (C1 * Lc**2 - C2 * Le**2) / (I * V)
    A = np.array([[0, 1, -V, 0], [0, a22, 0, a24], [0, 0, 0, 1], [0, a42, 0, a44]])
    B = np.array([[0, 0], [-C2 / M, C1 / M], [0, 0], [-C2 * Le / I, -C1 * Lc / I]])
    G = np.array([0, g, 0, 0])
    for _ in range(200):
        x = rng.uniform([-5, -6, -0.2, -4], [5, 6, 0.2, 4])
        u = rng.uniform(-0.5, 0.5, 2)
        F = np.array([0, Cp / M, 0, Cp * Le / I]) * float(
            planing_force_prime(x[1] - Lc * x[3], P.coefficients))
        expected = A @ x + B @ u + G + F
        np.testing.assert_allclose(f(x, [*u, 0, 0, 0]), expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())


def test_appendix_a_variant_is_the_printed_matrices():
    Ip = P.Iyy_printed
    x = np.array([0.0, 1.0, 0.0, 0.5])
    u = np.array([0.05, 0.02, 0, 0, 0])
    d = f(x, u, variant="appendix-a")
    wdot = (C1 - C2) / (M * V) * 1.0 + (C1 * Lc - C2 * Le) / (M * V) * 0.5 + C1 / M * 0.05 \
        + C2 / M * 0.02 + g
    qdot = (-C1 * Lc + C2 * Le) / (Ip * V) * 1.0 + (C1 * Lc**2 - C2 * Le**2) / (Ip * V) * 0.5 \
        - C1 * Lc / Ip * 0.05 - C2 * Le / Ip * 0.02
    np.testing.assert_allclose(d, [1.0, wdot, 0.5, qdot], rtol=1e-13)
    # printed planing: immersion by w (not w_c), d2 = Cp/M, d4 = -Cp/Iyy (no arm)
    d = f([0, 2.0, 0, 0], variant="appendix-a")
    base = f([0, 2.0, 0, 0], variant="appendix-a")
    assert base[1] == pytest.approx((C1 - C2) * 2 / (M * V) + g - 919.85 / M, abs=1e-3)
    assert d[3] == pytest.approx((-C1 * Lc + C2 * Le) * 2 / (Ip * V) + 919.85 / Ip, abs=2e-3)


# ----------------------------------------------------------------------------- back ends
@pytest.mark.parametrize("variant", ["dk", "appendix-a"])
def test_numpy_and_casadi_agree_to_1e12(rng, variant):
    c = P.coefficients
    ops = casadi_ops()
    xs, us = ca.SX.sym("x", 4), ca.SX.sym("u", 5)
    fun = ca.Function("rhs", [xs, us], [ca.vertcat(*vehicle_rhs(xs, us, c, ops, variant=variant)),
                                        ca.vertcat(*vehicle_outputs(xs, c, ops, variant=variant))])
    n = 400
    X = rng.uniform([-10, -6, -0.3, -5], [10, 6, 0.3, 5], (n, 4))
    U = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.normal(0, 200, n),
                         rng.normal(0, 50, n), rng.uniform(-10, 10, n)])
    vp = X[:, 1] - (Lc * X[:, 3] if variant == "dk" else 0)
    planing = np.abs(vp) > P.planing_onset_speed
    assert 80 < planing.sum() < 320  # both regimes are exercised
    for x, u in zip(X, U, strict=True):
        d_np = np.array(vehicle_rhs(x, u, c, NUMPY, variant=variant), dtype=float)
        y_np = np.array(vehicle_outputs(x, c, NUMPY, variant=variant), dtype=float)
        d_ca, y_ca = (np.array(v, dtype=float).ravel() for v in fun(x, u))
        d_sc = np.array(vehicle_rhs(x.tolist(), u.tolist(), c, SCALAR, variant=variant))
        scale = np.maximum(np.abs(d_np), 1.0)
        assert np.all(np.abs(d_np - d_ca) <= 1e-12 * scale)
        assert np.all(np.abs(d_np - d_sc) <= 1e-12 * scale)  # the plant's scalar back end
        assert np.all(np.abs(y_np - y_ca) <= 1e-12 * np.maximum(np.abs(y_np), 1.0))


# ----------------------------------------------------------------------------- trim, eigenvalues
def test_trim_by_hand_and_model_md():
    tr = trim()
    dc = -M * g * Le / (C1 * P.L)
    de = -Lc * C1 * dc / (Le * C2)
    assert tr.delta_c == pytest.approx(dc, rel=1e-12)
    assert tr.delta_e == pytest.approx(de, rel=1e-12)
    assert tr.delta_e == pytest.approx(0.0993265, rel=1e-5)
    assert tr.delta_c == pytest.approx(-0.0321350, rel=1e-5)
    assert round(tr.delta_e, 4) == 0.0993 and round(tr.delta_c, 4) == -0.0321
    np.testing.assert_allclose(f(tr.state, tr.inputs), 0.0, atol=1e-12)


@pytest.mark.parametrize("dm", [-10.0, 0.0, 4.3])
def test_trim_scales_with_mass(dm):
    tr = trim(mass_change=dm)
    assert tr.mass == pytest.approx(M + dm)
    assert tr.delta_c == pytest.approx(trim().delta_c * (M + dm) / M, rel=1e-12)
    np.testing.assert_allclose(f(tr.state, tr.inputs), 0.0, atol=1e-12)


def test_trim_of_appendix_variant_is_an_equilibrium():
    tr = trim(variant="appendix-a")
    np.testing.assert_allclose(f(tr.state, tr.inputs, "appendix-a"), 0.0, atol=1e-12)


def test_open_loop_eigenvalues():
    lin = linearize()
    eig = sorted(np.linalg.eigvals(lin.A), key=lambda v: (abs(v), v.imag))
    assert abs(eig[0]) < 1e-12 and abs(eig[1]) < 1e-12
    assert eig[2].real == pytest.approx(4.7321, rel=1e-5)
    assert eig[3].real == pytest.approx(4.7321, rel=1e-5)
    assert sorted([eig[2].imag, eig[3].imag]) == pytest.approx([-30.8096, 30.8096], rel=1e-5)
    # the 2x2 (w, q) block by hand: trace and determinant
    a22 = (C1 - C2) / (M * V)
    a24 = V - (C1 * Lc + C2 * Le) / (M * V)
    a42 = -(C1 * Lc + C2 * Le) / (I * V)
    a44 = (C1 * Lc**2 - C2 * Le**2) / (I * V)
    lam = np.roots([1, -(a22 + a44), a22 * a44 - a24 * a42])
    np.testing.assert_allclose(sorted(lam.imag), sorted([eig[2].imag, eig[3].imag]), rtol=1e-12)


def test_linearization_is_named_and_matches_finite_differences():
    lin = linearize()
    assert lin.state_labels == list(STATES)
    assert lin.input_labels == list(INPUTS)
    assert lin.output_labels == list(OUTPUTS)
    plant = supercav_plant()
    tr = trim()
    fd = ct.linearize(plant, tr.state, tr.inputs)
    np.testing.assert_allclose(lin.A, fd.A, atol=1e-6 * np.abs(lin.A).max())
    np.testing.assert_allclose(lin.B, fd.B, atol=1e-6 * np.abs(lin.B).max())


# ----------------------------------------------------------------------------- the IO system
def test_plant_signals():
    plant = supercav_plant()
    assert isinstance(plant, ct.NonlinearIOSystem)
    assert plant.state_labels == ["z", "w", "theta", "q"]
    assert plant.input_labels == ["delta_e", "delta_c", "dist_force", "dist_moment",
                                  "mass_change"]
    assert plant.output_labels == ["z", "w", "theta", "q", "planing_force"]
    assert plant.name == "vehicle"
    y = plant.output(0, np.array([1.0, 2.0, 0, 0]), np.zeros(5))
    assert y[-1] == pytest.approx(-919.85, abs=0.005)


def test_trim_is_an_equilibrium_and_a_perturbation_grows():
    plant = supercav_plant()
    tr = trim()
    t = np.linspace(0, 0.5, 501)
    u = np.tile(tr.inputs[:, None], (1, t.size))
    res = ct.input_output_response(plant, t, u, tr.state, solve_ivp_method="LSODA",
                                   solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    assert np.abs(res.states).max() < 1e-9
    x0 = tr.state + np.array([0, 0, 0, 1e-3])
    res = ct.input_output_response(plant, t, u, x0, solve_ivp_method="LSODA",
                                   solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    # growth rate of the unstable pair: 4.73 1/s -> about e^(4.73*0.5) ~ 10x
    assert np.abs(res.states[3]).max() > 5e-3


def test_unknown_variant_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"variant = 'paper'.*'dk', 'appendix-a'"):
        supercav_plant(variant="paper")
    with pytest.raises(ValueError, match="variant"):
        trim(variant="nope")


def test_mass_change_below_minus_nominal_mass_is_an_error():
    plant = supercav_plant()
    with pytest.raises(ValueError, match=r"mass_change = -23\.0 kg .* > -22\.7005 kg"):
        plant.dynamics(0, np.zeros(4), np.array([0, 0, 0, 0, -23.0]))
    with pytest.raises(ValueError, match="mass_change"):
        plant.dynamics(0, np.zeros(4), np.array([0, 0, 0, 0, -M]))
    with pytest.raises(ValueError, match="mass_change"):
        trim(mass_change=-30.0)


def test_wrong_length_state_or_input_is_an_error():
    plant = supercav_plant()
    with pytest.raises(ValueError, match=r"state must have 4 elements"):
        plant.dynamics(0, np.zeros(3), np.zeros(5))
    with pytest.raises(ValueError, match=r"input must have 5 elements"):
        plant.dynamics(0, np.zeros(4), np.zeros(2))


def test_bad_params_type():
    with pytest.raises(TypeError, match="VehicleParams"):
        supercav_plant({"L": 1.8})


def test_planing_can_be_switched_off():
    plant = supercav_plant(planing=False)
    d = plant.dynamics(0, np.array([0, 3.0, 0, 0]), np.zeros(5))
    assert d[1] == pytest.approx((C1 - C2) * 3 / (M * V) + g, rel=1e-14)
    assert math.isclose(plant.output(0, np.array([0, 3.0, 0, 0]), np.zeros(5))[-1], 0.0)
