"""The engine's own integrator (``integrator="ndf"``, engine/ndf.py): accuracy against cvodes at
tight tolerance on every scenario and controller (and a user's), the breakpoint semantics of
the cvodes chain, its numerics, failures, threads, pickling, the disk cache and the sweep."""

import pickle

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.engine import get_simulator
from supercav_ctrl.engine.ndf import NDFLibrary, lu_pattern
from supercav_ctrl.model.domain import SimulationDiverged
from supercav_ctrl.model.errors import InputError
from supercav_ctrl.runs.metrics import compute_metrics

pytestmark = pytest.mark.skipif(not __import__("shutil").which("cc")
                                and not __import__("shutil").which("gcc"),
                                reason="the ndf integrator needs a C compiler")

#: What integrating at rtol = atol = 1e-6 may cost each metric against rtol 1e-10 / atol
#: 1e-12 (relative; measured: the integral criteria within 1e-6, the peak planing force
#: within 4e-5, the final error 1.3e-5, the steady-state error at rest 2e-4 of its 0.01 %
#: floor, the STWSMC's chattering 6.6 % on the disturbance -- cvodes itself at 1e-6: 7.3 %).
TOL = {"iae": 1e-5, "ise": 1e-5, "itae": 1e-5, "peak_planing_force": 1e-4,
       "final_error": (1e-3, 1e-4), "steady_state_error": (1e-2, 1e-2)}


def _user_lqr():
    from test_user_controller import lqr_controller

    return lqr_controller()


CONTROLLERS = {"afosmc": sc.afosmc, "stwsmc": sc.stwsmc, "sf": sc.state_feedback,
               "user-lqr": _user_lqr}
SCENARIOS = {"step": lambda **kw: scenarios.step(duration=6.0, **kw),
             "disturbance": lambda **kw: scenarios.disturbance(duration=6.0, **kw),
             "mass_change": lambda **kw: scenarios.mass_change(duration=6.0, **kw)}


@pytest.mark.parametrize("scen", list(SCENARIOS))
@pytest.mark.parametrize("ctrl", list(CONTROLLERS))
def test_every_metric_agrees_with_cvodes_at_tight_tolerance(ctrl, scen):
    """An independent integrator (cvodes at 1e-10 / 1e-12) on every scenario -- one
    segment, a disturbance switched on and off, twelve payload changes -- for the three
    controllers and a user's numpy LQR (on the shaped reference it was designed for): the
    metrics to their accuracy at 1e-6, the
    final depth to 0.1 mm, the chattering to 7 %."""
    loop = sc.closed_loop(CONTROLLERS[ctrl]())
    # a user's LQR on the reference it was designed for (it loses the raw step)
    shape = {"shape": "septic", "time": 1.0, "pitch": "flight-path"} if ctrl == "user-lqr" \
        else {}
    s = SCENARIOS[scen](**shape)
    tight = compute_metrics(sc.simulate(loop, s, engine="casadi", rtol=1e-10, atol=1e-12))
    r = sc.simulate(loop, s, engine="casadi", integrator="ndf")
    m = compute_metrics(r)
    for key, tol in TOL.items():
        floor, rel = tol if isinstance(tol, tuple) else (0.0, tol)
        assert abs(m[key] - tight[key]) <= rel * max(abs(tight[key]), floor), (key, m[key],
                                                                                tight[key])
    assert m["chattering"] == pytest.approx(tight["chattering"], rel=0.07, abs=1e-3)
    assert r.numerics["solver"].startswith("ndf") and r.numerics["steps"] > 0
    assert r.numerics["breakpoints"] == list(s.breakpoints)


def test_the_c_integrator_is_scipys_bdf_step_for_step():
    """The port against scipy's own BDF on a stiff van der Pol oscillator (mu = 50): the
    same right-hand-side calls, Jacobians and factorizations -- the same steps -- and the
    same solution to rounding, from the same first step."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 2)  # p: mu, segment start
    ode = ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0])
    P = ca.SX.sym("P", 1)
    lib = NDFLibrary({"t": t, "x": x, "p": p, "ode": ode},
                     ca.Function("y", [t, x, P], [ca.vertcat(x[0], P[0] * x[1])]))
    T = np.linspace(0.0, 3.0, 31)[1:]
    X = np.empty((T.size, 2))
    rc, stats, reached = lib.segment(np.array([2.0, 0.0]), np.array([50.0, 0.0]), T, 1e-6,
                                     1e-6, 10_000, X)
    f = ca.Function("f", [t, x, p], [ode])
    J = ca.Function("J", [t, x, p], [ca.jacobian(ode, x)])
    pv = np.array([50.0, 0.0])
    ref = solve_ivp(lambda tt, y: np.array(f(tt, y, pv)).ravel(), (0.0, 3.0), [2.0, 0.0],
                    method="BDF", rtol=1e-6, atol=1e-6, t_eval=T,
                    jac=lambda tt, y: np.array(J(tt, y, pv)))
    assert rc == 0 and reached == 3.0 and stats[4] == T.size
    assert (stats[0], stats[1], stats[2]) == (ref.nfev, ref.njev, ref.nlu)
    np.testing.assert_allclose(X, ref.y.T, rtol=0, atol=1e-12)
    Y = lib.outputs(np.r_[0.0, T], np.vstack([[2.0, 0.0], X]), np.array([[3.0]]),
                    np.zeros(T.size + 1, dtype=np.int32), np.empty((T.size + 1, 2)))
    np.testing.assert_array_equal(Y[1:, 1], 3.0 * X[:, 1])


def test_the_same_states_and_outputs_as_the_cvodes_chain_at_every_sample():
    """States within the integration error everywhere; the outputs at a breakpoint sample
    are evaluated with the next segment's numbers, as the cvodes chain does: the
    disturbance force is on at exactly t = 3 s in both."""
    loop = sc.closed_loop(sc.afosmc())
    s = scenarios.disturbance(duration=4.0)
    a = sc.simulate(loop, s, engine="casadi", rtol=1e-10, atol=1e-12)
    b = sc.simulate(loop, s, engine="casadi", integrator="ndf", rtol=1e-9, atol=1e-11)
    assert b.time.tolist() == a.time.tolist() and b.output_labels == a.output_labels
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-6)
    k = int(np.argmin(np.abs(a.time - 3.0)))
    f = a.output_labels.index("dist_force")
    assert a.outputs[f, k] != 0.0 and b.outputs[f, k] == a.outputs[f, k]
    assert b.outputs[f, k - 1] == a.outputs[f, k - 1] == 0.0


def test_the_newton_matrix_pattern_and_its_fill():
    """Elimination without pivoting in the natural order: an arrow matrix with its dense
    row and column last has no fill, first fills everything below and right."""
    import casadi as ca

    n = 5
    last = np.eye(n, dtype=bool)
    last[-1, :] = last[:, -1] = True
    (_lptr, lidx, _uptr, uidx), fill = lu_pattern(ca.sparsify(ca.DM(last.astype(float)))
                                                  .sparsity(), n)
    assert fill == 0 and lidx.tolist() == [4, 4, 4, 4] and uidx.tolist() == [4, 4, 4, 4]
    first = np.eye(n, dtype=bool)
    first[0, :] = first[:, 0] = True
    _, fill = lu_pattern(ca.sparsify(ca.DM(first.astype(float))).sparsity(), n)
    assert fill == (n - 1) ** 2 - (n - 1)


def test_a_diverging_run_is_reported_with_its_time():
    """The divergence guard of the loop's right-hand side and the verdict hold for this
    integrator too: the same time as cvodes, to the recording grid."""
    from supercav_ctrl import DivergenceBounds

    loop = sc.closed_loop(sc.afosmc(), bounds=DivergenceBounds(w=1.0))  # w reaches ~1.9 m/s
    s = scenarios.step(duration=2.0)
    with pytest.raises(SimulationDiverged) as cv:
        sc.simulate(loop, s, engine="casadi")
    with pytest.raises(SimulationDiverged) as nd:
        sc.simulate(loop, s, engine="casadi", integrator="ndf")
    assert abs(nd.value.time - cv.value.time) <= 2 * s.output_dt and "|w|" in nd.value.reason
    assert nd.value.response.time[-1] == nd.value.time


def test_a_run_the_integrator_gives_up_on_is_a_failure_with_its_time():
    """At most ``max_num_steps`` steps between two records, as cvodes: one step is too few
    at the start of the step response, for both integrators."""
    from supercav_ctrl.model.domain import SimulationFailed

    loop = sc.closed_loop(sc.state_feedback())
    s = scenarios.step(duration=1.0)
    for integrator in ("cvodes", "ndf"):
        with pytest.raises(SimulationFailed) as err:
            sc.simulate(loop, s, engine="casadi", integrator=integrator, max_num_steps=1)
        assert 0.0 <= err.value.time < 0.01, integrator
    with pytest.raises(SimulationFailed, match="too many steps"):
        sc.simulate(loop, s, engine="casadi", integrator="ndf", max_num_steps=1)


def test_threads_pickling_and_the_disk_cache_give_the_same_numbers(tmp_path, monkeypatch):
    loop = sc.closed_loop(sc.state_feedback())
    s = scenarios.step(duration=2.0)
    sim = get_simulator(loop, s, integrator="ndf")
    runner = sim.runner(("z", "delta_e"))
    x0, p = loop.initial_state(), sim.pack()
    inputs = [runner.inputs(s)] * 4
    ps = np.array([p, p * 1.0, p, p])
    (one,) = runner.run(x0[None], p[None], inputs[:1])
    (four,) = runner.run(np.tile(x0, (4, 1)), ps, inputs, threads=2)
    for j in range(4):
        assert np.array_equal(four[j], one[0])
    again = pickle.loads(pickle.dumps(runner))
    assert np.array_equal(again.run(x0[None], p[None], inputs[:1])[0], one)
    # a second library of the structure comes from the disk cache
    lib = NDFLibrary(sim._dae, sim._yfun)
    assert lib.from_cache and lib.key == sim.ndf_library().key
    monkeypatch.setenv("SUPERCAV_CTRL_CACHE", str(tmp_path / "cold"))
    assert not NDFLibrary(sim._dae, sim._yfun).from_cache
    assert any(f.name.endswith(".ndf.z") for f in (tmp_path / "cold").iterdir())


def test_a_sweep_point_is_the_single_run_bit_for_bit():
    s = scenarios.step(duration=3.0)
    table = sc.sweep("afosmc", s, {"beta": [0.1, 0.3]}, progress=False, integrator="ndf")
    for row in table.rows:
        r = sc.simulate(sc.closed_loop(sc.afosmc(beta=row["beta"])), s, engine="casadi",
                        integrator="ndf")
        assert row["status"] == "ok" and row["iae"] == compute_metrics(r)["iae"]


def test_bad_integrator_and_no_gradients_are_clear_errors():
    loop = sc.closed_loop(sc.state_feedback())
    with pytest.raises(InputError, match="integrator = 'rk4' is unknown for engine 'casadi'; "
                                         "valid: 'ndf', 'cvodes', 'hold'"):
        sc.simulate(loop, scenarios.step(duration=1.0), engine="casadi", integrator="rk4")
    with pytest.raises(InputError, match="has no gradients"):
        sc.tune("afosmc", scenarios.step(duration=1.0), free=("lambda1",), search="ipopt",
                integrator="ndf")


def test_without_a_compiler_the_error_says_so(tmp_path, monkeypatch):
    """A structure not in the disk cache needs a C compiler: a one-line error naming the way
    out, not a traceback from the build."""

    sim = get_simulator(sc.closed_loop(sc.state_feedback()), scenarios.step(duration=1.0))
    monkeypatch.setenv("SUPERCAV_CTRL_CACHE", str(tmp_path / "empty"))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(sc.engine.cache.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="needs a C compiler .*use integrator='cvodes'"):
        NDFLibrary(sim._dae, sim._yfun)
