"""Derived-inputs recovery: fit with the true wheel inputs, then with inputs derived from speed and the two
accelerations only, with the generating car and with a car description that is off by +2 % mass, +10 % CoG
height and +10 % aero (ClA and CdA); the input uncertainty (tyrefit.derived_fit.input_uncertainty) of the
second.  Prints the figures and draws docs/figures/derive_recovery.png.

    python benchmarks/derive_recovery.py [--laps 3] [--seed 11] [--plot docs/figures/derive_recovery.png]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from tyrefit.derived_fit import PERTURBATIONS, compare_fits, fit_derived, input_uncertainty, motion_only
from tyrefit.fitting import fit
from tyrefit.io import load
from tyrefit.synth.generator import generate
from tyrefit.vehicle import Car
from tyrefit.vehicle.carfile import perturbed

REPO = Path(__file__).resolve().parents[1]
OFF = {"mass": 1.02, "cog_height": 1.10, "aero": 1.10}
#: the car's own ranges (the figure shows what the car description costs; the tyre's: derive_honesty.py)
CAR_KEYS = ("mass", "cog_height", "aero", "roll_balance")


def run(laps: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "stint.mcap"
        generate(laps, seed=seed).write(path, truth_file=False)
        tel = load(path)
    bare = motion_only(tel)
    started = time.perf_counter()
    true = fit(tel)
    exact = fit_derived(bare, Car())
    off_car = perturbed(Car(), **OFF)
    off = fit_derived(bare, off_car)
    unc = input_uncertainty(bare, off_car, perturbations={k: PERTURBATIONS[k] for k in CAR_KEYS}, laws=False)
    return {"true": true, "exact": compare_fits(true, exact).to_dict(), "off": compare_fits(true, off).to_dict(),
            "uncertainty": unc.to_dict(),
            "seconds": time.perf_counter() - started}


def table(name: str, cmp: dict) -> str:
    lines = [f"{name}:"]
    for c, e in cmp.items():
        lines.append(f"  {c}: p1 {e['p1']['rel'] * 100:+.2f} %, p2 {e['p2']['abs']:+.5f} abs "
                     f"({e['p2']['true']:.5f} -> {e['p2']['derived']:.5f}), p3 {e['p3']['rel'] * 100:+.2f} %, "
                     f"RMSE {e['rmse_true']:.3f} -> {e['rmse_derived']:.3f} degC ({e['rmse_rel'] * 100:+.1f} %)"
                     f"{'' if e['accepted'] else '   [outside the acceptance]'}")
    return "\n".join(lines)


def plot(res: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    corners = list(res["exact"])
    x = np.arange(len(corners))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for ax, p in zip(axes[:2], ("p1", "p3")):
        for k, (key, label, colour) in enumerate((("exact", "derived, exact car", "tab:blue"),
                                                 ("off", "derived, car +2 % m, +10 % h, +10 % aero", "tab:red"))):
            rel = [res[key][c][p]["rel"] * 100 for c in corners]
            err = None
            if key == "off":
                unc = res["uncertainty"]["corners"]
                err = [100 * unc[c]["parameters"][p]["input_spread"] / res[key][c][p]["derived"] for c in corners]
            ax.bar(x + (k - 0.5) * 0.38, rel, 0.38, yerr=err, capsize=3, color=colour, label=label)
        ax.axhspan(-5, 5, color="0.9", zorder=0, label="acceptance +-5 %")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(x, corners)
        ax.set_ylabel(f"{p}: derived vs true-input fit [%]")
        ax.set_title(f"{p} (bars on red: its input uncertainty, RSS of the half-ranges)", fontsize=9)
    axes[0].legend(fontsize=7, loc="lower left")
    ax = axes[2]
    bars = (("true", "true inputs", "0.5"), ("exact", "derived, exact car", "tab:blue"),
            ("off", "derived, car off", "tab:red"))
    for k, (key, label, colour) in enumerate(bars):
        vals = [res["true"][c].rmse if key == "true" else res[key][c]["rmse_derived"] for c in corners]
        ax.bar(x + (k - 1) * 0.27, vals, 0.27, color=colour, label=label)
    ax.plot(x, [1.2 * res["true"][c].rmse for c in corners], "k_", ms=22, label="acceptance: 1.2 x true")
    ax.set_xticks(x, corners)
    ax.set_ylabel("tread RMSE [degC]")
    ax.set_title("fit RMSE", fontsize=9)
    ax.legend(fontsize=7)
    fig.suptitle("Derived inputs (speed, accel_x, accel_y only) against the true wheel inputs "
                 "(3 synthetic laps, seed 11)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--plot", type=Path, default=REPO / "docs" / "figures" / "derive_recovery.png")
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run(args.laps, args.seed)
    print(table("derived with the generating car", res["exact"]))
    print(table("derived with the car off by +2 % mass, +10 % CoG height, +10 % aero", res["off"]))
    print("input uncertainty of the second (refits at mass +-2 %, CoG height +-10 %, aero +-10 %, roll +-10 %):")
    for c, block in res["uncertainty"]["corners"].items():
        print("  " + c + ": " + ", ".join(
            f"{n} {e['value']:.4g} stat +-{(e['stderr'] or float('nan')):.2g} input +-{e['input_spread']:.2g} "
            f"(worst {e['input_worst']:.2g})" for n, e in block["parameters"].items()))
    print(f"{res['seconds']:.1f} s for the {2 + 1 + 8} fits")
    plot(res, args.plot)
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
