"""Write the small sample files shipped in telemetry/ for the README quickstart.

telemetry/sample_inspect.csv (canonical CSV) and telemetry/sample_inspect.mcap
(default MCAP layout, JSON + zstd): 5 s of smooth made-up signals, forces at
100 Hz, tread temperatures at 50 Hz, seeded so the files are reproducible.
They are stand-ins until the synthetic generator (tyrefit.synth) writes real
laps.  Values are rounded to logger-like resolutions to keep the files small.

Run from the repository root:  python scripts/make_inspect_sample.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tyrefit.io.demo import demo_frame
from tyrefit.io.writers import write_csv, write_mcap

#: decimals kept per channel base name (logger-like resolution)
DECIMALS = {"time": 2, "distance": 2, "speed": 3, "ambient_temp": 2, "track_temp": 2, "wheel_vx": 3,
            "fx": 1, "fy": 1, "fz": 1, "slip_angle": 5, "slip_ratio": 5, "tread_temp": 2}


def main() -> None:
    root = Path(__file__).resolve().parents[1] / "telemetry"
    df = demo_frame(5.0, 100.0, 50.0, lap_time=60.0, seed=42)
    for col in df.columns:
        base = col if col in DECIMALS else col.rsplit("_", 1)[0]
        if base in DECIMALS:
            df[col] = np.round(df[col].to_numpy(), DECIMALS[base])
    meta = {"generator": "scripts/make_inspect_sample.py", "seed": "42",
            "note": "made-up smooth signals for `tyrefit inspect`; not a simulation"}
    write_csv(df, root / "sample_inspect.csv", metadata=meta)
    write_mcap(df, root / "sample_inspect.mcap", metadata=meta)
    for name in ("sample_inspect.csv", "sample_inspect.mcap"):
        print(f"{root / name}: {(root / name).stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    main()
