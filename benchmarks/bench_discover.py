"""Discovery speed (issue 14, item 6): a 4-lap stint, 4 corners, fit laps 1-3, lap 4 held out.

    python benchmarks/bench_discover.py

Prints, per hidden effect, the time of :func:`tyrefit.diagnostics.discover.discover_corners`
(the corners in threads, as ``diagnose`` runs them) and of ``diagnose`` itself, and what was
found.  Target: diagnose with discovery within 20 s.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import casadi as ca

from tyrefit.model import Parameter, Sensor, Term

CORNERS = ("FL", "FR", "RL", "RR")


class SlipLoadHeat(Term):
    """k max(|alpha| - 0.1, 0)^2 Fz (a hidden effect for the benchmark)."""

    name = "bench_slip_load_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_bench_slip", 0.0, (0.0, 1e8), "W rad^-2 kN^-1", "strength"),)

    def heat(self, x):
        return x.p("k_bench_slip") * x.smooth_pos(x.q("alpha_abs") - 0.1, 1e-3) ** 2 * x.q("fz_pos") / 1000.0


class HotPatch(Term):
    """A hot stretch of track from 1500 to 2100 m (a hidden effect for the benchmark)."""

    name = "bench_hot_patch"
    into = {"tread": +1}
    parameters = (Parameter("k_bench_patch", 0.0, (0.0, 1e5), "W", "heat on the stretch"),)

    def heat(self, x):
        s = x.u("distance")
        return x.p("k_bench_patch") * 0.5 * (ca.tanh((s - 1500.0) / 5.0) - ca.tanh((s - 2100.0) / 5.0))


class SpeedReading(Sensor):
    """The IR sensor reads high by 0.08 K per m/s above 55 m/s (a hidden sensor effect for the benchmark)."""

    name = "bench_speed_reading"
    parameters = (Parameter("k_bench_reading", 0.0, (0.0, 1.0), "K s m^-1", "reading error per m/s"),)

    def output(self, x, signal):
        return signal + x.p("k_bench_reading") * x.smooth_pos(x.u("speed") - 55.0, 0.5)


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.diagnostics.discover import discover_corners
    from tyrefit.fitting import fit
    from tyrefit.synth.generator import generate

    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-bench-"))
    cases = {"none": [], "slip_load": [(SlipLoadHeat(), {"k_bench_slip": 1e6})],
             "hot_patch": [(HotPatch(), {"k_bench_patch": 1500.0})],
             "speed_reading": [(SpeedReading(), {"k_bench_reading": 0.08})]}
    for label, extra in cases.items():
        path = tmp / f"{label}.mcap"
        generate(4, seed=3, extra_terms=extra).write(path, truth_file=False)
        tel = tio.load(path)
        res = fit(tel, laps=[1, 2, 3])
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            found = discover_corners(tel, res, CORNERS, fit_laps=[1, 2, 3], holdout_laps=[4],
                                     out_dir=tmp / f"{label}_out")
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        diagnose(tel, res, stability=False)
        t_diag = time.perf_counter() - t0
        print(f"hidden effect {label:13s}: discover 4 corners first {times[0]:.2f} s (may compile), "
              f"warm {times[1]:.2f} s; diagnose (no stability) {t_diag:.2f} s; "
              f"sum {times[1] + t_diag:.2f} s   target <= 20 s")
        for c, d in found.items():
            print("  " + d.describe().replace("\n", "\n  "))


if __name__ == "__main__":
    main()
