"""Smooth, made-up telemetry for tests, benchmarks and the small sample files.

This is *not* the synthetic generator (:mod:`tyrefit.synth` simulates a car
and the tyre thermal model); it only produces plausible, smooth signals in
the canonical layout so that the loaders can be exercised.  Temperatures are
sampled (NaN between readings) at ``temp_rate``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from tyrefit.io.schema import CORNERS


def demo_frame(duration: float = 5.0, rate: float = 100.0, temp_rate: float = 50.0, *,
               lap_time: float | None = None, lap_length: float = 4000.0, carcass: bool = False,
               seed: int = 0, t0: float = 0.0) -> pd.DataFrame:
    """A canonical frame (``time`` column + channels) of ``duration`` seconds at ``rate`` Hz.

    ``lap_time`` (default: ``duration``) sets how often ``lap`` increments and
    ``distance`` wraps.  Sampled channels hold a value every ``rate/temp_rate``
    rows and NaN in between.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = t0 + np.arange(n) / rate
    lap_time = duration if lap_time is None else lap_time
    phase = 2 * np.pi * (t - t0) / lap_time
    speed = 50 + 15 * np.sin(phase) + 5 * np.sin(3 * phase + 0.5)
    lap_f = (t - t0) / lap_time
    frame: dict[str, np.ndarray] = {
        "time": t,
        "lap": np.floor(lap_f) + 1,
        "distance": (lap_f - np.floor(lap_f)) * lap_length,
        "speed": speed,
        "ambient_temp": 24 + 0.5 * np.sin(0.01 * (t - t0)),
        "track_temp": 36 + 1.0 * np.sin(0.007 * (t - t0)),
    }
    every = max(1, int(round(rate / temp_rate)))
    for k, c in enumerate(CORNERS):
        off = rng.uniform(0, 2 * np.pi)
        front = c in ("FL", "FR")
        lat = np.sin(2 * phase + off)
        frame[f"wheel_vx_{c}"] = speed * (1 + 0.01 * np.sin(phase + off))
        frame[f"fx_{c}"] = 1500 * np.sin(5 * phase + off)
        frame[f"fy_{c}"] = 3000 * lat
        frame[f"fz_{c}"] = (4200 if front else 3800) + 900 * np.cos(2 * phase + off)
        frame[f"slip_angle_{c}"] = 0.03 * lat
        frame[f"slip_ratio_{c}"] = 0.02 * np.sin(5 * phase + off)
        tread = 85 + 8 * np.sin(0.2 * (t - t0) + off) + 3 * lat ** 2
        sampled = np.full(n, np.nan)
        sampled[k % every::every] = tread[k % every::every]
        frame[f"tread_temp_{c}"] = sampled
        if carcass:
            carc = 75 + 4 * np.sin(0.05 * (t - t0) + off)
            s2 = np.full(n, np.nan)
            s2[::every] = carc[::every]
            frame[f"carcass_temp_{c}"] = s2
    return pd.DataFrame(frame)
