"""Forza "Data Out": captures and recorder CSV files written in the test from the published packet layout load
into canonical channels (degF converted, signs turned to tyrefit's), a Sled-only capture, a wrong file and
truncated files are handled, the importer says the loads and forces are missing, and derive fills them."""

import re
import signal
import socket
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.exceptions import ChannelMissingError, FileFormatError, TelemetryWarning
from tyrefit.io.games.capture import write_capture
from tyrefit.io.games.forza import FORMAT
from tyrefit.io.schema import DERIVE_INPUTS

REPO = Path(__file__).resolve().parents[2]
SCRIPT = Path(sys.executable).with_name("tyrefit")
CORNERS = ("FL", "FR", "RL", "RR")

# The published layout (Turn 10's Data Out documentation), written out independently of tyrefit's reader:
# field names in packet order, and the struct formats of the Sled part, the Dash part and FM 2023's tail.
_W = "FrontLeft FrontRight RearLeft RearRight".split()
SLED_NAMES = ("IsRaceOn TimestampMS EngineMaxRpm EngineIdleRpm CurrentEngineRpm AccelerationX AccelerationY "
              "AccelerationZ VelocityX VelocityY VelocityZ AngularVelocityX AngularVelocityY AngularVelocityZ Yaw "
              "Pitch Roll").split() + [p + w for p in (
                  "NormalizedSuspensionTravel TireSlipRatio WheelRotationSpeed WheelOnRumbleStrip WheelInPuddleDepth "
                  "SurfaceRumble TireSlipAngle TireCombinedSlip SuspensionTravelMeters").split() for w in _W] + \
    "CarOrdinal CarClass CarPerformanceIndex DrivetrainType NumCylinders".split()
DASH_NAMES = "PositionX PositionY PositionZ Speed Power Torque".split() + ["TireTemp" + w for w in _W] + (
    "Boost Fuel DistanceTraveled BestLap LastLap CurrentLap CurrentRaceTime LapNumber RacePosition Accel Brake "
    "Clutch HandBrake Gear Steer NormalizedDrivingLine NormalizedAIBrakeDifference").split()
FM23_NAMES = ["TireWear" + w for w in _W] + ["TrackOrdinal"]
SLED, DASH, FM23 = "iI27f4i20f5i", "17fH6B3b", "4fi"
LAYOUTS = {311: ("<" + SLED + DASH, SLED_NAMES + DASH_NAMES),
           324: ("<" + SLED + "12x" + DASH + "x", SLED_NAMES + DASH_NAMES),
           331: ("<" + SLED + DASH + FM23, SLED_NAMES + DASH_NAMES + FM23_NAMES),
           232: ("<" + SLED, SLED_NAMES)}


def _f32(x):
    return float(np.float32(x))


def _speed(k):
    return 0.0 if k < 5 else 0.5 * (k - 4)


def _frames(n=120, flip_yaw=False):
    """Frame ``k`` at 50 Hz: at rest for 5 frames, then 0.5 m/s more each frame, in a left-hand corner at
    3 m/s^2 (AccelerationX = -3: X is to the right) with the matching yaw rate; wheel ``i`` (FL FR RL RR)
    names itself: tyre 150 + 10 i degF, wheel 50 + i rad/s, travel 0.05 + 0.01 i m (2 mm more when moving);
    lap 0 (the game's first lap) for the first half, then 1."""
    out = []
    for k in range(n):
        v = _speed(k)
        f = dict.fromkeys(SLED_NAMES + DASH_NAMES + FM23_NAMES, 0)
        f.update(IsRaceOn=1, TimestampMS=1000 + 20 * k, VelocityZ=v, AccelerationZ=1.5, AccelerationX=-3.0,
                 AngularVelocityY=(1 if flip_yaw else -1) * (3.0 / v if v else 0.0), Speed=v,
                 LapNumber=0 if k < n // 2 else 1, CarOrdinal=2352)
        for i, w in enumerate(_W):
            f.update({f"TireTemp{w}": 150.0 + 10 * i, f"WheelRotationSpeed{w}": 50.0 + i,
                      f"SuspensionTravelMeters{w}": 0.05 + 0.01 * i + (0.002 if v else 0.0),
                      f"TireSlipRatio{w}": 0.4, f"TireSlipAngle{w}": 0.7})
        out.append(f)
    return out


def _pack(frame, size):
    fmt, names = LAYOUTS[size]
    assert struct.calcsize(fmt) == size
    return struct.pack(fmt, *[frame[n] for n in names])


def _capture(path, size=311, frames=None, paused=0):
    frames = frames if frames is not None else _frames()
    grams = [(int(1e9 + k * 2e7), _pack(f, size)) for k, f in enumerate(frames)]
    if paused:  # menus: IsRaceOn = 0, the timestamp stands still
        grams += [(int(5e9 + k), _pack({**frames[-1], "IsRaceOn": 0}, size)) for k in range(paused)]
    return write_capture(path, grams, FORMAT)


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        return tio.load(path, inputs=DERIVE_INPUTS, **kw)


def _warned(path):
    """The telemetry and the warnings its load issued (each also in meta.warnings)."""
    tel = _load(path)
    return tel, "\n".join(tel.meta.warnings)


def _check(tel, frames):
    t = np.array([f["TimestampMS"] for f in frames]) / 1000.0
    v = np.array([_f32(f["VelocityZ"]) for f in frames])
    assert np.allclose(tel.channel("speed"), np.interp(tel.time, t, v), atol=1e-5)
    assert np.allclose(tel.channel("accel_x"), 1.5) and np.allclose(tel.channel("accel_y"), 3.0)
    moving = tel.channel("speed") > 1
    assert np.allclose((tel.channel("yaw_rate") * tel.channel("speed"))[moving], 3.0, rtol=2e-2)
    for i, c in enumerate(CORNERS):
        rows = tel.mask("tread_temp", c)
        assert rows.sum() > 100
        assert np.allclose(tel.channel("tread_temp", c)[rows], (150.0 + 10 * i - 32) * 5 / 9), c
        assert np.allclose(tel.channel("wheel_speed", c), 50.0 + i), c
        d = tel.channel("damper", c)
        assert np.allclose(d[tel.time < 1.07], 0.0, atol=1e-7) and np.allclose(d[tel.time > 1.2], 0.002, atol=1e-6)
        assert not tel.has("slip_ratio", c)  # Forza's slips are normalised by the peak slip: not mapped
    assert set(tel.lap_numbers) == {1, 2}


@pytest.mark.parametrize("size", [311, 324, 331])
def test_a_capture_of_each_dash_layout_round_trips(tmp_path, size):
    frames = _frames()
    path = _capture(tmp_path / "cap.mcap", size, frames, paused=5)
    assert tio.detect_format(path) == "forza-udp"
    with pytest.warns(TelemetryWarning, match=r"no fx_C, fy_C, fz_C, wheel_vx_C, slip_angle_C, slip_ratio_C .*"
                                              r"tyrefit derive FILE --car car.yaml"):
        tel = tio.load(path, inputs=DERIVE_INPUTS)
    _check(tel, frames)
    assert any("IsRaceOn = 0" in m for m in tel.meta.info)
    assert tel.meta.provenance["car_ordinal"] == "2352"


def test_without_derived_inputs_the_wheel_forces_are_required(tmp_path):
    with pytest.raises(ChannelMissingError):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TelemetryWarning)
            tio.load(_capture(tmp_path / "cap.mcap"))


def test_a_sled_only_capture_is_refused_with_the_setting_that_sends_dash(tmp_path):
    with pytest.raises(FileFormatError, match="only 'Sled' packets .* set the game's Data Out Packet Format to 'Dash'"):
        tio.load(_capture(tmp_path / "sled.mcap", 232))


def test_an_opposite_yaw_sign_is_warned(tmp_path):
    path = _capture(tmp_path / "flip.mcap", frames=_frames(flip_yaw=True))
    assert "accel_y and yaw_rate disagree in sign" in _warned(path)[1]
    assert "disagree in sign" not in _warned(_capture(tmp_path / "ok.mcap"))[1]


def _csv(path, frames, sep=",", snake=False, names=None):
    names = names or ["IsRaceOn", "TimestampMS", "AccelerationX", "AccelerationZ", "VelocityZ", "AngularVelocityY",
                      "LapNumber", "Steer"] + [p + w for p in ("TireTemp", "WheelRotationSpeed", "TireSlipRatio",
                                                               "SuspensionTravelMeters") for w in _W]
    head = [("_".join(s.lower() for s in re.findall("[A-Z][a-z]*|MS", n)) if snake else n)
            for n in names]
    rows = [sep.join(repr(_f32(f[n])) if isinstance(f[n], float) else str(f[n]) for n in names) for f in frames]
    path.write_text(sep.join(head) + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("sep,snake", [(",", False), ("\t", True), (";", False)])
def test_a_recorders_csv_is_recognised_by_its_header_and_round_trips(tmp_path, sep, snake):
    frames = _frames()
    path = _csv(tmp_path / "forza.csv", frames, sep, snake)
    assert tio.detect_format(path) == "forza-csv"
    tel = _load(path)
    assert tel.meta.format == "forza-csv"
    _check(tel, frames)


def test_truncated_files_are_salvaged_and_say_what_was_lost(tmp_path):
    whole = _capture(tmp_path / "whole.mcap", frames=_frames(400))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * 0.6)])
    tel, said = _warned(cut)
    assert "the capture ends early" in said and "packet(s) read, up to TimestampMS" in said
    assert "the rest of the recording is lost" in said
    assert 1.5 < tel.time[-1] < _load(whole).time[-1]
    csv = _csv(tmp_path / "f.csv", _frames())
    text = csv.read_text()
    csv.write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])  # cut inside the last row
    tel, said = _warned(csv)
    assert "the file ends inside a row (cut off at line 121): that partial row was dropped; 119 complete" in said
    assert tel.time[-1] == pytest.approx(1.0 + 0.02 * 118)


def test_a_csv_with_a_non_number_is_refused_with_its_line(tmp_path):
    path = _csv(tmp_path / "bad.csv", _frames(20))
    lines = path.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[4], "fast", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FileFormatError, match=r"line 6, column 'VelocityZ': 'fast' is not a number"):
        tio.load(path, inputs=DERIVE_INPUTS)


def test_the_importer_writes_canonical_mcap_and_derive_fills_the_forces(tmp_path):
    from tyrefit.vehicle import Car
    from tyrefit.vehicle.derive import derive

    frames = _frames()
    out = tmp_path / "canon.mcap"
    proc = subprocess.run([str(SCRIPT), "import", "forza", str(_csv(tmp_path / "f.csv", frames)), "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "no fx_C" in proc.stderr and "--car car.yaml" in proc.stderr
    tel = _load(out)
    assert tel.meta.format.startswith("mcap/") and tel.meta.provenance["importer"] == "forza"
    _check(tel, frames)
    der = derive(tel, Car())
    assert all(np.isfinite(der.channel("fz", c)).all() and f"fz_{c}" in der.meta.derived for c in CORNERS)
    assert "wheel_speed_FL" in der.meta.derived["slip_ratio_FL"]  # the slip ratio from the game's wheel speeds


def test_a_wrong_file_is_refused_by_the_importer(tmp_path):
    proc = subprocess.run([str(SCRIPT), "import", "forza", str(REPO / "telemetry" / "lap.mcap"), "-o",
                           str(tmp_path / "out.mcap")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "not a forza capture (Forza Data Out capture" in proc.stderr
    assert not (tmp_path / "out.mcap").exists()


def test_record_forza_captures_live_udp(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = tmp_path / "live.mcap"
    proc = subprocess.Popen([str(SCRIPT), "record", "forza", "--port", str(port), "--host", "127.0.0.1", "-o",
                             str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        frames = _frames()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for f in frames:
                s.sendto(_pack(f, 331), ("127.0.0.1", port))
                time.sleep(0.002)
        time.sleep(1.2)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    _check(_load(path), frames)
