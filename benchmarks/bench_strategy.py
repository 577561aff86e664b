"""Strategy at race length: adaptive stint lengths solved as Dask tasks (issue 17, item 3).

Fits the bundled 5-lap stint (``telemetry/stint_5laps.mcap``), then runs
:func:`tyrefit.race.strategy_run.run_strategy` -- what ``tyrefit strategy`` runs -- on a local cluster,
and prints where the time went: the stints solved (length, seconds, IPOPT iterations, in the order
they finished), the wall time against the summed solve time (the parallel share), the best plan and
whether the search settled it.

Run:  python benchmarks/bench_strategy.py [--race-laps 66] [--grid 10] [--workers 2] [--max-stops 2]
      [--compound supersoft --compound medium] [--pit-loss 20] [--wear-scale 1] [--json out.json]

A warm compile cache is the case the issue names; the first run on a machine also compiles the
one-lap problems and the node library (about 15-40 s of gcc per compound and grid).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

BUNDLED = Path(__file__).resolve().parents[1] / "telemetry" / "stint_5laps.mcap"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--race-laps", type=int, default=66)
    ap.add_argument("--grid", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-stops", type=int, default=2)
    ap.add_argument("--compound", action="append")
    ap.add_argument("--pit-loss", type=float, default=20.0)
    ap.add_argument("--wear-scale", type=float, default=1.0)
    ap.add_argument("--params")
    ap.add_argument("--json")
    a = ap.parse_args()

    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load
    from tyrefit.race import RaceOptions
    from tyrefit.race.strategy_run import run_strategy

    with tempfile.TemporaryDirectory() as tmp:
        path = a.params or str(Path(tmp) / "fitted.yaml")
        if not a.params:
            params.write(fit(load(BUNDLED)), path)
        pf = params.load(path)
    compounds = a.compound or ["supersoft", "medium"]
    opts = RaceOptions(laps=1, ds=a.grid, wear=True, wear_scale=a.wear_scale)
    t0 = time.perf_counter()

    def tick(p: dict) -> None:
        r, st = p["last"], p["status"]
        best = st["best"]
        print(f"{time.perf_counter() - t0:7.1f} s  {r.compound:>9} {r.laps:3d} laps  "
              f"{'%.3f s' % r.time if r.time is not None else 'FAILED':>12}  {r.seconds:6.1f} s  {r.iterations:4d} it  "
              f"running {p['running']}  best {'-' if best is None else '%.2f' % st['best_upper_s']}  "
              f"bound {'-' if st['threat_lower_s'] is None else '%.2f' % st['threat_lower_s']}", flush=True)

    res = run_strategy(pf, a.race_laps, compounds, a.pit_loss, options=opts, max_stops=a.max_stops,
                       workers=a.workers, progress=tick)
    wall = time.perf_counter() - t0
    rec = res.search
    doc = {"race_laps": a.race_laps, "grid_m": a.grid, "workers": a.workers, "compounds": compounds,
           "max_stops": a.max_stops, "wall_s": wall, "best": res.best.describe(), "settled": rec["settled"],
           "stints_solved": rec["stints_solved"], "laps_solved": rec["laps_solved"],
           "dense_laps": len(compounds) * a.race_laps * (a.race_laps + 1) // 2,
           "stint_seconds": rec["stint_seconds"], "parallel_share": rec["stint_seconds"] / max(wall, 1e-9),
           "failed": rec["failed"], "solved": rec["solved"], "stints": rec["stints"],
           "best_by_stops": {k: (None if p is None else p.describe()) for k, p in res.best_by_stops().items()}}
    print(json.dumps({k: v for k, v in doc.items() if k != "stints"}, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
