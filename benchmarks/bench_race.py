"""Benchmark and acceptance runs of the race optimiser (issue 6).

Cases (each in a fresh child process, so that peak RSS -- ``VmHWM`` of
/proc/self/status -- and the compile cache state are those of that case):

``lap``       one periodic lap at the final grid (5 m): stages 1-2 only;
``race``      15 laps from 60 degC without wear at 5 m (the paper's section 3.1),
              printed side by side with the paper's numbers;
``wearout``   one lap from 60 degC on new tyres: without wear, with nominal wear, and
              with the wear scaled so that the tyre would be worn out within the lap
              (the paper's Fig. 7);
``stint``     a long stint with nominal wear (the paper's Figs. 8-9).

Every case re-simulates its solution on a 5x finer grid.  Times are wall-clock
(the machine may be shared) and CPU; ``cold`` means the compiled problem was not
in the cache (``$TYREFIT_CACHE``), ``warm`` that it was.

The parameter file is fitted on the bundled telemetry (``telemetry/stint_5laps.mcap``) unless
``--params`` is given.

Run:  python benchmarks/bench_race.py [--cases lap,race,wearout,stint] [--grid 5] [--laps 15]
      [--stint-laps 15] [--params fitted.yaml] [--cold] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _peak_rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


#: the bundled 5-lap stint the parameters are fitted on (issue 6: "parameters fitted on the bundled telemetry")
BUNDLED = Path(__file__).resolve().parents[1] / "telemetry" / "stint_5laps.mcap"


def make_params(path: Path) -> None:
    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load

    params.write(fit(load(BUNDLED)), path)


def child(case: str, params_path: str, grid: float, laps: int, stint_laps: int, out: str | None) -> dict:
    import numpy as np

    from tyrefit import params
    from tyrefit.race import PAPER, RaceOptions, resimulate, solve_race, write_results

    pf = params.load(params_path)
    t0, c0 = time.perf_counter(), time.process_time()
    res: dict = {"case": case}
    if case == "lap":
        sol = solve_race(pf, RaceOptions(laps=1, ds=grid, wear=False, periodic=True))
    elif case == "race":
        sol = solve_race(pf, RaceOptions(laps=laps, ds=grid, wear=False))
    elif case == "stint":
        sol = solve_race(pf, RaceOptions(laps=stint_laps, ds=grid, wear=True))
    elif case == "wearout":
        # one lap from the standard start (60 degC, new tyres): without wear, with nominal wear, and with
        # the wear scaled so that the nominal lap's wear (of the most worn tyre) would reach the tyre's life
        no_wear = solve_race(pf, RaceOptions(laps=1, ds=grid, wear=False))
        nominal = solve_race(pf, RaceOptions(laps=1, ds=grid, wear=True))
        wear_lap = max(nominal.state(f"wear_{c}")[-1] for c in ("FL", "FR", "RL", "RR"))
        scale = float(nominal.model.compound.grip.life_mm / wear_lap)
        sol = solve_race(pf, RaceOptions(laps=1, ds=grid, wear=True, wear_scale=scale), warm=nominal)
        res.update({"nominal_lap_s": float(nominal.lap_times[0]), "no_wear_lap_s": float(no_wear.lap_times[0]),
                    "wear_scale": scale, "nominal_wear_mm": float(wear_lap),
                    "scaled_wear_end_mm": {c: float(sol.state(f"wear_{c}")[-1]) for c in ("FL", "FR", "RL", "RR")},
                    "mean_speed_no_wear_kmh": float(3.6 * no_wear.speed.mean()),
                    "mean_speed_nominal_kmh": float(3.6 * nominal.speed.mean()),
                    "mean_speed_scaled_kmh": float(3.6 * sol.speed.mean()),
                    "top_speed_no_wear_kmh": float(3.6 * no_wear.speed.max()),
                    "top_speed_scaled_kmh": float(3.6 * sol.speed.max())})
    else:
        raise SystemExit(f"unknown case {case}")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    chk = resimulate(sol, 5)
    lt = sol.lap_times
    res.update({
        "wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "peak_rss_mb": round(_peak_rss_mb(), 1),
        "stages": [{"laps": s.grid.laps, "nodes_per_lap": s.grid.n, "iterations": s.iterations,
                    "solve_s": round(s.seconds, 2), "build_s": round(s.build_seconds, 2), "status": s.status}
                   for s in sol.stages],
        "lap_times_s": [round(float(v), 3) for v in lt], "delta_s": [round(float(v - lt.min()), 3) for v in lt],
        "fastest_lap": int(np.argmin(lt)) + 1, "fastest_lap_s": round(float(lt.min()), 3),
        "check": chk.to_dict(), "paper": PAPER,
    })
    if out:
        write_results(sol, Path(out) / case, chk)
    return res


def _print(res: dict) -> None:
    print(f"\n== {res['case']}: wall {res['wall_s']} s, CPU {res['cpu_s']} s, peak RSS {res['peak_rss_mb']} MB")
    for s in res["stages"]:
        print(f"   stage {s['laps']} lap(s) x {s['nodes_per_lap']} nodes: {s['iterations']} iterations, "
              f"solve {s['solve_s']} s, build+compile {s['build_s']} s, {s['status']}")
    c = res["check"]
    print(f"   re-simulation 5x finer: lap time diff max {c['max_abs_lap_time_diff_s']:.4f} s, worst ellipse "
          f"violation {100 * c['ellipse_violation']:.2f} %")
    if res["case"] == "race":
        p = res["paper"]
        print(f"   {'lap':>4} {'ours s':>9} {'delta s':>8}")
        for k, (t, d) in enumerate(zip(res["lap_times_s"], res["delta_s"]), 1):
            print(f"   {k:>4} {t:9.3f} {d:8.3f}")
        print(f"   ours : fastest lap {res['fastest_lap']} in {res['fastest_lap_s']} s, last delta {res['delta_s'][-1]} s")
        print(f"   paper: fastest lap {p['fastest_lap']} in {p['fastest_lap_s']} s, plateau {p['plateau_delta_s']} s "
              f"after about {p['plateau_after_laps']} laps")
    elif res["case"] == "wearout":
        print(f"   no wear {res['no_wear_lap_s']:.3f} s, nominal wear {res['nominal_lap_s']:.3f} s, wear x"
              f"{res['wear_scale']:.1f} {res['lap_times_s'][0]:.3f} s; mean speed {res['mean_speed_no_wear_kmh']:.1f} / "
              f"{res['mean_speed_nominal_kmh']:.1f} / {res['mean_speed_scaled_kmh']:.1f} km/h; wear at the end of the lap "
              + ", ".join(f"{c} {v:.2f}" for c, v in res["scaled_wear_end_mm"].items()) + " mm")
    else:
        print(f"   lap times {res['lap_times_s']}\n   delta     {res['delta_s']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="lap,race,wearout,stint")
    ap.add_argument("--grid", type=float, default=5.0)
    ap.add_argument("--laps", type=int, default=15)
    ap.add_argument("--stint-laps", type=int, default=15)
    ap.add_argument("--params")
    ap.add_argument("--cold", action="store_true", help="use an empty compile cache (cold start)")
    ap.add_argument("--out", help="write each case's results and figures into this folder")
    ap.add_argument("--json")
    ap.add_argument("--child", nargs=6, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        case, params_path, grid, laps, stint_laps, out = a.child
        print(json.dumps(child(case, params_path, float(grid), int(laps), int(stint_laps), out or None)))
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench_race_"))
    params_path = Path(a.params) if a.params else tmp / "fitted.yaml"
    if not a.params:
        make_params(params_path)
    env = dict(os.environ)
    if a.cold:
        env["TYREFIT_CACHE"] = str(tmp / "cache")
    results = []
    for case in a.cases.split(","):
        proc = subprocess.run([sys.executable, __file__, "--child", case, str(params_path), str(a.grid), str(a.laps),
                               str(a.stint_laps), a.out or ""], capture_output=True, text=True, env=env)
        if proc.returncode != 0:
            print(proc.stderr[-3000:], file=sys.stderr)
            raise SystemExit(f"case {case} failed")
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        results.append(res)
        _print(res)
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
