"""Tyre: load-sensitive friction, Magic-Formula slip curve and its exact inverse, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tyrefit.vehicle import Tyre, VehicleError


def test_friction_is_load_sensitive_in_the_f1_range():
    tyre = Tyre()
    fz = np.array([1500.0, 4000.0, 9000.0])
    mu = tyre.mu(fz)
    assert np.all(np.diff(mu) < 0)  # higher grip at lower load
    assert 1.6 <= mu.min() and mu.max() <= 1.85
    assert tyre.mu(4000.0) == pytest.approx(tyre.mu_nominal)
    assert tyre.peak_force(-100.0) == 0.0  # a wheel off the ground has no grip
    assert tyre.peak_force(5000.0, grip=1.01) == pytest.approx(1.01 * tyre.mu(5000.0) * 5000.0)


@pytest.mark.parametrize("tyre", [Tyre(), Tyre(shape=1.3, stiffness_ratio=1.3 * math.tan(math.pi / 2.6)),
                                  Tyre(shape=1.5, stiffness_ratio=3.0), Tyre(peak_slip_angle=0.1)])
def test_inverse_reproduces_the_forces_below_the_peak(tyre):
    fz = 6000.0
    d = tyre.peak_force(fz)
    share = np.linspace(0.0, 0.999, 400)
    for angle in (0.0, 0.4, 1.3, 2.5, -2.0, math.pi):
        fx, fy = share * d * math.cos(angle), share * d * math.sin(angle)
        alpha, kappa = tyre.slips(fx, fy, fz)
        fx2, fy2 = tyre.forces(alpha, kappa, fz)
        assert np.allclose(fx2, fx, atol=1e-6 * d) and np.allclose(fy2, fy, atol=1e-6 * d)


def test_sign_conventions_and_peak():
    tyre = Tyre()
    fz = 5000.0
    d = tyre.peak_force(fz)
    alpha, kappa = tyre.slips(np.array([-0.5 * d, 0.5 * d, 0.0]), np.array([0.0, 0.0, 0.5 * d]), fz)
    assert kappa[0] < 0 < kappa[1]  # braking / driving
    assert alpha[2] > 0  # Fy to the left <=> positive slip angle
    assert alpha[0] == 0 and alpha[1] == 0 and kappa[2] == 0
    # the peak sits at the peak slips
    fx, _ = tyre.forces(0.0, tyre.peak_slip_ratio, fz)
    _, fy = tyre.forces(tyre.peak_slip_angle, 0.0, fz)
    assert fx == pytest.approx(d) and fy == pytest.approx(d)
    a_near, k_near = tyre.slips(0.0, 0.9999 * d, fz)
    assert a_near == pytest.approx(tyre.peak_slip_angle, rel=0.02)
    # a demand above the friction circle returns the peak slip, not a failure
    a_over, _ = tyre.slips(0.0, 2.0 * d, fz)
    assert a_over == pytest.approx(tyre.peak_slip_angle, rel=1e-3)
    assert np.all(np.isfinite(tyre.slips(1000.0, 1000.0, 0.0)))


def test_default_curve_is_concave_and_soft():
    """The calibrated curve is physical (concave up to the peak) and slides at part load."""
    tyre = Tyre()
    x = np.linspace(0.0, 1.0, 2001)
    fx, _ = tyre.forces(0.0, x * tyre.peak_slip_ratio, 5000.0)
    assert np.all(np.diff(fx, 2) <= 1e-9 * fx.max())
    _, kappa = tyre.slips(0.5 * tyre.peak_force(5000.0), 0.0, 5000.0)
    assert 0.25 < kappa / tyre.peak_slip_ratio < 0.4  # a plain sin(C atan(Bx)) curve gives about 0.17


@pytest.mark.parametrize("kw", [dict(shape=2.5), dict(stiffness_ratio=0.5), dict(peak_slip_angle=0.0),
                                dict(mu_nominal=float("nan")), dict(load_sensitivity=-0.1),
                                dict(shape=1.9, stiffness_ratio=6.0)])
def test_bad_parameters_are_refused(kw):
    with pytest.raises(VehicleError):
        Tyre(**kw)
