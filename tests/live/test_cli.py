"""`tyrefit live` from the shell: the real F1 25 capture replayed through the whole path, the log read back by fit
and inspect, a kill that loses at most the last second, and every refusal in one line with exit code 2."""

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tyrefit.io.games.capture import PacketScanner
from tyrefit.io.games.f1 import ENCODING

from .conftest import free_port, read_log, start_live_f1

REPO = Path(__file__).resolve().parents[2]
REAL = REPO / "telemetry" / "real" / "f1_25_race_start.mcap"
SCRIPT = Path(sys.executable).with_name("tyrefit")


def _cli(*args, cwd=None, timeout=300):
    return subprocess.run([str(SCRIPT), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def _refused(proc, text):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.fixture(scope="module")
def real_params(tmp_path_factory):
    out = tmp_path_factory.mktemp("real") / "f1.params.yaml"
    proc = _cli("fit", REAL, "-o", out)
    assert proc.returncode == 0, proc.stderr
    return out


def test_the_real_f1_25_capture_replays_at_20x_and_reports_its_nis_health(real_params, tmp_path):
    log = tmp_path / "real.live.mcap"
    proc = _cli("live", "replay", REAL, "--params", real_params, "--speed", 20, "--no-dashboard", "-o", log)
    assert proc.returncode == 0, proc.stderr
    print(proc.stdout)
    assert "NIS health" in proc.stdout and "Traceback" not in proc.stderr
    speed = float(proc.stdout.split("replayed ")[1].split("(")[1].split("x,")[0])
    # paced, never faster than asked; a 60 Hz capture at 20x is 1200 frames a second, about what one
    # core does (benchmarks/bench_live.py): tests/live/test_truth.py holds 20x on a 20 Hz stream
    assert "replayed 20.5 s in" in proc.stdout and 3 < speed < 21, proc.stdout
    logd = read_log(log)
    assert {f"/live/{c}/estimate" for c in ("FL", "FR", "RL", "RR")} <= set(logd)
    for c in ("FL", "FR", "RL", "RR"):
        nis = [m["nis"] for _, m in logd[f"/live/{c}/estimate"] if "nis" in m]
        assert len(nis) > 500
    # the log is a recording: inspect and fit read it back
    assert _cli("inspect", log).returncode == 0
    back = _cli("fit", log, "-o", tmp_path / "back.yaml")
    assert back.returncode == 0, back.stderr
    assert "noise_floor_C" in (tmp_path / "back.yaml").read_text()


def test_a_killed_run_loses_at_most_the_last_second(live_data, tmp_path):
    params, stint, _ = live_data
    port, log = free_port(), tmp_path / "killed.mcap"
    proc = start_live_f1(params, port, log, 60)
    try:
        scan = PacketScanner(stint.capture, ENCODING)
        scan.run()
        t0, start, last = scan.log_times[0] * 1e-9, time.perf_counter(), 0.0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for ns, data in zip(scan.log_times, scan.payloads):
                t = ns * 1e-9 - t0
                if t > 4.0:  # four seconds of stream at real time, then the kill, with no pause before it
                    break
                wait = start + t - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                s.sendto(data, ("127.0.0.1", port))
                last = t
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    logd = read_log(log)  # the file was never finished: read as far as it goes
    t_logged = max(t for t, _ in logd["/live/FL/estimate"])
    assert last - t_logged <= 1.0 + 0.2, (last, t_logged)  # a second, and the frame of latency and scheduling


def test_a_port_in_use_is_refused(live_data):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        proc = _cli("live", "f1", "--params", live_data[0], "--port", port, "--host", "127.0.0.1", "--no-dashboard",
                    "-o", Path(live_data[0]).with_name("never.mcap"))
    _refused(proc, f"cannot listen on UDP 127.0.0.1:{port} (Address already in use): another program")


STEER = '''
from tyrefit.model import Parameter, Term


class SteerHeat(Term):
    """Heat from steering work (a made-up term that needs the steering angle)."""
    name = "steer_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_steer", 0.0, (0.0, 10.0), "W rad^-1", "heat per radian"),)

    def heat(self, x):
        return x.p("k_steer") * x.smooth_abs(x.u("steering"), 0.01)
'''


def test_a_model_that_cannot_run_live_is_refused_saying_why(live_data, tmp_path):
    params, stint, _ = live_data
    (tmp_path / "steer.py").write_text(STEER)
    canon = Path(params).with_name("A.mcap")
    out = tmp_path / "steer.yaml"
    proc = _cli("fit", canon, "--laps", "1", "--corners", "FL", "--add", "steer.py:SteerHeat", "-o", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    proc = _cli("live", "replay", stint.capture, "--params", out, "--trust-terms", "--no-dashboard", "--speed", 0,
                "-o", tmp_path / "x.mcap")
    _refused(proc, "the model needs input(s) steering (its extra terms: steer_heat), which the F1 game's stream "
                   "does not carry, so it cannot run live on it")
    assert not (tmp_path / "x.mcap").exists()


def test_a_parameter_file_without_a_noise_floor_needs_noise(live_data, tmp_path):
    params, stint, _ = live_data
    doc = yaml.safe_load(Path(params).read_text())
    for block in doc["corners"].values():
        block["fit"].pop("noise_floor_C")
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump(doc, sort_keys=False))
    proc = _cli("live", "replay", stint.capture, "--params", old, "--no-dashboard", "-o", tmp_path / "x.mcap")
    _refused(proc, "corner FL has no noise floor (fit.noise_floor_C")
    proc = _cli("live", "replay", REAL, "--params", old, "--noise", 0.5, "--no-dashboard", "--speed", 0,
                "-o", tmp_path / "y.mcap")
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("args, text", [
    (["live", "tcp"], "tyrefit live 'tcp': unknown source; use one of f1, forza, replay"),
    (["live", "replay"], "tyrefit live replay: give the recording to replay"),
    (["live", "replay", "nowhere.mcap"], "tyrefit live replay: nowhere.mcap is not a file"),
    (["live", "replay", REAL, "--speed", "-1"], "--speed -1.0: give a factor >= 0"),
    (["live", "replay", REAL, "--track", "p2"], "--track 'p2': the live filter tracks p1 (--track p1)"),
    (["live", "replay", REAL, "-o", REAL], "is the input file"),
])
def test_usage_errors_are_one_line(live_data, args, text, tmp_path):
    proc = _cli(*args, "--params", live_data[0], "--no-dashboard", cwd=tmp_path)
    _refused(proc, text)


def test_the_cli_defaults_are_the_filters():
    from tyrefit.cli.live import Q_CARCASS, Q_P1, Q_TREAD
    from tyrefit.live import Tuning

    assert (Q_TREAD, Q_CARCASS, Q_P1) == (Tuning().q_tread, Tuning().q_carcass, Tuning().q_p1)
