"""Physically impossible telemetry is refused or cleaned with a warning (issue 13, item 6)."""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
import pytest

from tyrefit.exceptions import TelemetryError, TelemetryWarning, TimestampError, UnitError
from tyrefit.io import load, write_mcap
from tyrefit.io.plausibility import (FZ_NONPOSITIVE_MAX_SHARE, MAX_GRID_ROWS, MAX_LAP_DURATION, MAX_SAMPLE_INTERVAL,
                                     MIN_SAMPLE_INTERVAL, MIN_TOP_SPEED, TREAD_TEMP_MAX, TREAD_TEMP_MIN)
from tyrefit.io.telemetry import Telemetry

REPO = Path(__file__).resolve().parents[2]
LAP = REPO / "telemetry" / "lap.csv"
#: a refused file must be refused at once, not after building a huge grid
REFUSE_WITHIN_S = 2.0


def lap_frame() -> pd.DataFrame:
    return pd.read_csv(LAP, comment="#")


def write(df: pd.DataFrame, path: Path) -> Path:
    df.to_csv(path, index=False)
    return path


def load_recording(path: Path, **kw: Any) -> tuple[Telemetry, list[str]]:
    """Load ``path``; return the telemetry and every warning issued (all must be TelemetryWarnings)."""
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        tel = load(path, **kw)
    assert all(issubclass(w.category, TelemetryWarning) for w in got), [str(w.message) for w in got]
    msgs = [str(w.message) for w in got]
    assert tel.meta.warnings == msgs
    return tel, msgs


def refused(exc: type[Exception], call: Callable[[], object]) -> str:
    """Run ``call``, which must raise exactly ``exc`` quickly and without any warning; its message."""
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        start = time.perf_counter()
        with pytest.raises(exc) as info:
            call()
        elapsed = time.perf_counter() - start
    assert type(info.value) is exc
    assert elapsed < REFUSE_WITHIN_S
    assert [str(w.message) for w in got] == []
    return str(info.value)


def reading_rows(df: pd.DataFrame, corner: str = "FL") -> np.ndarray:
    return np.flatnonzero(df[f"tread_temp_{corner}"].notna().to_numpy())


# ----------------------------------------------------------------------------- thresholds
def test_thresholds() -> None:
    assert (MIN_SAMPLE_INTERVAL, MAX_SAMPLE_INTERVAL) == (1e-4, 1.0)
    assert MAX_LAP_DURATION == 1800.0
    assert FZ_NONPOSITIVE_MAX_SHARE == 0.5
    assert MIN_TOP_SPEED == 1.0
    assert (TREAD_TEMP_MIN, TREAD_TEMP_MAX) == (-40.0, 250.0)


def test_bundled_samples_load_without_warnings() -> None:
    files = sorted((REPO / "telemetry").glob("*.mcap")) + sorted((REPO / "telemetry").glob("*.csv"))
    assert {"lap.csv", "lap.mcap", "stint_5laps.mcap", "mystery_5laps.mcap"} <= {f.name for f in files}
    for f in files:
        tel, msgs = load_recording(f)
        assert msgs == [], f.name
        assert not tel.meta.unusable_corners, f.name


# ----------------------------------------------------------------------------- time
def test_time_in_milliseconds_is_refused(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 1000.0
    msg = refused(TimestampError, lambda: load(write(df, tmp_path / "ms.csv")))
    assert "the fastest input channel speed (speed) has a median sample interval of 10 s" in msg
    assert "(the recording spans 82020 s), outside the plausible 0.1 ms to 1 s" in msg
    assert "declare (or correct) its unit in the channel map, e.g. `time: {column: time, unit: ms}`" in msg


def test_time_in_milliseconds_loads_once_the_unit_is_declared(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 1000.0
    tel, msgs = load_recording(write(df, tmp_path / "ms.csv"), channel_map={"time": {"column": "time", "unit": "ms"}})
    assert msgs == []
    assert tel.meta.grid_rate_hz == 100
    assert len(tel.data) == len(df)
    assert [round(lap.duration, 2) for lap in tel.meta.laps] == [82.03]


def test_time_in_milliseconds_is_refused_whatever_the_grid_rate(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 1000.0
    path = write(df, tmp_path / "ms.csv")
    msg = refused(TimestampError, lambda: load(path, grid_rate=100.0))
    assert "median sample interval of 10 s" in msg


def test_time_scaled_by_1e300_is_refused_at_once(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 1e300
    path = write(df, tmp_path / "huge.csv")
    msg = refused(TimestampError, lambda: load(path))
    assert "median sample interval of 1e+298 s (the recording spans 8.202e+301 s)" in msg
    assert "`time: {column: time, unit: ms}`" in msg
    refused(TimestampError, lambda: load(path, grid_rate=100.0))


def test_microsecond_time_suggests_us(tmp_path: Path) -> None:
    df = lap_frame().rename(columns={"time": "Time [us]"})
    df["Time [us]"] *= 1e6
    path = write(df, tmp_path / "us.csv")
    msg = refused(TimestampError, lambda: load(path, channel_map={"time": {"column": "Time [us]"}}))
    assert "median sample interval of 1e+04 s" in msg
    assert '`time: {column: "Time [us]", unit: us}`' in msg


def test_mcap_time_not_in_seconds_points_at_the_writer(tmp_path: Path) -> None:
    df = lap_frame().iloc[:300].copy()
    df["time"] *= 1000.0
    path = write_mcap(df, tmp_path / "ms.mcap")
    msg = refused(TimestampError, lambda: load(path))
    assert "median sample interval of 10 s" in msg
    assert "MCAP message log_time must be in nanoseconds: fix the writer of the file" in msg


def test_a_timestamp_jump_is_refused_before_the_grid_is_built(tmp_path: Path) -> None:
    df = lap_frame()
    df.loc[len(df) - 1, "time"] = 1e300
    path = write(df, tmp_path / "jump.csv")
    msg = refused(TimestampError, lambda: load(path))
    assert "the time grid would have 1e+302 rows (1e+300 s at 100 Hz), more than 20,000,000" in msg
    assert "check the time stamps for a jump, or pass a lower grid_rate" in msg


def test_a_grid_rate_that_makes_a_huge_grid_is_refused() -> None:
    msg = refused(TimestampError, lambda: load(LAP, grid_rate=1e9))
    assert f"rows (82.02 s at 1e+09 Hz), more than {MAX_GRID_ROWS:,}" in msg


def test_a_lap_longer_than_30_minutes_warns(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 23.0  # 0.23 s sample interval, a 31.4 min lap
    tel, msgs = load_recording(write(df, tmp_path / "slow.csv"))
    assert msgs == ["1 lap(s) longer than 30 min (lap 1: 1886.69 s = 31.4 min): check the time unit "
                    "(`time: {column: NAME, unit: UNIT}` in the channel map) and the lap/distance channel"]
    assert len(tel.data) == len(df)
    assert tel.corners == ["FL", "FR", "RL", "RR"]


def test_a_lap_shorter_than_30_minutes_does_not_warn(tmp_path: Path) -> None:
    df = lap_frame()
    df["time"] *= 21.0  # 28.7 min
    _tel, msgs = load_recording(write(df, tmp_path / "slow.csv"))
    assert msgs == []


# ----------------------------------------------------------------------------- Fz
def test_negative_fz_on_every_row_is_refused(tmp_path: Path) -> None:
    df = lap_frame()
    for c in ("FL", "FR", "RL", "RR"):
        df[f"fz_{c}"] = -df[f"fz_{c}"]
    msg = refused(TelemetryError, lambda: load(write(df, tmp_path / "fz.csv")))
    assert msg.endswith(
        "no corner is usable (FL: Fz <= 0 on 100.0 % of the readings; FR: Fz <= 0 on 100.0 % of the readings; "
        "RL: Fz <= 0 on 100.0 % of the readings; RR: Fz <= 0 on 100.0 % of the readings); check the sign and unit "
        "of the Fz channels (the load on a tyre is positive) in the channel map or the logger")


def test_negative_fz_on_one_corner_leaves_it_out(tmp_path: Path) -> None:
    df = lap_frame()
    df["fz_FL"] = -df["fz_FL"]
    tel, msgs = load_recording(write(df, tmp_path / "fz.csv"))
    reason = ("Fz <= 0 on 100.0 % of its 8203 readings (fz_FL); check the sign and unit of the Fz channel "
              "(the load on a tyre is positive)")
    assert msgs == [f"corner FL left out: {reason}"]
    assert tel.meta.unusable_corners == {"FL": reason}
    assert tel.corners == ["FR", "RL", "RR"]
    assert tel.flags["fz_nonpositive_FL"].all()


def test_fz_share_threshold_is_more_than_half(tmp_path: Path) -> None:
    df = lap_frame()
    n = len(df)
    df.loc[: n // 2 - 1, "fz_FR"] = -100.0  # 4101 of 8203 rows: below half, only flagged
    df.loc[: n // 2, "fz_RR"] = -100.0  # 4102 of 8203 rows: above half, left out
    tel, msgs = load_recording(write(df, tmp_path / "fz.csv"))
    assert len(msgs) == 2
    assert msgs[0].startswith("corner RR left out: Fz <= 0 on 50.0 % of its 8203 readings (fz_RR)")
    assert msgs[1].startswith("fz_FR: Fz <= 0 on 4101 row(s)")
    assert tel.corners == ["FL", "FR", "RL"]


# ----------------------------------------------------------------------------- speed
def test_speed_zero_everywhere_is_refused(tmp_path: Path) -> None:
    df = lap_frame()
    df["speed"] = 0.0
    msg = refused(TelemetryError, lambda: load(write(df, tmp_path / "still.csv")))
    assert msg.endswith(
        "the car never moves: speed (speed) never exceeds 1 m/s over the whole recording (maximum 0 m/s); "
        "check which channel is mapped to speed and its unit in the channel map, e.g. "
        "`speed: {column: NAME, unit: km/h}`")


def test_speed_above_1_m_s_somewhere_is_enough(tmp_path: Path) -> None:
    df = lap_frame()
    df["speed"] = 0.5
    df.loc[4000, "speed"] = 1.5
    _tel, msgs = load_recording(write(df, tmp_path / "slow.csv"))
    assert msgs == []


# ----------------------------------------------------------------------------- Inf
def test_infinite_readings_are_counted_and_dropped(tmp_path: Path) -> None:
    df = lap_frame()
    tread_rows = reading_rows(df)[100:1300:100]  # 12 readings
    df.loc[tread_rows, "tread_temp_FL"] = np.inf
    fx_rows = [500, 1500, 2500, 3500, 4500]
    df.loc[fx_rows, "fx_FR"] = [np.inf, -np.inf, np.inf, -np.inf, np.inf]
    tel, msgs = load_recording(write(df, tmp_path / "inf.csv"))
    assert len(msgs) == 3
    assert "fx_FR (fx_FR): 5 infinite reading(s) dropped (treated as missing)" in msgs
    assert "tread_temp_FL (tread_temp_FL): 12 infinite reading(s) dropped (treated as missing)" in msgs
    assert any(m.startswith("fx_FR (fx_FR): 5 gap(s) of up to 0.2 s interpolated linearly") for m in msgs)
    assert tel.meta.channels["tread_temp_FL"].n_samples == 4102 - 12
    assert not tel.measured["tread_temp_FL"].to_numpy()[tread_rows].any()
    fx = tel.channel("fx", "FR")
    assert np.isfinite(fx).all()
    assert tel.flags["gap_interpolated"].to_numpy()[fx_rows].all()


# ----------------------------------------------------------------------------- tread temperature
def test_tread_in_kelvin_is_refused_with_unit_k(tmp_path: Path) -> None:
    df = lap_frame()
    for c in ("FL", "FR", "RL", "RR"):
        df[f"tread_temp_{c}"] += 273.15
    msg = refused(UnitError, lambda: load(write(df, tmp_path / "k.csv")))
    assert "tread_temp_FL (tread_temp_FL) has median 353.8, which looks like Kelvin, not °C" in msg
    assert '`tread_temp_FL: {column: "tread_temp_FL", unit: K}`' in msg


def test_tread_in_kelvin_loads_once_declared(tmp_path: Path) -> None:
    df = lap_frame()
    for c in ("FL", "FR", "RL", "RR"):
        df[f"tread_temp_{c}"] += 273.15
    cmap = {"channels": {"tread_temp_{corner}": {"column": "tread_temp_{corner}", "unit": "K"}}}
    tel, msgs = load_recording(write(df, tmp_path / "k.csv"), channel_map=cmap)
    assert msgs == []
    assert tel.measured["tread_temp_FL"].sum() == 4102


def test_a_few_tread_spikes_are_dropped_with_a_warning(tmp_path: Path) -> None:
    df = lap_frame()
    rows = reading_rows(df)[[50, 500, 1000, 3000]]
    df.loc[rows, "tread_temp_FL"] = [400.0, 400.0, 400.0, -60.0]
    tel, msgs = load_recording(write(df, tmp_path / "spikes.csv"))
    assert msgs == ["tread_temp_FL (tread_temp_FL): 4 reading(s) outside the plausible -40 to 250 °C treated as "
                    "missing (most extreme: 400 °C)"]
    assert tel.meta.channels["tread_temp_FL"].n_samples == 4102 - 4
    assert not tel.measured["tread_temp_FL"].to_numpy()[rows].any()
    assert np.nanmax(tel.channel("tread_temp", "FL")) < TREAD_TEMP_MAX
    assert tel.corners == ["FL", "FR", "RL", "RR"]


def test_most_tread_readings_out_of_range_are_refused(tmp_path: Path) -> None:
    df = lap_frame()
    rows = reading_rows(df, "RR")
    df.loc[rows[: int(0.6 * rows.size)], "tread_temp_RR"] = -100.0
    msg = refused(UnitError, lambda: load(write(df, tmp_path / "cold.csv")))
    assert msg.endswith(
        "tread_temp_RR (tread_temp_RR): 2461 of 4102 readings (60 %) are outside the plausible -40 to 250 °C; "
        "check the channel and declare its unit in the channel map, e.g. "
        '`tread_temp_RR: {column: "tread_temp_RR", unit: K}` for Kelvin')
