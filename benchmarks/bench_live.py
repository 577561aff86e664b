"""The live estimator's cost: one update of four corners, and replays at 20x real time.

    python benchmarks/bench_live.py [--laps 2]

A synthetic stint (seed 31, 20 Hz rows, whole-degree readings as the F1 game sends them) is fitted,
then fed frame by frame to a :class:`tyrefit.live.LiveSession`: the filters alone, with the p1 scale,
and with the MCAP log and the forecast (the whole path of ``tyrefit live``).  Each is timed three
times and the fastest run is kept (the machine is shared); the figure is milliseconds per frame of
four corners.  Then ``tyrefit live replay`` plays the stint as F1 packets and the real F1 25 capture
(60 Hz) at ``--speed 20``, and the achieved speed is printed.  docs/live.md quotes the figures.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REAL = REPO / "telemetry" / "real" / "f1_25_race_start.mcap"


def _stint(folder: Path, laps: int):
    import tyrefit
    from tyrefit.io import write_mcap
    from tyrefit.io.games.f1_capture import write_capture
    from tyrefit.live.emulate import f1_datagrams
    from tyrefit.synth.generator import SensorSpec, generate

    frame = generate(laps, seed=31, sensor=SensorSpec(noise_C=0.3, rate_hz=100.0)).frame.iloc[::5]
    frame = frame.reset_index(drop=True)
    for c in ("FL", "FR", "RL", "RR"):
        frame[f"tread_temp_{c}"] = np.round(frame[f"tread_temp_{c}"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = tyrefit.params.write(tyrefit.fit(tyrefit.load(write_mcap(frame, folder / "s.mcap"))),
                                      folder / "s.params.yaml")
    capture = write_capture(folder / "s_f1.mcap", [(int(round(t * 1e9)), d) for t, d in f1_datagrams(frame)])
    return frame, params, capture


def _frames(capture):
    from tyrefit.io.games.capture import PacketScanner
    from tyrefit.io.games.f1 import ENCODING
    from tyrefit.live.f1stream import F1Stream

    scan = PacketScanner(Path(capture), ENCODING)
    scan.run()
    stream = F1Stream()
    out = [f for d in scan.payloads for f in stream.feed(d)]
    return out + stream.flush()


def _time(make, frames, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        session = make()
        t0 = time.perf_counter()
        for f in frames:
            session.process(f)
        best = min(best, (time.perf_counter() - t0) / len(frames))
        session.close()
    return 1e3 * best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--laps", type=int, default=2)
    args = ap.parse_args()
    from tyrefit.live import LiveOptions, LiveSession, Tuning, live_params, run_live
    from tyrefit.live.log import EstimateLog

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        frame, params, capture = _stint(folder, args.laps)
        lp = live_params(params)
        frames = _frames(capture)
        tuning = Tuning(resolution_C=1.0)
        logs = iter(range(1000))
        print(f"{len(frames)} frames ({frames[-1].t:.0f} s at 20 Hz), four corners; ms per frame, best of 3:")
        for name, make in (
            ("filters", lambda: LiveSession(lp, tuning=tuning, forecast_every_s=1e9)),
            ("filters + p1 scale", lambda: LiveSession(lp, tuning=tuning, track_p1=True, forecast_every_s=1e9)),
            ("filters + forecast (1/s) + MCAP log", lambda: LiveSession(
                lp, tuning=tuning, sinks=[EstimateLog(folder / f"log{next(logs)}.mcap", lp.corners)])),
        ):
            print(f"  {name:40s} {_time(make, frames):6.3f} ms")
        for what, path in (("the stint as F1 packets (20 Hz)", capture), ("the F1 25 capture (60 Hz)", REAL)):
            p = params if path == capture else _real_params(folder)
            run = run_live(p, LiveOptions("replay", str(path), speed=20.0, log=str(folder / f"r{next(logs)}.mcap")))
            rp = run.summary["replay"]
            print(f"replay of {what} at --speed 20: {rp['stream_s']:.1f} s in {rp['wall_s']:.1f} s, "
                  f"{rp['achieved_speed']:.1f}x, fell behind at most {rp['behind_s']:.2f} s")


def _real_params(folder: Path) -> Path:
    import tyrefit

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tyrefit.params.write(tyrefit.fit(tyrefit.load(REAL)), folder / "real.params.yaml")


if __name__ == "__main__":
    main()
