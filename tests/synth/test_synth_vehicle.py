"""Car: wheel loads, force split, wheel speeds and brake power against hand balances."""

from __future__ import annotations

import numpy as np
import pytest

from tyrefit.vehicle import Car, VehicleError

CAR = Car()
G = CAR.gravity


def test_static_loads():
    fx, fy, fz = CAR.forces(0.0, 0.0, 0.0)
    assert fz.sum() == pytest.approx(CAR.mass * G, rel=1e-12)
    assert fz[0] + fz[1] == pytest.approx(CAR.weight_front * CAR.mass * G, rel=1e-12)
    assert fz[0] == fz[1] and fz[2] == fz[3]
    # 740 kg, 46 % front: about 1.67 kN per front and 1.96 kN per rear wheel
    assert fz[0] == pytest.approx(0.5 * 0.46 * 740 * 9.81) and fz[2] == pytest.approx(0.5 * 0.54 * 740 * 9.81)
    assert not fx.any() and not fy.any()


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(1)
    v = rng.uniform(10.0, 90.0, 500)
    ay = rng.uniform(-30.0, 30.0, 500)
    ax = rng.uniform(-40.0, 12.0, 500)
    mass = rng.uniform(720.0, 745.0, 500)
    return v, ax, ay, mass


def test_balances(states):
    v, ax, ay, mass = states
    fx, fy, fz = CAR.forces(v, ax, ay, mass)
    lift = 0.5 * 1.2 * 4.5 * v ** 2
    drag = 0.5 * 1.2 * 1.4 * v ** 2
    assert np.allclose(fz.sum(-1), mass * G + lift, rtol=1e-12)
    assert np.allclose(fy.sum(-1), mass * ay, rtol=1e-12, atol=1e-9)
    assert np.allclose(fx.sum(-1), mass * ax + drag, rtol=1e-12, atol=1e-9)
    # roll moment: the load moved to the right-hand wheels (y < 0) balances m ay h
    assert np.allclose(-(fz * CAR.wheel_y).sum(-1), mass * ay * CAR.cog_height, rtol=1e-9)
    # pitch moment: the loads' moment about the centre of gravity, less the static and aero
    # parts, balances the tyre forces at the ground, sum(Fx) h
    static = CAR.forces(v, -drag / mass, 0.0, mass)[2]
    assert np.allclose(-((fz - static) * CAR.wheel_x).sum(-1), fx.sum(-1) * CAR.cog_height, rtol=1e-9)
    # yaw moment balance of the axle lateral forces
    assert np.allclose((fy * CAR.wheel_x).sum(-1), 0.0, atol=1e-6)


def test_force_split(states):
    v, ax, ay, mass = states
    fx, fy, fz = CAR.forces(v, ax, ay, mass)
    braking = fx.sum(-1) < 0
    front = fx[:, :2].sum(-1)
    assert np.allclose(front[braking] / fx[braking].sum(-1), CAR.brake_bias)
    assert np.allclose(fx[braking, 0], fx[braking, 1]) and np.allclose(fx[braking, 2], fx[braking, 3])
    assert not front[~braking].any()  # rear-wheel drive
    # lateral force shared in proportion to load on each axle
    assert np.allclose(fy[:, 0] / fz[:, 0], fy[:, 1] / fz[:, 1])
    assert np.allclose(fy[:, 2] / fz[:, 2], fy[:, 3] / fz[:, 3])
    # differential: open = equal drive force, locked = in proportion to load
    for lock, expect in ((0.0, lambda f, z: f[:, 2] - f[:, 3]), (1.0, lambda f, z: f[:, 2] / z[:, 2] - f[:, 3] / z[:, 3])):
        car = Car(diff_lock=lock)
        f, _, z = car.forces(v, np.abs(ax), ay, mass)
        assert np.allclose(expect(f, z), 0.0, atol=1e-9)


def test_wheel_speeds_and_brake_power():
    v, kappa = np.array([50.0, 50.0, 30.0]), np.array([0.0, 0.01, -0.02])
    ws = CAR.wheel_states(v, np.array([0.0, 0.0, -30.0]), kappa)
    assert np.allclose(ws.wheel_vx[0], 50.0)  # straight line: every wheel at the car's speed
    left_turn = ws.wheel_vx[1]
    r = 50.0 * 0.01
    assert left_turn[3] - left_turn[2] == pytest.approx(r * CAR.track_rear)  # inner rear slower
    assert left_turn[1] > left_turn[0]
    # steered fronts: |wheel velocity| cos(alpha), within 1 % of speed -/+ r t / 2 at 2.5 g
    assert np.allclose(left_turn[:2], 50.0 + np.array([-1, 1]) * r * CAR.track_front / 2, rtol=1e-2)
    # braking in a right-hand bend: brake power = -Fx u_n (1 + kappa); with the tyre's
    # sliding power it makes up all of -Fx u_n
    b = ws.corner("FL")
    assert b["brake_power"][2] == pytest.approx(-b["fx"][2] * b["wheel_vx"][2] * (1 + b["slip_ratio"][2]))
    total = ws.brake_power[2] + ws.fx[2] * ws.slip_ratio[2] * ws.wheel_vx[2]
    assert np.allclose(total, -ws.fx[2] * ws.wheel_vx[2])
    assert not ws.brake_power[:2].any() and np.all(ws.brake_power >= 0)
    assert np.all(np.sign(ws.slip_angle[1]) == 1) and np.all(np.sign(ws.slip_angle[2]) == -1)


def test_bad_car_parameters():
    with pytest.raises(VehicleError, match="weight_front"):
        Car(weight_front=1.2)
    with pytest.raises(VehicleError, match="mass"):
        Car(mass=-1.0)
    with pytest.raises(VehicleError, match="diff_lock"):
        Car(diff_lock=2.0)
