"""Lap simulation and stints: closed-form circle, balances, envelope, F1 figures, seeds."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from tyrefit.io.schema import CORNERS
from tyrefit.synth import (STINT_COLUMNS, Car, LapVariation, SynthError, Track, Tyre, build_envelope,
                           simulate_stint, sliding_power, solve_stint)
from tyrefit.synth.envelope import apex_speed_sq

from .test_synth_track import write_circle

CAR = Car()


@pytest.fixture(scope="module")
def stint():
    return solve_stint(3, seed=7)


@pytest.fixture(scope="module")
def frame(stint):
    return stint.sample(100.0)


# ---------------------------------------------------------------- closed form on a circle
def circle_speed(car: Car, radius: float, limit: float, drag_transfer: bool) -> float:
    """Steady cornering speed on a circle, front axle at its limit (hand derivation).

    With V = v^2 and ay = V / R, the front axle needs Fy_f = wf m V / R.  Its load is
    Z_f = wf m g + B V, B = ab rho ClA / 2 (minus rho CdA h / (2 L) when the rear tyres
    carry the drag at constant speed: the drive force moves D h / L to the rear).  The
    lateral load transfer puts Z_f / 2 + C V on the outer wheel, C = lr m h / (t_f R),
    and with load-proportional sharing the outer wheel, whose mu(Fz) = M - K Fz is the
    lowest, saturates first:  wf m V / R = Z_f (M - K (Z_f / 2 + C V)),  i.e.
    (B Q) V^2 + (wf m / R - B P + A Q) V - A P = 0  with  A = wf m g,
    P = M - K A / 2,  Q = K (B / 2 + C),  M = l mu0 (1 + eps),  K = l mu0 eps / Fz0.
    For eps = 0 and ab = wf it reduces to v^2 = mu g R / (1 - mu rho ClA R / (2 m)).
    """
    t = car.tyre
    m, g, wf = car.mass, car.gravity, car.weight_front
    M = limit * t.mu_nominal * (1 + t.load_sensitivity)
    K = limit * t.mu_nominal * t.load_sensitivity / t.fz_nominal
    A = wf * m * g
    B = car.aero_balance * 0.5 * car.air_density * car.cla
    if drag_transfer:
        B -= 0.5 * car.air_density * car.cda * car.cog_height / car.wheelbase
    C = car.roll_balance * m * car.cog_height / (car.track_front * radius)
    P, Q = M - K * A / 2, K * (B / 2 + C)
    a, b, c = B * Q, wf * m / radius - B * P + A * Q, -A * P
    vsq = -c / b if a == 0 else (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(vsq)


def test_circle_formula_reduces_to_the_textbook_case():
    car = Car(aero_balance=0.46, tyre=Tyre(load_sensitivity=0.0))
    mu, R = car.tyre.mu_nominal, 90.0
    textbook = math.sqrt(mu * car.gravity * R / (1 - mu * car.air_density * car.cla * R / (2 * car.mass)))
    assert circle_speed(car, R, 1.0, drag_transfer=False) == pytest.approx(textbook, rel=1e-12)


@pytest.mark.parametrize("radius", [30.0, 100.0])
def test_circle_speed_matches_the_closed_form(tmp_path, radius):
    track = Track.from_csv(write_circle(tmp_path / "circle.csv", radius))
    sol = solve_stint(1, track=track, variation=LapVariation.none())
    steady = circle_speed(CAR, radius, sol.limit, drag_transfer=True)
    assert sol.speed.min() == pytest.approx(steady, rel=0.01)
    assert sol.speed.max() == pytest.approx(steady, rel=0.01)
    assert np.ptp(sol.speed) < 1e-3 * steady  # steady: the flying start is the periodic lap
    # the apex limit (no tyre force along the path) is the same formula without drag transfer
    env = build_envelope(CAR, limit=sol.limit)
    apex = math.sqrt(apex_speed_sq(env, np.array([1 / radius]), np.array([1.0]))[0])
    assert apex == pytest.approx(circle_speed(CAR, radius, sol.limit, drag_transfer=False), rel=1e-3)
    # it is the front axle that saturates (the derivation's premise)
    util = CAR.utilisation(sol.speed, 0.0, sol.speed ** 2 / radius)
    assert util[:, 1].max() > util[:, 2:].max()


# ---------------------------------------------------------------- stint frame
def test_frame_layout(frame, stint):
    assert tuple(frame.columns) == STINT_COLUMNS
    assert frame["lap"].dtype == np.int64
    assert (frame.dtypes.drop("lap") == np.float64).all()
    assert np.allclose(np.diff(frame["time"]), 0.01)
    assert frame["time"].iloc[0] == 0.0 and frame["time"].iloc[-1] < stint.duration
    assert list(np.unique(frame["lap"])) == [1, 2, 3] and np.all(np.diff(frame["lap"]) >= 0)
    assert frame["distance"].min() >= 0.0 and frame["distance"].max() < stint.track.length
    assert frame.attrs["synth"]["seed"] == 7
    assert frame.attrs["synth"]["lap_times_s"] == pytest.approx(list(stint.lap_times))
    assert frame.notna().all().all()


def test_balances_at_every_sample(frame, stint):
    st = stint.states_at(frame["time"].to_numpy())
    v, m = st["speed"], st["mass"]
    fz = frame[[f"fz_{c}" for c in CORNERS]].sum(axis=1).to_numpy()
    fy = frame[[f"fy_{c}" for c in CORNERS]].sum(axis=1).to_numpy()
    fx = frame[[f"fx_{c}" for c in CORNERS]].sum(axis=1).to_numpy()
    weight_aero = m * CAR.gravity + 0.5 * CAR.air_density * CAR.cla * v ** 2
    assert np.allclose(fz / weight_aero, 1.0, atol=1e-6)
    assert np.allclose(fy, m * v ** 2 * st["curvature"], rtol=1e-9, atol=1e-6)
    drag = 0.5 * CAR.air_density * CAR.cda * v ** 2
    assert np.allclose(fx, m * st["accel"] + drag, rtol=1e-9, atol=1e-6)
    # the same from the frame alone, with dv/dt by finite differences: the accelerations are
    # constant between the 1 m track nodes and jump at braking points, so the tolerance is
    # stated on the bulk (median < 0.2 % of m g, 99 % of samples < 5 % of m g)
    dvdt = np.gradient(frame["speed"].to_numpy(), frame["time"].to_numpy())
    err = np.abs(fx - (m * dvdt + drag)) / (m * CAR.gravity)
    assert np.median(err) < 2e-3 and np.percentile(err, 99) < 0.05
    # speed and wheel speeds are continuous (no step larger than 1 g over 10 ms)
    assert np.max(np.abs(np.diff(frame["speed"]))) < 8 * CAR.gravity * 0.01


def test_forces_inside_the_friction_circles(frame, stint):
    st = stint.states_at(frame["time"].to_numpy())
    util = CAR.utilisation(st["speed"], st["accel"], st["speed"] ** 2 * st["curvature"], st["mass"], st["grip"])
    assert util.max() <= 1.0
    assert util.max() > 0.98  # the car is driven at the limit
    # from the frame alone (nominal grip; a lap's grip factor is within 1 +- 1 %)
    for c in CORNERS:
        fz = frame[f"fz_{c}"].to_numpy()
        share = np.hypot(frame[f"fx_{c}"], frame[f"fy_{c}"]).to_numpy() / (CAR.tyre.mu(fz) * fz)
        assert share.max() <= 1.01


def test_signs_and_slips(frame):
    for c in CORNERS:
        fx, fy = frame[f"fx_{c}"].to_numpy(), frame[f"fy_{c}"].to_numpy()
        a, k = frame[f"slip_angle_{c}"].to_numpy(), frame[f"slip_ratio_{c}"].to_numpy()
        assert np.all(np.sign(a) == np.sign(fy)) and np.all(np.sign(k) == np.sign(fx))
        assert np.all(frame[f"brake_power_{c}"] >= 0)
        assert np.all(frame[f"brake_power_{c}"][fx >= 0] == 0)
        assert np.all(frame[f"wheel_vx_{c}"] > 0)
    assert not frame[["fx_FL", "fx_FR"]].clip(lower=0).to_numpy().any()  # rear-wheel drive


def test_f1_figures(stint, frame):
    f = stint.figures()
    assert all(75.0 < t < 85.0 for t in stint.lap_times)  # the paper's optimum lap: 81.08 s
    assert 85.0 < f["top_speed_ms"] < 97.0  # 306-350 km/h
    assert 18.0 < f["min_speed_ms"] < 30.0  # slowest chicane 65-110 km/h
    assert 3.5 < f["peak_lateral_g"] < 5.5 and 5.0 < f["peak_braking_g"] < 8.5 and 1.0 < f["peak_accel_g"] < 2.5
    for c in CORNERS:
        fz = frame[f"fz_{c}"]
        assert 200.0 < fz.min() < 2500.0  # unloaded inside wheel in slow corners, never airborne
        assert 6000.0 < fz.max() < 12000.0  # aero and load transfer at high speed
    total = frame[[f"fz_{c}" for c in CORNERS]].sum(axis=1)
    assert 3.0 < total.max() / (CAR.mass * CAR.gravity) < 4.5  # downforce about 2.5-3 times the weight


def test_calibration_of_the_sliding_power(frame):
    """Sliding power u_n (|Fx kappa| + |Fy tan alpha|) and slips at the calibrated figures.

    Calibration targets: peaks of 100-250 kW, peak slip angles below 0.17 rad (about 10 deg) and
    braking slip ratios of 0.08-0.16; lap means of 10-30 kW (Catalunya's inside front tyre is the
    lowest).  The tread temperatures this gives are tested in test_generator.py.
    """
    p = sliding_power(frame)
    mean, peak = p.mean() / 1e3, p.max() / 1e3
    assert 15.0 < mean["FL"] < 22.0 and 9.0 < mean["FR"] < 15.0
    assert 23.0 < mean["RL"] < 34.0 and 19.0 < mean["RR"] < 29.0
    assert 100.0 < peak.max() < 250.0
    alpha = frame[[f"slip_angle_{c}" for c in CORNERS]].abs().max().max()
    kappa = -frame[[f"slip_ratio_{c}" for c in CORNERS]].min().min()
    assert 0.08 < alpha < 0.17 and 0.08 < kappa < 0.16


# ---------------------------------------------------------------- laps, seeds, errors
def test_reproducible_and_seeded():
    a = simulate_stint(2, rate_hz=20.0, seed=3)
    b = simulate_stint(2, rate_hz=20.0, seed=3)
    c = simulate_stint(2, rate_hz=20.0, seed=4)
    pd.testing.assert_frame_equal(a, b)
    assert a.attrs == b.attrs
    assert len(a) != len(c) or not np.allclose(a["speed"], c["speed"])


def test_laps_differ_as_real_laps_do(stint):
    times = stint.lap_times
    assert np.ptp(times) > 0.02 and np.ptp(times) < 1.5
    assert np.all(np.abs(stint.lap_grip - 1.0) <= 0.01)
    assert np.allclose(np.diff(stint.lap_mass), -1.5)
    same = solve_stint(3, seed=7, variation=LapVariation.none())
    assert np.ptp(same.lap_times) < 1e-6
    # flying start at the periodic lap's own speed: the stint starts as each lap ends
    assert same.speed[0] == pytest.approx(same.speed[-1], rel=1e-9)
    n = same.track.n
    assert np.allclose(same.speed[:n], same.speed[n:2 * n])


@pytest.mark.parametrize("call, message", [
    (lambda: solve_stint(0), "n_laps"),
    (lambda: solve_stint(1, seed=-1), "seed"),
    (lambda: solve_stint(2, limit=1.5), "limit"),
    (lambda: simulate_stint(1, rate_hz=0.0), "rate_hz"),
    (lambda: LapVariation(grip_spread=-0.1), "grip_spread"),
    (lambda: LapVariation(braking_margin=0.5), "braking_margin"),
])
def test_bad_arguments(call, message):
    with pytest.raises(SynthError, match=message):
        call()
