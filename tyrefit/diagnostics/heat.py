"""The heat the tread balance misses: one definition for the diagnosis, the regimes and discovery.

With ``e = measured - modelled`` tread temperature, a tread that lacks a heat flow ``dQ`` answers
with its own time constant: ``m_t c_t de/dt = dQ - G e``, ``G`` its total conductance to air, track
and carcass (the model's ``G_tread`` quantity).  So the missing heat is ``m_t c_t de/dt + G e``,
with ``e`` and its derivative from a Savitzky-Golay filter of ``SMOOTH_S`` seconds.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.signal import savgol_filter

#: the smoothing window of the residual and of every series compared with the missing heat [s]
SMOOTH_S = 0.5
#: the fewest samples of a smoothing window
MIN_WINDOW = 5


def smoothing_window(dt: float) -> int:
    """The odd number of samples spanning ``SMOOTH_S`` at sample spacing ``dt`` (at least ``MIN_WINDOW``)."""
    return max(MIN_WINDOW, int(round(SMOOTH_S / dt)) | 1)


def smooth(v: np.ndarray, dt: float, *, deriv: int = 0, segments: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """``v`` (or its ``deriv``-th derivative) smoothed over ``SMOOTH_S``, segment by segment (default: one);
    NaN on a segment no longer than the window."""
    win = smoothing_window(dt)
    out = np.full(np.shape(v), np.nan)
    for s in segments if segments is not None else [np.arange(len(v))]:
        if s.size > win:
            out[s] = savgol_filter(v[s], win, 2, deriv=deriv, delta=dt, axis=0)
    return out


def missing_heat(err: np.ndarray, dt: float, capacity: float, conductance: np.ndarray | float, *,
                 segments: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """``m_t c_t de/dt + G e`` [W] at each sample of ``err = measured - modelled`` [degC].

    ``capacity``: m_t c_t [J/K]; ``conductance``: G per sample (or one value) [W/K]; ``dt``: the
    sample spacing [s]; ``segments``: index ranges smoothed apart (gaps, runs).
    """
    return capacity * smooth(err, dt, deriv=1, segments=segments) + conductance * smooth(err, dt, segments=segments)


__all__ = ["SMOOTH_S", "smoothing_window", "smooth", "missing_heat"]
