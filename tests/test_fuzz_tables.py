"""Fuzzing the car file and the trend table: any content gives a car (a trend) or a TyrefitError, nothing else.

Car: the bundled sample car with keys replaced by any YAML value (numbers near and past every range, units,
text, lists, mappings), removed or added, and Magic-Formula tyres with any C, E and B.  Trend: a valid
results table with cells overwritten (text, 1e308, inf, NaN, negative, zero), columns dropped and rows
repeated.  Derandomized, so CI sees the same examples every time.
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tyrefit.batch import trend
from tyrefit.exceptions import TyrefitError, TyrefitWarning
from tyrefit.vehicle import Car
from tyrefit.vehicle.carfile import car_from_dict, sample_car_path, _peaks_from_mf

FUZZ = settings(max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
SAMPLE = yaml.safe_load(sample_car_path().read_text())
CORNERS = ("FL", "FR", "RL", "RR")

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.sampled_from([0, -0.0, 1e-300, 1 - 1e-12, 1 + 1e-12, 2 - 1e-12, 1e308, -1e308]))
values = st.one_of(numbers, st.booleans(), st.none(), st.text(max_size=12),
                   numbers.map(lambda v: f"{v} {np.random.default_rng(0).choice(['kg', 'mm', '%', 'kW', 'lb'])}"),
                   st.lists(numbers, max_size=3), st.dictionaries(st.text(max_size=5), numbers, max_size=2))


def _paths(doc, prefix=()):
    for k, v in doc.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))


PATHS = list(_paths(SAMPLE))


@st.composite
def car_docs(draw: st.DrawFn) -> dict:
    doc = copy.deepcopy(SAMPLE)
    if draw(st.booleans()):
        doc["tyre"] = {"B_lateral": draw(numbers), "B_longitudinal": draw(numbers), "C": draw(numbers),
                       "E": draw(numbers)}
    for _ in range(draw(st.integers(0, 4))):
        path = draw(st.sampled_from(PATHS))
        node = doc
        for k in path[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            continue
        if draw(st.integers(0, 4)) == 0:
            node.pop(path[-1], None)
        else:
            node[path[-1]] = draw(values)
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.text(min_size=1, max_size=6))] = draw(values)
    return doc


@FUZZ
@given(car_docs())
def test_a_car_file_gives_a_car_or_a_tyrefit_error(doc):
    try:
        car = car_from_dict(doc, where="fuzz.yaml")
    except TyrefitError as exc:
        assert str(exc).startswith("fuzz.yaml: ") and len(str(exc)) < 1000
        return
    assert isinstance(car, Car) and math.isfinite(car.mass)


@FUZZ
@given(st.floats(1.0, 2.0, exclude_min=True, exclude_max=True), st.floats(-50.0, 1.0, exclude_min=True,
                                                                          exclude_max=True))
def test_every_c_and_e_inside_their_ranges_give_peaks_or_a_named_refusal(c, e):
    try:
        out = _peaks_from_mf(10.0, 12.0, c, e, "car.yaml")
    except TyrefitError as exc:
        assert str(exc).startswith("car.yaml: tyre.")
        return
    u = out["stiffness_ratio"] / c  # the peak's B*slip solves (1 - E) u + E atan(u) = tan(pi / (2 C))
    assert (1 - e) * u + e * math.atan(u) == pytest.approx(math.tan(math.pi / (2 * c)), rel=1e-9)


def _table() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    return pd.DataFrame([{"path": f"/s/r{i}.mcap", "recording": f"r{i}.mcap", "corner": c, "status": "ok",
                          "p1": 0.73 + rng.normal(0, 1e-3), "p1_stderr": 1e-3, "p2": 0.006, "p2_stderr": 1e-4,
                          "p3": 250.0, "p3_stderr": 1.0, "date": f"2026-05-0{i + 1}", "track": "Monza",
                          "track_temp_C": 30.0 + i} for i in range(5) for c in CORNERS])


CELLS = st.one_of(numbers, st.text(max_size=8), st.none(), st.sampled_from(["2026-13-45", "yesterday", "XX"]))
COLUMNS = list(_table().columns)


@st.composite
def tables(draw: st.DrawFn) -> pd.DataFrame:
    df = _table().astype(object)
    for _ in range(draw(st.integers(0, 6))):
        df.iat[draw(st.integers(0, len(df) - 1)), draw(st.integers(0, len(COLUMNS) - 1))] = draw(CELLS)
    if draw(st.integers(0, 5)) == 0:
        df = df.drop(columns=[draw(st.sampled_from(COLUMNS))])
    if draw(st.integers(0, 3)) == 0:
        df = pd.concat([df, df.iloc[: draw(st.integers(0, len(df)))]])
    return df


@settings(FUZZ, max_examples=30)
@given(tables(), st.sampled_from([None, "track_temp_C"]))
def test_a_trend_table_gives_a_trend_or_a_tyrefit_error(df, by):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            doc = trend(df, by=by if by in df.columns else None).to_dict()
        except TyrefitError as exc:
            assert len(str(exc)) < 1000
            return
    for s in doc["series"]:
        assert math.isfinite(s["weighted_mean"]) and s["n"] >= 1
