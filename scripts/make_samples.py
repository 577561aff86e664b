"""Write the sample telemetry shipped in telemetry/ (reproducible: fixed seeds).

    python scripts/make_samples.py

* ``lap.csv`` / ``lap.mcap``: one flying lap, baseline physics (Table 1), the same data in both.
* ``stint_5laps.mcap``: a 5-lap stint, baseline physics.
* ``mystery_5laps.mcap``: a 5-lap stint with one hidden effect.  Neither the file name nor
  the file says which: its provenance names the generator and the seed only.  The truth is
  in tests/test_samples.py.

MCAP files are JSON/zstd in the default layout; the two 5-lap stints are written without
message indexes (valid MCAP; tyrefit scans the chunks) at zstd level 19 to stay small.
"""

from __future__ import annotations

from pathlib import Path

from tyrefit.synth.generator import generate

ROOT = Path(__file__).resolve().parents[1] / "telemetry"

LAP_SEED = 101
STINT_SEED = 202
MYSTERY_SEED = 303
#: kept here so the script can rebuild the file; the tests hold the truth they check against
_MYSTERY = {"track_temp_profile": None}


def main() -> None:
    ROOT.mkdir(exist_ok=True)
    lap = generate(1, seed=LAP_SEED)
    lap.write(ROOT / "lap.csv", truth_file=True)
    lap.write(ROOT / "lap.mcap", truth_file=False, zstd_level=19)
    stint = generate(5, seed=STINT_SEED)
    stint.write(ROOT / "stint_5laps.mcap", truth_file=True, zstd_level=19, indexed=False)
    mystery = generate(5, seed=MYSTERY_SEED, effects=_MYSTERY)
    mystery.write(ROOT / "mystery_5laps.mcap", truth_file=False, zstd_level=19, indexed=False)
    for p in sorted(ROOT.iterdir()):
        print(f"{p.name:28s} {p.stat().st_size / 1e6:6.2f} MB")


if __name__ == "__main__":
    main()
