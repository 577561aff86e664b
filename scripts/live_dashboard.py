"""The figure of docs/live.md: the terminal dashboard of a real run, as PNG.

    python scripts/live_dashboard.py [-o docs/figures/live_dashboard.png] [--at 300]

A synthetic stint of four laps (seed 22; 20 Hz, whole-degree readings, as the F1 game sends them) is
encoded as F1 packets and decoded by the live stream; a second stint (seed 21) is fitted for the
parameters.  The session runs with ``--track p1`` up to ``--at`` seconds, and the dashboard at that
moment is recorded by rich (SVG) and converted to PNG with ``rsvg-convert`` (Debian: librsvg2-bin).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _stint(seed: int):
    from tyrefit.synth.generator import SensorSpec, generate

    frame = generate(4, seed=seed, sensor=SensorSpec(noise_C=0.3, rate_hz=100.0)).frame.iloc[::5]
    frame = frame.reset_index(drop=True)
    for c in ("FL", "FR", "RL", "RR"):
        frame[f"tread_temp_{c}"] = np.round(frame[f"tread_temp_{c}"])
    return frame


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=str(REPO / "docs" / "figures" / "live_dashboard.png"))
    ap.add_argument("--at", type=float, default=300.0)
    args = ap.parse_args()
    import tyrefit
    from rich.console import Console

    from tyrefit.io import write_mcap
    from tyrefit.live import LiveSession, Tuning
    from tyrefit.live.dashboard import render
    from tyrefit.live.emulate import f1_datagrams
    from tyrefit.live.f1stream import F1Stream
    from tyrefit.live.frames import StreamLog

    with tempfile.TemporaryDirectory() as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fitted = tyrefit.fit(tyrefit.load(write_mcap(_stint(21), Path(tmp) / "a.mcap")))
        params = tyrefit.params.write(fitted, Path(tmp) / "a.params.yaml")
        session = LiveSession(params, track_p1=True, tuning=Tuning(resolution_C=1.0))
        log = StreamLog()
        stream = F1Stream(log)
        for t, data in f1_datagrams(_stint(22)):
            if t > args.at:
                break
            for frame in stream.feed(data):
                session.process(frame)
        console = Console(record=True, width=118, force_terminal=True)
        console.print(render(session, "replay of a synthetic stint (F1 packets, seed 22)", log))
        svg = Path(tmp) / "dashboard.svg"
        svg.write_text(console.export_svg(title="tyrefit live"))
        subprocess.run(["rsvg-convert", "--zoom", "1.5", "-o", args.output, str(svg)], check=True)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
