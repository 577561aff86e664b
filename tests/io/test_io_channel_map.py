"""Channel maps (YAML) and unit conversion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import simple_frame
from tyrefit.exceptions import ChannelMapError, ChannelMissingError, UnitError
from tyrefit.io import load, write_mcap
from tyrefit.io.channel_map import default_map, from_dict, list_presets, preset, resolve_channel_map
from tyrefit.io.units import check_unit, convert, convert_from_canonical, same_unit


def test_presets_ship_and_canonical_equals_the_default_map() -> None:
    assert {"canonical", "motec_example"} <= set(list_presets())
    canon = preset("canonical").with_defaults()
    default = default_map()
    assert set(canon.entries) == set(default.entries)
    for name, src in default.entries.items():
        c = canon.entries[name]
        assert (c.column, c.topic, c.field) == (src.column, src.topic, src.field), name


def test_motec_preset_names() -> None:
    m = preset("motec_example")
    assert m.entries["tread_temp_FL"].column == "Tyre Temp FL Centre"
    assert m.entries["speed"].column == "Ground Speed"
    assert m.time.column == "Time"


def test_corner_templates_shorthand_and_null() -> None:
    m = from_dict({"channels": {"fx_{corner}": {"column": "Fx {corner}", "unit": "kN"},
                                "speed": "v", "pressure_FL": None}}).with_defaults()
    assert [m.entries[f"fx_{c}"].column for c in ("FL", "FR", "RL", "RR")] == ["Fx FL", "Fx FR", "Fx RL", "Fx RR"]
    assert m.entries["fx_RR"].unit == "kN"
    assert m.entries["speed"].column == "v"
    assert m.entries["pressure_FL"] is None
    assert m.entries["fy_FL"].column == "fy_FL"  # unmapped channels keep their canonical names


@pytest.mark.parametrize("data, phrase", [
    ({"channels": {"speed": {"colum": "v"}}}, "unknown key(s) ['colum']"),
    ({"channels": {"speed": {"topic": "/v"}}}, "needs both 'topic' and 'field'"),
    ({"channels": {"speed": {"unit": "m/s"}}}, "needs a 'column'"),
    ({"channels": {"speed": 3}}, "must be a mapping"),
    ({"channels": ["speed"]}, "'channels' must be a mapping"),
    ({"chanels": {}}, "unknown top-level key(s) ['chanels']"),
    ({"channels": {"time": {"column": "t"}}}, "'time' is not a canonical channel"),
])
def test_channel_map_errors(data: dict, phrase: str) -> None:
    with pytest.raises(ChannelMapError) as exc:
        from_dict(data)
    assert phrase in str(exc.value)


def test_unknown_preset_name() -> None:
    with pytest.raises(ChannelMapError, match="not found"):
        resolve_channel_map("motec_exampel")


def test_mcap_channel_map_with_nested_fields(tmp_path: Path) -> None:
    """A map can point at other topics and nested JSON fields (``a.b``)."""
    import json

    from mcap.writer import Writer

    df = simple_frame(0.5)
    path = tmp_path / "custom.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("car", "jsonschema", b"{}")
        car = w.register_channel("/car/state", "json", sid)
        tyre_ids = {c: w.register_channel(f"/tyre/{c}", "json", sid) for c in ("FL", "FR", "RL", "RR")}
        temp_ids = {c: w.register_channel(f"/tyre/{c}/temperature", "json", sid) for c in ("FL", "FR", "RL", "RR")}
        for _, row in df.iterrows():
            t = int(round(row.time * 1e9))
            w.add_message(car, t, json.dumps({"motion": {"v_kmh": row.speed * 3.6}}).encode(), t)
            for c in ("FL", "FR", "RL", "RR"):
                w.add_message(tyre_ids[c], t, json.dumps({b: row[f"{b}_{c}"] for b in (
                    "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio")}).encode(), t)
                if np.isfinite(row[f"tread_temp_{c}"]):
                    w.add_message(temp_ids[c], t, json.dumps({"tread": row[f"tread_temp_{c}"]}).encode(), t)
        w.finish()
    with pytest.raises(ChannelMissingError, match="speed"):
        load(path)
    tel = load(path, {"channels": {"speed": {"topic": "/car/state", "field": "motion.v_kmh", "unit": "km/h"}}})
    np.testing.assert_allclose(tel.channel("speed"), df.speed.to_numpy())
    assert tel.meta.channels["speed"].source == "/car/state.motion.v_kmh"


def test_optional_channels_through_the_map(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df["brake_temp_FL"] = 300 + df.time
    df["pressure_FL"] = 1.8 + 0 * df.time
    path = tmp_path / "a.csv"
    df.rename(columns={"brake_temp_FL": "Brake FL", "pressure_FL": "P FL"}).to_csv(path, index=False)
    tel = load(path, {"channels": {"brake_temp_FL": {"column": "Brake FL"},
                                   "pressure_FL": {"column": "P FL", "unit": "bar"}}})
    np.testing.assert_allclose(tel.channel("brake_temp", "FL"), 300 + tel.time)
    np.testing.assert_allclose(tel.channel("pressure", "FL"), 180.0)


# ----------------------------------------------------------------------------- units
@pytest.mark.parametrize("value, unit, canonical, expected", [
    (36.0, "km/h", "m/s", 10.0), (72.0, "kph", "m/s", 20.0), (1.5, "kN", "N", 1500.0),
    (180.0, "deg", "rad", np.pi), (212.0, "F", "degC", 100.0), (32.0, "°F", "degC", 0.0),
    (373.15, "K", "degC", 100.0), (50.0, "C", "degC", 50.0), (5.0, "%", "", 0.05),
    (2.0, "bar", "kPa", 200.0), (29.0076, "psi", "kPa", 200.0), (1500.0, "ms", "s", 1.5),
])
def test_unit_conversions(value: float, unit: str, canonical: str, expected: float) -> None:
    np.testing.assert_allclose(convert(np.array([value]), "x", unit, canonical), [expected], rtol=1e-5, atol=1e-9)
    back = convert_from_canonical(np.array([expected]), "x", canonical, unit)
    np.testing.assert_allclose(back, [value], rtol=1e-5)


def test_same_unit_spellings() -> None:
    assert same_unit("C", "degC") and same_unit("m/s", "m / s") and same_unit("-", "")
    assert not same_unit("K", "degC")


@pytest.mark.parametrize("declared, canonical, phrase", [
    ("m/s", "degC", "a velocity"), ("deg", "", "an angle"), ("N", "rad", "a force"), ("zorks", "m", "unknown unit"),
])
def test_wrong_units_are_refused(declared: str, canonical: str, phrase: str) -> None:
    with pytest.raises(UnitError, match=phrase):
        check_unit("ch", declared, canonical)


def test_no_pint_needed_for_canonical_units() -> None:
    v = np.array([1.0, 2.0])
    assert convert(v, "speed", None, "m/s") is v
    assert convert(v, "speed", "m/s", "m/s") is v


def test_ros2_and_protobuf_with_unit_map(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df2 = df.copy()
    df2["speed"] = df.speed * 3.6
    tel = load(write_mcap(df2, tmp_path / "a.mcap", encoding="protobuf"),
               {"channels": {"speed": {"topic": "/vehicle", "field": "speed", "unit": "km/h"}}})
    np.testing.assert_allclose(tel.channel("speed"), df.speed.to_numpy())
    assert isinstance(tel.data, pd.DataFrame)
