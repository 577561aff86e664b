"""Derived inputs on a tyre that is not tyrefit's (docs/car.md, "Measured: a tyre that is not tyrefit's"): the
input uncertainty of a fit on speed, accelerations and wheel speeds, with the tyre described from its published
data or not described at all, and with a body-slip sensor (and yaw rate and steering) logged as well.

    python benchmarks/derive_honesty.py [--laps 4] [--seed 25]

The generating tyre and the described car are those of tests/vehicle/test_derive_honesty.py.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.vehicle.test_derive_honesty import DESCRIBED, LOGGED, TRUE_TYRE, WITH_BODY_SLIP  # noqa: E402
from tyrefit.derived_fit import input_uncertainty, motion_only  # noqa: E402
from tyrefit.fitting import fit  # noqa: E402
from tyrefit.io import load  # noqa: E402
from tyrefit.synth.generator import generate  # noqa: E402
from tyrefit.vehicle import Car  # noqa: E402

CASES = {"described tyre": (DESCRIBED, LOGGED), "no tyre block (generic tyre)": (Car(), LOGGED),
         "described tyre + yaw rate, steering": (DESCRIBED, LOGGED + ("yaw_rate", "steering")),
         "described tyre + body slip, yaw rate, steering": (DESCRIBED, WITH_BODY_SLIP),
         "no tyre block + body slip, yaw rate, steering": (Car(), WITH_BODY_SLIP)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=4)
    ap.add_argument("--seed", type=int, default=25)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "stint.mcap"
        generate(args.laps, seed=args.seed, car=Car(tyre=TRUE_TYRE)).write(path, truth_file=False)
        tel = load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        true = fit(tel)
    for name, (car, logged) in CASES.items():
        started = time.perf_counter()
        rep = input_uncertainty(motion_only(tel, logged), car)
        print(f"{name}: {rep['refits']} refits, {time.perf_counter() - started:.1f} s")
        for c, block in rep["corners"].items():
            for n in ("p1", "p3"):
                e, truth = block["parameters"][n], true[c].params[n].value
                print(f"  {c} {n}: error {100 * (e['value'] - truth) / truth:+.1f} %, input_worst {e['input_worst']:.4g} "
                      f"({100 * e['input_worst'] / e['value']:.0f} %), truth inside: "
                      f"{abs(e['value'] - truth) <= e['input_worst']}, dominant {e['input_dominant']}")


if __name__ == "__main__":
    main()
