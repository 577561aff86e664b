"""Simulation speed (issue 3): one 90 s lap at 100 Hz, 4 corners, after the model is built.

    python benchmarks/bench_model.py
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np


def main() -> None:
    os.environ["TYREFIT_CACHE"] = tempfile.mkdtemp(prefix="tyrefit-cold-")
    from tyrefit.model import ThermalModel, simulate_arrays
    from tyrefit.model.simulate import frame_inputs
    from tyrefit.synth.lapsim import simulate_stint

    frame = simulate_stint(1, rate_hz=100.0, seed=0)
    frame = frame[frame["time"] < 90.0]
    t = frame["time"].to_numpy()
    t0 = time.perf_counter()
    built = ThermalModel().build()
    t_sym = time.perf_counter() - t0
    t0 = time.perf_counter()
    k = built.kernels
    t_cold = time.perf_counter() - t0
    U = {c: frame_inputs(built, frame, c, time=t, constants={}) for c in ("FL", "FR", "RL", "RR")}

    def sim_all(m):
        for c in ("FL", "FR", "RL", "RR"):
            simulate_arrays(m, c, t, U[c], m.default_parameters(c), m.initial_state(70.0, 80.0))

    reps = []
    for _ in range(20):
        t0 = time.perf_counter()
        sim_all(built)
        reps.append(time.perf_counter() - t0)
    vm = ThermalModel().build(compile=False)
    t0 = time.perf_counter()
    sim_all(vm)
    t_vm = time.perf_counter() - t0
    print(f"rows per corner                       {t.size}")
    print(f"symbolic build                        {t_sym * 1e3:8.1f} ms")
    print(f"C code generation + compile (cold)    {t_cold * 1e3:8.1f} ms   (compiled: {k.compiled})")
    print(f"simulate 4 corners, compiled: median  {np.median(reps) * 1e3:8.2f} ms  min {min(reps) * 1e3:.2f} ms"
          "   target < 50 ms")
    print(f"simulate 4 corners, CasADi VM         {t_vm * 1e3:8.1f} ms")
    tau = built.time_constants("FL", dict(speed=55.0, wheel_vx=55.0, fz=4000.0, slip_angle=0.03))
    print(f"time constants FL at 55 m/s, 4 kN     carcass {tau[0]:.0f} s ({tau[0] / 60:.1f} min), tread {tau[1]:.2f} s")


if __name__ == "__main__":
    main()
