"""Derived wheel inputs: hand-computed loads and forces, the filter's cut-off, the sensors that refine the
estimate, the provenance of every derived channel, and derive_file."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from tyrefit.exceptions import ChannelMissingError, OutputError
from tyrefit.io import load, write_csv
from tyrefit.io.schema import CORNERS, DERIVE_INPUTS, MODEL_INPUTS
from tyrefit.io.telemetry import Telemetry
from tyrefit.synth.generator import ImuSpec, generate
from tyrefit.synth.lapsim import LapVariation
from tyrefit.vehicle import Car, Tyre, load_car, sample_car_path
from tyrefit.vehicle.derive import IMU_CUTOFF_HZ, derive, derive_file, lowpass

RATE = 100.0


def _frame(n=400, speed=50.0, ax=0.0, ay=0.0, **extra) -> pd.DataFrame:
    t = np.arange(n) / RATE
    d = {"time": t, "lap": np.ones(n, int), "speed": np.full(n, speed), "accel_x": np.full(n, ax),
         "accel_y": np.full(n, ay)}
    d.update({k: np.broadcast_to(v, (n,)).astype(float) for k, v in extra.items()})
    for c in CORNERS:
        tread = np.full(n, np.nan)
        tread[::5] = 80.0
        d[f"tread_temp_{c}"] = tread
    return pd.DataFrame(d)


def _load(tmp_path, frame, name="in.csv") -> Telemetry:
    path = tmp_path / name
    write_csv(frame, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(path, inputs=DERIVE_INPUTS)


def test_straight_at_constant_speed_hand_computed(tmp_path):
    """v = 50 m/s, no acceleration: weight + downforce, and the pitch of the drag the rears push against."""
    der = derive(_load(tmp_path, _frame()), Car())
    weight, down, drag = 740 * 9.81, 0.5 * 1.2 * 4.5 * 2500, 0.5 * 1.2 * 1.4 * 2500
    transfer = drag * 0.30 / 3.6
    front = (0.46 * weight + 0.45 * down - transfer) / 2
    rear = (0.54 * weight + 0.55 * down + transfer) / 2
    row = der.data.iloc[200]
    assert row["fz_FL"] == pytest.approx(front) and row["fz_FR"] == pytest.approx(front)
    assert row["fz_RL"] == pytest.approx(rear) and row["fz_RR"] == pytest.approx(rear)
    # rear drive, diff between open and locked: equal loads -> equal halves of the drag
    assert row["fx_RL"] == pytest.approx(drag / 2) and row["fx_FL"] == pytest.approx(0.0, abs=1e-9)
    assert row["fy_FL"] == pytest.approx(0.0, abs=1e-9)
    assert row["wheel_vx_FL"] == pytest.approx(50.0) and row["slip_angle_RR"] == pytest.approx(0.0, abs=1e-12)


def test_left_hand_bend_shifts_load_to_the_right_by_roll_balance(tmp_path):
    ay = 20.0
    der = derive(_load(tmp_path, _frame(ay=ay)), Car())
    row = der.data.iloc[200]
    m, h = 740.0, 0.30
    d_front = 0.52 * m * ay * h / 1.60
    d_rear = 0.48 * m * ay * h / 1.55
    assert row["fz_FR"] - row["fz_FL"] == pytest.approx(2 * d_front)
    assert row["fz_RR"] - row["fz_RL"] == pytest.approx(2 * d_rear)
    # the axles share m ay as the static weight (steady yaw balance), the wheels by load
    assert row["fy_FL"] + row["fy_FR"] == pytest.approx(0.46 * m * ay)
    assert row["fy_FR"] / row["fy_FL"] == pytest.approx(row["fz_FR"] / row["fz_FL"])
    # yaw rate from ay / v: the inner (left) wheels roll slower
    r = ay / 50.0
    assert row["wheel_vx_RL"] == pytest.approx(50.0 - r * 1.55 / 2)
    assert row["slip_angle_FL"] > 0 and row["slip_angle_RR"] > 0


def test_braking_splits_by_brake_bias(tmp_path):
    ax = -30.0
    der = derive(_load(tmp_path, _frame(ax=ax)), Car())
    row = der.data.iloc[200]
    total = 740 * ax + 0.5 * 1.2 * 1.4 * 2500
    assert row["fx_FL"] + row["fx_FR"] == pytest.approx(0.58 * total)
    assert row["fx_RL"] == pytest.approx(0.42 * total / 2)
    assert row["slip_ratio_FL"] < 0


def test_dampers_give_the_spring_loads(tmp_path):
    """Damper travel in mm: Fz = static + k_s z + k_arb (z - z_other) per wheel."""
    z = {"FL": 0.010, "FR": 0.004, "RL": 0.012, "RR": 0.008}
    frame = _frame(ay=0.0, **{f"damper_{c}": v for c, v in z.items()})
    der = derive(_load(tmp_path, frame), Car())
    row = der.data.iloc[200]
    w = 740 * 9.81
    assert row["fz_FL"] == pytest.approx(0.23 * w + 200e3 * 0.010 + 150e3 * 0.006)
    assert row["fz_FR"] == pytest.approx(0.23 * w + 200e3 * 0.004 - 150e3 * 0.006)
    assert row["fz_RR"] == pytest.approx(0.27 * w + 180e3 * 0.008 - 100e3 * 0.004)
    assert "damper_C" in der.meta.derived["fz_FL"]


def test_wheel_speeds_give_the_slip_ratio(tmp_path):
    omega = 50.0 * 1.05 / 0.33
    der = derive(_load(tmp_path, _frame(wheel_speed_RL=omega)), Car())
    assert der.data["slip_ratio_RL"].iloc[200] == pytest.approx(0.05)
    assert der.meta.derived["slip_ratio_RL"] == "wheel_speed_RL x wheel radius against the estimated wheel_vx"
    assert der.meta.derived["slip_ratio_RR"].startswith("tyre model inverse")


def test_acceleration_from_speed_and_lateral_from_yaw_rate(tmp_path):
    n = 600
    t = np.arange(n) / RATE
    frame = _frame(n, yaw_rate=0.4).drop(columns=["accel_x", "accel_y"])
    frame["speed"] = 30.0 + 2.0 * t
    der = derive(_load(tmp_path, frame), Car())
    row = der.data.iloc[300]
    v = 36.0  # 30 m/s + 2 m/s^2 x 3 s
    total = 740 * 2.0 + 0.5 * 1.2 * 1.4 * v * v
    assert row["fx_RL"] + row["fx_RR"] == pytest.approx(total, rel=1e-6)
    assert row["fy_FL"] + row["fy_FR"] + row["fy_RL"] + row["fy_RR"] == pytest.approx(740 * v * 0.4, rel=1e-6)
    assert der.meta.derived["fx_FL"].endswith(f"from speed, d(speed)/dt ({IMU_CUTOFF_HZ:g} Hz low-pass), "
                                              f"speed x yaw_rate ({IMU_CUTOFF_HZ:g} Hz low-pass)")


def test_without_lateral_acceleration_or_yaw_rate_it_says_what_to_map(tmp_path):
    tel = _load(tmp_path, _frame().drop(columns=["accel_y"]))
    with pytest.raises(ChannelMissingError, match=r"needs the lateral acceleration \(accel_y\) or the yaw rate"):
        derive(tel, Car())


def test_lowpass_cut_off_is_the_documented_butterworth():
    """Zero-phase 2nd-order digital Butterworth (bilinear transform): gain |H|^2 = 1 / (1 + (w / wc)^4) at
    frequency f, with the pre-warped w = tan(pi f / fs)."""
    t = np.arange(4000) / RATE
    for f in (1.0, 5.0, 15.0):
        x = np.sin(2 * math.pi * f * t)
        y = lowpass(x, RATE, [slice(0, t.size)])
        gain = np.std(y[500:-500]) / np.std(x[500:-500])
        ratio = math.tan(math.pi * f / RATE) / math.tan(math.pi * IMU_CUTOFF_HZ / RATE)
        assert gain == pytest.approx(1 / (1 + ratio ** 4), rel=0.01), f


def test_measured_channels_are_kept_and_derived_ones_listed(tmp_path):
    frame = _frame(**{f"fz_{c}": 3000.0 for c in CORNERS})
    der = derive(_load(tmp_path, frame), Car())
    assert (der.data["fz_FL"] == 3000.0).all()
    assert "fz_FL" not in der.meta.derived
    assert set(der.meta.derived) == {f"{b}_{c}" for b in MODEL_INPUTS for c in CORNERS if b != "fz"}


def test_exact_car_and_clean_sensors_reproduce_the_generators_inputs(tmp_path):
    """With the generating car, no sensor noise and no filter, every derivation path is exact."""
    tel = _clean_stint(tmp_path)
    sensors = {"accel only": ("yaw_rate", "steering", "wheel_speed", "damper", "body_slip"),
               "yaw and steering": ("wheel_speed", "damper", "body_slip"),
               "wheel speeds": ("yaw_rate", "steering", "damper", "body_slip"),
               "dampers": ("yaw_rate", "steering", "wheel_speed", "body_slip")}
    for what, absent in sensors.items():
        drop = [c for c in tel.data.columns if c.rsplit("_", 1)[0] in MODEL_INPUTS + absent or c in absent]
        der = derive(Telemetry(tel.data.drop(columns=drop), tel.measured, tel.flags, tel.meta), Car(), cutoff_hz=1e9)
        for c in CORNERS:
            for b in MODEL_INPUTS:
                np.testing.assert_allclose(der.channel(b, c), tel.channel(b, c), rtol=1e-9, atol=1e-9,
                                           err_msg=f"{what}: {b}_{c}")


def _clean_stint(tmp_path):
    syn = generate(1, seed=2, imu=ImuSpec(0, 0, 0, 0, 0, 0), variation=LapVariation.none())
    path = tmp_path / "z.mcap"
    syn.write(path, truth_file=False, quantize=False)
    return load(path)


def test_body_slip_gives_kinematic_slip_angles_on_every_wheel(tmp_path):
    """With body slip, yaw rate and steering, the slip angles are the rigid body's: each axle's mean equals
    the generator's (whose wheels share an axle's lateral velocity), whatever tyre the car description has;
    the generator's left/right difference (from its tyre model) is what the kinematics cannot see."""
    tel = _clean_stint(tmp_path)
    drop = [c for c in tel.data.columns if c.rsplit("_", 1)[0] in MODEL_INPUTS + ("wheel_speed", "damper")]
    bare = Telemetry(tel.data.drop(columns=drop), tel.measured, tel.flags, tel.meta)
    wrong_tyre = Car(tyre=Tyre(peak_slip_angle=0.10, stiffness_ratio=2.5))
    der = derive(bare, wrong_tyre, cutoff_hz=1e9)
    assert der.meta.derived["slip_angle_RL"].startswith("kinematic from body_slip")
    for axle in (("FL", "FR"), ("RL", "RR")):
        mean = sum(der.channel("slip_angle", c) for c in axle) / 2
        truth = sum(tel.channel("slip_angle", c) for c in axle) / 2
        np.testing.assert_allclose(mean, truth, atol=2e-4)
    tyre_model = derive(Telemetry(bare.data.drop(columns=["body_slip"]), tel.measured, tel.flags, tel.meta),
                        wrong_tyre, cutoff_hz=1e9)
    assert np.abs(tyre_model.channel("slip_angle", "RL") - tel.channel("slip_angle", "RL")).max() > 0.01


def test_wheel_speed_in_km_h_is_a_road_speed_divided_by_the_wheel_radius(tmp_path):
    """A wheel speed column in km/h loads as wheel_road_speed_C [m/s] (the load says so) and gives the same
    slip ratio as omega in rad/s."""
    frame = _frame(ax=3.0)
    omega = frame["speed"].to_numpy() * 1.02 / Car().tyre.radius
    radians = frame.assign(**{f"wheel_speed_{c}": omega for c in CORNERS})
    road = frame.assign(**{f"wheel_speed_{c}": omega * Car().tyre.radius * 3.6 for c in CORNERS})
    path = tmp_path / "road.csv"
    road.to_csv(path, index=False)
    cmap = tmp_path / "map.yaml"
    cmap.write_text("channels:\n" + "".join(f"  wheel_speed_{c}: {{column: wheel_speed_{c}, unit: km/h}}\n"
                                             for c in CORNERS))
    tel = load(path, str(cmap), inputs=DERIVE_INPUTS)
    assert "wheel_road_speed_FL" in tel.data.columns and "wheel_speed_FL" not in tel.data.columns
    assert any("wheel_speed_FL (wheel_speed_FL) is logged in km/h, a road speed: converted to m/s as "
               "wheel_road_speed_FL" in note for note in tel.meta.info)
    np.testing.assert_allclose(tel.channel("wheel_road_speed", "FL"), omega * Car().tyre.radius, rtol=1e-9)
    der_road = derive(tel, Car())
    der_rad = derive(_load(tmp_path, radians), Car())
    for c in CORNERS:
        np.testing.assert_allclose(der_road.channel("slip_ratio", c), der_rad.channel("slip_ratio", c), atol=1e-9)
    assert der_road.meta.derived["slip_ratio_FL"].startswith("wheel_road_speed_FL (a road speed")


def test_derive_file_writes_mcap_with_the_derived_channels_in_its_provenance(tmp_path):
    frame = _frame(ay=10.0)
    src = tmp_path / "logger.csv"
    write_csv(frame, src, metadata={"logger": "test"})
    out = tmp_path / "derived.mcap"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tel = derive_file(src, sample_car_path(), out)
        back = load(out)
    assert back.meta.derived == tel.meta.derived and len(back.meta.derived) == 24
    assert back.meta.provenance["logger"] == "test"
    assert back.meta.provenance["car_description"] == str(sample_car_path())
    assert back.meta.provenance["imu_cutoff_hz"] == "5"
    np.testing.assert_allclose(back.channel("fz", "FR"), tel.channel("fz", "FR"), rtol=1e-12)
    np.testing.assert_array_equal(back.mask("tread_temp", "FL"), tel.mask("tread_temp", "FL"))
    with pytest.raises(OutputError, match="is the input file"):
        derive_file(src, sample_car_path(), src)
    assert load_car(sample_car_path()) == Car()


@pytest.mark.parametrize("cutoff", [0.0, -5.0, float("nan"), float("inf")])
def test_the_imu_cutoff_is_a_frequency_above_zero(cutoff):
    from tyrefit.exceptions import TyrefitError
    from tyrefit.vehicle.derive import check_cutoff

    with pytest.raises(TyrefitError, match=r"--imu-cutoff .*: give the low-pass cut-off of the IMU channels as a "
                                           r"frequency above 0 Hz, e\.g\. 5"):
        check_cutoff(cutoff)
    assert check_cutoff(2) == 2.0
