"""The smooth car of the optimiser reproduces the synthetic generator's Car."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tyrefit.race.vehicle import SmoothCar
from tyrefit.vehicle import Car


def _wheels_fn(sc: SmoothCar):
    v, F, k = ca.SX.sym("v"), ca.SX.sym("F"), ca.SX.sym("k")
    g = ca.SX.sym("g", 4)
    w = sc.wheels(v, F, k, [g[i] for i in range(4)])
    names = ("fz", "fx", "fy", "slip_angle", "slip_ratio", "share")
    return ca.Function("w", [v, F, k, g], [ca.vertcat(*w[n]) for n in names]), names


@pytest.mark.parametrize("v, ax, kappa", [(30.0, 0.0, 0.02), (60.0, 5.0, -0.004), (80.0, -30.0, 0.001),
                                          (45.0, -15.0, -0.008)])
def test_loads_and_forces_match_car(v, ax, kappa):
    car = Car()
    sc = SmoothCar(car)
    fn, names = _wheels_fn(sc)
    F = car.mass * ax + car.drag(v)
    out = dict(zip(names, (np.asarray(o).ravel() for o in fn(v, F, kappa, [0.95] * 4))))
    fx, fy, fz = car.forces(v, ax, v * v * kappa)
    assert out["fz"] == pytest.approx(fz, rel=1e-9)
    assert out["fy"] == pytest.approx(fy, rel=1e-9)
    assert out["fx"] == pytest.approx(fx, abs=2.0)  # the smooth drive/brake split (1 N wide)
    ws = car.wheel_states(v, ax, kappa, grip=0.95)
    share = np.hypot(fx, fy) / car.tyre.peak_force(fz, 0.95)
    ok = share < 0.98
    peak = np.array([car.tyre.peak_slip_angle, car.tyre.peak_slip_ratio])
    assert np.abs(out["slip_angle"] - ws.slip_angle)[ok].max(initial=0) < 2e-4 * peak[0]
    assert np.abs(out["slip_ratio"] - ws.slip_ratio)[ok].max(initial=0) < 2e-4 * peak[1] + 1e-4 * np.abs(fx).max() / 1e5
    assert out["share"] == pytest.approx(share, abs=1e-6)


def test_inverse_slip_curve_accuracy():
    car = Car()
    sc = SmoothCar(car)
    fx, fy, fz, g = (ca.SX.sym(n) for n in ("fx", "fy", "fz", "g"))
    f = ca.Function("f", [fx, fy, fz, g], list(sc.slips(fx, fy, fz, g)))
    worst = 0.0
    for share in (0.05, 0.5, 0.9, 0.98):
        for th in np.linspace(0, 2 * np.pi, 9):
            D = car.tyre.peak_force(5000.0, 0.9)
            a, k, _ = f(share * D * np.cos(th), share * D * np.sin(th), 5000.0, 0.9)
            a0, k0 = car.tyre.slips(share * D * np.cos(th), share * D * np.sin(th), 5000.0, 0.9)
            worst = max(worst, abs(float(a) - a0) / car.tyre.peak_slip_angle, abs(float(k) - k0) / car.tyre.peak_slip_ratio)
    assert worst < 2e-4
    # finite derivatives beyond the circle (an infeasible iterate)
    J = ca.Function("J", [fx, fy, fz, g], [ca.jacobian(ca.vertcat(*sc.slips(fx, fy, fz, g)[:2]), ca.vertcat(fx, fy))])
    assert np.all(np.isfinite(np.asarray(J(2e4, 1e4, 3000.0, 0.9))))
