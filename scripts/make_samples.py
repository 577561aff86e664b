"""Write the sample telemetry shipped in telemetry/ (reproducible: fixed seeds).

    python scripts/make_samples.py

* ``lap.csv`` / ``lap.mcap``: one flying lap, baseline physics (Table 1), the same data in both.
* ``stint_5laps.mcap``: a 5-lap stint, baseline physics.
* ``mystery_5laps.mcap``: a 5-lap stint with one hidden effect.  Neither the file name nor
  the file says which: its provenance names the generator and the seed only.  The truth is
  in tests/test_samples.py.
* ``unknown_4laps.mcap``: a 4-lap stint with an effect that is in no library: it is defined
  only here (:class:`_SlipLoadHeat`), so neither ``tyrefit diagnose`` nor its candidates can
  know it.  The diagnosis must say that no library effect explains it, and discovery must
  find it.

MCAP files are JSON/zstd in the default layout; the two 5-lap stints are written without
message indexes (valid MCAP; tyrefit scans the chunks) at zstd level 19 to stay small.
"""

from __future__ import annotations

from pathlib import Path

from tyrefit.model import Parameter, Term
from tyrefit.synth.generator import generate

ROOT = Path(__file__).resolve().parents[1] / "telemetry"

LAP_SEED = 101
STINT_SEED = 202
MYSTERY_SEED = 303
#: kept here so the script can rebuild the file; the tests hold the truth they check against
_MYSTERY = {"track_temp_profile": None}
UNKNOWN_SEED = 404
#: slip-angle threshold [rad] and strength [W rad^-2 kN^-1] of the effect outside the library
_UNKNOWN_ALPHA = 0.1
_UNKNOWN_K = 1.0e6


class _SlipLoadHeat(Term):
    """Extra tread heat once the slip angle passes a threshold, growing with the load:
    k max(|alpha| - 0.1 rad, 0)^2 Fz (a sliding zone that grows faster than eq. 1 says)."""

    name = "sample_slip_load_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_sample_slip", 0.0, (0.0, 1e8), "W rad^-2 kN^-1", "strength"),)

    def heat(self, x):
        ramp = x.smooth_pos(x.q("alpha_abs") - _UNKNOWN_ALPHA, 1e-3)
        return x.p("k_sample_slip") * ramp ** 2 * x.q("fz_pos") / 1000.0


def main() -> None:
    ROOT.mkdir(exist_ok=True)
    lap = generate(1, seed=LAP_SEED)
    lap.write(ROOT / "lap.csv", truth_file=True)
    lap.write(ROOT / "lap.mcap", truth_file=False, zstd_level=19)
    stint = generate(5, seed=STINT_SEED)
    stint.write(ROOT / "stint_5laps.mcap", truth_file=True, zstd_level=19, indexed=False)
    mystery = generate(5, seed=MYSTERY_SEED, effects=_MYSTERY)
    mystery.write(ROOT / "mystery_5laps.mcap", truth_file=False, zstd_level=19, indexed=False)
    unknown = generate(4, seed=UNKNOWN_SEED, extra_terms=[(_SlipLoadHeat(), {"k_sample_slip": _UNKNOWN_K})])
    unknown.write(ROOT / "unknown_4laps.mcap", truth_file=False, zstd_level=19, indexed=False)
    for p in sorted(ROOT.iterdir()):
        print(f"{p.name:28s} {p.stat().st_size / 1e6:6.2f} MB")


if __name__ == "__main__":
    main()
