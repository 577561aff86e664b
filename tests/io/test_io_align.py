"""Grid alignment against hand-made data with known answers."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import simple_frame
from tyrefit.exceptions import TelemetryWarning
from tyrefit.io import load, write_csv, write_mcap
from tyrefit.io.align import find_gaps
from tyrefit.model import ThermalModel
from tyrefit.model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from tyrefit.model.inputs import model_inputs


def test_50hz_temperatures_land_on_every_second_100hz_row(tmp_path: Path) -> None:
    df = simple_frame(2.0, 100.0, temp_every=2)
    tel = load(write_mcap(df, tmp_path / "a.mcap"))
    mask = tel.mask("tread_temp", "FL")
    assert mask.tolist() == [True, False] * 100
    t = tel.time
    np.testing.assert_allclose(tel.channel("tread_temp", "FL")[mask], 80 + t[mask])
    assert np.isnan(tel.channel("tread_temp", "FL")[~mask]).all()
    assert tel.meta.warnings == []  # a slower channel is not a gap
    assert tel.meta.grid_rate_hz == 100
    assert tel.meta.channels["tread_temp_FL"].rate_hz == 50


def test_off_grid_readings_go_to_the_nearest_row_and_are_not_interpolated(tmp_path: Path) -> None:
    df = simple_frame(1.0, 100.0, temp_every=1)
    # temperature logged at 20 Hz, 3 ms after the force samples, in its own topic
    t_temp = np.arange(20) / 20 + 0.003
    forces = df.drop(columns=[c for c in df.columns if c.startswith("tread")])
    temps = pd.DataFrame({"time": t_temp, **{f"tread_temp_{c}": 90 + t_temp for c in ("FL", "FR", "RL", "RR")}})
    merged = pd.concat([forces, temps]).sort_values("time", kind="stable").reset_index(drop=True)
    tel = load(write_mcap(merged, tmp_path / "a.mcap"))
    rows = np.flatnonzero(tel.mask("tread_temp", "RR"))
    assert rows.tolist() == list(range(0, 100, 5))
    np.testing.assert_allclose(tel.channel("tread_temp", "RR")[rows], 90 + t_temp)  # the real readings
    assert tel.meta.warnings == []


def test_sampled_channel_faster_than_grid_keeps_the_nearest_reading(tmp_path: Path) -> None:
    df = simple_frame(1.0, 100.0, temp_every=1)
    tel = load(write_csv(df, tmp_path / "a.csv"), grid_rate=50)
    assert tel.meta.grid_rate_hz == 50
    assert tel.mask("tread_temp", "FL").all()
    np.testing.assert_allclose(tel.channel("tread_temp", "FL"), 80 + tel.time)
    np.testing.assert_allclose(tel.channel("fx", "FL"), 100 * tel.time + 10)
    assert any("faster than the 50 Hz grid" in note for note in tel.meta.info)


def test_short_gap_is_interpolated_on_the_known_line_with_a_warning(tmp_path: Path) -> None:
    df = simple_frame(2.0, 100.0)
    df.loc[(df.time > 0.995) & (df.time < 1.095), "fx_FL"] = np.nan  # 10 rows = 0.1 s
    path = write_csv(df, tmp_path / "a.csv")
    with pytest.warns(TelemetryWarning, match=r"fx_FL .*1 gap\(s\).*interpolated.*0\.1 s at t = 0\.990 s"):
        tel = load(path)
    np.testing.assert_allclose(tel.channel("fx", "FL"), 100 * tel.time + 10, atol=1e-9)
    assert len(tel.data) == 200 and tel.meta.segments == [(0, 200)]
    gap = tel.meta.gaps[0]
    assert (gap.channel, gap.action) == ("fx_FL", "interpolated")
    assert gap.duration == pytest.approx(0.1)
    assert tel.flags["gap_interpolated"].sum() == 10
    assert len(tel.meta.warnings) == 1


def test_gap_of_exactly_0_2_s_is_still_interpolated(tmp_path: Path) -> None:
    df = simple_frame(2.0, 100.0)
    df.loc[(df.time > 0.995) & (df.time < 1.195), "speed"] = np.nan  # 20 rows
    with pytest.warns(TelemetryWarning, match="interpolated"):
        tel = load(write_csv(df, tmp_path / "a.csv"))
    assert tel.meta.segments == [(0, 200)]


def test_long_gap_splits_the_data_into_two_segments(tmp_path: Path) -> None:
    df = simple_frame(3.0, 100.0)
    df.loc[(df.time > 0.995) & (df.time < 1.995), "slip_angle_RL"] = np.nan  # 100 rows = 1 s
    path = write_csv(df, tmp_path / "a.csv")
    with pytest.warns(TelemetryWarning, match=r"slip_angle_RL .*longer than 0\.2 s cut out.*1 s at t = 0\.990 s"):
        tel = load(path)
    assert tel.meta.segments == [(0, 100), (100, 200)]
    assert len(tel.data) == 200
    t = tel.time
    assert t[99] == pytest.approx(0.99) and t[100] == pytest.approx(2.0)
    assert tel.meta.gaps[0].action == "cut" and tel.meta.gaps[0].duration == pytest.approx(1.0)
    # the readings inside the cut are gone, the others stay on their rows
    assert tel.mask("tread_temp", "FL").sum() == 100
    assert [s.stop - s.start for s in tel.segment_slices()] == [100, 100]


def test_gap_from_missing_mcap_messages(tmp_path: Path) -> None:
    df = simple_frame(3.0, 100.0)
    keep = ~((df.time > 0.995) & (df.time < 1.995))
    tyre = [c for c in df.columns if c.endswith("_FR") and not c.startswith("tread")]
    df.loc[~keep, tyre] = np.nan  # no /tyre/FR messages for 1 s
    path = write_mcap(df, tmp_path / "a.mcap")
    with pytest.warns(TelemetryWarning, match="cut out"):
        tel = load(path)
    assert tel.meta.segments == [(0, 100), (100, 200)]


def test_long_gap_in_optional_channel_is_left_nan(tmp_path: Path) -> None:
    df = simple_frame(3.0, 100.0).assign(distance=lambda d: 10 * d.time)
    df.loc[(df.time > 0.995) & (df.time < 1.995), "distance"] = np.nan
    with pytest.warns(TelemetryWarning, match=r"distance .*left as NaN"):
        tel = load(write_csv(df, tmp_path / "a.csv"))
    assert tel.meta.segments == [(0, 300)]
    assert np.isnan(tel.channel("distance")[100:199]).all()


def test_slower_linear_channel_is_interpolated_without_warning(tmp_path: Path) -> None:
    df = simple_frame(1.0, 100.0)
    df.loc[df.index % 5 != 0, "speed"] = np.nan  # speed at 20 Hz: /vehicle messages at 20 Hz
    tel = load(write_mcap(df, tmp_path / "a.mcap"))
    assert tel.meta.warnings == []
    t = tel.time
    inside = t <= 0.95 + 1e-9
    np.testing.assert_allclose(tel.channel("speed")[inside], 50 + t[inside])
    assert tel.meta.channels["speed"].rate_hz == 20


def test_fz_nonpositive_rows_are_flagged_with_one_warning_per_corner(tmp_path: Path) -> None:
    df = simple_frame(1.0, 100.0)
    df.loc[10:14, "fz_FL"] = 0.0
    df.loc[50:51, "fz_FL"] = -20.0
    df.loc[30, "fz_RR"] = -1.0
    with pytest.warns(TelemetryWarning) as rec:
        tel = load(write_csv(df, tmp_path / "a.csv"))
    msgs = [str(w.message) for w in rec]
    assert len([m for m in msgs if "Fz <= 0" in m]) == 2
    assert any("fz_FL: Fz <= 0 on 7 row(s)" in m for m in msgs)
    assert tel.flags["fz_nonpositive_FL"].sum() == 7
    assert tel.flags["fz_nonpositive_RR"].to_numpy().nonzero()[0].tolist() == [30]
    assert not tel.flags["fz_nonpositive_FR"].any()
    assert tel.meta.warnings == msgs


def test_laps_from_lap_channel(tmp_path: Path) -> None:
    df = simple_frame(3.0, 100.0)
    df["lap"] = np.where(df.time < 1.0, 3, np.where(df.time < 2.0, 4, 5))
    df["distance"] = 100 * (df.time % 1.0)
    tel = load(write_csv(df, tmp_path / "a.csv"))
    assert [(lap.lap, lap.t_start, round(lap.duration, 9)) for lap in tel.meta.laps] == [
        (3, 0.0, 1.0), (4, 1.0, 1.0), (5, 2.0, 1.0)]
    assert [lap.complete for lap in tel.meta.laps] == [True, True, True]
    assert tel.select_laps([4]).time[0] == pytest.approx(1.0)


def test_partial_laps_are_not_complete(tmp_path: Path) -> None:
    df = simple_frame(2.0, 100.0)
    df["lap"] = np.where(df.time < 0.5, 1, np.where(df.time < 1.5, 2, 3))
    df["distance"] = 100 * ((df.time + 0.5) % 1.0)  # starts and ends mid-lap
    tel = load(write_csv(df, tmp_path / "a.csv"))
    assert [lap.complete for lap in tel.meta.laps] == [False, True, False]


def test_laps_from_distance_wrapping(tmp_path: Path) -> None:
    df = simple_frame(3.0, 100.0)
    df["distance"] = 100 * (df.time % 1.0)
    tel = load(write_mcap(df, tmp_path / "a.mcap"))
    assert [lap.lap for lap in tel.meta.laps] == [1, 2, 3]
    assert tel.meta.laps[1].t_start == pytest.approx(1.0)
    assert any("distance" in note for note in tel.meta.info)


def test_missing_ambient_and_track_use_documented_constants_without_warning(tmp_path: Path) -> None:
    """io reports the missing channels and fills nothing in; the model applies its 25/35 degC, once."""
    path = write_csv(simple_frame(1.0), tmp_path / "a.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tel = load(path)
    assert tel.meta.constants == {}
    assert any("no ambient_temp channel" in note and "model uses its default" in note for note in tel.meta.info)
    assert tel.meta.warnings == []
    built = ThermalModel().build()
    U = model_inputs(built, tel, "FL")
    assert (DEFAULT_AMBIENT_C, DEFAULT_TRACK_C) == (25.0, 35.0)
    assert (U[:, built.input_names.index("ambient_temp")] == 25.0).all()
    assert (U[:, built.input_names.index("track_temp")] == 35.0).all()
    tel2 = load(path, ambient_temp=18.5, track_temp=41)
    assert tel2.meta.constants == {"ambient_temp": 18.5, "track_temp": 41.0}
    assert (model_inputs(built, tel2, "FL")[:, built.input_names.index("track_temp")] == 41.0).all()


def test_grid_covers_only_the_overlap_of_the_inputs(tmp_path: Path) -> None:
    df = simple_frame(2.0, 100.0)
    df.loc[:49, "fy_FR"] = np.nan  # starts 0.5 s late
    with pytest.warns(TelemetryWarning, match=r"fy_FR starts at t = 0\.500 s"):
        tel = load(write_csv(df, tmp_path / "a.csv"))
    assert tel.time[0] == pytest.approx(0.5)


def test_find_gaps_known_answer() -> None:
    t = np.arange(10) * 0.1
    v = np.ones(10)
    v[3:6] = np.nan
    gaps, period = find_gaps(t, v)
    assert period == pytest.approx(0.1)
    assert gaps == [(pytest.approx(0.2), pytest.approx(0.6), pytest.approx(0.3))]
