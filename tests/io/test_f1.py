"""The F1 game's UDP telemetry: captures built with f1-packets' own structures round-trip into canonical
channels; another year's format, a truncated capture and a live recording that crashes are handled; the
real F1 25 capture is imported and fitted on all four corners."""

import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from f1.packets import (PacketCarTelemetryData, PacketHeader, PacketLapData, PacketMotionExData,
                        PacketSessionData)

import tyrefit.io as tio
from tyrefit.exceptions import FileFormatError, TelemetryWarning
from tyrefit.io.games.f1 import WHEELS
from tyrefit.io.games.f1_capture import write_capture

REPO = Path(__file__).resolve().parents[2]
REAL = REPO / "telemetry" / "real" / "f1_25_race_start.mcap"
SCRIPT = Path(sys.executable).with_name("tyrefit")
PSI_KPA = 6.894757293168361
RATE = 20.0


def _header(pid: int, t: float, fmt: int = 2026) -> PacketHeader:
    return PacketHeader(packet_format=fmt, game_year=fmt % 100, packet_version=1, packet_id=pid, session_time=t,
                        player_car_index=3)


def _packets(n: int = 60, fmt: int = 2026) -> list[tuple[int, bytes]]:
    """``n`` frames at 20 Hz: car telemetry and motion ex every frame, lap data and session every 10th.

    Wheel ``i`` (game order RL, RR, FL, FR) carries values that name it: force 1000 (i + 1), tread
    80 + i, inner 70 + i, pressure 20 + i psi; the car runs at 10 + k / 10 m/s on frame k."""
    out = []
    for k in range(n):
        t = 5.0 + k / RATE
        ct = PacketCarTelemetryData(header=_header(6, t, fmt))
        car = ct.car_telemetry_data[3]
        car.speed = int(round((10 + k / 10) * 3.6))
        mx = PacketMotionExData(header=_header(13, t, fmt))
        mx.local_velocity_z = 10 + k / 10
        for i in range(4):
            car.tyres_surface_temperature[i] = 80 + i
            car.tyres_inner_temperature[i] = 70 + i
            car.tyres_pressure[i] = 20.0 + i
            car.brakes_temperature[i] = 300 + i
            mx.wheel_long_force[i] = 1000.0 * (i + 1)
            mx.wheel_lat_force[i] = -500.0 * (i + 1)
            mx.wheel_vert_force[i] = 3000.0 + 100 * i
            mx.wheel_slip_ratio[i] = 0.01 * (i + 1)
            mx.wheel_slip_angle[i] = 0.02 * (i + 1)
            mx.wheel_speed[i] = 99.0  # the tread's circumferential speed: not the wheel centre's
        out += [(int(t * 1e9), ct.pack()), (int(t * 1e9) + 1000, mx.pack())]
        if k % 10 == 0:
            ses = PacketSessionData(header=_header(1, t, fmt))
            ses.air_temperature, ses.track_temperature = 21, 33
            lap = PacketLapData(header=_header(2, t, fmt))
            lap.lap_data[3].current_lap_num = 2
            lap.lap_data[3].lap_distance = 100.0 + 10 * k
            out += [(int(t * 1e9) + 2000, ses.pack()), (int(t * 1e9) + 3000, lap.pack())]
    return out


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        return tio.load(path)


def test_a_capture_round_trips_into_canonical_channels(tmp_path):
    path = write_capture(tmp_path / "cap.mcap", _packets())
    assert tio.detect_format(path) == "f1-udp"
    tel = _load(path)
    assert tel.meta.format == "f1-udp" and tel.corners == ["FL", "FR", "RL", "RR"]
    for i, w in enumerate(WHEELS):
        rows = tel.mask("tread_temp", w)
        assert np.all(tel.channel("tread_temp", w)[rows] == 80 + i), w
        assert np.allclose(tel.channel("fx", w), 1000.0 * (i + 1)), w
        assert np.allclose(tel.channel("fy", w), -500.0 * (i + 1)), w
        assert np.allclose(tel.channel("fz", w), 3000.0 + 100 * i), w
        assert np.allclose(tel.channel("slip_angle", w), 0.02 * (i + 1)), w
        assert np.allclose(tel.channel("pressure", w), (20.0 + i) * PSI_KPA, rtol=1e-6), w
        # the wheel centre moves with the car, whatever the tread's circumferential speed
        assert np.allclose(tel.channel("wheel_vx", w), tel.channel("speed")), w
        assert w and f"wheel_vx_{w}" in tel.meta.derived
    assert np.allclose(tel.channel("speed"), 10 + (tel.time - 5.0) * RATE / 10, atol=1e-4)
    assert np.allclose(tel.values("ambient_temp"), 21.0) and np.allclose(tel.values("track_temp"), 33.0)
    assert set(tel.lap_numbers) == {2}
    assert tel.meta.provenance["packet_format"] == "2026" and tel.meta.provenance["player_car_index"] == "3"


def test_another_years_format_is_refused_naming_the_release_that_reads_it(tmp_path):
    path = write_capture(tmp_path / "f1_24.mcap", _packets(fmt=2024))
    with pytest.raises(FileFormatError, match=r"packet format 2024 \(game year 24\); this tyrefit reads format "
                                              r"2026 with f1-packets 2026.1.x. The release that reads it: packet "
                                              r"format 2024: f1-packets 2024.1.0"):
        tio.load(path)
    proc = subprocess.run([str(SCRIPT), "import", "f1", str(path), "-o", str(tmp_path / "out.mcap")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "f1-packets 2024.1.0" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out.mcap").exists()


def test_a_wrong_file_is_refused_by_the_importer(tmp_path):
    proc = subprocess.run([str(SCRIPT), "import", "f1", str(REPO / "telemetry" / "lap.mcap"), "-o",
                           str(tmp_path / "out.mcap")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "not a f1 capture (F1 game UDP capture" in proc.stderr and "Traceback" not in proc.stderr


def test_a_truncated_capture_is_salvaged_and_says_what_was_lost(tmp_path):
    whole = write_capture(tmp_path / "whole.mcap", _packets(200))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * 0.6)])
    with pytest.warns(TelemetryWarning, match="the capture ends early"):
        tel = tio.load(cut)
    full = _load(whole)
    assert 0.3 * full.time[-1] < tel.time[-1] < full.time[-1]


def test_the_importer_writes_canonical_mcap_that_loads_alike(tmp_path):
    cap = write_capture(tmp_path / "cap.mcap", _packets())
    out = tmp_path / "canon.mcap"
    proc = subprocess.run([str(SCRIPT), "import", "f1", str(cap), "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    a, b = _load(cap), _load(out)
    assert b.meta.format.startswith("mcap/")
    for col in ("fx_FL", "fz_RR", "speed", "tread_temp_RL", "pressure_FR"):
        assert np.allclose(a.data[col].to_numpy(), b.data[col].to_numpy(), equal_nan=True), col
    assert b.meta.derived == a.meta.derived and b.meta.provenance["importer"] == "f1"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _recorder(path, port):
    proc = subprocess.Popen([str(SCRIPT), "record", "f1", "--port", str(port), "--host", "127.0.0.1", "-o", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    return proc


@pytest.mark.parametrize("stop", ["interrupt", "crash"])
def test_record_captures_live_udp_and_a_crash_loses_at_most_a_second(tmp_path, stop):
    port, path = _free_port(), tmp_path / "live.mcap"
    proc = _recorder(path, port)
    try:
        packets = _packets(40)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _, data in packets:
                s.sendto(data, ("127.0.0.1", port))
                time.sleep(0.002)
        time.sleep(1.6)  # longer than the flush interval: everything sent is on disk
        proc.send_signal(signal.SIGINT if stop == "interrupt" else signal.SIGKILL)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    if stop == "interrupt":
        assert proc.returncode == 0, err
    from tyrefit.io.games.f1 import _Packets

    scan = _Packets(path)
    scan.run()
    assert len(scan.payloads) == len(packets)  # UDP on the loopback at this rate loses nothing
    assert bool(scan.truncated) == (stop == "crash")
    assert _load(path).corners == ["FL", "FR", "RL", "RR"]


def test_the_real_f1_25_capture_is_imported_and_fitted_on_all_four_corners(tmp_path):
    out = tmp_path / "f1.params.yaml"
    proc = subprocess.run([str(SCRIPT), "fit", str(REAL), "-o", str(out), "--report", str(tmp_path / "f1.html")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    warned = [ln for ln in proc.stderr.splitlines() if ln.startswith("warning:")]
    # each kind of gap said once, with the channels that share it counted
    assert len(warned) <= 10, warned
    assert any("25 channels (fx_RL" in w and "interpolated linearly" in w for w in warned), warned
    assert any("Fz <= 0 on 1 row(s)" in w for w in warned)
    rmse = {c: float(ln.split("RMSE ")[1].split(" ")[0]) for ln in proc.stdout.splitlines() for c in ("FL", "FR", "RL", "RR")
            if ln.startswith(f"{c}: RMSE")}
    # the hand-written reference fit of the issue reaches FL 2.27, FR 0.68, RL 3.68, RR 1.76 degC on the tread
    # alone; these fit the inner (carcass) temperature too, see docs/telemetry.md
    assert rmse["FR"] < 0.8 and rmse["RR"] < 1.9 and rmse["RL"] < 3.0 and rmse["FL"] < 2.8, rmse
    assert "gaps (tread time constant" in proc.stdout
    assert (tmp_path / "f1.html").stat().st_size > 10_000
    text = out.read_text()
    assert "wheel_vx_FL" in text and "derived" in text  # the estimated wheel-centre speed is recorded


def test_record_refuses_an_existing_file(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"keep me")
    proc = subprocess.run([str(SCRIPT), "record", "f1", "--port", str(_free_port()), "-o", str(path)],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and path.read_bytes() == b"keep me"
    assert os.path.getsize(path) == 7
