"""The gap policies on a real capture: the F1 25 race start (telemetry/real/), all four corners.

    python benchmarks/bench_f1_capture.py

The capture has gaps of 0.24-0.86 s between frames (the game drops them), whole-degree tyre
temperatures, wheelspin at the start (rear slip ratio up to 5) and a wheel unloaded over a kerb.
Each policy is fitted twice: on the tread readings and the inner (carcass) temperatures, as
``tyrefit fit`` does, and on the tread alone, which is what the issue's hand-written reference fit
used (forward Euler over every frame: FL 2.27, FR 0.68, RL 3.68, RR 1.76 degC).  Prints a table of
RMSE per corner; docs/telemetry.md quotes it.
"""

from __future__ import annotations

import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CAPTURE = REPO / "telemetry" / "real" / "f1_25_race_start.mcap"
REFERENCE = {"FL": 2.27, "FR": 0.68, "RL": 3.68, "RR": 1.76}


def _tread_only(tel):
    from tyrefit.io.telemetry import Telemetry

    drop = [c for c in tel.data.columns if c.startswith("carcass_temp_")]
    return Telemetry(tel.data.drop(columns=drop), tel.measured.drop(columns=drop, errors="ignore"),
                     tel.flags, tel.meta)


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.fitting import fit
    from tyrefit.model.simulator import GapPolicy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tel = tio.load(CAPTURE)
    cuts = [round(float(tel.time[a] - tel.time[a - 1]), 3) for a, _ in tel.meta.segments[1:]]
    print(f"{CAPTURE.name}: {len(tel.data)} rows at {tel.meta.grid_rate_hz:.1f} Hz, cuts of {cuts} s")
    policies = [("integrate, re-anchor (default)", GapPolicy()),
                ("integrate, bridge the tread", GapPolicy(tread_after_gap="bridge")),
                ("carry, re-anchor (no time passes)", GapPolicy(integrate_up_to_tau=0.0))]
    print(f"{'policy':36s} {'readings':16s} " + " ".join(f"{c:>6s}" for c in REFERENCE))
    for name, policy in policies:
        for what, data in (("tread + carcass", tel), ("tread only", _tread_only(tel))):
            res = fit(data, gaps=policy)
            print(f"{name:36s} {what:16s} " + " ".join(f"{res[c].rmse:6.2f}" for c in REFERENCE))
    print(f"{'reference (issue 16)':36s} {'tread only':16s} " + " ".join(f"{v:6.2f}" for v in REFERENCE.values()))


if __name__ == "__main__":
    main()
