"""The stall rule of the race solver's iteration callback, on hand-made iterates."""

from __future__ import annotations

import numpy as np
import pytest

from tyrefit.race.ipopt import IterationMonitor


def _callback(**kw):
    # two variables (x0 in [0, 10], x1 free), one inequality g <= 0, one equality g = 0
    return IterationMonitor(2, 2, np.array([-np.inf, 0.0]), np.array([0.0, 0.0]), None, lbx=np.array([0.0, -np.inf]),
                     ubx=np.array([10.0, np.inf]), **kw)


def _iterate(cb, f, lam_g0, lam_x0=-0.01, g=(-0.5, 0.0)):
    x = np.array([2.0, 5.0])
    return cb.eval([x, np.array(f), np.array(g), np.array([lam_x0, 0.0]), np.array([lam_g0, 3.0]), np.zeros(0)])


def test_duality_gap_by_hand():
    cb = _callback()
    _iterate(cb, 1.0, 0.1)
    # lower bound of x0: 0.01 * (2 - 0); inequality: 0.1 * (0 - (-0.5)); the equality and the free
    # variable contribute nothing
    assert cb.gap == pytest.approx(0.02 + 0.05, rel=1e-12)
    _iterate(cb, 1.0, 0.1, lam_x0=+0.01)  # a positive multiplier belongs to the upper bound: 0.01 * (10 - 2)
    assert cb.gap == pytest.approx(0.08 + 0.05, rel=1e-12)


def test_stall_rule_waits_for_a_small_duality_gap():
    """A flat objective on a barrier plateau (large gap) must not stop IPOPT; once the gap is small it does."""
    cb = _callback(stall_iter=3, stall_tol=1e-3, stall_viol=1e-5, stall_gap=1e-3)
    out = [_iterate(cb, 100.0, 0.1, lam_x0=-1e-5)[0] for _ in range(15)]
    assert out == [0] * 15 and cb.stalled_at is None
    out = [_iterate(cb, 100.0, 1e-4, lam_x0=-1e-5)[0] for _ in range(2)]
    assert out[-1] == 1 and cb.stalled_at == 16
    assert cb.gap == pytest.approx(1e-4 * 0.5 + 1e-5 * 2.0)


def test_stall_rule_needs_feasibility_and_a_flat_objective():
    cb = _callback(stall_iter=3, stall_tol=1e-3, stall_viol=1e-5)
    assert [_iterate(cb, 100.0, 1e-4, g=(-0.5, 1e-3))[0] for _ in range(15)] == [0] * 15  # equality violated
    cb = _callback(stall_iter=3, stall_tol=1e-3, stall_viol=1e-5)
    assert [_iterate(cb, 100.0 - 0.01 * k, 1e-4)[0] for k in range(15)] == [0] * 15  # still improving
