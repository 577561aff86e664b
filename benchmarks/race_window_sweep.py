"""Where the tyres run against the compound's window decides the shape of the no-wear stint (issue 6).

The paper's 15-lap pattern (lap 1 slow, the fastest lap early, then a delta that grows and settles
as the carcasses heat) needs treads that a hot carcass pushes *above* the grip window.  With the
parameters fitted on the bundled telemetry, the optimal laps keep the treads at 60-83 degC on lap
average, below the supersoft's 90-105 degC window, so a hotter carcass only helps.  This script
shows that the optimiser reproduces the paper's mechanism once the window sits where this car's
tyres operate: it shifts the supersoft's window down in steps (everything else unchanged) and, as
other levers, runs the real window on a hotter day and with a quarter more of the frictional power
going into the treads (the fitted p1 of every corner times 1.25 or 1.5, capped at 1).

Each case: ``--laps`` laps (default 8) from 60 degC, no wear, on a ``--grid`` m grid (default 10 m).

Run:  python benchmarks/race_window_sweep.py [--laps 8] [--grid 10] [--params fitted.yaml] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

BUNDLED = Path(__file__).resolve().parents[1] / "telemetry" / "stint_5laps.mcap"
COMPOUND = Path(__file__).resolve().parents[1] / "tyrefit" / "data" / "compounds" / "supersoft.yaml"

#: (label, window shift [degC], ambient [degC], track [degC], factor on the fitted p1)
CASES = [("supersoft 90-105, Table A.4 day (25/35 degC)", 0.0, 25.0, 35.0, 1.0),
         ("window -10 degC (80-95)", -10.0, 25.0, 35.0, 1.0),
         ("window -20 degC (70-85)", -20.0, 25.0, 35.0, 1.0),
         ("supersoft 90-105, hot day (30/50 degC)", 0.0, 30.0, 50.0, 1.0),
         ("supersoft 90-105, hotter treads (fitted p1 x 1.25)", 0.0, 25.0, 35.0, 1.25),
         ("supersoft 90-105, hotter treads (fitted p1 x 1.5)", 0.0, 25.0, 35.0, 1.5)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=8)
    ap.add_argument("--grid", type=float, default=10.0)
    ap.add_argument("--params")
    ap.add_argument("--json")
    a = ap.parse_args()

    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load
    from tyrefit.race.grip import load_compound
    from tyrefit.race import RaceOptions, solve_race

    tmp = Path(tempfile.mkdtemp(prefix="race_window_"))
    path = Path(a.params) if a.params else tmp / "fitted.yaml"
    if not a.params:
        params.write(fit(load(BUNDLED)), path)
    pf = params.load(path)
    base = yaml.safe_load(COMPOUND.read_text())
    out = []
    hot = {}
    for label, shift, amb, trk, k in CASES:
        if k != 1.0 and k not in hot:
            pdoc = yaml.safe_load(path.read_text())
            for block in pdoc["corners"].values():
                block["parameters"]["p1"]["value"] = min(1.0, block["parameters"]["p1"]["value"] * k)
            hot[k] = tmp / f"params_p1x{k:g}.yaml"
            hot[k].write_text(yaml.safe_dump(pdoc, sort_keys=False))
        case_pf = params.load(hot[k]) if k != 1.0 else pf
        doc = yaml.safe_load(COMPOUND.read_text())
        doc["grip"]["window_C"] = [w + shift for w in base["grip"]["window_C"]]
        doc["name"] = f"supersoft{shift:+.0f}"
        cfile = tmp / f"{doc['name']}.yaml"
        cfile.write_text(yaml.safe_dump(doc))
        t0 = time.perf_counter()
        sol = solve_race(case_pf, RaceOptions(laps=a.laps, ds=a.grid, wear=False, ambient_temp=amb, track_temp=trk),
                         compound=load_compound(cfile))
        lt = sol.lap_times
        n = sol.grid.n
        means = {c: [round(float(sol.state(f"tread_{c}")[k * n:(k + 1) * n].mean()), 1) for k in range(a.laps)]
                 for c in ("FL", "FR", "RL", "RR")}
        row = {"case": label, "window_C": doc["grip"]["window_C"], "ambient_C": amb, "track_C": trk, "p1_factor": k,
               "lap_times_s": [round(float(v), 3) for v in lt], "delta_s": [round(float(v - lt.min()), 3) for v in lt],
               "fastest_lap": int(np.argmin(lt)) + 1, "tread_lap_mean_C": means,
               "wall_s": round(time.perf_counter() - t0, 1)}
        out.append(row)
        print(f"\n== {label}: fastest lap {row['fastest_lap']}, {row['wall_s']} s")
        print("   lap times " + " ".join(f"{v:.3f}" for v in row["lap_times_s"]))
        print("   delta     " + " ".join(f"{v:.3f}" for v in row["delta_s"]))
        print("   tread lap means (first, last): " + ", ".join(f"{c} {v[0]}->{v[-1]}" for c, v in means.items()))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
