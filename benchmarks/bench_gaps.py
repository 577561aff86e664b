"""The gap policies against the truth, on a recording with many short gaps (issue 14, item 2).

    python benchmarks/bench_gaps.py [--laps 2] [--gaps 40] [--seed 11]

Two laps from the printed equations (0.5 degC noise, the generator's lap-to-lap variation),
then ``--gaps`` holes of 0.2-0.9 s in the inputs and the tread readings at random times
(seed 3), as game and logger captures have.  Each policy is fitted on all four corners and
compared with the generator's parameters; the gapless recording is the reference.  Prints a
table; docs/telemetry.md quotes it.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

INPUT_PREFIXES = ("fx_", "fy_", "fz_", "slip_", "wheel_vx_")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--gaps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()

    import tyrefit.io as tio
    from tyrefit.fitting import fit
    from tyrefit.io import write_mcap
    from tyrefit.model.simulator import GapPolicy
    from tyrefit.synth.generator import generate, quantized

    syn = generate(args.laps, seed=args.seed)
    frame = quantized(syn.frame)
    rng = np.random.default_rng(3)
    t_end = float(frame["time"].iloc[-1])
    cols = [c for c in frame.columns if c.startswith(INPUT_PREFIXES + ("tread_temp",))] + ["speed"]
    holed = frame.copy()
    for a in np.sort(rng.uniform(5.0, t_end - 5.0, args.gaps)):
        holed.loc[(holed["time"] > a) & (holed["time"] < a + rng.uniform(0.2, 0.9)), cols] = np.nan
    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-gaps-"))
    write_mcap(frame, tmp / "full.mcap")
    write_mcap(holed, tmp / "gaps.mcap")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full, gapped = tio.load(tmp / "full.mcap"), tio.load(tmp / "gaps.mcap")
    truth = syn.truth["parameters"]
    cases = [("no gaps (reference)", full, GapPolicy()),
             ("integrate, re-anchor (default)", gapped, GapPolicy()),
             ("carry, re-anchor", gapped, GapPolicy(integrate_up_to_tau=0.0)),
             ("integrate, bridge the tread", gapped, GapPolicy(tread_after_gap="bridge"))]
    print(f"{len(gapped.meta.segments) - 1} cuts in {args.laps} laps")
    print(f"{'policy':34s} {'RMSE degC FL/FR/RL/RR':28s} {'worst p1':>9s} {'worst p3':>9s} {'time':>7s}")
    for name, tel, policy in cases:
        t0 = time.perf_counter()
        res = fit(tel, gaps=policy)
        dt = time.perf_counter() - t0
        rmse = "/".join(f"{res[c].rmse:.2f}" for c in res.corners)
        e1 = max(abs(res[c].value("p1") / truth[c]["p1"] - 1) for c in res.corners)
        e3 = max(abs(res[c].value("p3") / truth[c]["p3"] - 1) for c in res.corners)
        print(f"{name:34s} {rmse:28s} {100 * e1:8.2f}% {100 * e3:8.2f}% {dt:6.1f}s")


if __name__ == "__main__":
    main()
