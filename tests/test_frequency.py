"""The loop in the frequency domain: margins of hand-computable loops, the user's LQR against
an independent computation, the prediction checked in the nonlinear loop, the exact
fractional operator, the describing-function prediction of chattering."""

import json
import math

import control as ct
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl.cli.main import main
from supercav_ctrl.engine import compile_system
from supercav_ctrl.loop.hardware import Hardware
from supercav_ctrl.model.errors import InputError
from supercav_ctrl.studies.chattering import predicted_chattering, simulated_chattering
from supercav_ctrl.studies.frequency import (
    holds,
    linearize_loop,
    loop_margins,
    margins,
    simulated_margin,
)

DESIGNED = sc.scenarios.step(shape="septic", time=1.0, pitch="flight-path", duration=4.0)
OMEGA = np.logspace(-2, 4, 2000)


def lqr():
    """The README's LQR (Q = diag(100, 4, 2500, 4), R = 100 I, trim feed-forward, tanh)."""
    lin = sc.linearize(planing=False)
    K, _, _ = ct.lqr(lin.A, lin.B[:, :2], np.diag([100, 4, 2500, 4]), 100 * np.eye(2))

    def law(t, x, u, params):
        xref = np.array([u[4], u[5] + 75.0 * u[6], u[6], u[7]])
        return 0.35 * np.tanh((lin.trim.inputs[:2] - params["gain"] * K @ (u[:4] - xref))
                              / 0.35)
    return ct.nlsys(None, law, params={"gain": 1.0}, name="lqr",
                    outputs=["delta_e", "delta_c"],
                    inputs=["z", "w", "theta", "q", "z_ref", "z_ref_dot", "theta_ref",
                            "theta_ref_dot"]), K, lin


def _of(sys):
    return lambda w: sys.frequency_response(w).complex.reshape(sys.noutputs, sys.ninputs, -1)


def test_margins_of_a_first_order_loop_are_the_hand_computed_ones():
    K = 4.0  # L = K/(s + 1): |L| = 1 at w = sqrt(K^2 - 1), PM = 180 - atan(w)
    L = ct.tf([K], [1, 1])
    m = margins(_of(ct.ss(L)), OMEGA)
    wc = math.sqrt(K * K - 1)
    pm = 180 - math.degrees(math.atan(wc))
    assert m["crossover_rad_s"] == pytest.approx(wc, rel=1e-9)
    assert m["phase_margin_deg"] == pytest.approx(pm, rel=1e-9)
    assert m["delay_margin_s"] == pytest.approx(math.radians(pm) / wc, rel=1e-9)
    assert m["gain_margin_db"] == math.inf
    gm, pm_ct, _sm, _wg, wc_ct, _ws = ct.stability_margins(L)
    assert (m["phase_margin_deg"], m["crossover_rad_s"]) == pytest.approx((pm_ct, wc_ct))
    assert m["disk_margin"] == pytest.approx(ct.disk_margins(L, OMEGA)[0], rel=1e-9)
    assert m["peak_sensitivity"] == pytest.approx(1.0, abs=1e-3)  # |1 + L| >= 1 here
    # 4/(s + 1)^3: the phase is -180 deg at w = sqrt(3), where |L| = 1/2
    L3 = ct.tf([4.0], [1, 3, 3, 1])
    m3 = margins(_of(ct.ss(L3)), OMEGA)
    gm3, pm3, *_ = ct.stability_margins(L3)
    assert m3["gain_margin_db"] == pytest.approx(20 * math.log10(2.0), rel=1e-9)
    assert m3["phase_crossover_rad_s"] == pytest.approx(math.sqrt(3), rel=1e-9)
    assert m3["gain_margin_db"] == pytest.approx(20 * math.log10(gm3), rel=1e-9)
    assert m3["phase_margin_deg"] == pytest.approx(pm3, rel=1e-9)


def test_two_loops_at_once_take_the_worse_of_two_decoupled_loops():
    L1, L2 = ct.ss(ct.tf([4.0], [1, 1])), ct.ss(ct.tf([10.0], [1, 0]))
    both = margins(_of(ct.append(L1, L2)), OMEGA)
    one, two = margins(_of(L1), OMEGA), margins(_of(L2), OMEGA)
    assert both["delay_margin_s"] == pytest.approx(min(one["delay_margin_s"],
                                                       two["delay_margin_s"]), rel=1e-9)
    assert two["delay_margin_s"] == pytest.approx(math.pi / 2 / 10.0, rel=1e-9)
    assert both["disk_margin"] == pytest.approx(min(one["disk_margin"], two["disk_margin"]))


@pytest.fixture(scope="module")
def lqr_linear():
    ctrl, K, lin = lqr()
    return linearize_loop(sc.closed_loop(ctrl), DESIGNED), K, lin


def test_lqr_margins_agree_with_an_independent_computation(lqr_linear):
    lin_loop, K, lin = lqr_linear
    rows = {r["loop"]: r for r in loop_margins(lin_loop, ("delta_e", "delta_c", "all"))}
    slope = 1 - np.tanh(lin.trim.inputs[:2] / 0.35) ** 2  # of the limiter at the trim
    A, B = lin.A, lin.B[:, :2]

    def L(w):  # at the plant input: L = diag(slope) K (sI - A)^-1 B
        G = np.linalg.solve(1j * w[:, None, None] * np.eye(4) - A, B)
        return np.moveaxis(slope[:, None] * K @ G, 0, -1)

    def loop_at_a_time(i):
        j = 1 - i

        def f(w):
            Lw = L(w)
            return (Lw[i, i] - Lw[i, j] * Lw[j, i] / (1 + Lw[j, j]))[None, None]
        return f
    for where, ev in (("delta_e", loop_at_a_time(0)), ("delta_c", loop_at_a_time(1)),
                      ("all", L)):
        ref = margins(ev, OMEGA)
        assert rows[where]["phase_margin_deg"] == pytest.approx(ref["phase_margin_deg"],
                                                                abs=1.5), where
        assert rows[where]["delay_margin_s"] == pytest.approx(ref["delay_margin_s"],
                                                              rel=0.03), where
    assert rows["all"]["delay_margin_s"] == pytest.approx(5.69e-3, rel=0.01)
    # the disk margins are python-control's (its structured singular value by slycot's
    # AB13MD for the two surfaces at once) of the same linearized loop
    for where in ("delta_e", "delta_c", "all"):
        dm = ct.disk_margins(lin_loop.transfer(where), OMEGA)[0]
        assert rows[where]["disk_margin"] == pytest.approx(dm, rel=1e-3), where
    # the block-by-block linearization is the compiled loop's own Jacobian
    import casadi as ca

    cs = compile_system(lin_loop.loop)
    X = ca.SX.sym("x", cs.nx)
    r = np.array([3, 3, 0, 0, 0, 0, 0, 0, 0, 0], dtype=float)
    J = ca.Function("j", [X], [ca.jacobian(cs.update(lin_loop.time, X, r, cs.pack(
        lin_loop.loop)), X)])(lin_loop.state)
    assert np.allclose(lin_loop._closed(())[0], np.array(J), rtol=1e-10, atol=1e-8)


def test_lqr_holds_at_0_8_and_is_lost_at_1_25_times_the_uniform_delay_margin(lqr_linear):
    lin_loop = lqr_linear[0]
    tau = next(r for r in loop_margins(lin_loop, ("all",)))["delay_margin_s"]
    ctrl = lin_loop.loop.controller
    runs = {f: sc.run(sc.closed_loop(ctrl, hardware=Hardware(delay=f * tau)), DESIGNED,
                      engine="casadi") for f in (0.8, 1.25)}
    assert holds(runs[0.8]) and not holds(runs[1.25])
    found = simulated_margin(lin_loop.loop, DESIGNED, "delay", tau, steps=4)
    assert 0.95 < found["ratio"] < 1.05


def test_the_exact_operator_replaces_each_oustaloup_filter():
    lin = linearize_loop(sc.closed_loop(sc.afosmc()), DESIGNED.replace(duration=2.0))
    assert lin.fractional and abs(lin.max_real_pole) < 1e-12  # the pitch adaptation: neutral
    bank = next(b for b in lin.loop.syslist if b.name == "afosmc_fractional")
    i = lin.loop.syslist.index(bank)
    w = np.array([0.1, 10.0, 300.0])
    col = sum(b.ninputs for b in lin.loop.syslist[:i])
    row = sum(b.noutputs for b in lin.loop.syslist[:i])
    G = lin._blocks_response(w, True)[:, row:row + bank.noutputs, col:col + bank.ninputs]
    d = bank.D  # zero: the feedthrough is in the core
    s = lin.loop.controller.settings
    from supercav_ctrl.controllers.afosmc import fractional_bank

    _b, (d_e, _d_edot, d_i) = fractional_bank(s, "x")
    e1, ie1 = bank.input_index["e1"], bank.output_index["Ie1_sp"]
    de1 = bank.output_index["De1_sp"]
    assert np.allclose(G[:, ie1, e1] + d_i, (1j * w) ** -s.beta, rtol=1e-12) and not d.any()
    assert np.allclose(G[:, de1, e1] + d_e, (1j * w) ** (1 - s.beta), rtol=1e-12)
    rows = {(r["loop"], r["operator"]): r for r in loop_margins(lin, ("all",))}
    exact, real = rows[("all", "exact")], rows[("all", "oustaloup")]
    assert exact["delay_margin_s"] == pytest.approx(real["delay_margin_s"], rel=0.01)


def test_the_ideal_sign_is_refused_for_the_describing_functions():
    with pytest.raises(InputError, match="describing functions"):
        linearize_loop(sc.closed_loop(sc.afosmc(switching="sign")), DESIGNED)


def test_describing_function_predicts_the_relays_limit_cycle():
    """One channel switching (the pitch gain k2 small): frequency and amplitudes within
    the 10 % the describing function promises for a well filtered loop."""
    st, hw = {"k1": 5.0, "k2": 0.2}, Hardware(bandwidth=20.0)
    scen = DESIGNED.replace(duration=3.0)
    p = predicted_chattering("afosmc", 1, hardware=hw, scenario=scen, settings=st)
    s = simulated_chattering("afosmc", 1, hardware=hw, scenario=scen, settings=st, window=2.0)
    assert s["status"] == "ok"
    assert s["frequency_rad_s"] == pytest.approx(p["frequency_rad_s"], rel=0.05)
    assert s["s_amplitude"] == pytest.approx(p["s_amplitude"], rel=0.10)
    assert s["fin_amplitude"] == pytest.approx(p["fin_amplitude"], rel=0.10)


def test_cli_margins_writes_its_files(tmp_path):
    out = tmp_path / "m"
    assert main(["margins", "--controller", "state-feedback", "--reference-shape", "septic",
                 "--pitch", "flight-path", "--duration", "3", "--quiet", "--out", str(out)]) == 0
    text = (out / "margins.csv").read_text().splitlines()
    assert text[0].startswith("controller,loop,operator,gain_margin_db")
    assert [line.split(",")[1] for line in text[1:]] == ["delta_e", "delta_c", "all", "z"]
    assert ",inf," in text[1]  # an infinite gain margin is written inf
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["files"]["margins.csv"]["columns"]["delay_margin_s"]["unit"] == "s"
    assert (out / "bode.png").stat().st_size > 10_000 and (out / "nyquist.png").exists()
