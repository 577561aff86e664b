"""The reading noise the fit records: known white noise recovered, whole-degree rounding included, where the
median-deviation floor of the diagnosis cannot measure it."""

import math

import numpy as np
import pytest

from tyrefit.fitting.noise import noise_floor, reading_noise


def _readings(sigma: float, resolution: float | None, n: int = 20000, seed: int = 1):
    t = np.arange(n) * 0.05
    slow = 80 + 10 * np.sin(2 * np.pi * t / 30)  # what a model misses changes over seconds: cancels in d2
    y = slow + np.random.default_rng(seed).normal(0.0, sigma, n)
    if resolution:
        y = resolution * np.round(y / resolution)
    return t, y - slow


@pytest.mark.parametrize("sigma", [0.2, 0.5, 1.0])
def test_white_noise_is_recovered(sigma):
    t, r = _readings(sigma, None)
    assert reading_noise(r, t) == pytest.approx(sigma, rel=0.03)
    assert noise_floor(r, t) == pytest.approx(sigma, rel=0.05)


def test_whole_degrees_are_measured_with_their_rounding():
    t, r = _readings(0.3, 1.0)
    expected = math.sqrt(0.3 ** 2 + 1.0 / 12)  # the noise and a uniform rounding error, independent
    assert reading_noise(r, t) == pytest.approx(expected, rel=0.04)
    # the median deviation of second differences that take a few whole values is no measure of it
    assert abs(noise_floor(r, t) / expected - 1) > 0.2


def test_spikes_do_not_inflate_it():
    t, r = _readings(0.5, None)
    r = r.copy()
    r[::500] += 25.0  # 0.2 % spikes
    assert reading_noise(r, t) == pytest.approx(0.5, rel=0.08)


def test_too_few_neighbouring_readings_give_nan():
    t, r = _readings(0.5, None, n=40)
    assert math.isnan(reading_noise(r, t))
