"""The live tests' data, made once per session: two synthetic stints (one to fit, one to filter), the
second also with a p1 step written here only, as F1 captures; the fitted parameter file."""

from __future__ import annotations

import socket
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tyrefit.io.schema import CORNERS

#: F1 telemetry rate of the stints [Hz]: the generator's 100 Hz rows, every fifth
RATE_HZ = 20.0
LAPS = 4
#: the tread sensor's own noise before the game rounds it to whole degrees [degC]
NOISE_C = 0.3
#: the p1 step of the p1-tracking test, from the start of lap 3
P1_STEP = 1.10


@dataclass(frozen=True)
class Stint:
    frame: pd.DataFrame                 #: canonical rows at 20 Hz, tread readings in whole degrees
    truth: dict[str, pd.DataFrame]      #: per corner: true tread, carcass, sensor output at the rows
    capture: Path                       #: the rows as an F1 capture (raw UDP packets)
    p1: dict[str, np.ndarray]           #: the true p1 at every row


def _stint(seed: int, folder: Path, name: str, p1_step: float | None = None) -> Stint:
    from tyrefit.io.games.f1_capture import write_capture
    from tyrefit.live.emulate import f1_datagrams
    from tyrefit.model.inputs import frame_inputs
    from tyrefit.model.model import ThermalModel
    from tyrefit.model.simulate import simulate_arrays
    from tyrefit.synth.generator import SensorSpec, generate

    syn = generate(LAPS, seed=seed, sensor=SensorSpec(noise_C=NOISE_C, rate_hz=100.0))
    frame = syn.frame.iloc[::5].reset_index(drop=True)
    truth = {c: syn.states[c].iloc[::5] for c in CORNERS}
    p1 = {c: np.full(len(frame), syn.truth["parameters"][c]["p1"]) for c in CORNERS}
    if p1_step is not None:  # the p1 step: the thermal truth integrated again from the start of lap 3
        model = ThermalModel().build()
        t = frame["time"].to_numpy()
        k = int(np.flatnonzero(frame["lap"].to_numpy() >= 3)[0])
        rng = np.random.default_rng(seed + 1000)
        truth = {}
        for c in CORNERS:
            U = frame_inputs(model, frame, c, time=t)
            p = model.default_parameters(c)
            for n, v in syn.truth["parameters"][c].items():
                p.set(n, value=v)
            a = simulate_arrays(model, c, t[:k + 1], U[:k + 1], p, model.initial_state(75.0, 82.0))
            p_after = p.copy()
            p_after.set("p1", value=p["p1"].value * p1_step)
            b = simulate_arrays(model, c, t[k:], U[k:], p_after, np.array([a.tread[-1], a.carcass[-1]]))
            out = np.r_[a.output[:k], b.output]
            truth[c] = pd.DataFrame({"tread": np.r_[a.tread[:k], b.tread], "carcass": np.r_[a.carcass[:k], b.carcass],
                                     "sensor": out}, index=pd.Index(t, name="time"))
            frame[f"tread_temp_{c}"] = out + rng.normal(0.0, NOISE_C, out.size)
            p1[c] = np.r_[np.full(k, p["p1"].value), np.full(t.size - k, p_after["p1"].value)]
    for c in CORNERS:
        frame[f"tread_temp_{c}"] = np.round(frame[f"tread_temp_{c}"])
    capture = write_capture(folder / f"{name}_f1.mcap", [(int(round(t * 1e9)), d) for t, d in f1_datagrams(frame)])
    return Stint(frame, truth, capture, p1)


@pytest.fixture(scope="session")
def live_data(tmp_path_factory):
    """(parameter file fitted on stint A, stint B, stint B with a p1 step at lap 3)."""
    import tyrefit
    from tyrefit.io import write_mcap

    folder = tmp_path_factory.mktemp("live")
    fit_stint = _stint(21, folder, "A")
    path = write_mcap(fit_stint.frame, folder / "A.mcap")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = tyrefit.fit(tyrefit.load(path))
    params = tyrefit.params.write(result, folder / "A.params.yaml")
    return params, _stint(22, folder, "B"), _stint(22, folder, "B_step", p1_step=P1_STEP)


def start_live_f1(params, port: int, log: Path, duration_s: float):
    """`tyrefit live f1` on 127.0.0.1:port writing ``log``, started and listening (its log exists)."""
    import subprocess
    import sys
    import time

    script = Path(sys.executable).with_name("tyrefit")
    proc = subprocess.Popen([str(script), "live", "f1", "--params", str(params), "--port", str(port), "--host",
                             "127.0.0.1", "-o", str(log), "--no-dashboard", "--duration", str(duration_s)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not log.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    if not log.exists():
        proc.kill()
        raise AssertionError(proc.communicate(timeout=10))
    return proc


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_log(path) -> dict[str, list]:
    """topic -> [(t [s], message)] of a live MCAP log (salvaged if cut)."""
    import json

    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message

    out: dict[str, list] = {}
    topics: dict[int, str] = {}
    with open(path, "rb") as fh:
        try:
            for record in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    out.setdefault(topics[record.channel_id], []).append((record.log_time * 1e-9,
                                                                          json.loads(record.data)))
        except EndOfFile:  # a cut file ends in a partial record: what came before is kept
            pass
    return out
