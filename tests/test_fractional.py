"""Fractional operators: Oustaloup filters against exact mathematics.

Frequency responses are checked against the ideal (j w)^alpha and against the
exact zero-pole-gain product; time responses against the Riemann-Liouville
closed forms D^alpha t = t^(1-alpha)/Gamma(2-alpha) and
D^alpha 1 = t^-alpha/Gamma(1-alpha); the Grunwald-Letnikov reference against
the same closed forms (first order in h) and against the filters.
"""

import csv
import json
import math

import control as ct
import numpy as np
import pytest
import scipy.signal
from scipy.special import binom, gamma

from supercav_ctrl.fractional import (
    CONTROLLER_OUSTALOUP,
    FORMS,
    METHODS,
    OustaloupSettings,
    grunwald_letnikov,
    grunwald_letnikov_weights,
    oustaloup,
    oustaloup_accuracy,
    oustaloup_bank,
    oustaloup_zpk,
    zpk_frequency_response,
)
from supercav_ctrl.report.plotting import plot_bode_vs_ideal

EPS = np.finfo(float).eps
ALPHAS = np.round(np.linspace(-0.95, 0.95, 39), 10)  # step 0.05, includes 0
FEW_ALPHAS = (-0.95, -0.5, -0.05, 0.05, 0.5, 0.95)


def ss_response(sys, omega):
    """C (jw I - A)^-1 B + D by one dense solve per frequency (independent of the evaluator
    python-control picks, which is SLICOT's TB05AD when slycot is installed)."""
    eye = np.eye(sys.nstates)
    return np.array([(sys.C @ np.linalg.solve(1j * w * eye - sys.A, sys.B) + sys.D)[0, 0]
                     for w in omega])


def errors(G, alpha, omega):
    ratio = G / (1j * omega) ** alpha
    return 20 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


# ----------------------------------------------------------------------------- zpk
@pytest.mark.parametrize("alpha", [0.95, 0.3, -0.05, -0.7])
def test_oustaloup_zpk_structure(alpha):
    wb, wh, N = 1e-3, 1e3, 5
    z, p, k = oustaloup_zpk(alpha, wb, wh, N)
    assert z.size == p.size == 2 * N + 1
    assert np.all(z < 0) and np.all(p < 0)
    assert k == pytest.approx(wh**alpha, rel=1e-15)
    # geometric spacing (wh/wb)^(1/(2N+1)), zero k and pole k a factor (wh/wb)^(alpha/(2N+1)) apart
    step = (wh / wb) ** (1 / (2 * N + 1))
    np.testing.assert_allclose(p[1:] / p[:-1], step, rtol=1e-13)
    np.testing.assert_allclose(p / z, (wh / wb) ** (alpha / (2 * N + 1)), rtol=1e-13)
    # zeros and poles mirror each other about wc = sqrt(wb wh): z_k p_{-k} = wc^2
    np.testing.assert_allclose(z * p[::-1], wb * wh, rtol=1e-13)


def test_alpha_zero_is_the_identity():
    for method in METHODS:
        z, p, k = oustaloup_zpk(0.0, method=method)
        assert z.size == p.size == 0 and k == 1.0
    G = oustaloup(0.0)
    assert G.nstates == 0 and G.D[0, 0] == 1.0


def test_refined_structure_and_properness():
    N = 5
    z, p, k = oustaloup_zpk(0.6, N=N, method="refined")
    assert z.size == p.size == 2 * N + 3 and z[0] == 0.0  # zero at the origin: G(0) = 0
    z, p, k = oustaloup_zpk(-0.4, N=N, method="refined")
    assert z.size == 2 * N + 2 and p.size == 2 * N + 3  # strictly proper, finite DC gain
    assert np.all(p < 0)
    G = oustaloup(-0.4, method="refined")
    assert G.D[0, 0] == 0.0


def test_zpk_frequency_response_is_the_product():
    z, p, k = np.array([-1.0, -10.0]), np.array([-2.0, -20.0, -200.0]), 3.0
    w = np.array([0.0, 0.5, 7.0, 1e4])
    s = 1j * w
    expected = k * (s + 1) * (s + 10) / ((s + 2) * (s + 20) * (s + 200))
    np.testing.assert_allclose(zpk_frequency_response(z, p, k, w), expected, rtol=1e-15)


# ----------------------------------------------------------------------------- frequency accuracy
@pytest.mark.parametrize("method", METHODS)
def test_n5_accuracy_over_centre_two_decades_for_every_alpha(method):
    """N = 5 on [1e-3, 1e3]: |mag err| <= 0.05 dB and |phase err| <= 1 deg over [0.1, 10]."""
    w = np.logspace(-1, 1, 401)
    for alpha in ALPHAS:
        G = ss_response(oustaloup(alpha, 1e-3, 1e3, 5, method=method), w)
        mag, ph = errors(G, alpha, w)
        assert np.max(np.abs(mag)) <= 0.05, (method, alpha)
        assert np.max(np.abs(ph)) <= 1.0, (method, alpha)


@pytest.mark.parametrize("method", METHODS)
def test_slope_and_phase_at_band_centre(method):
    """At wc = 1 rad/s: slope 20 alpha dB/decade (within 0.1) and phase 90 alpha deg (0.15)."""
    h = 1e-3  # decades, central difference on the block's own response
    w = np.array([10**-h, 1.0, 10**h])
    for alpha in ALPHAS:
        G = ss_response(oustaloup(alpha, 1e-3, 1e3, 5, method=method), w)
        slope = 20 * (np.log10(abs(G[2])) - np.log10(abs(G[0]))) / (2 * h)
        assert abs(slope - 20 * alpha) <= 0.1, (method, alpha, slope)
        assert abs(np.degrees(np.angle(G[1])) - 90 * alpha) <= 0.15, (method, alpha)
        # and the analytic slope of the accuracy table agrees with the difference quotient
        row = oustaloup_accuracy(alpha, method=method, points_per_decade=20)
        assert row["centre_slope_db_per_decade"] == pytest.approx(slope, abs=1e-4)


def test_oustaloup_is_exact_in_magnitude_at_the_centre():
    for wb, wh in ((1e-3, 1e3), (1e-2, 1e4), (0.5, 20.0)):
        wc = math.sqrt(wb * wh)
        for alpha in (0.95, 0.3, -0.05, -0.8):
            G = oustaloup(alpha, wb, wh, 4)
            assert abs(ss_response(G, np.array([wc]))[0]) == pytest.approx(wc**alpha, rel=1e-12)


def test_refined_gain_is_normalized_at_the_centre():
    """The refined filter matches |(j wc)^alpha| at wc (the published constant misses by
    20 alpha log10(d/b) dB), also on bands that are not centred on 1 rad/s."""
    for wb, wh in ((1e-3, 1e3), (1e-2, 1e4), (1e-4, 1e1)):
        wc = math.sqrt(wb * wh)
        for alpha in (0.95, 0.5, 0.05, -0.05, -0.5, -0.95):
            G = ss_response(oustaloup(alpha, wb, wh, 5, method="refined"), np.array([wc]))[0]
            assert abs(20 * np.log10(abs(G) / wc**alpha)) < 1e-4, (wb, wh, alpha)
            assert abs(np.degrees(np.angle(G)) - 90 * alpha) < 0.1, (wb, wh, alpha)
    # b and d are real parameters: other values still give a normalized filter
    G = ss_response(oustaloup(0.5, method="refined", b=4.0, d=3.0), np.array([1.0]))[0]
    assert abs(20 * np.log10(abs(G))) < 1e-3


# ----------------------------------------------------------------------------- realization
@pytest.mark.parametrize("form", FORMS)
def test_realization_matches_zpk_to_1e_9(form):
    """Oustaloup's filter, N <= 10: the StateSpace block equals the zpk product to 1e-9."""
    w = np.logspace(-3, 3, 601)
    worst = 0.0
    for N in range(1, 11):
        for alpha in ALPHAS[::3]:
            z, p, k = oustaloup_zpk(alpha, 1e-3, 1e3, N)
            exact = zpk_frequency_response(z, p, k, w)
            G = ss_response(oustaloup(alpha, 1e-3, 1e3, N, form=form), w)
            worst = max(worst, np.max(np.abs(G - exact) / np.abs(exact)))
    assert worst <= 1e-9


@pytest.mark.parametrize("method", METHODS)
def test_cascade_reaches_the_cancellation_bound(method):
    """In any realization, D u + C x cancels where |G| << |D|; the cascade's error stays
    within a few eps |D| / |G(jw)| (the refined filter's |D| is ~1.6e4 for alpha = 0.95)."""
    w = np.logspace(-3, 3, 301)
    for N in (3, 10):
        for alpha in (0.95, 0.5, -0.05, -0.95):
            z, p, k = oustaloup_zpk(alpha, 1e-3, 1e3, N, method=method)
            exact = zpk_frequency_response(z, p, k, w)
            G = oustaloup(alpha, 1e-3, 1e3, N, method=method)
            bound = EPS * (2 * G.nstates + 8 * abs(G.D[0, 0]) / np.abs(exact))
            assert np.all(np.abs(ss_response(G, w) - exact) / np.abs(exact) <= bound)


def test_realizations_are_real_well_scaled_and_stable():
    for form in FORMS:
        for alpha in (0.95, -0.05):
            G = oustaloup(alpha, form=form)
            z, p, k = G.zpk
            for M in (G.A, G.B, G.C, G.D):
                assert M.dtype == np.float64 and np.all(np.isfinite(M))
            np.testing.assert_allclose(np.sort(np.diag(G.A)), np.sort(p), rtol=1e-15)
            assert np.count_nonzero(np.triu(G.A, 1)) == 0  # triangular (diagonal for modal)
            if form == "modal":
                assert np.count_nonzero(np.tril(G.A, -1)) == 0
            # no entry far beyond the fastest pole or the high-frequency gain
            scale = 10 * max(np.abs(p).max(), abs(G.D[0, 0]), 1.0)
            for M in (G.A, G.B, G.C):
                assert np.abs(M).max() <= scale
    # the companion form of the same filter is what the realization avoids
    G = oustaloup(0.95)
    num, den = ct.tfdata(ct.tf(G))
    companion = ct.ss(*scipy.signal.tf2ss(num[0][0], den[0][0]))
    assert np.linalg.cond(companion.A) > 1e9 > 1e6 > np.linalg.cond(G.A)


# ----------------------------------------------------------------------------- time domain
@pytest.mark.parametrize("form", FORMS)
def test_step_and_ramp_give_the_closed_forms(form):
    """Filtering 1 and t (t >= 0) through N = 5 on [1e-3, 1e3]: within 3 % (relative) of
    t^-alpha / Gamma(1 - alpha) and t^(1-alpha) / Gamma(2 - alpha) over t in [0.1, 1] s."""
    h = 1e-3
    t = np.arange(0.0, 1.0 + h / 2, h)
    window = t >= 0.1
    for alpha in FEW_ALPHAS:
        G = oustaloup(alpha, form=form)
        step = ct.forced_response(G, t, np.ones_like(t)).outputs
        ramp = ct.forced_response(G, t, t).outputs
        tw = t[window]
        np.testing.assert_allclose(step[window], tw**-alpha / gamma(1 - alpha), rtol=0.03)
        np.testing.assert_allclose(ramp[window], tw ** (1 - alpha) / gamma(2 - alpha),
                                   rtol=0.03)


def test_controller_operators_over_a_10_s_run():
    """CONTROLLER_OUSTALOUP over t in [0.1, 10] s: D^-0.05 of 1 and of t within 0.1 %,
    D^0.95 of t within 1 % (D^0.95 of 1, which decays to 0.006 at 10 s, is not checked:
    the filter's floor wb^0.95 = 0.0014 makes it 19 % high there; see docs/fractional.md)."""
    h = 1e-3
    t = np.arange(0.0, 10.0 + h / 2, h)
    window = t >= 0.1
    tw = t[window]
    Ie = CONTROLLER_OUSTALOUP.filter(-0.05)
    De = CONTROLLER_OUSTALOUP.filter(0.95)
    step = ct.forced_response(Ie, t, np.ones_like(t)).outputs[window]
    np.testing.assert_allclose(step, tw**0.05 / gamma(1.05), rtol=1e-3)
    ramp = ct.forced_response(Ie, t, t).outputs[window]
    np.testing.assert_allclose(ramp, tw**1.05 / gamma(2.05), rtol=1e-3)
    ramp = ct.forced_response(De, t, t).outputs[window]
    np.testing.assert_allclose(ramp, tw**0.05 / gamma(1.05), rtol=1e-2)


def test_accuracy_table_time_columns_agree_with_simulation():
    row = oustaloup_accuracy(0.5, window=(0.1, 1.0))
    h = 1e-3
    t = np.arange(0.0, 1.0 + h / 2, h)
    y = ct.forced_response(oustaloup(0.5), t, np.ones_like(t)).outputs
    sim = np.max(np.abs(y[100:] * gamma(0.5) * np.sqrt(t[100:]) - 1))
    assert row["step_rel_err"] == pytest.approx(sim, rel=0.05)


def test_fractional_integral_cannot_wind_up():
    """D^alpha, alpha < 0: positive impulse response, so |y| <= G(0) max|u| = wb^alpha max|u|."""
    for alpha in (-0.05, -0.5, -0.95):
        G = oustaloup(alpha, form="modal")
        r = G.B[:, 0] * G.C[0]  # residues: h(t) = D delta(t) + sum r_k exp(p_k t)
        assert G.D[0, 0] > 0 and np.all(r > 0)
        dc = G.D[0, 0] - np.sum(r / np.diag(G.A))
        assert dc == pytest.approx(1e-3**alpha, rel=1e-12)
    t = np.linspace(0, 10, 10001)
    u = np.sign(np.sin(2 * t))  # bang-bang, the worst case for winding up
    y = ct.forced_response(CONTROLLER_OUSTALOUP.filter(-0.05), t, u).outputs
    assert np.max(np.abs(y)) <= 1e-3**-0.05


# ----------------------------------------------------------------------------- Grunwald-Letnikov
def test_gl_weights_are_signed_binomials():
    for alpha in (0.95, 0.5, -0.05, -1.5, 2.0):
        j = np.arange(30)
        np.testing.assert_allclose(grunwald_letnikov_weights(alpha, 30),
                                   (-1.0) ** j * binom(alpha, j), rtol=1e-12, atol=1e-300)
    assert grunwald_letnikov_weights(0.3, 0).size == 0


@pytest.mark.parametrize("alpha", [0.95, 0.5, 0.05, -0.05, -0.5, -0.95])
def test_gl_converges_to_closed_forms_at_first_order(alpha):
    errs = {"ramp": [], "step": []}
    hs = [1e-2, 5e-3, 2.5e-3, 1.25e-3]
    for h in hs:
        n = round(1 / h)
        t = np.arange(n + 1) * h
        tw = t[n // 2:]  # t in [0.5, 1]
        ramp = grunwald_letnikov(t, h, alpha)[n // 2:]
        step = grunwald_letnikov(np.ones_like(t), h, alpha)[n // 2:]
        errs["ramp"].append(np.max(np.abs(ramp / (tw ** (1 - alpha) / gamma(2 - alpha)) - 1)))
        errs["step"].append(np.max(np.abs(step / (tw**-alpha / gamma(1 - alpha)) - 1)))
    for kind, e in errs.items():
        e = np.array(e)
        order = np.log2(e[:-1] / e[1:])
        assert np.all(np.abs(order - 1) < 0.05), (kind, order)
        assert e[-1] <= 2 * abs(alpha) * hs[-1] / 0.5, (kind, e)  # |err| ~ c h / t, c < 1


def test_gl_integer_orders_and_inverse():
    h = 0.01
    t = np.arange(200) * h
    f = np.sin(3 * t) + t**2
    np.testing.assert_allclose(grunwald_letnikov(f, h, 0.0), f, rtol=0, atol=0)
    d1 = grunwald_letnikov(f, h, 1.0)
    np.testing.assert_allclose(d1[1:], np.diff(f) / h, rtol=1e-12, atol=1e-12)
    # (1 - z)^a (1 - z)^-a = 1: the GL integral undoes the GL derivative exactly
    np.testing.assert_allclose(grunwald_letnikov(grunwald_letnikov(f, h, -0.3), h, 0.3), f,
                               atol=1e-12)


def test_gl_axis_and_fft_path(rng):
    f = rng.standard_normal((3, 5000))
    out = grunwald_letnikov(f, 1e-3, 0.7, axis=1)  # n > 4096: FFT convolution
    direct = np.stack([np.convolve(row, grunwald_letnikov_weights(0.7, 5000))[:5000]
                       for row in f]) * 1e-3**-0.7
    np.testing.assert_allclose(out, direct, rtol=0, atol=1e-9 * np.abs(direct).max())
    np.testing.assert_allclose(grunwald_letnikov(f.T, 1e-3, 0.7, axis=0), out.T)


def test_filter_agrees_with_gl_on_a_smooth_signal():
    """D^alpha of f(t) = 1 - cos 2t by the filter and by GL (h = 1e-4): within 2 % of the
    peak over [0.1, 1] s."""
    h = 1e-4
    t = np.arange(0.0, 1.0 + h / 2, h)
    f = 1 - np.cos(2 * t)
    window = t >= 0.1
    for alpha in (0.95, 0.5, -0.05, -0.5):
        ref = grunwald_letnikov(f, h, alpha)[window]
        y = ct.forced_response(oustaloup(alpha), t, f).outputs[window]
        assert np.max(np.abs(y - ref)) <= 0.02 * np.max(np.abs(ref)), alpha


# ----------------------------------------------------------------------------- blocks in loops
def test_block_drops_into_interconnect_by_signal_name():
    """Unity feedback around P = 1/(s+1) with a D^0.5 controller, connected by names."""
    G = oustaloup(0.5, input="e", output="u", name="Dhalf")
    P = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs="u", outputs="y", name="plant")
    err = ct.summing_junction(inputs=["r", "-y"], output="e", name="err")
    loop = ct.interconnect([G, P, err], inplist=["r"], outlist=["y"])
    w = np.logspace(-2, 2, 41)
    L = zpk_frequency_response(*G.zpk, w) / (1j * w + 1)
    np.testing.assert_allclose(ss_response(loop, w), L / (1 + L), rtol=1e-9)
    assert np.all(loop.poles().real < 0)
    t = np.linspace(0, 5, 501)
    y = ct.step_response(loop, t).outputs
    y_ref = ct.step_response(ct.feedback(ct.series(G, P), 1), t).outputs
    np.testing.assert_allclose(y, y_ref, rtol=1e-8, atol=1e-10)
    assert 0.1 < y[-1] < 1.0  # it does respond (the half-order loop settles slowly)


def test_bank_equals_the_individual_filters():
    specs = [("e1", "De1", 0.95), ("e1", "Ie1", -0.05), ("e2", "De2", 0.95),
             ("e2", "Ie2", -0.05)]
    bank = oustaloup_bank(specs, 1e-3, 1e3, 5, name="frac")
    assert bank.input_labels == ["e1", "e2"]
    assert bank.output_labels == ["De1", "Ie1", "De2", "Ie2"]
    assert bank.nstates == 4 * 11 and bank.name == "frac"
    assert bank.state_labels[:2] == ["De1[0]", "De1[1]"]
    w = np.logspace(-3, 3, 61)
    resp = bank(1j * w)  # (outputs, inputs, freqs)
    for i, (inp, out, alpha) in enumerate(specs):
        j = bank.input_labels.index(inp)
        assert bank.output_labels[i] == out
        single = ss_response(oustaloup(alpha, 1e-3, 1e3, 5), w)
        np.testing.assert_allclose(resp[i, j], single, rtol=1e-9)  # cancellation bound
        np.testing.assert_array_equal(resp[i, 1 - j], 0)
    # in a loop by name: u = De1 + 2 Ie1 closes around the bank like two separate filters
    mix = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 2.0]],
                inputs=["De1", "Ie1"], outputs=["v"])
    sysA = ct.interconnect([oustaloup_bank(specs[:2]), mix], inplist=["e1"], outlist=["v"])
    expected = (zpk_frequency_response(*oustaloup_zpk(0.95), w)
                + 2 * zpk_frequency_response(*oustaloup_zpk(-0.05), w))
    np.testing.assert_allclose(ss_response(sysA, w), expected, rtol=1e-9)


def test_bank_records_its_settings_and_takes_the_refined_method():
    bank = oustaloup_bank([("x", "Dx", 0.5)], 1e-2, 1e2, 3, method="refined", form="modal")
    assert bank.oustaloup_settings == OustaloupSettings(1e-2, 1e2, 3, "refined", form="modal")
    assert bank.specs == (("x", "Dx", 0.5),)
    w = np.logspace(-2, 2, 9)
    exact = zpk_frequency_response(*oustaloup_zpk(0.5, 1e-2, 1e2, 3, method="refined"), w)
    np.testing.assert_allclose(ss_response(bank, w), exact, rtol=1e-10)


# ----------------------------------------------------------------------------- settings
def test_settings_build_blocks_and_validate():
    s = OustaloupSettings(wb=1e-2, wh=1e3, N=4)
    G = s.filter(0.95, input="e", output="De", name="D")
    assert G.input_labels == ["e"] and G.output_labels == ["De"] and G.name == "D"
    assert G.oustaloup_settings == s and G.fractional_order == 0.95
    np.testing.assert_array_equal(s.zpk(0.95)[1], oustaloup_zpk(0.95, 1e-2, 1e3, 4)[1])
    assert s.bank([("e", "De", 0.95)]).nstates == 9
    assert s.replace(N=7).N == 7 and s.as_dict()["wb"] == 1e-2
    assert CONTROLLER_OUSTALOUP == OustaloupSettings(1e-3, 1e3, 5, "oustaloup", form="modal")
    with pytest.raises(ValueError, match="wh"):
        s.replace(wh=1e-3)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(wb=0.0), "wb"), (dict(wb=-1.0), "wb"), (dict(wb=1e3, wh=1e3), "wh"),
        (dict(wb=10.0, wh=1.0), "wh"), (dict(wh=math.inf), "wh"), (dict(N=0), "N"),
        (dict(N=-2), "N"), (dict(N=2.5), "N"), (dict(N=5.0), "N"), (dict(N="5"), "N"),
        (dict(alpha=math.nan), "alpha"), (dict(alpha=math.inf), "alpha"),
        (dict(alpha=1.0), "alpha"), (dict(alpha=-1.0), "alpha"), (dict(alpha=1.5), "alpha"),
        (dict(method="grunwald"), "method"), (dict(method="refined", b=0.0), "b"),
        (dict(method="refined", d=-9.0), "d"), (dict(method="refined", wb=1.0, wh=1.1, b=1.0,
                                                     d=9.0), "b"),
        (dict(form="companion"), "form"),
    ],
)
def test_bad_input_raises_value_error_naming_the_parameter(kwargs, name):
    kwargs = dict(alpha=0.5) | kwargs
    alpha = kwargs.pop("alpha")
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        oustaloup(alpha, **kwargs)
    if "form" not in kwargs:
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            oustaloup_zpk(alpha, **kwargs)


def test_bad_bank_specs_and_gl_input():
    for specs, match in [([], "non-empty"), ("e", "non-empty"), ([("e", "y")], r"specs\[0\]"),
                         ([("e", "y", 0.5), ("f", "y", 0.3)], "unique"),
                         ([("e", "y", 0.5), ("y", "z", 0.3)], "both"),
                         ([("e", "y", 1.2)], "alpha")]:
        with pytest.raises(ValueError, match=match):
            oustaloup_bank(specs)
    with pytest.raises(ValueError, match="h"):
        grunwald_letnikov([0.0, 1.0], 0.0, 0.5)
    with pytest.raises(ValueError, match="alpha"):
        grunwald_letnikov([0.0, 1.0], 0.1, math.nan)
    with pytest.raises(ValueError, match="finite"):
        grunwald_letnikov([0.0, math.inf], 0.1, 0.5)
    with pytest.raises(TypeError, match="alpha"):
        oustaloup("0.5")


# ----------------------------------------------------------------------------- plot and CLI
def test_plot_helper_returns_its_lines(tmp_path):
    lines = plot_bode_vs_ideal(oustaloup(0.5), 0.5, label="N=5")
    assert len(lines) == 4 and lines[0].get_label() == "N=5"
    axes = [line.axes for line in lines]
    assert axes[2].get_ylim()[1] < 1.0  # error panels zoomed on the inner band
    lines[0].figure.savefig(tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_cli_writes_figure_table_and_metadata(tmp_path, capsys):
    from supercav_ctrl.cli.main import main

    out = tmp_path / "frac"
    argv = ["fractional", "--alpha", "0.95", "-0.05", "--order", "3", "5", "--method",
            "oustaloup", "refined", "--signal-band", "0.1", "100", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("| alpha | method |") and "bode.png" in printed
    assert (out / "bode.png").stat().st_size > 10_000
    with open(out / "accuracy.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8
    for col in ("alpha", "method", "N", "wb", "wh", "max_mag_err_db_inner",
                "max_phase_err_deg_inner", "max_mag_err_db_centre", "max_phase_err_deg_centre",
                "max_mag_err_db_signal", "realization_rel_err", "step_rel_err"):
        assert col in rows[0]
    row = rows[3]  # alpha 0.95, refined, N = 5
    assert (row["alpha"], row["method"], row["N"]) == ("0.95", "refined", "5")
    ref = oustaloup_accuracy(0.95, method="refined", signal_band=(0.1, 100))
    assert float(row["max_phase_err_deg_inner"]) == pytest.approx(ref["max_phase_err_deg_inner"])
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["inputs"]["order"] == [3, 5] and meta["inputs"]["band"] == [1e-3, 1e3]
    assert {"control", "numpy", "scipy", "supercav_ctrl"} <= set(meta["versions"])
    assert meta["command_line"].startswith("supercav-ctrl fractional --alpha 0.95 -0.05")


@pytest.mark.parametrize("args, text", [
    (["--alpha", "1.5"], "alpha"), (["--alpha", "nan"], "alpha"),
    (["--alpha", "0.5", "--band", "10", "1"], "wh"),
    (["--alpha", "0.5", "--order", "0"], "--order"),
    (["--alpha", "0.5", "--signal-band", "10", "1"], "signal_band"),
    (["--alpha", "0.5", "--window", "1", "0.5"], "window"),
])
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, text):
    from supercav_ctrl.cli.main import main

    out = tmp_path / "never"
    assert main(["fractional", *args, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and text in err
    assert not out.exists()


def test_cli_quiet_prints_nothing(tmp_path, capsys):
    from supercav_ctrl.cli.main import main

    assert main(["fractional", "--alpha", "0.5", "--out", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert (tmp_path / "accuracy.csv").exists()


def test_docs_accuracy_table_is_what_the_subcommand_prints():
    """docs/fractional.md quotes the table of the documented command (realization column:
    bounded only, its last digits depend on the platform's rounding)."""
    from pathlib import Path

    from supercav_ctrl.report.fractional import summary_table

    text = (Path(__file__).resolve().parents[1] / "docs" / "fractional.md").read_text()
    start = text.index("<!-- accuracy-table")
    quoted = text[text.index("\n", start) + 1:text.index("<!-- /accuracy-table -->")].strip()
    rows = [oustaloup_accuracy(alpha, 1e-3, 1e3, N, method=method)
            for alpha in (0.95, -0.05) for method in METHODS for N in (3, 5, 7, 10)]
    fresh = summary_table(rows)
    col = fresh.splitlines()[0].split(" | ").index("ss vs zpk")
    for q, f in zip(quoted.splitlines(), fresh.splitlines(), strict=True):
        qc, fc = q.split(" | "), f.split(" | ")
        assert qc[:col] + qc[col + 1:] == fc[:col] + fc[col + 1:]
    assert max(r["realization_rel_err"] for r in rows) < 1e-8
