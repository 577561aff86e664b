"""Benchmark and calibration figures of the synthetic car on Circuit de Catalunya.

    python benchmarks/bench_lapsim.py [--laps 5] [--rate 100] [--seed 0]

Prints the lap times, top and slowest speed, peak lateral and longitudinal
acceleration, the range of each wheel's load, the sliding power
``u_n (|Fx kappa| + |Fy tan(alpha)|)`` per tyre (the frictional heating of the
thermal model before the factor p1) with the peak slips, and the time to
simulate the stint.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tyrefit.io.schema import CORNERS
from tyrefit.synth import LapVariation, Track, sliding_power, solve_stint


def best_of(n: int, fn):
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=5)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    t0 = time.perf_counter()
    track = Track.catalunya()
    t_track = time.perf_counter() - t0
    t_solve, sol = best_of(3, lambda: solve_stint(args.laps, seed=args.seed, track=track))
    t_sample, frame = best_of(3, lambda: sol.sample(args.rate))
    t_single, single = best_of(3, lambda: solve_stint(1, track=track, variation=LapVariation.none()))

    f = sol.figures()
    g = sol.car.gravity
    print(f"track {track.name}: {track.length:.1f} m, {track.n} nodes of {track.ds:.3f} m (fit {t_track * 1e3:.0f} ms)")
    print(f"reference lap (no variation): {single.lap_times[0]:.2f} s   (paper's optimum: 81.08 s)")
    print(f"stint of {sol.n_laps} laps, seed {args.seed}: " + ", ".join(f"{t:.2f}" for t in sol.lap_times) + " s")
    print(f"top speed {f['top_speed_ms']:.1f} m/s ({f['top_speed_ms'] * 3.6:.0f} km/h), "
          f"slowest apex {f['min_speed_ms']:.1f} m/s ({f['min_speed_ms'] * 3.6:.0f} km/h)")
    print(f"peak lateral {f['peak_lateral_g']:.2f} g, peak braking {f['peak_braking_g']:.2f} g, "
          f"peak traction {f['peak_accel_g']:.2f} g")

    st = sol.states_at(frame["time"].to_numpy())
    util = sol.car.utilisation(st["speed"], st["accel"], st["speed"] ** 2 * st["curvature"], st["mass"], st["grip"])
    print(f"largest friction-circle share used: {util.max():.4f} (limit {sol.limit})")

    power = sliding_power(frame) / 1e3
    print("\ncorner   Fz min   Fz max   sliding kW: lap mean  peak   |alpha| max  kappa brake  kappa drive")
    for c in CORNERS:
        fz = frame[f"fz_{c}"]
        lap_means = power[c].groupby(frame["lap"]).mean()
        print(f"{c:6s} {fz.min():8.0f} {fz.max():8.0f}   {lap_means.min():9.1f}-{lap_means.max():<5.1f}"
              f" {power[c].max():6.0f}   {frame[f'slip_angle_{c}'].abs().max():10.3f}"
              f" {-frame[f'slip_ratio_{c}'].min():12.3f} {frame[f'slip_ratio_{c}'].max():12.3f}")
    total = frame[[f"fz_{c}" for c in CORNERS]].sum(axis=1)
    print(f"total load up to {total.max() / (sol.car.mass * g):.2f} x weight; "
          f"mean sliding power of the four tyres {power.mean().mean():.1f} kW "
          f"(calibration target 25-45 kW per tyre; peaks 100-250 kW)")

    n = len(frame)
    print(f"\n{sol.n_laps}-lap stint at {args.rate:g} Hz ({n} rows): solve {t_solve * 1e3:.0f} ms + "
          f"sample {t_sample * 1e3:.0f} ms = {(t_solve + t_sample) * 1e3:.0f} ms (best of 3); "
          f"one lap {t_single * 1e3:.0f} ms")


if __name__ == "__main__":
    np.seterr(all="raise")
    main()
