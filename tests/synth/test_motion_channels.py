"""The motion channels the generator writes beside the wheel inputs (what a logger without force channels
records): consistent with the lap simulation, the car's suspension and the tyre, with the stated noise."""

from __future__ import annotations

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.io.schema import CORNERS
from tyrefit.synth.generator import ImuSpec, generate
from tyrefit.synth.lapsim import solve_stint
from tyrefit.vehicle import Car


@pytest.fixture(scope="module")
def clean():
    return generate(1, seed=4, imu=ImuSpec(0.0, 0.0, 0.0, 0.0, 0.0))


def test_accelerations_and_yaw_rate_are_the_lap_simulations(clean):
    f = clean.frame
    sol = solve_stint(1, seed=clean.truth["lapsim"]["seed"])
    st = sol.states_at(f["time"].to_numpy())
    np.testing.assert_allclose(f["accel_x"], st["accel"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(f["accel_y"], st["speed"] ** 2 * st["curvature"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f["yaw_rate"], st["speed"] * st["curvature"], rtol=1e-12, atol=1e-15)
    # sum of the lateral tyre forces is m ay (mass of lap 1)
    fy = f[[f"fy_{c}" for c in CORNERS]].sum(axis=1)
    np.testing.assert_allclose(fy, 740.0 * f["accel_y"], rtol=1e-9, atol=1e-6)


def test_wheel_speeds_dampers_and_steering_follow_the_car(clean):
    car, f = Car(), clean.frame
    for c in CORNERS:
        kappa = (f[f"wheel_speed_{c}"] * car.tyre.radius - f[f"wheel_vx_{c}"]) / f[f"wheel_vx_{c}"]
        np.testing.assert_allclose(kappa, f[f"slip_ratio_{c}"], rtol=1e-9, atol=1e-12)
    damper = np.stack([f[f"damper_{c}"] for c in CORNERS], axis=-1)
    w = car.mass * car.gravity
    static = np.array([0.23 * w, 0.23 * w, 0.27 * w, 0.27 * w])
    fz = np.stack([f[f"fz_{c}"] for c in CORNERS], axis=-1)
    np.testing.assert_allclose(static + car.suspension.load_change(damper), fz, rtol=1e-9)
    # heave of the front axle under downforce alone: on the straight at top speed the dampers are compressed
    fast = f["speed"].to_numpy() > 80.0
    assert (damper[fast] > 0).all()
    # the steering-wheel angle is steering_ratio x road-wheel angle: in a bend about L kappa (+ slip)
    bend = np.abs(f["accel_y"].to_numpy()) > 30.0
    road = f["steering"].to_numpy()[bend] / car.steering_ratio
    geometric = car.wheelbase * f["yaw_rate"].to_numpy()[bend] / f["speed"].to_numpy()[bend]
    assert np.all(np.sign(road) == np.sign(geometric))


def test_noise_is_as_specified_and_independent_of_the_thermal_streams(clean):
    noisy = generate(1, seed=4)
    spec = ImuSpec()
    for name, sd in (("accel_x", spec.accel_noise), ("accel_y", spec.accel_noise),
                     ("yaw_rate", spec.yaw_rate_noise), ("steering", spec.steering_noise),
                     ("wheel_speed_RL", spec.wheel_speed_noise), ("damper_FR", spec.damper_noise)):
        diff = noisy.frame[name].to_numpy() - clean.frame[name].to_numpy()
        assert np.std(diff) == pytest.approx(sd, rel=0.05), name
    np.testing.assert_array_equal(noisy.frame["tread_temp_FL"], clean.frame["tread_temp_FL"])


def test_written_files_carry_the_new_channels(tmp_path, clean):
    path = tmp_path / "s.mcap"
    clean.write(path, truth_file=False)
    tel = tio.load(path)
    for name in ("accel_x", "accel_y", "yaw_rate", "steering", "wheel_speed_FL", "damper_RR"):
        assert name in tel.data.columns
    assert tel.meta.channels["accel_x"].source == "/imu.accel_x"
    assert tel.meta.channels["damper_RR"].source == "/wheel/RR.damper"
