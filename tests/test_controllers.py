"""Control laws: allocation, switching, nominal model, back-end agreement, settings."""

import casadi as ca
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl.controllers.afosmc import afosmc_law
from supercav_ctrl.controllers.common import (
    ActuatorLimits,
    NominalModel,
    allocate,
    switch,
)
from supercav_ctrl.controllers.stwsmc import stwsmc_law
from supercav_ctrl.model.ops import NUMPY, SCALAR, casadi_ops

P = sc.VehicleParams()
MODEL = NominalModel(P)
LIM = ActuatorLimits(0.35, 0.35)


def test_nominal_model_is_the_plant_without_planing_by_hand():
    M, I, Lc, Le, C1, C2 = P.mass, P.Iyy, P.Lc, P.Le, P.C1, P.C2
    # z'' = (F_c + F_f)/M + g and theta'' = q' along delta: the columns of B_s
    np.testing.assert_allclose(MODEL.B, [[-C2 / M, C1 / M], [-C2 * Le / I, -C1 * Lc / I]],
                               rtol=1e-13)
    np.testing.assert_allclose(MODEL.gravity, [P.g, 0.0], atol=1e-14)
    x = [0.0, 1.0, 0.01, 0.5]
    zdd, thdd = MODEL.mass_accel(x, 0.0, 0.0, SCALAR)
    plant = sc.supercav_plant(planing=False)
    d = plant.dynamics(0, np.array(x), np.zeros(5))
    assert zdd + P.g == pytest.approx(d[1] - P.V * x[3], rel=1e-13)
    assert thdd == pytest.approx(d[3], rel=1e-13)


def test_nominal_model_of_the_appendix_variant_uses_its_matrices():
    m = NominalModel(P, "appendix-a")
    M, Ip = P.mass, P.Iyy_printed
    np.testing.assert_allclose(m.B, [[P.C1 / M, P.C2 / M], [-P.C1 * P.Lc / Ip, -P.C2 * P.Le / Ip]],
                               rtol=1e-13)


def test_switching_functions():
    s = np.array([-2.0, -0.05, 0.0, 0.05, 2.0])
    np.testing.assert_array_equal(switch(s, "sign", 0.1), np.sign(s))
    np.testing.assert_allclose(switch(s, "sat", 0.1), [-1, -0.5, 0, 0.5, 1])
    np.testing.assert_allclose(switch(s, "tanh", 0.1), np.tanh(s / 0.1))


def test_allocation_is_exact_inside_the_box(rng):
    for _ in range(200):
        delta = rng.uniform(-0.34, 0.34, 2)
        a = MODEL.B @ delta
        for mode in ("pitch-priority", "depth-priority", "clip"):
            out = np.array(allocate(a, MODEL.B, MODEL.Binv, LIM, SCALAR, mode))
            np.testing.assert_allclose(out, delta, atol=1e-12)


def test_pitch_priority_keeps_pitch_exact_and_stays_in_the_box(rng):
    n_exact = 0
    for _ in range(2000):
        a = rng.normal(0, 1, 2) * [80.0, 400.0]
        d = np.array(allocate(a, MODEL.B, MODEL.Binv, LIM, SCALAR, "pitch-priority"))
        assert np.all(np.abs(d) <= 0.35 + 1e-12)
        reach = np.abs(MODEL.B[1]).sum() * 0.35  # largest |theta''| the box gives
        if abs(a[1]) < reach:
            assert MODEL.B[1] @ d == pytest.approx(a[1], abs=1e-9)
            n_exact += 1
            # and no other point on that line in the box comes closer in depth
            line = np.linspace(-1, 1, 2001)
            nvec = np.array([MODEL.B[1, 1], -MODEL.B[1, 0]])
            pts = d[None, :] + line[:, None] * nvec[None, :] * 1e-3
            inside = np.all(np.abs(pts) <= 0.35 + 1e-12, axis=1)
            best = np.min(np.abs(pts[inside] @ MODEL.B[0] - a[0]))
            assert abs(MODEL.B[0] @ d - a[0]) <= best + 1e-9
        else:
            np.testing.assert_allclose(np.abs(d), 0.35)  # the corner toward the demand
    assert n_exact > 500


def test_allocation_is_continuous(rng):
    for _ in range(500):
        a = rng.normal(0, 1, 2) * [80.0, 400.0]
        da = rng.normal(0, 1, 2) * 1e-6
        d1 = np.array(allocate(a, MODEL.B, MODEL.Binv, LIM, SCALAR, "pitch-priority"))
        d2 = np.array(allocate(a + da, MODEL.B, MODEL.Binv, LIM, SCALAR, "pitch-priority"))
        assert np.abs(d1 - d2).max() < 1e-4


def test_clip_allocation_can_invert_a_channel():
    """Why clipping is not the default: the depth demand comes out with the wrong sign."""
    a = np.array([51.2, 42.0])  # needs delta_e = -0.586 rad: clipped to -0.35
    d = np.array(allocate(a, MODEL.B, MODEL.Binv, LIM, SCALAR, "clip"))
    assert np.sign(MODEL.B[1] @ d) != np.sign(a[1])  # pitch acceleration comes out reversed
    d = np.array(allocate(a, MODEL.B, MODEL.Binv, LIM, SCALAR, "pitch-priority"))
    assert MODEL.B[1] @ d == pytest.approx(a[1], abs=1e-9)


@pytest.mark.parametrize("law", ["afosmc", "stwsmc"])
def test_control_laws_agree_on_scalar_numpy_and_casadi(rng, law):
    ops = casadi_ops()
    st = sc.AFOSMCSettings() if law == "afosmc" else sc.STWSMCSettings()
    x = ca.SX.sym("x", 4)
    r = ca.SX.sym("r", 6)
    f = ca.SX.sym("f", 6)
    a = ca.SX.sym("a", 2)
    direct = (700.0, 0.0, 0.7)
    kw = dict(switching="sat", allocation="pitch-priority", limits=st.delta_max)
    if law == "afosmc":
        def ev(xv, rv, fv, av, o):
            return afosmc_law(xv, rv, fv, av, st, MODEL, direct, o, **kw)
    else:
        def ev(xv, rv, fv, av, o):
            return stwsmc_law(xv, rv, av, st, MODEL, o, **kw)
    out = ev([x[i] for i in range(4)], [r[i] for i in range(6)], [f[i] for i in range(6)],
             [a[i] for i in range(2)], ops)
    fun = ca.Function("law", [x, r, f, a], [ca.vertcat(*[v for grp in out for v in grp])])
    for _ in range(300):
        xv = rng.uniform([-3, -3, -0.2, -3], [3, 3, 0.2, 3])
        rv = rng.uniform(-3, 3, 6)
        fv = rng.normal(0, 2, 6)
        av = rng.uniform(0.6, 1.6, 2) if law == "afosmc" else rng.normal(0, 20, 2)
        v_sc = np.array([v for grp in ev(list(xv), list(rv), list(fv), list(av), SCALAR)
                         for v in grp], dtype=float)
        v_np = np.array([v for grp in ev(xv, rv, fv, av, NUMPY) for v in grp], dtype=float)
        v_ca = np.array(fun(xv, rv, fv, av), dtype=float).ravel()
        scale = np.maximum(np.abs(v_sc), 1.0)
        assert np.all(np.abs(v_sc - v_ca) <= 1e-12 * scale)
        assert np.all(np.abs(v_sc - v_np) <= 1e-12 * scale)


def test_afosmc_io_system_signals():
    c = sc.afosmc()
    assert c.input_labels == ["z", "w", "theta", "q", "z_ref", "z_ref_dot", "z_ref_ddot",
                              "theta_ref", "theta_ref_dot", "theta_ref_ddot"]
    for name in ("delta_e", "delta_c", "s1", "s2", "alpha1", "alpha2"):
        assert name in c.output_labels
    core, bank = c.syslist
    assert bank.nstates == 6 * 11  # six Oustaloup filters of order N = 5
    assert np.all(bank.D == 0)  # feedthrough applied in the core
    assert c.settings.beta == 0.05 and c.settings.lambda1 == 16 and c.settings.gamma2 == 0.005
    assert core.params["lambda1"] == 16 and core.params["allocation_delta_e_max"] == 0.35
    # At rest at the zero state (python-control's default): the correction factors are 1.
    y = dict(zip(c.output_labels, c.output(0.0, np.zeros(c.nstates), np.zeros(10)),
                 strict=True))
    assert y["alpha1"] == y["alpha2"] == 1.0


def test_afosmc_at_rest_outputs_the_trim():
    c = sc.afosmc()
    u = np.zeros(10)
    y = c.output(0.0, np.zeros(c.nstates), u)
    tr = sc.trim()
    np.testing.assert_allclose(y[:2], [tr.delta_e, tr.delta_c], rtol=1e-12)
    s = sc.stwsmc()
    np.testing.assert_allclose(s.output(0.0, np.zeros(2), u)[:2], [tr.delta_e, tr.delta_c],
                               rtol=1e-12)
    f = sc.state_feedback()
    np.testing.assert_allclose(f.output(0.0, [], u)[:2], [tr.delta_e, tr.delta_c], rtol=1e-12)


def test_state_feedback_gain_stabilizes_the_linearization():
    f = sc.state_feedback()
    lin = sc.linearize(planing=False)
    acl = lin.A - lin.B[:, :2] @ f.gain
    assert np.all(np.linalg.eigvals(acl).real < 0)


@pytest.mark.parametrize("factory,kw,match", [
    (sc.afosmc, {"beta": 0.0}, r"beta = 0\.0 .*\(0, 1\)"),
    (sc.afosmc, {"beta": 1.2}, r"beta"),
    (sc.afosmc, {"lambda1": -1.0}, r"lambda1 = -1\.0 .*> 0"),
    (sc.afosmc, {"k2": float("nan")}, r"k2"),
    (sc.afosmc, {"switching": "sgn"}, r"switching = 'sgn' is unknown; valid: 'sign', 'sat'"),
    (sc.afosmc, {"phi1": 0.0}, r"phi1 = 0\.0"),
    (sc.afosmc, {"adaptation": "magic"}, r"adaptation"),
    (sc.afosmc, {"alpha_min": 1.5}, r"alpha bounds"),
    (sc.afosmc, {"allocation": "random"}, r"allocation"),
    (sc.afosmc, {"delta_max": -0.1}, r"delta_e_max = -0\.1"),
    (sc.afosmc, {"derivative": "exact"}, r"derivative"),
    (sc.stwsmc, {"ki1": -5.0}, r"ki1 = -5\.0"),
    (sc.stwsmc, {"phi2": -1.0}, r"phi2"),
    (sc.state_feedback, {"z_scale": 0.0}, r"z_scale"),
])
def test_bad_controller_settings_are_clear_errors(factory, kw, match):
    with pytest.raises(ValueError, match=match):
        factory(**kw)


@pytest.mark.parametrize("factory", [sc.afosmc, sc.stwsmc, sc.state_feedback])
def test_unknown_keyword_is_a_type_error(factory):
    with pytest.raises(TypeError, match="unknown keyword"):
        factory(lamda1=3.0)


def test_bad_sample_time():
    with pytest.raises(ValueError, match="sample_time"):
        sc.afosmc(sample_time=0.0)
