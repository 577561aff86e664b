"""Discovery speed (issues 14 and 24): a 4-lap stint, 4 corners, fit laps 1-3, lap 4 held out.

    python benchmarks/bench_discover.py [--whole-only]

First the whole process, as a user runs it: ``tyrefit diagnose FILE --params P --discover DIR
--no-stability`` in a fresh interpreter (imports, loading, the diagnosis and discovery with the
composed library), wall and CPU seconds, per hidden effect.  Target: <= 20 s.  Then, in process,
how the time splits: :func:`tyrefit.diagnostics.discover.discover_corners` (first and warm) and
``diagnose`` without discovery, and what was found.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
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


ROOT = Path(__file__).resolve().parent.parent


def whole_process(path: Path, params: Path, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of ``tyrefit diagnose PATH --params PARAMS --discover OUT`` in a new process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tyrefit", "diagnose", str(path), "--params", str(params),
                    "--no-stability", "--discover", str(out)], check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    import tyrefit.io as tio
    import tyrefit.params as tparams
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
        params = tmp / f"{label}.yaml"
        tparams.write(res, params)
        wall, cpu = whole_process(path, params, tmp / f"{label}_cli")
        print(f"hidden effect {label:13s}: tyrefit diagnose --discover, whole process {wall:.1f} s wall, "
              f"{cpu:.1f} s CPU   target <= 20 s")
        if "--whole-only" in sys.argv:
            continue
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
