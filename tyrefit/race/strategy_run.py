"""A whole strategy study as one result: the stint curves, every plan, the pit-loss sensitivity.

>>> res = run_strategy(pf, 20, ("supersoft", "medium"), pit_loss=20.0, options=RaceOptions(ds=10.0))
>>> res.best.describe(), res.to_dict()["best_by_stops"]
>>> write_strategy(res, "strategy/")        # stints.csv, plans.csv, sensitivity.csv, strategy.yaml, strategy.png
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import pandas as pd
import yaml

from ..outputs import atomic_write_text, output_folder
from ..params import ParamsFile
from .results import csv_text
from .solve import RaceOptions
from .strategy import Plan, StintCurve, pit_loss_sensitivity, plans, stint_curves, strategy_figure

#: the files :func:`write_strategy` writes
STRATEGY_FILES = ("stints.csv", "plans.csv", "sensitivity.csv", "strategy.yaml", "strategy.png")
#: the pit losses of the sensitivity table, as multiples of the given one
PIT_LOSS_FACTORS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
#: plans listed in plans.csv
PLANS_LISTED = 50


@dataclass(frozen=True)
class StrategyResult:
    """Stint curves per compound, every plan (fastest first) and the sensitivity to the pit loss."""

    race_laps: int
    pit_loss: float
    max_stops: int
    grid_m: float
    wear_scale: float
    curves: dict[str, StintCurve]
    plans: list[Plan]
    sensitivity: pd.DataFrame

    @property
    def best(self) -> Plan:
        return self.plans[0]

    def best_by_stops(self) -> dict[int, Plan | None]:
        return {k: next((p for p in self.plans if p.stops == k), None) for k in range(self.max_stops + 1)}

    def stint_table(self) -> pd.DataFrame:
        return pd.DataFrame([{"compound": name, "stint_laps": int(L), "stint_time_s": float(T),
                              "mean_lap_s": float(T / L)}
                             for name, c in self.curves.items() for L, T in zip(c.lengths, c.times)])

    def plan_table(self) -> pd.DataFrame:
        best = self.best.race_time
        return pd.DataFrame([{"plan": p.describe(), "stops": p.stops, "pit_laps": " ".join(map(str, p.pit_laps)),
                              "race_time_s": p.race_time, "gap_s": p.race_time - best}
                             for p in self.plans[:PLANS_LISTED]])

    def to_dict(self) -> dict:
        best = self.best
        return {"race_laps": self.race_laps, "pit_loss_s": self.pit_loss, "compounds": list(self.curves),
                "grid_m": self.grid_m, "wear_scale": self.wear_scale,
                "best": {"plan": best.describe(), "stints": [list(s) for s in best.stints],
                         "pit_laps": list(best.pit_laps), "race_time_s": best.race_time},
                "best_by_stops": {k: (None if p is None else {"plan": p.describe(), "race_time_s": p.race_time,
                                                              "gap_s": p.race_time - best.race_time})
                                  for k, p in self.best_by_stops().items()},
                "sensitivity": self.sensitivity.to_dict("records")}


def run_strategy(pf: ParamsFile, race_laps: int, compounds: Sequence[str], pit_loss: float, *,
                 options: RaceOptions, max_stops: int = 2, two_compounds: bool = False,
                 lengths: Sequence[int] | None = None,
                 progress: Optional[Callable[[str], None]] = None) -> StrategyResult:
    """Solve the stints, enumerate the plans and tabulate the sensitivity to the pit loss."""
    curves = stint_curves(pf, race_laps, compounds, options=options, lengths=lengths, progress=progress)
    every = plans(curves, race_laps, pit_loss, max_stops=max_stops, two_compounds=two_compounds)
    losses = sorted({max(0.0, pit_loss * f) for f in PIT_LOSS_FACTORS})
    sens = pit_loss_sensitivity(curves, race_laps, losses, max_stops=max_stops, two_compounds=two_compounds)
    return StrategyResult(race_laps, float(pit_loss), max_stops, float(options.ds), float(options.wear_scale),
                          curves, every, sens)


def write_strategy(result: StrategyResult, folder: str | Path) -> list[Path]:
    """Write :data:`STRATEGY_FILES` into ``folder`` (each atomically)."""
    from ..report.plots import save

    out = output_folder(folder, "-o")
    atomic_write_text(out / "stints.csv", csv_text(result.stint_table()))
    atomic_write_text(out / "plans.csv", csv_text(result.plan_table()))
    atomic_write_text(out / "sensitivity.csv", csv_text(result.sensitivity))
    atomic_write_text(out / "strategy.yaml", yaml.safe_dump(result.to_dict(), sort_keys=False, width=120))
    save(strategy_figure(result.curves, result.race_laps, result.pit_loss, result.sensitivity), out / "strategy.png")
    return [out / name for name in STRATEGY_FILES]


__all__ = ["StrategyResult", "run_strategy", "write_strategy", "STRATEGY_FILES"]
