"""The Forza live stream: wheel inputs derived causally (a frame never depends on a later packet), close to the
offline derivation; bad packets counted; a replay through `tyrefit live` with --car, and without it refused."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tyrefit.io.games.forza import FORMAT
from tyrefit.io.games.capture import write_capture
from tyrefit.io.schema import CORNERS
from tyrefit.live.emulate import forza_datagrams
from tyrefit.live.forza import ForzaStream
from tyrefit.live.frames import StreamLog
from tyrefit.vehicle.carfile import load_car

REPO = Path(__file__).resolve().parents[2]
CAR = REPO / "tyrefit" / "data" / "cars" / "sample_car.yaml"
SCRIPT = Path(sys.executable).with_name("tyrefit")


@pytest.fixture(scope="module")
def lap():
    from tyrefit.synth.generator import generate

    return generate(1, seed=3, rate_hz=60.0).frame  # the sample car is the generator's car


def _frames(stream, datagrams):
    return [f for _, d in datagrams for f in stream.feed(d)]


def test_a_frame_never_depends_on_a_later_packet(lap):
    car = load_car(CAR)
    a = _frames(ForzaStream(car), forza_datagrams(lap))
    later = lap.copy()
    k = 2000
    for col in ("accel_x", "accel_y", "yaw_rate", "speed"):
        later.loc[k + 1:, col] = later.loc[k + 1:, col] * 1.5 + 3.0
    b = _frames(ForzaStream(car), forza_datagrams(later))
    assert len(a) == len(b) == len(lap)
    for fa, fb in zip(a[:k + 1], b[:k + 1]):
        assert fa.channels == fb.channels and fa.readings == fb.readings
    assert a[k + 1].channels != b[k + 1].channels


def test_the_derived_loads_follow_the_true_ones(lap):
    said = []
    frames = _frames(ForzaStream(load_car(CAR), StreamLog(said.append)), forza_datagrams(lap))
    assert said == ["the stream started with the car moving: the dampers cannot be zeroed at rest, so the loads "
                    "come from the car model (downforce, load transfer) until the car stops"]
    for c in CORNERS:
        derived = np.array([f.channels[f"fz_{c}"] for f in frames])
        true = lap[f"fz_{c}"].to_numpy()
        # the causal filter lags the motion by about 0.05 s; loads follow within 10 % of their range
        rms = float(np.sqrt(np.mean((derived - true) ** 2)))
        assert rms < 0.10 * (true.max() - true.min()), (c, rms)
        reading = np.array([f.readings[c] for f in frames])
        ok = np.isfinite(lap[f"tread_temp_{c}"].to_numpy())
        np.testing.assert_allclose(reading[ok], lap[f"tread_temp_{c}"].to_numpy()[ok], atol=1e-3)  # degF back


def test_bad_packets_are_counted(lap):
    said = []
    stream = ForzaStream(load_car(CAR), StreamLog(said.append))
    good = [d for _, d in forza_datagrams(lap.iloc[:50])]
    paused = [d for _, d in forza_datagrams(lap.iloc[50:60], race_on=False)]
    frames = [f for d in good[:20] + [good[5], b"\x00" * 232, b"\x01" * 17] + paused + good[20:] for f in stream.feed(d)]
    assert len(frames) == 50
    assert stream.log.counts["late"] == 1 and stream.log.counts["paused"] == 10
    assert stream.log.counts["length 232"] == 1 and stream.log.counts["length 17"] == 1
    assert "Sled packets (232 bytes: no tyre temperature; set Data Out to Dash) dropped" in said


def test_a_forza_capture_replays_with_a_car_and_is_refused_without(live_data, lap, tmp_path):
    params = live_data[0]
    cap = write_capture(tmp_path / "forza.mcap", [(int(t * 1e9), d) for t, d in forza_datagrams(lap)], FORMAT)
    proc = subprocess.run([str(SCRIPT), "live", "replay", str(cap), "--params", str(params), "--speed", "0",
                           "--no-dashboard", "-o", str(tmp_path / "f.mcap")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("error: Forza sends no wheel loads or forces: give the "
                                                           "car description"), proc.stderr
    proc = subprocess.run([str(SCRIPT), "live", "replay", str(cap), "--params", str(params), "--car", str(CAR),
                           "--speed", "0", "--no-dashboard", "-o", str(tmp_path / "f.mcap")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert f"{len(lap)} frame(s)" in proc.stdout
