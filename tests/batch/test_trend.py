"""The season trend: outlier and drift tests against tables built with known values."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tyrefit.batch import read_table, trend, write_table
from tyrefit.exceptions import TyrefitError
from tyrefit.io.schema import CORNERS
from tyrefit.report.trend import trend_report_html


def _table(p1: np.ndarray, se: float, track_temp=None, compounds=None, dated=True) -> pd.DataFrame:
    """One recording per value: p1 as given in every corner, p2 and p3 constant, each with stderr ``se``."""
    rows = []
    for i, v in enumerate(p1):
        for c in CORNERS:
            rows.append({"path": f"/season/r{i:02d}.mcap", "recording": f"r{i:02d}.mcap", "corner": c,
                         "status": "ok", "p1": v, "p1_stderr": se, "p2": 0.006, "p2_stderr": 1e-4,
                         "p3": 250.0, "p3_stderr": 1.0, "track": "Catalunya" if i % 2 else "Monza",
                         "compound": None if compounds is None else compounds[i],
                         "date": f"2026-05-{i + 1:02d}" if dated else None,
                         "track_temp_C": None if track_temp is None else track_temp[i]})
    rows.append({"path": "/season/bad.mcap", "recording": "bad.mcap", "corner": None, "status": "failed",
                 "error": "no time column"})
    return pd.DataFrame(rows)


def _series(doc, corner="FL", parameter="p1"):
    return next(s for s in doc["series"] if s["corner"] == corner and s["parameter"] == parameter)


def test_one_shifted_recording_is_the_only_outlier():
    rng = np.random.default_rng(3)
    se = 1e-3
    p1 = 0.73 + rng.normal(0, se, 15)
    p1[6] += 20 * se
    doc = trend(_table(p1, se)).to_dict()
    s = _series(doc)
    assert [p["recording"] for p in s["points"] if p["outlier"]] == ["r06.mcap"]
    assert _series(doc, parameter="p3")["points"] and not any(p["outlier"] for p in _series(doc, parameter="p3")
                                                             ["points"])
    # the leave-one-out z of the shifted one: (x - mean of the others) / sqrt(phi (se^2 + se^2/14)), phi the
    # others' Birge ratio (chi-square over 13 degrees of freedom, at least 1)
    others = np.delete(p1, 6)
    phi = max(1.0, ((others - others.mean()) ** 2).sum() / se ** 2 / 13)
    z = (p1[6] - others.mean()) / np.sqrt(phi * (se ** 2 + se ** 2 / 14))
    assert s["points"][6]["z"] == pytest.approx(z, rel=1e-9) and z > 10
    assert s["weighted_mean"] == pytest.approx(p1.mean(), rel=1e-12)  # equal weights
    assert {o["recording"] for o in doc["outliers"]} == {"r06.mcap"} and len(doc["outliers"]) == 4
    assert doc["recordings"] == 15 and doc["time_axis"].startswith("days")


def test_a_drift_is_found_with_the_slope_of_weighted_least_squares():
    rng = np.random.default_rng(4)
    se = 5e-4
    days = np.arange(12, dtype=float)
    p1 = 0.73 + 2e-3 * days + rng.normal(0, se, 12)
    d = _series(trend(_table(p1, se)).to_dict())["drift"]
    slope, intercept = np.polyfit(days, p1, 1, w=np.full(12, 1 / se))
    assert d["slope"] == pytest.approx(slope, rel=1e-9) and d["intercept"] == pytest.approx(intercept, rel=1e-9)
    assert d["flagged"] and d["p_value"] < 1e-6 and abs(d["slope"] - 2e-3) < 3 * d["slope_stderr"]
    flat = _series(trend(_table(0.73 + rng.normal(0, se, 12), se)).to_dict())["drift"]
    assert not flat["flagged"] and flat["p_value"] > 0.01


def test_scatter_beyond_the_stderrs_is_not_an_outlier_or_a_drift():
    """Recordings that scatter ten times more than their stderrs (day-to-day variation): the Birge ratio
    scales the errors, so ordinary scatter is not flagged, while a drift against a column still is."""
    rng = np.random.default_rng(5)
    se, spread = 1e-4, 1e-3
    temp = np.linspace(20, 45, 16)
    p1 = 0.73 + rng.normal(0, spread, 16)
    doc = trend(_table(p1 + 4e-4 * (temp - 30), se, track_temp=temp), by="track_temp_C").to_dict()
    s = _series(doc)
    assert s["birge_ratio"] > 20 and not any(p["outlier"] for p in s["points"])
    assert s["drift_by"]["flagged"] and abs(s["drift_by"]["slope"] - 4e-4) < 3 * s["drift_by"]["slope_stderr"]
    calm = trend(_table(p1, se, track_temp=temp), by="track_temp_C").to_dict()
    assert not _series(calm)["drift_by"]["flagged"]


def test_groups_per_track_and_compound_and_the_report(tmp_path):
    p1 = np.array([0.70, 0.72, 0.74, 0.76, 0.71, 0.73])
    df = _table(p1, 1e-3, compounds=["C2", "C2", "C3", "C3", "C2", "C3"], dated=False)
    write_table(df.to_dict("records"), tmp_path)
    table = read_table(tmp_path / "results.parquet")
    doc = trend(table, source="results.parquet").to_dict()
    assert doc["time_axis"].startswith("recording order")
    g = {(x["track"], x["compound"]): x for x in doc["groups"] if x["corner"] == "RR" and x["parameter"] == "p1"}
    # Monza = even rows (0.70 C2, 0.74 C3, 0.71 C2), Catalunya = odd rows (0.72 C2, 0.76 C3, 0.73 C3)
    assert g[("Monza", "C2")]["mean"] == pytest.approx(0.705) and g[("Monza", "C2")]["n"] == 2
    assert g[("Catalunya", "C3")]["mean"] == pytest.approx(0.745) and g[("Monza", "C3")]["n"] == 1
    out = trend_report_html(doc, tmp_path / "trend.html")
    html = out.read_text()
    assert html.count("data:image/png;base64,") == 3 and "Monza" in html and "http" not in html.split("<body>")[1]
    with pytest.raises(TyrefitError, match="holds no numbers"):
        trend(table, by="track")
    with pytest.raises(TyrefitError, match="no fitted recording"):
        trend(table[table["status"] == "failed"])


def test_repeated_rows_count_once_and_bad_dates_fall_back_to_the_recording_order():
    rng = np.random.default_rng(5)
    table = _table(0.73 + rng.normal(0, 1e-3, 4), 1e-3)
    once = trend(table).to_dict()
    thrice = trend(pd.concat([table] * 3)).to_dict()
    assert [s["n"] for s in thrice["series"]] == [s["n"] for s in once["series"]] == [4] * 12
    assert thrice["recordings"] == 4 and thrice["series"][0]["weighted_mean"] == once["series"][0]["weighted_mean"]
    assert thrice["warnings"] == ["32 row(s) repeat a recording and corner already in the table (e.g. "
                                  "/season/r00.mcap FL); each recording is counted once (its last row)"]
    dated = table.copy()
    dated.loc[dated["recording"] == "r01.mcap", "date"] = "not-a-date"
    doc = trend(dated).to_dict()
    assert doc["time_axis"].startswith("recording order")
    assert doc["warnings"] == ["4 row(s) have a date that is not a date ('not-a-date'); the drift is tested against "
                               "the recording order"]
