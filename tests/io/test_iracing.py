"""iRacing .ibt files written in the test from the published layout (SDK header, disk sub-header, variable
headers, session YAML, rows) load through pyirsdk into canonical channels: the tread is the mean of the three
surface zones and the zones stay as inner/middle/outer by the car's side, the carcass is the mean of the carcass
zones; truncated files are salvaged with a warning, a file cut in its headers and a wrong file are refused."""

import struct
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.exceptions import FileFormatError, TelemetryWarning
from tyrefit.io.schema import DERIVE_INPUTS

REPO = Path(__file__).resolve().parents[2]
SCRIPT = Path(sys.executable).with_name("tyrefit")
RATE = 60
WHEELS = {"LF": "FL", "RF": "FR", "LR": "RL", "RR": "RR"}
# irsdk_VarType: char, bool, int, bitfield, float, double -> struct code
CODES = {0: "c", 1: "?", 2: "i", 3: "I", 4: "f", 5: "d"}


def _variables():
    """(name, type, count, unit, description) of the file, in the SDK's spelling."""
    out = [("SessionTime", 5, 1, "s", "Seconds since session start"), ("Lap", 2, 1, "", "Laps started count"),
           ("LapDist", 4, 1, "m", "Meters traveled from S/F this lap"), ("Speed", 4, 1, "m/s", "GPS vehicle speed"),
           ("LongAccel", 4, 1, "m/s^2", "Longitudinal acceleration (including gravity)"),
           ("LatAccel", 4, 1, "m/s^2", "Lateral acceleration (including gravity)"),
           ("LatAccel_ST", 4, 6, "m/s^2", "Lateral acceleration (including gravity) at 360 Hz"),
           ("YawRate", 4, 1, "rad/s", "Yaw rate"), ("SteeringWheelAngle", 4, 1, "rad", "Steering wheel angle"),
           ("AirTemp", 4, 1, "C", "Temperature of air at start/finish line"),
           ("TrackTempCrew", 4, 1, "C", "Temperature of track measured by crew around track"),
           ("IsOnTrack", 1, 1, "", "1=Car on track physics running with player in car")]
    for w in WHEELS:
        out += [(f"{w}temp{z}", 4, 1, "C", f"{w} tire {s} surface temperature") for z, s in
                zip("LMR", ("left", "middle", "right"))]
        out += [(f"{w}tempC{z}", 4, 1, "C", f"{w} tire {s} carcass temperature") for z, s in
                zip("LMR", ("left", "middle", "right"))]
        out += [(f"{w}shockDefl", 4, 1, "m", f"{w} shock deflection"), (f"{w}pressure", 4, 1, "kPa",
                                                                          f"{w} tire pressure"),
                (f"{w}speed", 4, 1, "m/s", f"{w} wheel speed")]
    return out


def _speed(k):
    return 0.0 if k < 10 else 20.0 + 0.125 * k


def _row(k):
    """Row ``k``: at rest for 10 rows, then 20 + k / 8 m/s in a left-hand corner at 4 m/s^2; wheel ``i``
    (LF RF LR RR) names itself: surface L/M/R 90/85/80 + i, carcass L/M/R 70/72/74 + i degC, shock
    0.03 + 0.005 i m (4 mm more when moving), 170 + i kPa; the lap changes from 3 to 4 half-way."""
    v = _speed(k)
    vals = {"SessionTime": 100.0 + k / RATE, "Lap": 3 if k < 150 else 4, "LapDist": 10.0 * k, "Speed": v,
            "LongAccel": -2.0, "LatAccel": 4.0, "LatAccel_ST": [4.0] * 6, "YawRate": 4.0 / v if v else 0.0,
            "SteeringWheelAngle": 0.5 if v else 0.0, "AirTemp": 22.0, "TrackTempCrew": 31.0, "IsOnTrack": True}
    for i, w in enumerate(WHEELS):
        vals.update({f"{w}tempL": 90.0 + i, f"{w}tempM": 85.0 + i, f"{w}tempR": 80.0 + i, f"{w}tempCL": 70.0 + i,
                     f"{w}tempCM": 72.0 + i, f"{w}tempCR": 74.0 + i, f"{w}shockDefl": 0.03 + 0.005 * i + (
                         0.004 if v else 0.0), f"{w}pressure": 170.0 + i, f"{w}speed": v})
    return vals


def write_ibt(path, n=300, record_count=None):
    """An .ibt file of ``n`` rows: irsdk_header (10 ints, 2 pad, 4 varBuf of tickCount, bufOffset, 2 pad),
    irsdk_diskSubHeader (start date, start and end time, lap count, record count), 144-byte irsdk_varHeaders
    (type, offset, count, countAsTime + 3 pad, name[32], desc[64], unit[32]), the session YAML, the rows."""
    variables = _variables()
    offsets, pos = [], 0
    for _name, typ, count, _u, _d in variables:
        offsets.append(pos)
        pos += struct.calcsize("<" + CODES[typ]) * count
    buf_len = pos
    var_off = 144
    yaml = b"---\nWeekendInfo:\n TrackName: test\n...\n"
    yaml_off = var_off + 144 * len(variables)
    rows_off = yaml_off + len(yaml)
    rows_off += -rows_off % 16
    head = struct.pack("<10i2i", 2, 1, RATE, 1, len(yaml), yaml_off, len(variables), var_off, 1, buf_len, 0, 0)
    head += struct.pack("<4i", n, rows_off, 0, 0) + bytes(16 * 3)
    head += struct.pack("<Qddii", 1700000000, 100.0, 100.0 + n / RATE, 2, n if record_count is None else record_count)
    assert len(head) == 144
    vh = b"".join(struct.pack("<3i?3x32s64s32s", typ, off, count, False, name.encode(), d.encode(), u.encode())
                  for (name, typ, count, u, d), off in zip(variables, offsets))
    body = bytearray(head + vh + yaml + bytes(rows_off - yaml_off - len(yaml)))
    for k in range(n):
        row = bytearray(buf_len)
        vals = _row(k)
        for (name, typ, count, _u, _d), off in zip(variables, offsets):
            v = vals[name] if count > 1 else [vals[name]]
            struct.pack_into("<" + CODES[typ] * count, row, off, *v)
        body += row
    Path(path).write_bytes(bytes(body))
    return Path(path)


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        return tio.load(path, inputs=DERIVE_INPUTS)


def _check(tel, n=300):
    t = 100.0 + np.arange(n) / RATE
    v = np.array([np.float32(_speed(k)) for k in range(n)], dtype=float)
    assert np.allclose(tel.channel("speed"), np.interp(tel.time, t, v), atol=1e-4)
    assert np.allclose(tel.channel("accel_x"), -2.0) and np.allclose(tel.channel("accel_y"), 4.0)
    moving = tel.time > 100.0 + 11 / RATE
    assert np.allclose((tel.channel("yaw_rate") * tel.channel("speed"))[moving], 4.0, rtol=1e-3)
    assert np.allclose(tel.channel("steering")[moving], 0.5)
    assert np.allclose(tel.values("ambient_temp"), 22.0) and np.allclose(tel.values("track_temp"), 31.0)
    for i, c in enumerate(WHEELS.values()):
        rows = tel.mask("tread_temp", c)
        assert rows.sum() > 0.9 * tel.time.size
        assert np.allclose(tel.channel("tread_temp", c)[rows], 85.0 + i), c  # the mean of the three zones
        left_wheel = c in ("FL", "RL")  # L is the car's left: a left wheel's outer, a right wheel's inner zone
        inner, outer = (80.0 + i, 90.0 + i) if left_wheel else (90.0 + i, 80.0 + i)
        assert np.allclose(tel.data[f"tread_temp_inner_{c}"].dropna(), inner), c
        assert np.allclose(tel.data[f"tread_temp_middle_{c}"].dropna(), 85.0 + i), c
        assert np.allclose(tel.data[f"tread_temp_outer_{c}"].dropna(), outer), c
        assert np.allclose(tel.channel("carcass_temp", c)[tel.mask("carcass_temp", c)], 72.0 + i), c
        assert np.allclose(tel.channel("pressure", c), 170.0 + i), c
        d = tel.channel("damper", c)
        assert np.allclose(d[~moving & (tel.time < 100.1)], 0.0, atol=1e-7) and np.allclose(d[moving], 0.004,
                                                                                             atol=1e-6), c
    assert set(tel.lap_numbers) == {3, 4}


def test_an_ibt_file_round_trips_into_canonical_channels(tmp_path):
    path = write_ibt(tmp_path / "run.ibt")
    assert tio.detect_format(path) == "iracing-ibt"
    tel = _load(path)
    assert tel.meta.format == "iracing-ibt" and tel.corners == ["FL", "FR", "RL", "RR"]
    _check(tel)
    said = "\n".join(tel.meta.warnings)
    assert "iRacing telemetry carries no fx_C, fy_C, fz_C, wheel_vx_C, slip_angle_C, slip_ratio_C" in said
    assert "tyrefit derive FILE --car car.yaml -o derived.mcap" in said
    assert "disagree in sign" not in said
    assert tel.meta.provenance["reader"] == "pyirsdk (irsdk.IBT)"


@pytest.mark.parametrize("record_count", [300, 0])
def test_a_truncated_file_is_salvaged_and_says_what_was_lost(tmp_path, record_count):
    whole = write_ibt(tmp_path / "whole.ibt", record_count=record_count)
    data = whole.read_bytes()
    row = (len(data) - struct.unpack_from("<i", data, 52)[0]) // 300
    cut = tmp_path / "cut.ibt"
    cut.write_bytes(data[: len(data) - 120 * row - row // 2])  # 179 whole rows and half of the next
    tel = _load(cut)
    said = "\n".join(tel.meta.warnings)
    if record_count:
        assert ("the iRacing file ends early: its header says 300 rows but the file holds 179 whole row(s); 179 "
                "row(s) read, up to session time 102.967 s; the other 121 row(s) (about 2.0 s) are lost") in said
    else:
        assert "its header holds no record count (iRacing did not close it); 179 row(s) read" in said
    assert tel.time[-1] == pytest.approx(100.0 + 178 / RATE)
    _check(tel, 179)


def test_the_importer_writes_canonical_mcap_that_loads_alike(tmp_path):
    out = tmp_path / "canon.mcap"
    proc = subprocess.run([str(SCRIPT), "import", "iracing", str(write_ibt(tmp_path / "run.ibt")), "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "no fx_C" in proc.stderr and "--car car.yaml" in proc.stderr
    tel = _load(out)
    assert tel.meta.format.startswith("mcap/") and tel.meta.provenance["importer"] == "iracing"
    _check(tel)


def test_derive_file_turns_an_ibt_file_into_model_inputs(tmp_path):
    from tyrefit.vehicle import sample_car_path
    from tyrefit.vehicle.derive import derive_file

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        derive_file(write_ibt(tmp_path / "run.ibt"), sample_car_path(), tmp_path / "derived.mcap")
        tel = tio.load(tmp_path / "derived.mcap")  # the wheel inputs now present: loads as a fit needs it
    for c in WHEELS.values():
        assert np.isfinite(tel.channel("fz", c)).all() and f"fz_{c}" in tel.meta.derived
        i = list(WHEELS.values()).index(c)
        assert np.allclose(tel.channel("tread_temp", c)[tel.mask("tread_temp", c)], 85.0 + i)


def test_a_file_cut_in_its_headers_and_a_wrong_file_are_refused(tmp_path):
    cut = tmp_path / "cut.ibt"
    cut.write_bytes(write_ibt(tmp_path / "run.ibt").read_bytes()[:144 * 20])
    with pytest.raises(FileFormatError, match="not a readable iRacing .ibt file .* ends inside its headers"):
        tio.load(cut)
    for bad in (cut, REPO / "telemetry" / "lap.mcap"):
        proc = subprocess.run([str(SCRIPT), "import", "iracing", str(bad), "-o", str(tmp_path / "o.mcap")],
                              capture_output=True, text=True)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert not (tmp_path / "o.mcap").exists()
    assert "not a iracing capture (iRacing disk telemetry" in proc.stderr


def test_a_variable_whose_values_do_not_fit_its_row_is_a_damaged_file(tmp_path):
    path = write_ibt(tmp_path / "run.ibt", n=20)
    data = bytearray(path.read_bytes())
    struct.pack_into("<i", data, 144 + 3 * 144 + 8, 2 ** 28)  # Speed, the fourth variable header: its count
    path.write_bytes(bytes(data))
    with pytest.raises(FileFormatError, match=r"the iRacing file is damaged: variable 'Speed' declares 268435456 "
                                              r"value\(s\) of type 4 at byte 16 of a \d+-byte row"):
        tio.load(path, inputs=DERIVE_INPUTS)


def test_without_pyirsdk_an_ibt_file_names_the_games_extra(tmp_path, monkeypatch, capsys):
    from tyrefit.cli import main

    path = write_ibt(tmp_path / "run.ibt")
    monkeypatch.setitem(sys.modules, "irsdk", None)  # import irsdk now fails as if it were not installed
    with pytest.raises(SystemExit) as info:
        main(["inspect", str(path)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "Traceback" not in err
    assert err.strip() == ("error: reading iRacing .ibt files needs the optional package 'pyirsdk', which is not "
                           "installed; install it with: pip install 'tyrefit[games]'")
