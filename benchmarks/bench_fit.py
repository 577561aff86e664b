"""Fit speed (issue 4): one lap, a 20-lap stint, the CLI process, and the hand-written reference.

    python benchmarks/bench_fit.py [--skip-reference]

Prints a table.  Timings are wall-clock on this machine; compare ratios within one run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))


def best_of(fn, n=3):
    ts = []
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.fitting import fit
    from tyrefit.fitting.problem import prepare_run
    from tyrefit.model.simulator import Simulator
    from tyrefit.model import TABLE1, ThermalModel
    from tyrefit.synth.generator import generate

    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-bench-"))
    # -- (a) one 90 s lap at 100 Hz, 4 corners
    lap = tmp / "lap.mcap"
    generate(1, seed=1).write(lap, truth_file=False)
    t0 = time.perf_counter()
    tel = tio.load(lap)
    t_io = time.perf_counter() - t0
    from tyrefit.model.model import _BUILD_CACHE

    _BUILD_CACHE.clear()
    os.environ["TYREFIT_CACHE"] = str(tmp / "cache")  # a cold compile, measured once
    t0 = time.perf_counter()
    built = ThermalModel().build()
    t_sym = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = built.kernels
    t_kern = time.perf_counter() - t0
    t_fit, res = best_of(lambda: fit(tel, model=built))
    rows.append(("(a) 1 lap, 4 corners: fit after build", t_fit, "< 0.5 s"))
    rows.append(("    load (MCAP, %d rows)" % len(tel.data), t_io, ""))
    rows.append(("    model build (symbolic)", t_sym, ""))
    rows.append(("    C code generation + compile (cold, cached after)", t_kern, ""))
    t_one, _ = best_of(lambda: fit(tel, model=built, threads=1))
    rows.append(("    same, one thread", t_one, ""))

    # -- reference
    if "--skip-reference" not in sys.argv:
        from reference_fit import fit_reference

        t_ref = 0.0
        ratios = []
        for c in ("FL", "FR", "RL", "RR"):
            run = prepare_run(Simulator(built), tel, c, built.default_parameters(c))
            t0 = time.perf_counter()
            sol, rmse_ref = fit_reference(tel, c, TABLE1[c], res[c].initial_states[0]["tread_temp_C"],
                                          run.carcass0_guess)
            t_ref += time.perf_counter() - t0
            ratios.append(rmse_ref / res[c].rmse)
        rows.append(("(a) reference: scipy trf 2-point + numpy Euler", t_ref, ""))
        rows.append(("    speed-up of tyrefit", t_ref / t_fit, ">= 20x"))
        rows.append(("    RMSE reference / tyrefit (worst corner)", max(abs(r - 1) for r in ratios) + 1, "within 1 %"))

    # -- (b) 20-lap stint
    st = tmp / "stint20.mcap"
    generate(20, seed=2).write(st, truth_file=False)
    tel20 = tio.load(st)
    t20, res20 = best_of(lambda: fit(tel20, model=built), n=2)
    rows.append(("(b) 20 laps (%d rows), 4 corners" % len(tel20.data), t20, "< 10 s"))

    # -- (c) the CLI, whole process
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "tyrefit", "fit", str(REPO / "telemetry" / "lap.mcap"), "-o", str(tmp / "p.yaml")]
    cold_env = dict(env, TYREFIT_CACHE=str(tmp / "cold-cache"))
    t0 = time.perf_counter()
    subprocess.run(cmd, env=cold_env, check=True, capture_output=True)
    t_cold = time.perf_counter() - t0
    t_warm, _ = best_of(lambda: subprocess.run(cmd, env=cold_env, check=True, capture_output=True))
    rows.append(("(c) tyrefit fit telemetry/lap.mcap, warm cache", t_warm, "< 5 s"))
    rows.append(("    same, cold cache (compiles the model)", t_cold, ""))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import tyrefit.cli"], check=True)
    rows.append(("    python start-up + import tyrefit.cli", time.perf_counter() - t0, ""))

    print(f"{'what':58s} {'value':>10s}  target")
    for name, v, target in rows:
        unit = "x" if "speed-up" in name or "RMSE" in name else "s"
        print(f"{name:58s} {v:10.3f}{unit} {target}")


if __name__ == "__main__":
    main()
