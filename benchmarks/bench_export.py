"""Export time and the FMUs' speed in FMPy over one lap of the bundled stint.

    python benchmarks/bench_export.py [--repeat N]

Fits lap 1 of telemetry/stint_5laps.mcap (82.4 s, 100 Hz, four corners), then times each export
(C, CasADi, FMI 3.0 ME, FMI 2.0 CS; the fastest of N) and each FMU run over the lap in FMPy:
FMI 3 Model Exchange in CVode at rtol 1e-8 (tyrefit.export.replay, inputs set at every
right-hand-side call) and FMPy's own simulate_fmu (inputs set at each 0.01 s output point), and
FMI 2 Co-Simulation with one communication step per row. Prints seconds (exports: wall clock;
runs: CPU time of this process) and the real-time factor.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import tyrefit
from tyrefit import params as P
from tyrefit.export import export, fitted_model
from tyrefit.export.replay import input_table, run_fmu

REPO = Path(__file__).resolve().parents[1]


def best(fn, repeat: int, clock=time.process_time) -> float:
    """The fewest seconds of ``clock`` over ``repeat`` runs: CPU time of this process by default (the
    machine may be shared); the exports are timed by the wall clock (the compiler is a child process)."""
    times = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    import fmpy

    tel = tyrefit.load(REPO / "telemetry" / "stint_5laps.mcap")
    rows = np.flatnonzero(tel.data["lap"].to_numpy() == 1)
    lap_s = float(tel.time[rows[-1]] - tel.time[rows[0]])
    with tempfile.TemporaryDirectory() as tmp:
        params = Path(tmp, "p.yaml")
        P.write(tyrefit.fit(tel, laps=[1]), params)
        out = {k: Path(tmp, k) for k in ("c", "f.casadi", "me.fmu", "cs.fmu")}
        print(f"one lap: {lap_s:.1f} s, {rows.size} rows, four corners")
        for what, kw in (("C code", {"c_dir": out["c"]}), ("CasADi function", {"casadi_file": out["f.casadi"]}),
                         ("FMI 3.0 ME FMU", {"fmu": out["me.fmu"]}),
                         ("FMI 2.0 CS FMU", {"fmu": out["cs.fmu"], "fmi": 2})):
            print(f"export {what:<16} {best(lambda: export(params, **kw), args.repeat, time.perf_counter):7.2f} s wall")
        model = fitted_model(params)
        table = input_table(model, tel, rows)
        outs = [f"{c}.tread" for c in model.corners]
        runs = {
            "FMI 3 ME, CVode rtol 1e-8 (replay)": lambda: run_fmu(out["me.fmu"], table, outs),
            "FMI 3 ME, fmpy.simulate_fmu": lambda: fmpy.simulate_fmu(
                str(out["me.fmu"]), stop_time=float(table["time"][-1]), input=table, output=outs,
                output_interval=0.01, relative_tolerance=1e-8),
            "FMI 2 CS, step 0.01 s": lambda: run_fmu(out["cs.fmu"], table, outs),
        }
        for what, fn in runs.items():
            s = best(fn, args.repeat)
            print(f"run {what:<36} {s:7.2f} s CPU ({lap_s / s:6.0f}x real time)")


if __name__ == "__main__":
    main()
