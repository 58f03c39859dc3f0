"""Law systems under python-control: outputs asked for alone cost no update.

python-control evaluates a sampled-data interconnection's outputs several
times per sample, with trial inputs, and its update once.  A discretized
plant's update is a whole RK4 sample (substeps x 4 right-hand sides), its
output the continuous law's at the sample instant: the output must not run
the RK4, and must equal what the full law returns.
"""

import numpy as np

import supercav_ctrl as sc
from supercav_ctrl.model.discretize import rk4_discretize


def _counted_decay():
    """x' = -a x + u, y = (x, x + 2u): a continuous law that counts its evaluations."""
    calls = [0]

    def law(t, x, u, p, ops):
        calls[0] += 1
        return [-p["a"] * x[0] + u[0]], [x[0], x[0] + 2 * u[0]]

    sys = sc.lawsys(law, inputs=["u"], outputs=["y", "yu"], states=["x"], params={"a": 3.0},
                    name="decay")
    return sys, calls


def test_outputs_of_a_discretized_law_do_not_run_its_update():
    sys, calls = _counted_decay()
    held = rk4_discretize(sys, 0.01, substeps=5)
    params = dict(held.params)  # python-control passes one dict through a run
    x = np.array([0.7])
    for u in (0.0, 0.5, -1.0):  # trial inputs, as python-control's fixed-point iteration
        y = held.outfcn(0.0, x, np.array([u]), params)
        np.testing.assert_array_equal(y, [0.7, 0.7 + 2 * u])
    assert calls[0] == 3  # one continuous evaluation each, no RK4 sample
    calls[0] = 0
    x1 = held.updfcn(0.0, x, np.array([0.5]), params)
    assert calls[0] == 5 * 4  # the update: substeps x 4 stages
    # the update is the RK4 sample of the continuous law: the exact solution to O(h^5)
    a, h = 3.0, 0.01
    exact = np.exp(-a * h) * 0.7 + 0.5 / a * (1 - np.exp(-a * h))
    assert abs(x1[0] - exact) < 1e-12
    # outputs asked for at the point just updated reuse that evaluation
    calls[0] = 0
    np.testing.assert_array_equal(held.outfcn(0.0, x, np.array([0.5]), params), [0.7, 1.7])
    assert calls[0] == 0


def test_digital_loop_runs_one_rk4_sample_per_step():
    """On the closed loop the plant's RK4 runs once per sample (python-control used to run
    it at every output request: six times per sample on the AFOSMC loop)."""
    from supercav_ctrl.model import discretize as disc

    loop = sc.closed_loop(sc.discretize(sc.state_feedback(), 1e-3))
    scen = sc.scenarios.step(duration=0.05)
    real = disc.rk4
    count = [0]

    def counted(*args, **kw):
        count[0] += 1
        return real(*args, **kw)

    disc.rk4 = counted
    try:
        resp = sc.simulate(loop, scen)
    finally:
        disc.rk4 = real
    samples = resp.time.size
    assert count[0] <= samples


def test_discretize_refuses_a_transfer_function_and_keeps_a_static_block():
    """A TransferFunction is not an IO block the loop samples (it has no states to read): a
    TypeError, not a 1/(z + 1) with the continuous coefficients."""
    import control as ct
    import pytest

    from supercav_ctrl.model.discretize import discretize

    with pytest.raises(TypeError, match="TransferFunction"):
        discretize(ct.tf([1], [1, 1]), 0.1)
    gain = ct.ss([], [], [], [[2.0]], name="gain")
    held = discretize(gain, 0.1)
    assert held.dt == 0.1 and held.nstates == 0 and float(held.D[0, 0]) == 2.0
