"""The live forecast: the mean of runs on the last laps' inputs, its band widened by how much those runs disagree,
and a lap memory that forgets laps that are not the ones before the coming lap."""

import numpy as np
import pytest

from tyrefit.live import Estimator, LapMemory, Tuning, forecast

U = {"speed": 60.0, "wheel_vx": 60.0, "fx": 1500.0, "fy": -2500.0, "fz": 4000.0, "slip_angle": 0.04,
     "slip_ratio": 0.02, "ambient_temp": 25.0, "track_temp": 35.0}
LAP_S, DT = 40.0, 0.05


@pytest.fixture(scope="module")
def params(live_data):
    return live_data[0]


def _vector(est, **scaled) -> np.ndarray:
    return np.array([U[n] * scaled.get(n, 1.0) for n in est.model.input_names])


def _drive(memory: LapMemory, est, laps: list[dict]) -> None:
    """Laps of constant inputs (each ``scaled`` from U), the same time steps each, then the next lap's first row."""
    n = int(LAP_S / DT)
    for k, scaled in enumerate(laps):
        u = _vector(est, **scaled)
        for i in range(n):
            memory.add(k * LAP_S + i * DT, k + 1, i * DT * U["speed"], {"FL": u})
    memory.add(len(laps) * LAP_S, len(laps) + 1, 0.0, {"FL": _vector(est)})


def _started(params, tuning=None):
    est = Estimator(params, "FL", tuning=tuning or Tuning(noise_C=0.5))
    est.update(0.0, U, 80.0)
    return est


def test_the_forecast_is_the_mean_of_the_laps_runs_and_its_band_their_spread(params):
    est = _started(params, Tuning(noise_C=0.5, q_tread=0.0))
    est.P[:] = 0.0  # no state uncertainty, no process noise: the band is the laps' spread alone
    hot, cool = {"fx": 1.3, "fy": 1.3}, {"fx": 0.8, "fy": 0.8}
    both = LapMemory(("FL",), laps=2)
    _drive(both, est, [hot, cool])
    singles = []
    for scaled in (hot, cool):
        one = LapMemory(("FL",), laps=1)
        _drive(one, est, [scaled])
        singles.append(forecast(est, one, 10.0))
    f = forecast(est, both, 10.0)
    np.testing.assert_allclose(f.tread, (singles[0].tread + singles[1].tread) / 2, rtol=0, atol=1e-9)
    spread = np.var([s.tread for s in singles], axis=0, ddof=1) * (1 + 1 / 2)
    np.testing.assert_allclose(f.sigma ** 2, spread, rtol=1e-9, atol=1e-12)
    assert f.sigma[-1] > 1.0 and singles[0].tread[-1] > singles[1].tread[-1] + 2.0  # the hot lap heats more


def test_laps_driven_alike_give_the_one_lap_forecast(params):
    est = _started(params)
    alike, one = LapMemory(("FL",), laps=3), LapMemory(("FL",), laps=1)
    _drive(alike, est, [{}, {}, {}])
    _drive(one, est, [{}])
    a, b = forecast(est, alike, 10.0), forecast(est, one, 10.0)
    np.testing.assert_allclose(a.tread, b.tread, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.sigma, b.sigma, rtol=1e-9)


def test_the_memory_keeps_the_newest_laps_and_forgets_them_when_a_lap_is_skipped(params):
    est = _started(params)
    memory = LapMemory(("FL",), laps=2)
    _drive(memory, est, [{"fx": 1.1}, {"fx": 1.2}, {"fx": 1.3}])
    assert len(memory.laps) == 2
    assert memory.last[2]["FL"][0] == pytest.approx(_vector(est, fx=1.3))
    memory.add(500.0, 7, 0.0, {"FL": _vector(est)})  # lap 4 never completed: a jump to lap 7
    assert len(memory.laps) == 0 and forecast(est, memory, 10.0) is None
    with pytest.raises(ValueError, match="at least one lap"):
        LapMemory(("FL",), laps=0)
