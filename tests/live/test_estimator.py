"""tyrefit.live.Estimator from a user's own loop: its start, one Kalman correction by hand, the prediction equal
to the simulator's, time that runs backwards, gaps, divergence and its re-initialisation."""

import math
from pathlib import Path

import numpy as np
import pytest

from tyrefit.exceptions import LiveError
from tyrefit.live import Estimator, Tuning
from tyrefit.model.inputs import frame_inputs

U = {"speed": 60.0, "wheel_vx": 60.0, "fx": 1500.0, "fy": -2500.0, "fz": 4000.0, "slip_angle": 0.04,
     "slip_ratio": 0.02, "ambient_temp": 25.0, "track_temp": 35.0}


@pytest.fixture(scope="module")
def params(live_data):
    return live_data[0]


def test_it_waits_for_a_reading_then_starts_from_it(params):
    est = Estimator(params, "FL", tuning=Tuning(noise_C=0.5))
    assert est.update(0.0, U) is None and est.counts["before first reading"] == 1
    e = est.update(0.05, U, 82.0)
    assert e.events == ("started",)
    assert e.tread == pytest.approx(82.0) and e.carcass == pytest.approx(82.0)  # identity sensor, offset 0
    assert e.sigma("tread") == pytest.approx(1.0) and e.sigma("carcass") == pytest.approx(8.0)
    assert e.names == ("tread", "carcass")


def test_one_correction_is_the_kalman_update_by_hand(params):
    est = Estimator(params, "FL", tuning=Tuning(noise_C=0.5))
    est.update(0.0, U, 80.0)
    e = est.update(0.0, U, 81.0)  # same time: a correction only
    S = 1.0 + 0.25            # H P H' + R with H = (1, 0), P = diag(1, 64)
    assert e.innovation == pytest.approx(1.0) and e.innovation_var == pytest.approx(S)
    assert e.nis == pytest.approx(1.0 / S)
    assert e.tread == pytest.approx(80.0 + 1.0 / S)           # K = P H' / S = (0.8, 0)
    assert e.carcass == pytest.approx(80.0)
    assert e.covariance[0, 0] == pytest.approx(1.0 - 1.0 / S)  # (1 - K H) P
    assert e.covariance[1, 1] == pytest.approx(64.0)


def test_without_readings_the_state_is_the_simulators(params, live_data):
    stint = live_data[1]
    est = Estimator(params, "RL")
    m = est.model
    t = stint.frame["time"].to_numpy()[:200]
    Uf = frame_inputs(m, stint.frame.iloc[:200], "RL", time=t)
    est.update(t[0], Uf[0], 80.0)
    x0 = est.z.copy()
    for k in range(1, 200):
        e = est.update(t[k], Uf[k])
    X, _ = m.kernels.simulate(np.ascontiguousarray(Uf), np.diff(t), est.p, m.constants("RL"), x0)
    np.testing.assert_allclose(e.state, X[-1], rtol=0, atol=1e-10)
    assert e.sigma("tread") > 0.5  # no reading for 10 s: the uncertainty grew
    assert e.innovation is None and e.nis is None


def test_late_repeated_and_gapped_updates_are_handled_and_said(params):
    est = Estimator(params, "FR")
    est.update(10.0, U, 80.0)
    est.update(10.05, U, 80.0)
    assert est.update(10.0, U, 80.0) is None                       # late: dropped
    assert est.update(10.05, U) is None                            # repeated without a reading
    assert est.counts["late or repeated"] == 2
    e = est.update(11.05, U, 80.0)                                 # 1 s: integrated in 0.1 s steps
    assert e.events == ("gap of 1.00 s: integrated, inputs linear across it",)
    before = est.last.sigma("carcass")
    e = est.update(11.05 + 600.0, U, 60.0)                         # ten minutes: a pause, states carried
    assert "states carried, uncertainty widened" in e.events[0] and est.counts["long gap"] == 1
    assert e.sigma("carcass") > before
    assert abs(e.tread - 60.0) < 1.0  # the tread, widened, follows the next reading


def test_a_diverging_filter_says_so_and_starts_again(params):
    tuning = Tuning(noise_C=0.3, nis_window=20, divergence_s=2.0)
    est = Estimator(params, "RR", tuning=tuning)
    model = Estimator(params, "RR", tuning=tuning)  # the model alone: what a right sensor reads
    rng = np.random.default_rng(5)
    events = []
    for k in range(400):
        t = k * 0.05
        truth = model.update(t, U, 80.0 if k == 0 else None).output
        # from 5 s on the sensor reads a 10 degC swing the model cannot follow
        reading = truth + rng.normal(0, 0.3) + (10.0 * math.sin(2 * math.pi * t / 4.0) if t >= 5.0 else 0.0)
        e = est.update(t, U, reading)
        events += [(t, ev) for ev in e.events if ev != "started"]
    diverged = [t for t, ev in events if ev.startswith("diverged")]
    assert diverged and est.counts["diverged"] == len(diverged)
    assert diverged[0] >= 5.0 + tuning.divergence_s - 1e-9  # after the swing starts and lasts, not before
    assert est.health()["events"]["diverged"] == len(diverged)


def test_inputs_by_name_and_their_errors(params):
    est = Estimator(params, "FL", tuning=Tuning(noise_C=0.5))
    vec = np.array([U[n] for n in est.model.input_names])
    a = est.update(0.0, U, 80.0)
    b = Estimator(params, "FL", tuning=Tuning(noise_C=0.5)).update(0.0, vec, 80.0)
    np.testing.assert_array_equal(a.state, b.state)
    with pytest.raises(LiveError, match="update: input 'fz' is missing; the model takes speed, wheel_vx"):
        est.update(1.0, {k: v for k, v in U.items() if k != "fz"})
    with pytest.raises(LiveError, match="update: 3 inputs given; the model takes 9"):
        est.update(1.0, [1.0, 2.0, 3.0])
    with pytest.raises(LiveError, match="no parameters for corner XX"):
        Estimator(params, "XX")
    with pytest.raises(LiveError, match="filter tuning: q_tread = -1; give a number >= 0"):
        Tuning(q_tread=-1)


def test_the_p1_scale_is_a_state_when_tracked(params):
    est = Estimator(params, "FL", track_p1=True, tuning=Tuning(noise_C=0.5))
    e = est.update(0.0, U, 80.0)
    assert e.names[-1] == "p1_scale" and e.value("p1_scale") == 1.0 and e.sigma("p1_scale") == pytest.approx(0.02)
    for k in range(1, 50):
        e = est.update(k * 0.05, U, 80.0 + 0.1 * k)
    assert e.value("p1_scale") != 1.0  # the readings moved it, and narrowed it below the random walk's growth
    assert e.sigma("p1_scale") < math.sqrt(0.02 ** 2 + est.tuning.q_p1 * 2.45)


def test_the_fit_recorded_the_reading_noise_with_its_rounding(params):
    import yaml

    from .conftest import NOISE_C

    doc = yaml.safe_load(Path(params).read_text())
    expected = math.sqrt(NOISE_C ** 2 + 1.0 / 12)  # the sensor's noise and the whole-degree rounding
    for c, block in doc["corners"].items():
        assert block["fit"]["noise_floor_C"] == pytest.approx(expected, rel=0.06), c
    est = Estimator(params, "RL")
    assert est.R == pytest.approx(doc["corners"]["RL"]["fit"]["noise_floor_C"] ** 2)
