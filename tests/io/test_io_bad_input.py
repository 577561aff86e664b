"""Every bad input of issue 2 gets a specific exception whose message names the problem."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import simple_frame
from tyrefit.exceptions import (ChannelMapError, ChannelMissingError, FileFormatError, TelemetryError,
                                TelemetryWarning, TimestampError, UnitError)
from tyrefit.io import load, write_csv, write_mcap, write_motec_csv
from tyrefit.io import loader as loader_module


# ----------------------------------------------------------------------------- files
def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="no such file"):
        load(tmp_path / "nope.mcap")


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="is a directory"):
        load(tmp_path)


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "locked.csv"
    path.write_text("time,speed\n0,1\n")

    def refuse(*args, **kwargs):  # noqa: ANN002, ANN003
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(loader_module, "open", refuse, raising=False)
    with pytest.raises(FileFormatError, match="cannot be read.*Permission denied"):
        load(path)


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    with pytest.raises(FileFormatError, match="is empty"):
        load(path)


def test_binary_file_is_not_mcap_or_csv(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(FileFormatError, match="not an MCAP or CSV file"):
        load(path)


def test_text_without_fields_is_not_csv(tmp_path: Path) -> None:
    path = tmp_path / "notes.csv"
    path.write_text("just some notes\nnothing tabular here\n")
    with pytest.raises(FileFormatError, match="not an MCAP or CSV file"):
        load(path)


def test_csv_header_without_data(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    path.write_text("time,speed\n")
    with pytest.raises(FileFormatError, match="no data rows"):
        load(path)


def test_csv_non_number_in_a_channel(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    path = write_csv(df, tmp_path / "a.csv")
    lines = path.read_text().splitlines()
    fields = lines[5].split(",")
    fields[2] = "abc"  # wheel_vx_FL
    lines[5] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FileFormatError, match=r"column 'wheel_vx_FL' holds a non-number 'abc' at data row 5 \(about line 6\)"):
        load(path)


# ----------------------------------------------------------------------------- channels
def test_required_channel_missing_names_it_and_suggests(tmp_path: Path) -> None:
    df = simple_frame(0.5).rename(columns={"fx_FL": "fx_FL_N"})
    path = tmp_path / "a.csv"
    df.to_csv(path, index=False)
    with pytest.raises(ChannelMissingError) as exc:
        load(path)
    msg = str(exc.value)
    assert "required channel(s) missing: fx_FL (looked for column 'fx_FL', closest: 'fx_FL_N'" in msg
    assert "The file has: fx_FL_N, fz_FL, fy_FL, time, speed" in msg
    assert "fx_FL: {column: \"fx_FL_N\"}" in msg and "--map" in msg


def test_required_channel_missing_in_mcap(tmp_path: Path) -> None:
    df = simple_frame(0.5).drop(columns=["slip_ratio_RR"])
    with pytest.raises(ChannelMissingError, match=r"slip_ratio_RR \(looked for /tyre/RR\.slip_ratio"):
        load(write_mcap(df, tmp_path / "a.mcap"))


def test_speed_missing(tmp_path: Path) -> None:
    df = simple_frame(0.5).drop(columns=["speed"])
    with pytest.raises(ChannelMissingError, match=r"missing: speed"):
        load(write_csv(df, tmp_path / "a.csv"))


def test_time_column_missing(tmp_path: Path) -> None:
    path = tmp_path / "a.csv"
    simple_frame(0.5).rename(columns={"time": "Time_s"}).to_csv(path, index=False)
    with pytest.raises(ChannelMissingError, match=r"no time column 'time'; closest: Time_s"):
        load(path)


def test_channel_map_fixes_the_missing_channel(tmp_path: Path) -> None:
    df = simple_frame(0.5).rename(columns={"fx_FL": "Fx front left"})
    path = tmp_path / "a.csv"
    df.to_csv(path, index=False)
    tel = load(path, {"channels": {"fx_FL": {"column": "Fx front left"}}})
    assert tel.meta.channels["fx_FL"].source == "Fx front left"


# ----------------------------------------------------------------------------- units
def test_kelvin_looking_tread_is_refused(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df["tread_temp_RL"] += 273.15
    with pytest.raises(UnitError) as exc:
        load(write_csv(df, tmp_path / "a.csv"))
    msg = str(exc.value)
    assert "tread_temp_RL" in msg and "median 353.4" in msg and "looks like Kelvin" in msg
    assert "declare unit K in the channel map" in msg and "unit: K" in msg


def test_kelvin_declared_in_channel_map_is_converted(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df["tread_temp_RL"] += 273.15
    tel = load(write_csv(df, tmp_path / "a.csv"),
               {"channels": {"tread_temp_RL": {"column": "tread_temp_RL", "unit": "K"}}})
    np.testing.assert_allclose(tel.channel("tread_temp", "RL")[tel.mask("tread_temp", "RL")],
                               simple_frame(0.5)["tread_temp_RL"].dropna().to_numpy())


def test_kelvin_declared_in_units_row_is_converted(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    tel = load(write_motec_csv(df, tmp_path / "m.csv", units={"tread_temp": "K"}))
    assert tel.meta.channels["tread_temp_FL"].source_unit == "K"
    np.testing.assert_allclose(tel.channel("tread_temp", "FL")[tel.mask("tread_temp", "FL")],
                               df["tread_temp_FL"].dropna().to_numpy())


def test_impossible_unit_in_units_row(tmp_path: Path) -> None:
    path = write_motec_csv(simple_frame(0.5), tmp_path / "m.csv")
    text = path.read_text().replace('"Tyre Temp FR Centre"', '"Tyre Temp FR Centre"', 1)
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith('"Time"'))
    names = lines[i].split('","')
    units = lines[i + 1].split('","')
    j = names.index("Tyre Temp FR Centre")
    units[j] = "m/s"
    lines[i + 1] = '","'.join(units)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(UnitError, match=r"tread_temp_FR .*declares unit 'm/s' \(a velocity\), but it must be "
                                        r"a temperature"):
        load(path)


def test_impossible_unit_in_channel_map(tmp_path: Path) -> None:
    path = write_csv(simple_frame(0.5), tmp_path / "a.csv")
    with pytest.raises(UnitError, match=r"slip_angle_FL .*declares unit 'N' \(a force\)"):
        load(path, {"channels": {"slip_angle_FL": {"column": "slip_angle_FL", "unit": "N"}}})


def test_unknown_unit(tmp_path: Path) -> None:
    path = write_csv(simple_frame(0.5), tmp_path / "a.csv")
    with pytest.raises(UnitError, match=r"speed .*unknown unit 'furlongs per fortnightz'"):
        load(path, {"channels": {"speed": {"column": "speed", "unit": "furlongs per fortnightz"}}})


def test_unit_conflict_between_map_and_units_row(tmp_path: Path) -> None:
    path = write_motec_csv(simple_frame(0.5), tmp_path / "m.csv", units={"speed": "km/h"})
    with pytest.raises(UnitError, match=r"unit conflict for speed: the channel map says 'm/s'.*'km/h'"):
        load(path, {"time": {"column": "Time"}, "channels": {"speed": {"column": "Ground Speed", "unit": "m/s"}}})


def test_declared_kelvin_on_celsius_data_is_refused(tmp_path: Path) -> None:
    path = write_csv(simple_frame(0.5), tmp_path / "a.csv")
    with pytest.raises(UnitError, match=r"tread_temp_FL .*median -19\d\.\d+ °C after converting from the declared "
                                        r"unit 'K'"):
        load(path, {"channels": {"tread_temp_FL": {"column": "tread_temp_FL", "unit": "K"}}})


# ----------------------------------------------------------------------------- time stamps
def test_non_monotonic_csv_time(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df.loc[20, "time"] = 0.1  # row 21 goes back in time
    with pytest.raises(TimestampError, match=r"time goes backwards at data row 21 .*t = 0\.1 s after t = 0\.19 s"):
        load(write_csv(df, tmp_path / "a.csv"))


def test_duplicated_csv_time(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df.loc[7, "time"] = df.loc[6, "time"]
    with pytest.raises(TimestampError, match=r"time duplicated at data row 8 .*t = 0\.06 s"):
        load(write_csv(df, tmp_path / "a.csv"))


def test_empty_time_value(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df.loc[3, "time"] = np.nan
    with pytest.raises(TimestampError, match=r"empty or not a number at data row 4"):
        load(write_csv(df, tmp_path / "a.csv"))


def _raw_mcap(path: Path, messages: list[tuple[str, int, bytes]], chunk_size: int = 1 << 20) -> Path:
    """Write JSON messages [(topic, log_time_ns, payload)] in the given order."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        ids: dict[str, int] = {}
        for topic, t, data in messages:
            if topic not in ids:
                ids[topic] = w.register_channel(topic, "json", sid)
            w.add_message(ids[topic], log_time=t, data=data, publish_time=t)
        w.finish()
    return path


def _frame_messages(df: pd.DataFrame) -> list[tuple[str, int, bytes]]:
    import json

    out = []
    for _, row in df.iterrows():
        t = int(round(row.time * 1e9))
        out.append(("/vehicle", t, json.dumps({"speed": row.speed}).encode()))
        for c in ("FL", "FR", "RL", "RR"):
            out.append((f"/tyre/{c}", t, json.dumps({b: row[f"{b}_{c}"] for b in
                        ("wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio")}).encode()))
            if np.isfinite(row[f"tread_temp_{c}"]):
                out.append((f"/tyre/{c}/temperature", t, json.dumps({"tread": row[f"tread_temp_{c}"]}).encode()))
    return out


def test_mcap_out_of_order_across_chunks_is_sorted(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    msgs = _frame_messages(df)
    half = len(msgs) // 2
    path = _raw_mcap(tmp_path / "a.mcap", msgs[half:] + msgs[:half], chunk_size=2000)  # second half first
    tel = load(path)
    np.testing.assert_allclose(tel.channel("fx", "FL"), 100 * tel.time + 10)
    assert len(tel.data) == 50


def test_mcap_duplicated_log_time_within_a_topic(tmp_path: Path) -> None:
    msgs = _frame_messages(simple_frame(0.5))
    dup = next(m for m in msgs if m[0] == "/tyre/RL" and m[1] == 100_000_000)
    msgs.append(dup)
    with pytest.raises(TimestampError, match=r"topic /tyre/RL has two messages with the same log_time "
                                             r"100000000 ns \(0\.100000 s"):
        load(_raw_mcap(tmp_path / "a.mcap", msgs))


# ----------------------------------------------------------------------------- MCAP decoding
def test_mcap_json_message_that_cannot_be_decoded(tmp_path: Path) -> None:
    msgs = _frame_messages(simple_frame(0.5))
    msgs[13] = (msgs[13][0], msgs[13][1], b'{"fx": 1.0, oops')
    with pytest.raises(FileFormatError, match=rf"message at log_time .* on topic {msgs[13][0]} cannot be decoded "
                                              r"as JSON"):
        load(_raw_mcap(tmp_path / "a.mcap", msgs))


def test_mcap_json_field_not_a_number(tmp_path: Path) -> None:
    msgs = _frame_messages(simple_frame(0.5))
    msgs[0] = ("/vehicle", msgs[0][1], b'{"speed": "fast"}')
    with pytest.raises(FileFormatError, match=r"field 'speed' of topic /vehicle is not a number \(got 'fast'\)"):
        load(_raw_mcap(tmp_path / "a.mcap", msgs))


def test_mcap_protobuf_message_that_its_schema_cannot_decode(tmp_path: Path) -> None:
    path = write_mcap(simple_frame(0.5), tmp_path / "a.mcap", encoding="protobuf", compression="none")
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        target = next(m for _s, c, m in make_reader(fh).iter_messages() if c.topic == "/tyre/FL")
    raw = bytearray(path.read_bytes())
    pos = bytes(raw).find(target.data)
    assert pos > 0
    raw[pos:pos + len(target.data)] = b"\xff" * len(target.data)  # 0xff... is not a valid protobuf tag
    _clear_chunk_crcs(raw)  # the chunk is sound, its message is not: with its CRC the chunk would be skipped
    path.write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match=r"on topic /tyre/FL cannot be decoded with its schema tyrefit\.Tyre "
                                              r"\(protobuf\)"):
        load(path)


def _clear_chunk_crcs(raw: bytearray) -> None:
    """Set the uncompressed_crc of every chunk to 0 ("not computed")."""
    pos = 8
    while pos + 9 <= len(raw):
        op, ln = struct.unpack_from("<BQ", raw, pos)
        if op == 0x06:
            raw[pos + 9 + 24:pos + 9 + 28] = bytes(4)
        if op == 0x0F:
            break
        pos += 9 + ln


def test_mcap_ros2_message_too_short_for_its_schema(tmp_path: Path) -> None:
    from mcap.writer import CompressionType, Writer

    path = tmp_path / "r.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="ros2")
        sid = w.register_schema("m/msg/Tyre", "ros2msg", b"float64 fx\nfloat64 fy\n")
        cid = w.register_channel("/tyre/FL", "cdr", sid)
        w.add_message(cid, log_time=0, data=b"\x00\x01\x00\x00" + struct.pack("<d", 1.0), publish_time=0)
        w.finish()
    with pytest.raises(FileFormatError, match=r"on topic /tyre/FL cannot be decoded with its schema m/msg/Tyre "
                                              r"\(cdr\)"):
        load(path)


def test_mcap_unsupported_message_encoding(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "c.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("v", "flatbuffer", b"\x00")
        cid = w.register_channel("/vehicle", "flatbuffer", sid)
        w.add_message(cid, log_time=0, data=b"\x00", publish_time=0)
        w.finish()
    with pytest.raises(FileFormatError, match=r"topic /vehicle uses message encoding 'flatbuffer'.*cannot decode"):
        load(path)


def test_mcap_without_messages(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "e.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        w.finish()
    with pytest.raises(FileFormatError, match="holds no messages"):
        load(path)


def test_truncated_mcap_is_salvaged_with_a_warning(tmp_path: Path) -> None:
    path = write_mcap(simple_frame(4.0), tmp_path / "a.mcap", chunk_size=8192)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.warns(TelemetryWarning, match=r"is truncated \(the file ends inside the (chunk|\w+ record|message index) "
                                              r"at byte \d+\): salvaged \d+ messages, \d\.\d\d s of data recovered"):
        tel = load(cut)
    assert 1.0 < tel.time[-1] < 3.0
    np.testing.assert_allclose(tel.channel("fx", "FL"), 100 * tel.time + 10)


def test_truncated_mcap_with_nothing_left(tmp_path: Path) -> None:
    path = write_mcap(simple_frame(1.0), tmp_path / "a.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(FileFormatError, match="truncated .* no complete message could be recovered"):
        load(cut)


def test_mcap_cut_inside_magic(tmp_path: Path) -> None:
    path = tmp_path / "m.mcap"
    path.write_bytes(b"\x89MCA")
    with pytest.raises(FileFormatError, match="cut off inside its magic bytes"):
        load(path)


# ----------------------------------------------------------------------------- corners
def test_dead_tread_sensor_leaves_the_corner_out(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    df["tread_temp_RR"] = np.nan
    with pytest.warns(TelemetryWarning, match=r"corner RR left out: tread temperature channel tread_temp_RR "
                                              r"holds no reading"):
        tel = load(write_csv(df, tmp_path / "a.csv"))
    assert tel.corners == ["FL", "FR", "RL"]
    assert "RR" in tel.meta.unusable_corners


def test_no_usable_corner_is_an_error(tmp_path: Path) -> None:
    df = simple_frame(0.5)
    for c in ("FL", "FR", "RL", "RR"):
        df[f"tread_temp_{c}"] = np.nan
    with pytest.raises(TelemetryError, match="no corner is usable"):
        load(write_csv(df, tmp_path / "a.csv"))


# ----------------------------------------------------------------------------- channel maps
def test_channel_map_not_yaml(tmp_path: Path) -> None:
    p = tmp_path / "m.yaml"
    p.write_text("channels:\n  speed: {column: [unclosed\n")
    with pytest.raises(ChannelMapError, match=r"not valid YAML at line \d+"):
        load(write_csv(simple_frame(0.5), tmp_path / "a.csv"), p)


def test_channel_map_unknown_channel(tmp_path: Path) -> None:
    p = tmp_path / "m.yaml"
    p.write_text("channels:\n  tread_tmp_FL: {column: T}\n")
    with pytest.raises(ChannelMapError, match=r"'tread_tmp_FL' is not a canonical channel; did you mean tread_temp_FL"):
        load(write_csv(simple_frame(0.5), tmp_path / "a.csv"), p)


def test_channel_map_missing(tmp_path: Path) -> None:
    with pytest.raises(ChannelMapError, match=r"channel map .*nomap.yaml' not found \(presets: canonical, "
                                              r"motec_example\)"):
        load(write_csv(simple_frame(0.5), tmp_path / "a.csv"), tmp_path / "nomap.yaml")
