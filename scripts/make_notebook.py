"""Write notebooks/find_the_missing_effect.ipynb (the source of truth for the notebook's cells).

    python scripts/make_notebook.py            # write and execute (outputs kept, for readers)
    python scripts/make_notebook.py --no-run   # write the cells only
"""

from pathlib import Path

import nbformat as nbf

cells = []
md = lambda s: cells.append(nbf.v4.new_markdown_cell(s.strip()))  # noqa: E731
code = lambda s: cells.append(nbf.v4.new_code_cell(s.strip()))  # noqa: E731

md("""
# Find the missing effect

This notebook walks the tyrefit loop on the bundled **mystery stint** (`telemetry/mystery_5laps.mcap`): five laps
of synthetic telemetry in which one physical effect the paper's model lacks was switched on. Neither the file name
nor the file says which.

1. load, 2. fit the reference model on laps 1–4 (lap 5 is held out), 3. look at the residual,
4. diagnose, 5. add the effect the ranking suggests and refit, 6. compare — and watch the error fall;
7. the same loop on a stint whose effect is in no library: the diagnosis says so, and discovery writes the term.

Set the environment variable `TYREFIT_FAST=1` for a quicker run (two corners, no lap-by-lap refits): the test
suite runs it that way.
""")
code("""
%matplotlib inline
import os
import tempfile
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

import tyrefit
from tyrefit.diagnostics import diagnose
from tyrefit.model import ThermalModel, effects
from tyrefit.model.data import DataContext
from tyrefit.report import plots

FAST = os.environ.get("TYREFIT_FAST") == "1"
CORNERS = ["FL", "RR"] if FAST else ["FL", "FR", "RL", "RR"]
root = Path.cwd() if (Path.cwd() / "telemetry").exists() else Path.cwd().parent
path = root / "telemetry" / "mystery_5laps.mcap"
""")
md("## 1. Load")
code("""
tel = tyrefit.load(path)
print(tel)
print("provenance:", tel.meta.provenance)
print("laps:", [(lap.lap, round(lap.duration, 2)) for lap in tel.meta.laps])
""")
md("## 2. Fit the reference model on laps 1–4")
code("""
base = tyrefit.fit(tel, laps=[1, 2, 3, 4], corners=CORNERS)
print(base.fit_report())
""")
code("""
fig = plots.fit_figure(base["FL"])
fig
""")
md("""
## 3. Look at the residual

The fit is far from the 0.5 °C sensor noise, and the residual is not noise: plotted against lap distance it
repeats at the same places on every lap. An error that repeats with position points to the track.
""")
code("""
found_m = Path(tempfile.mkdtemp(prefix="tyrefit-mystery-"))
diag = diagnose(tel, base, corners=CORNERS, stability=not FAST, discover=found_m)
plots.residual_by_position_figure(diag["FL"])
""")
md("""
The verdict per corner weighs the error against a noise floor estimated from the data, and *where the error
lives* bins the residual against every input, heat flow and derived quantity:
""")
code("""
for c in CORNERS:
    d = diag[c]
    print(f"{c}: {d.verdict}, RMSE {d.rmse_C:.3f} °C against a floor of {d.noise_floor_C:.3f} °C; "
          f"missing heat in: {d.missing_heat_location}")
    for g in d.regimes[:3]:
        print(f"    {g.text}: {100 * g.share:.0f} % of the structured variance (p {g.p_value:.1g})")
plots.regimes_figure(diag["FL"])
""")
md("## 4. Diagnose: which effect would remove the error?")
code("""
rows = []
for c in CORNERS:
    d = diag[c]
    for cand in d.candidates[:5]:
        rows.append({"corner": c, "candidate": cand.name, "predicted RMSE °C": round(cand.predicted_rmse_C, 3),
                     "refit RMSE °C": round(cand.refit["rmse_C"], 3) if cand.refit else None,
                     "p (Bonferroni)": cand.p_value_corrected, "absorbed": cand.absorbed})
pd.DataFrame(rows)
""")
code("""
for c in CORNERS:
    print(c, "missing effect:", diag[c].missing_effect)
    for line in diag[c].reasoning:
        print("   ", line)
plots.candidate_figure(diag["FL"])
""")
md("""
Discovery, run alongside, proposes a term from the model's own quantities (lap 5 held out). Here the library
has the answer, and discovery finds its shape too: a harmonic of the lap position.
""")
code("""
for c in CORNERS:
    print(diag[c].discovered.describe())
""")
md("## 5. Add the effect the ranking suggests, refit")
code("""
votes = pd.Series([diag[c].candidates[0].name for c in CORNERS]).value_counts()
best = votes.index[0]
print("best candidate on every corner:", dict(votes))
extra = effects.get(best).configure(DataContext.of(tel))  # a lap-position effect takes the lap length
ext = tyrefit.fit(tel, laps=[1, 2, 3, 4], corners=CORNERS, model=ThermalModel().add(extra))
print(ext.fit_report())
""")
md("## 6. Compare on the fitted laps and on the held-out lap 5")
code("""
from tyrefit.fitting import FitOptions

def lap_rmse_on(recording, result, corner, model):
    '''RMSE per lap of a fit replayed over the whole recording (held-out laps included).'''
    cf = result[corner]
    fixed = {n: e.value for n, e in cf.params.items()}
    fixed.update(carcass0=cf.initial_states[0]["carcass_temp_C"], tread0=cf.initial_states[0]["tread_temp_C"])
    whole = tyrefit.fit(recording, corners=[corner], model=model, options=FitOptions(fix=fixed))[corner]
    r = whole.residuals
    return {lap: float(np.sqrt(np.mean(g ** 2))) for lap, g in r.groupby("lap")["residual"]}, whole.residuals


def lap_rmse(result, corner, model):
    return lap_rmse_on(tel, result, corner, model)

table = []
series = {}
for c in CORNERS:
    before, rb = lap_rmse(base, c, base.model)
    after, ra = lap_rmse(ext, c, ext.model)
    series[c] = [("reference model", rb), (f"+ {best}", ra)]
    table.append({"corner": c, "fitted laps before": np.mean([before[k] for k in (1, 2, 3, 4)]),
                  "fitted laps after": np.mean([after[k] for k in (1, 2, 3, 4)]),
                  "held-out lap 5 before": before[5], "held-out lap 5 after": after[5]})
result = pd.DataFrame(table).set_index("corner").round(3)
result
""")
code("""
plots.compare_figure("FL", series["FL"])
""")
code("""
import json
summary = {"best": best, "rmse_before": float(result["held-out lap 5 before"].mean()),
           "rmse_after": float(result["held-out lap 5 after"].mean()),
           "verdicts": [diag[c].verdict for c in CORNERS],
           "regimes": [diag[c].regimes[0].channel if diag[c].regimes else None for c in CORNERS],
           "discovered": [bool(diag[c].discovered and diag[c].discovered.features) for c in CORNERS]}
print("SUMMARY", json.dumps(summary))
""")
md("""
## 7. When the missing effect is in no library

`telemetry/unknown_4laps.mcap` holds an effect that tyrefit's library does not have: it is defined only in
`scripts/make_samples.py`. Fit laps 1–3, then diagnose with **discovery**: the verdict says whether any library
effect reaches the noise floor, and sparse regression on the model's own quantities proposes a term, refits it,
and judges it on the held-out lap 4.
""")
code("""

unknown = tyrefit.load(root / "telemetry" / "unknown_4laps.mcap")
base_u = tyrefit.fit(unknown, laps=[1, 2, 3], corners=CORNERS)
found = Path(tempfile.mkdtemp(prefix="tyrefit-discovered-"))
diag_u = diagnose(unknown, base_u, corners=CORNERS, stability=False, discover=found)
for c in CORNERS:
    d = diag_u[c]
    print(f"{c}: {d.verdict} (RMSE {d.rmse_C:.3f} °C, noise floor {d.noise_floor_C:.3f} °C)")
    print("   ", d.advice[0])
""")
md("""
No library effect brings the error down to the floor: the diagnosis says so. The discovered term names the slip
angle and the load, and the held-out lap decides whether it is kept:
""")
code("""
for c in CORNERS:
    print(diag_u[c].discovered.describe())
print(open(found / "discovered.py").read()[:1500])
""")
md("Add it like any user term (`tyrefit fit FILE --add DIR/discovered.py:DiscoveredFL`), and compare on lap 4:")
code("""
from tyrefit.model.effects import resolve

rows = []
for c in CORNERS:
    d = diag_u[c].discovered
    term = resolve(f"{d.file}:{d.class_name}")
    ext_u = tyrefit.fit(unknown, laps=[1, 2, 3], corners=[c], model=ThermalModel().add(term))
    before, _ = lap_rmse_on(unknown, base_u, c, base_u.model)
    after, _ = lap_rmse_on(unknown, ext_u, c, ext_u.model)
    rows.append({"corner": c, "term": d.expression[:60] + "…", "held-out lap 4 before": before[4],
                 "held-out lap 4 after": after[4], "noise floor": diag_u[c].noise_floor_C})
unknown_result = pd.DataFrame(rows).set_index("corner").round(3)
unknown_result
""")
code("""
print("UNKNOWN", json.dumps({"verdicts": [diag_u[c].verdict for c in CORNERS],
                             "kept": [bool(diag_u[c].discovered.kept) for c in CORNERS],
                             "before": float(unknown_result["held-out lap 4 before"].mean()),
                             "after": float(unknown_result["held-out lap 4 after"].mean())}))
""")

nb = nbf.v4.new_notebook()
nb["cells"] = cells
nb["metadata"]["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
out = Path(__file__).resolve().parents[1] / "notebooks" / "find_the_missing_effect.ipynb"
if "--no-run" not in __import__("sys").argv:
    from nbclient import NotebookClient

    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(out.parent)}}).execute()
nbf.write(nb, out)
print("wrote", out)
