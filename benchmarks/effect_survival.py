"""How much of each hidden effect's signal survives a refit of the baseline p1-p3 (issue 3).

For every library effect at its plausible magnitude, a 3-lap stint is generated with no sensor noise,
the baseline model is fitted, and the share of the effect's signal (the RMS difference its truth makes
to the sensor reading) that the refitted baseline cannot reproduce is printed per corner.

    python benchmarks/effect_survival.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np


def main() -> None:
    import tyrefit.io as tio
    from tyrefit.fitting import fit
    from tyrefit.model import effects
    from tyrefit.synth.generator import SensorSpec, generate

    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-survival-"))
    quiet = SensorSpec(noise_C=0.0)
    base = generate(3, seed=1, sensor=quiet)
    print(f"{'effect':20s} {'magnitude':>10s}   " + "   ".join(f"{c}: signal -> left" for c in ("FL", "FR", "RL", "RR")))
    for name in effects.names():
        cls = effects.effect_class(name)
        syn = generate(3, seed=1, sensor=quiet, effects=[name])
        path = tmp / f"{name}.mcap"
        syn.write(path, truth_file=False, quantize=False)
        res = fit(tio.load(path))
        cells = []
        for c in ("FL", "FR", "RL", "RR"):
            signal = syn.states[c]["sensor"].to_numpy() - base.states[c]["sensor"].to_numpy()
            rows = np.isfinite(syn.frame[f"tread_temp_{c}"].to_numpy())
            s_rms = float(np.sqrt(np.mean(signal[rows] ** 2)))
            left = res[c].rmse
            cells.append(f"{s_rms:5.2f} -> {left:5.3f} ({100 * left / s_rms:4.1f} %)")
        print(f"{name:20s} {cls.default_magnitude:10.4g}   " + "   ".join(cells))


if __name__ == "__main__":
    main()
