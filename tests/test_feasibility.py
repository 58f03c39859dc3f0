"""Time-optimal depth changes: the optimizer's manoeuvre checked by an independent integrator."""

import numpy as np
import pytest

from supercav_ctrl.studies.feasibility import minimum_time_manoeuvre


def test_minimum_time_without_planing_is_verified_and_monotone():
    fast = minimum_time_manoeuvre(3.0, delta_max=0.35, planing=False, N=60)
    slow = minimum_time_manoeuvre(3.0, delta_max=0.2, planing=False, N=60)
    coarse = minimum_time_manoeuvre(3.0, delta_max=0.2, planing=False, N=30)
    for m in (fast, slow):
        assert m.status == "Solve_Succeeded"
        assert m.verify_error < 5e-6  # LSODA lands on the optimizer's states
        np.testing.assert_allclose(m.states[:, -1], [3.0, 0, 0, 0], atol=1e-8)
        np.testing.assert_allclose(m.states[:, 0], 0.0, atol=1e-12)
        assert np.max(np.abs(m.inputs)) <= m.settings["delta_max"] + 1e-8
    assert fast.duration < slow.duration  # more authority, faster
    # the defect is RK4's: halving the interval divides it by about 2^4
    assert coarse.verify_error / slow.verify_error > 8
    # (a coarser control grid is a smaller search space: slightly slower, never faster)
    assert slow.duration <= coarse.duration < 1.01 * slow.duration


def test_bad_arguments():
    with pytest.raises(ValueError, match="delta_max"):
        minimum_time_manoeuvre(delta_max=0.0)
    with pytest.raises(ValueError, match="N = 2"):
        minimum_time_manoeuvre(N=2)
