"""Diagnose speed (issue 5): a 3-lap stint, 4 corners, the whole candidate library ranked.

    python benchmarks/bench_diagnose.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.fit import fit
    from tyrefit.synth.generator import generate

    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-bench-"))
    for effect in (None, "sensor_lag"):
        path = tmp / f"{effect}.mcap"
        generate(3, seed=1, effects=[effect] if effect else None).write(path, truth_file=False)
        tel = tio.load(path)
        res = fit(tel)
        t0 = time.perf_counter()
        d = diagnose(tel, res)
        first = time.perf_counter() - t0
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            d = diagnose(tel, res)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        diagnose(tel, res, stability=False)
        nostab = time.perf_counter() - t0
        best = {c: d[c].candidates[0].name for c in d.corners}
        print(f"hidden effect {effect or 'none':12s}: diagnose 4 corners, {len(d['FL'].candidates)} candidates: "
              f"first {first:.2f} s (may compile), warm {min(times):.2f} s, warm without stability {nostab:.2f} s"
              f"   target < 10 s; missing_effect {[d[c].missing_effect for c in d.corners]}, best {best}")


if __name__ == "__main__":
    main()
