"""The sensor's noise floor: the white-noise standard deviation of a residual, from its second differences.

The second differences of the residual on the sensor's own, evenly spaced samples,
``d_i = r_{i+1} - 2 r_i + r_{i-1}``, have a standard deviation of ``sqrt(6) sigma`` for white noise
of standard deviation ``sigma``, while the slow part of the residual (whatever the model misses,
which changes over seconds) all but cancels in them.  The spread is taken robustly (the median
absolute deviation times 1.4826), so spikes and a few steps do not inflate it.  The fit records it
per corner in the parameter file (``fit.noise_floor_C``), where the live filter takes its
measurement noise from; the diagnosis judges its verdicts against it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import norm, truncnorm

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: consistency constant of the median absolute deviation for a Gaussian
MAD_TO_SIGMA = 1.4826
#: the standard deviation of a second difference of white noise, in units of its sigma
SECOND_DIFFERENCE_GAIN = math.sqrt(6.0)
#: two samples are neighbours when their gap is at most this multiple of the median gap
NEIGHBOUR_GAP = 1.5
#: fewest second differences the floor is estimated from
MIN_DIFFERENCES = 50


def _second_differences(residual: np.ndarray, time: np.ndarray) -> np.ndarray | None:
    """Second differences of the residual over neighbouring samples; None when there are too few."""
    r = np.asarray(residual, dtype=float)
    t = np.asarray(time, dtype=float)
    ok = np.isfinite(r) & np.isfinite(t)
    r, t = r[ok], t[ok]
    if r.size < MIN_DIFFERENCES + 2:
        return None
    gap = np.diff(t)
    step = float(np.median(gap))
    if not step > 0:
        return None
    near = gap <= NEIGHBOUR_GAP * step
    triplet = near[:-1] & near[1:]
    d2 = (r[2:] - 2.0 * r[1:-1] + r[:-2])[triplet]
    return d2 if d2.size >= MIN_DIFFERENCES else None


def noise_floor(residual: np.ndarray, time: np.ndarray) -> float:
    """The sensor's white-noise standard deviation [degC] from a residual on its own samples.

    Only triplets of neighbouring samples (gaps at most ``NEIGHBOUR_GAP`` times the
    median gap) are used, so dropouts and stint joins do not count as noise.
    Returns NaN when fewer than ``MIN_DIFFERENCES`` such triplets exist.
    """
    d2 = _second_differences(residual, time)
    if d2 is None:
        return float("nan")
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return MAD_TO_SIGMA * mad / SECOND_DIFFERENCE_GAIN


#: share of the largest second differences :func:`reading_noise` leaves out (spikes, steps)
TRIM_SHARE = 0.01
#: the variance of a unit Gaussian cut at its two-sided ``TRIM_SHARE`` points
_TRIMMED_VARIANCE = float(truncnorm.var(norm.ppf(TRIM_SHARE / 2), -norm.ppf(TRIM_SHARE / 2)))


def reading_noise(residual: np.ndarray, time: np.ndarray) -> float:
    """The reading's noise [degC], rounding included: the trimmed root mean square of the second differences.

    :func:`noise_floor` takes the median absolute deviation, which is robust but fails on readings
    rounded to a resolution near their noise (the F1 game's whole degrees): the second differences
    then take a few values and their median deviation jumps between 0 and 1.  The mean square does
    not: it measures the variance of noise and rounding together, what a filter's measurement noise
    must be.  The largest ``TRIM_SHARE`` are left out (spikes, steps) and the loss of variance of a
    Gaussian so cut is put back.  NaN with fewer than ``MIN_DIFFERENCES`` evenly spaced triplets.
    """
    d2 = _second_differences(residual, time)
    if d2 is None:
        return float("nan")
    a = np.abs(d2 - np.median(d2))
    kept = d2[a <= np.quantile(a, 1.0 - TRIM_SHARE)]
    return float(math.sqrt(np.mean(np.square(kept - np.median(d2))) / _TRIMMED_VARIANCE) / SECOND_DIFFERENCE_GAIN)


def pooled_noise_floor(residuals: "pd.DataFrame") -> float:
    """The reading noise of a fit's residual table (columns run, time, residual): each run's
    :func:`reading_noise`, pooled in variance."""
    floors = [reading_noise(g["residual"].to_numpy(), g["time"].to_numpy()) for _, g in residuals.groupby("run")]
    floors = [f for f in floors if math.isfinite(f)]
    return float(math.sqrt(np.mean(np.square(floors)))) if floors else float("nan")


__all__ = ["noise_floor", "reading_noise", "pooled_noise_floor", "TRIM_SHARE", "MAD_TO_SIGMA", "SECOND_DIFFERENCE_GAIN", "NEIGHBOUR_GAP", "MIN_DIFFERENCES"]
