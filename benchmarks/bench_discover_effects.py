"""Discovery on effects outside every library (issue 24's acceptance table), and on clean data.

    python benchmarks/bench_discover_effects.py [EFFECT ...] [--clean-seeds N]

Every effect of ``tests/diagnostics/discovery_effects.py`` (written there, never in tyrefit/) is
hidden in a 4-lap stint of the bundled generator (every lap driven differently, IR at 50 Hz with
0.5 degC noise); the baseline is fitted on laps 1-3 of all four corners and ``diagnose`` runs with
discovery, lap 4 held out.  Prints, per effect and corner: the verdict, the baseline's held-out RMSE,
the discovered law, its held-out RMSE against the noise floor (acceptance: within 12 %) and the
composed library's counts; a corner counts when the baseline's held-out RMSE is at least 1.5 times the
floor (the effect matters there) and the discovered term's is within 12 % of it; then the clean seeds (acceptance: nothing kept, verdict clean).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CORNERS = ("FL", "FR", "RL", "RR")
#: a discovered term must bring the held-out RMSE within this share of the noise floor
WITHIN = 0.12
#: an effect matters on a corner when the baseline's held-out RMSE is at least this many times the floor
STRONG = 1.5
SEED = 21
#: library effects (the README's mystery stint's track-temperature profile, a sensor lag): the library wins
IN_LIBRARY = ("track_temp_profile", "sensor_lag")


def run(label: str, extra, seed: int, tmp: Path, effects=None, **generator) -> list[dict]:
    import tyrefit.io as tio
    from tyrefit.diagnostics import diagnose
    from tyrefit.fitting import fit
    from tyrefit.synth.generator import generate

    path = tmp / f"{label}_{seed}.mcap"
    generate(4, seed=seed, extra_terms=extra, effects=effects, **generator).write(path, truth_file=False)
    tel = tio.load(path)
    t0 = time.perf_counter()
    base = fit(tel, laps=[1, 2, 3])
    diag = diagnose(tel, base, stability=False, discover=tmp / f"{label}_{seed}_found", holdout_laps=[4])
    seconds = time.perf_counter() - t0
    rows = []
    for c in CORNERS:
        cd = diag[c]
        d = cd.discovered
        rows.append(dict(corner=c, verdict=cd.verdict, base=d.baseline_holdout_rmse_C if d else float("nan"),
                         hold=d.holdout_rmse_C if d else float("nan"), floor=d.noise_floor_C if d else float("nan"),
                         kept=bool(d and d.kept), law=(d.law[0] if d and d.law else "-"), kind=d.kind if d else "-",
                         library=d.library if d else {}, seconds=seconds,
                         top=cd.candidates[0].name if cd.candidates else "-"))
    return rows


def main() -> None:
    from tests.diagnostics.discovery_effects import EFFECTS, GENERATOR

    ap = argparse.ArgumentParser()
    ap.add_argument("effects", nargs="*", default=list(EFFECTS))
    ap.add_argument("--clean-seeds", type=int, default=5)
    ap.add_argument("--no-in-library", action="store_true")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="tyrefit-effects-"))
    print("| effect (family) | corner | verdict | baseline held-out °C (× floor) | discovered (form) | held-out °C | "
          "floor °C | within 12 % | library generated/screened |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    summary = []
    for name in args.effects:
        family, extra = EFFECTS[name]
        rows = run(name, extra, SEED, tmp, **GENERATOR.get(name, {}))
        ok = 0
        for r in rows:
            strong = r["base"] >= STRONG * r["floor"]
            good = strong and r["kept"] and r["hold"] <= (1 + WITHIN) * r["floor"] and r["verdict"] != "clean"
            ok += good
            lib = "; ".join(f"{k} {v['generated']}/{v['surviving']}" for k, v in r["library"].items())
            print(f"| {name} ({family}) | {r['corner']} | {r['verdict']} | {r['base']:.3f} "
                  f"({r['base'] / r['floor']:.2f}x{'' if strong else ', weak'}) | `{r['law']}` "
                  f"({r['kind']}) | {r['hold']:.3f} | {r['floor']:.3f} | {'yes' if good else 'NO'} | {lib} |")
        summary.append((name, ok, rows[0]["seconds"]))
        sys.stdout.flush()
    for name in () if args.no_in_library else IN_LIBRARY:
        rows = run(name, [], SEED, tmp, effects={name: None})
        for r in rows:
            print(f"in-library {name} {r['corner']}: verdict {r['verdict']}, leading candidate {r['top']}, "
                  f"discovered `{r['law']}` ({r['kind']}, kept {r['kept']}, held-out {r['hold']:.3f} against "
                  f"{r['base']:.3f}, floor {r['floor']:.3f})")
    for seed in range(1, args.clean_seeds + 1):
        rows = run("clean", [], 100 + seed, tmp)
        kept = [r["corner"] for r in rows if r["kept"]]
        verdicts = sorted({r["verdict"] for r in rows})
        print(f"clean seed {100 + seed}: verdicts {verdicts}, kept on {kept or 'no corner'}, "
              f"fit + diagnose {rows[0]['seconds']:.1f} s")
    for name, ok, sec in summary:
        print(f"{name}: {ok}/4 corners strong (>= {STRONG:g} x floor) and within {100 * WITHIN:.0f} % of the floor "
              f"(fit + diagnose {sec:.1f} s)")


if __name__ == "__main__":
    main()
