"""Tables and files of a race solution: per-lap results (CSV and YAML), node traces (CSV).

Per-lap columns: ``lap``, ``time_s``, ``delta_s`` (to the fastest lap), and
per corner ``tread_mean_C``, ``tread_peak_C``, ``carcass_mean_C``,
``carcass_peak_C``, ``wear_end_mm`` (wear at the end of the lap; 0 without
wear).  Every file is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ..io.schema import CORNERS
from ..outputs import atomic_write_text, output_folder

__all__ = ["lap_table", "traces", "summary", "write_results", "PAPER"]

#: the reference paper's multi-lap result without wear (section 3.1)
PAPER = {"laps": 15, "initial_temp_C": 60.0, "fastest_lap": 2, "fastest_lap_s": 81.08,
         "plateau_delta_s": 0.18, "plateau_after_laps": 10}


def lap_table(sol) -> pd.DataFrame:
    """One row per lap (see the module docstring)."""
    m = sol.model
    lt = sol.lap_times
    rows = []
    for k in range(1, sol.grid.laps + 1):
        sl = sol.lap_slice(k)
        row = {"lap": k, "time_s": float(lt[k - 1]), "delta_s": float(lt[k - 1] - lt.min())}
        for c in CORNERS:
            tr = sol.state(f"tread_{c}")[sl]
            ca_ = sol.state(f"carcass_{c}")[sl]
            row[f"tread_mean_C_{c}"] = float(tr.mean())
            row[f"tread_peak_C_{c}"] = float(tr.max())
            row[f"carcass_mean_C_{c}"] = float(ca_.mean())
            row[f"carcass_peak_C_{c}"] = float(ca_.max())
            row[f"wear_end_mm_{c}"] = float(sol.state(f"wear_{c}")[sl][-1]) if m.wear else 0.0
        rows.append(row)
    return pd.DataFrame(rows)


def traces(sol) -> pd.DataFrame:
    """Node values: distance, lap, speed, time, force, temperatures, wear, grip and circle share per corner."""
    g = sol.grid
    out = {"s_m": g.s, "lap": g.lap, "distance_m": g.distance, "speed_ms": sol.speed, "time_s": sol.time,
           "force_N": sol.force, "curvature_1pm": g.kappa}
    for i, c in enumerate(CORNERS):
        out[f"tread_C_{c}"] = sol.state(f"tread_{c}")
        out[f"carcass_C_{c}"] = sol.state(f"carcass_{c}")
        out[f"wear_mm_{c}"] = sol.state(f"wear_{c}") if sol.model.wear else np.zeros(g.K + 1)
        out[f"grip_{c}"] = sol.wheels["grip"][i]
        out[f"share_{c}"] = sol.wheels["share"][i]
        out[f"fz_N_{c}"] = sol.wheels["fz"][i]
    return pd.DataFrame(out)


def summary(sol, check=None, *, params_path: str | None = None) -> dict:
    """Everything of a race in plain types (the YAML file's content)."""
    table = lap_table(sol)
    lt = sol.lap_times
    fastest = int(np.argmin(lt)) + 1
    comp = sol.model.compound
    out = {
        "race": {"laps": sol.grid.laps, "grid_m": float(sol.grid.ds), "nodes_per_lap": sol.grid.n,
                 "track": sol.grid.track.name, "lap_length_m": float(sol.grid.track.length),
                 "compound": comp.name, "wear": bool(sol.model.wear), "wear_scale": float(sol.model.wear_scale),
                 "params": params_path or sol.model.pf.source,
                 "initial": {"tread_C": {c: sol.options.corner_value("tread0", c) for c in CORNERS},
                             "carcass_C": {c: sol.options.corner_value("carcass0", c) for c in CORNERS},
                             "wear_mm": {c: sol.options.corner_value("wear0", c) for c in CORNERS}},
                 "ambient_C": sol.options.ambient_temp, "track_C": sol.options.track_temp},
        "result": {"total_time_s": sol.total_time, "fastest_lap": fastest, "fastest_lap_s": float(lt.min()),
                   "last_delta_s": float(lt[-1] - lt.min()),
                   "control_penalty_s": float(sol.final.penalty)},
        "laps": [{k: (int(v) if k == "lap" else round(float(v), 4)) for k, v in row.items()}
                 for row in table.to_dict("records")],
        "solver": [{"stage": i + 1, "laps": st.grid.laps, "nodes_per_lap": st.grid.n, "periodic": st.periodic,
                    "status": st.status, "iterations": st.iterations, "solve_s": round(st.seconds, 3),
                    "build_s": round(st.build_seconds, 3), "compiled": bool(st.stats.get("compiled", False))}
                   for i, st in enumerate(sol.stages)],
        "seconds": round(sol.seconds, 3),
        "car": dict(sol.model.car_info),
        "paper": dict(PAPER),
    }
    if check is not None:
        out["check"] = check.to_dict()
    return out


def csv_text(df: pd.DataFrame) -> str:
    """A table as CSV text (6 significant digits, no index)."""
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.6g")
    return buf.getvalue()


def write_results(sol, folder: str | Path, check=None, *, plots: bool = True,
                  params_path: str | None = None) -> list[Path]:
    """Write ``laps.csv``, ``race.yaml``, ``traces.csv`` and (``plots``) the figures into ``folder``."""
    folder = output_folder(folder, "race output folder")
    written = []
    atomic_write_text(folder / "laps.csv", csv_text(lap_table(sol)))
    written.append(folder / "laps.csv")
    atomic_write_text(folder / "traces.csv", csv_text(traces(sol)))
    written.append(folder / "traces.csv")
    text = yaml.safe_dump(summary(sol, check, params_path=params_path), sort_keys=False, width=120)
    atomic_write_text(folder / "race.yaml", text)
    written.append(folder / "race.yaml")
    if plots:
        from ..report.plots import save
        from ..report.race import race_figures

        for name, fig in race_figures(sol).items():
            written.append(save(fig, folder / f"{name}.png"))
    return written
