"""Shared helpers for the io tests: small canonical frames and files written from them."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tests.support.demo import demo_frame
from tyrefit.io.schema import CORNERS, MODEL_INPUTS
from tyrefit.io.writers import canonical_frame


def simple_frame(duration: float = 2.0, rate: float = 100.0, temp_every: int = 2) -> pd.DataFrame:
    """Hand-made frame with known values: linear inputs are straight lines in time.

    ``<base>_C = 100 t + 10 j + k`` (j: index of the base in MODEL_INPUTS, k: corner index;
    fz adds 4000 N), so ``fx_FL = 100 t + 10``; ``speed = 50 + t``; tread temperature ``80 + t`` every
    ``temp_every`` rows (NaN in between).
    """
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    d: dict[str, np.ndarray] = {"time": t, "speed": 50 + t}
    for k, c in enumerate(CORNERS):
        for j, base in enumerate(MODEL_INPUTS):
            d[f"{base}_{c}"] = 100.0 * t + 10 * j + k + (4000.0 if base == "fz" else 0.0)
        tread = np.full(n, np.nan)
        tread[::temp_every] = 80 + t[::temp_every]
        d[f"tread_temp_{c}"] = tread
    return pd.DataFrame(d)


@pytest.fixture
def frame() -> pd.DataFrame:
    """3 s of smooth demo data: 100 Hz forces, 50 Hz tread and carcass temperatures."""
    return demo_frame(3.0, 100.0, 50.0, lap_time=1.5, carcass=True, seed=3)


@pytest.fixture
def reference(frame: pd.DataFrame) -> pd.DataFrame:
    return canonical_frame(frame).set_index("time")
