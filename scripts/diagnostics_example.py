"""The worked example of docs/diagnostics.md, from a real run: verdicts, regimes and discovery.

    python scripts/diagnostics_example.py [--out docs/figures]

On ``telemetry/unknown_4laps.mcap`` (four laps from the printed equations plus a slip-and-load heat
defined only in scripts/make_samples.py, outside the library) it fits laps 1-3, diagnoses all four
corners with discovery (lap 4 held out), and writes:

* ``diagnostics_regimes_FL.png``: where the error lives on FL;
* ``diagnostics_candidates_FL.png``: the library's candidates on FL;
* ``diagnostics_discovery_FL.png``: FL's residual on the held-out lap, baseline against the
  discovered term;

and prints the figures the docs quote (verdicts, floors, regimes, the discovered expressions and the
held-out RMSE).
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "telemetry" / "unknown_4laps.mcap"
CORNER = "FL"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    args = ap.parse_args()

    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.fitting import fit, replay
    from tyrefit.model.effects import resolve
    from tyrefit.report.plots import candidate_figure, compare_figure, regimes_figure, save

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tel = tio.load(SAMPLE)
    base = fit(tel, laps=[1, 2, 3])
    folder = Path(tempfile.mkdtemp(prefix="tyrefit-example-"))
    diag = diagnose(tel.select_laps([1, 2, 3, 4]), base, stability=False, discover=folder, holdout_laps=[4])
    print(f"{SAMPLE.name}: fitted laps 1-3, lap 4 held out")
    for c, cd in diag.corners.items():
        top = cd.regimes[0] if cd.regimes else None
        print(f"{c}: verdict {cd.verdict}, RMSE {cd.rmse_C:.3f} degC, floor {cd.noise_floor_C:.3f} degC, best "
              f"effect {cd.judgement.best_effect} -> {cd.judgement.best_refit_rmse_C}, share "
              f"{cd.explained_share}; regime {top.text if top else '-'} ({100 * top.share:.0f} %, p {top.p_value:.1g})"
              f" [{cd.missing_heat_location}]")
        d = cd.discovered
        if d is not None:
            print(f"   discovered ({d.kind}, kept {d.kept}): {d.expression}; coefficients "
                  + ", ".join(f"{k} = {v:.4g}" for k, v in d.coefficients.items())
                  + f"; held-out {d.baseline_holdout_rmse_C:.3f} -> {d.holdout_rmse_C:.3f} degC")
    cd = diag[CORNER]
    args.out.mkdir(parents=True, exist_ok=True)
    save(regimes_figure(cd), args.out / f"diagnostics_regimes_{CORNER}.png")
    save(candidate_figure(cd), args.out / f"diagnostics_candidates_{CORNER}.png")
    d = cd.discovered
    term = resolve(f"{d.file}:{d.class_name}")
    with_term = fit(tel, laps=[1, 2, 3], corners=[CORNER], model=base.model.model.add(term))
    series = []
    for label, result in (("baseline", base), ("with the discovered term", with_term)):
        # laps 1-4 replayed, the initial state estimated on the fitted laps 1-3
        rep = replay(result.fitted, tel.select_laps([1, 2, 3, 4]), CORNER)
        res = rep.fit.residuals
        series.append((f"{label}, lap 4", res[res["lap"] == 4]))
        print(f"{label}: held-out lap 4 RMSE {rep.rmse_on([4]):.3f} degC")
    save(compare_figure(CORNER, series), args.out / f"diagnostics_discovery_{CORNER}.png")
    print(f"figures written to {args.out}")


if __name__ == "__main__":
    main()
