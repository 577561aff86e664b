"""A whole strategy study as one result: the stint curves, every plan, the pit-loss sensitivity.

>>> res = run_strategy(pf, 20, ("supersoft", "medium"), pit_loss=20.0, options=RaceOptions(ds=10.0))  # local cluster
>>> res.best.describe(), res.to_dict()["best_by_stops"]
>>> write_strategy(res, "strategy/")        # stints.csv, plans.csv, sensitivity.csv, strategy.yaml, strategy.png
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional, Sequence

import pandas as pd
import yaml

from ..outputs import atomic_write_text, output_folder
from ..fitting import FittedModel
from ..vehicle import Track
from . import limits
from .car_choice import race_car
from .errors import RaceError
from .grip import Compound, load_compound
from .results import csv_text
from .solve import RaceOptions
from .stint_search import DaskStintPool, SearchResult, SearchSettings, StintSearch, search
from .stint_plan import Plan, StintCurve
from .strategy import best_by_stops, nearby_plans, one_stop_tables, pit_loss_sensitivity

if TYPE_CHECKING:  # pragma: no cover
    from ..batch.cluster import TlsFiles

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
    #: how the stint lengths were chosen and solved (:func:`run_strategy`)
    search: dict = field(default_factory=dict)
    two_compounds: bool = False
    #: the car raced (:func:`~tyrefit.race.car_choice.race_car`: source, sha256, combined_slip)
    car: dict = field(default_factory=dict)

    @property
    def best(self) -> Plan:
        return self.plans[0]

    def best_by_stops(self) -> dict[int, Plan | None]:
        return best_by_stops(self.curves, self.race_laps, self.pit_loss, max_stops=self.max_stops,
                             two_compounds=self.two_compounds)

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
                "sensitivity": self.sensitivity.to_dict("records"),
                "stint_search": {k: v for k, v in self.search.items() if k != "stints"}, "car": dict(self.car)}


def run_strategy(pf: FittedModel, race_laps: int, compounds: Sequence[str | Compound], pit_loss: float, *,
                 options: RaceOptions, max_stops: int | None = None, two_compounds: bool = False,
                 lengths: Sequence[int] | None = None, settings: SearchSettings = SearchSettings(),
                 scheduler: str | None = None, workers: int | None = None, processes: bool = True,
                 track: Track | None = None, progress: Optional[Callable[[dict], None]] = None,
                 tls: TlsFiles | None = None) -> StrategyResult:
    """Solve the stints as Dask tasks, then find the best plan and its sensitivity to the pit loss.

    By default the stint lengths are chosen adaptively (:mod:`.stint_search`); ``lengths`` solves
    exactly those (the others interpolated).  ``scheduler``/``workers``/``processes``: the Dask cluster,
    as for ``tyrefit batch`` (:func:`tyrefit.batch.cluster.open_client`; ``tls``: the certificates of a
    ``tls://`` scheduler), but a local cluster has one
    worker per ``options.ipopt.threads`` cores by default (a solve keeps that many busy).  ``progress`` is called with
    ``{"solved", "running", "status", "last"}`` as each stint finishes."""
    from ..batch.cluster import check_tls, open_client, require_batch

    require_batch()
    check_tls(scheduler, tls)
    max_stops = limits.max_stops(max_stops, limits.race_laps(race_laps))
    car, car_info = race_car(pf, options.car, source="options.car")
    options = replace(options, car=car)
    comps = {c.name: c for c in (load_compound(x) if isinstance(x, str) else x for x in compounds)}
    if lengths is not None:
        settings = replace(settings, initial=tuple(limits.stint_lengths(race_laps, lengths)), fixed=True)
    searcher = StintSearch(list(comps), race_laps, pit_loss, max_stops=max_stops, two_compounds=two_compounds,
                           settings=settings)
    if scheduler is None and workers is None:  # each solve already runs its Hessian blocks on this many threads
        workers = max(1, (os.cpu_count() or 1) // max(1, options.ipopt.threads))
    client, cluster = open_client(scheduler, workers, processes, tls)
    try:
        pool = DaskStintPool(client, pf, comps, options, track)
        found = search(pool, searcher, progress)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    curves = {}
    for name in comps:
        recs = sorted((r for r in found.records if r.compound == name and r.time is not None), key=lambda r: r.laps)
        if not recs:
            why = next((r.error for r in found.records if r.compound == name), "no stint was solved")
            raise RaceError(f"no stint on {name} could be solved: {why}")
        curves[name] = StintCurve(name, {r.laps: float(r.time) for r in recs}, {r.laps: r.lap_times for r in recs})
    by = best_by_stops(curves, race_laps, pit_loss, max_stops=max_stops, two_compounds=two_compounds)
    found_plans = [p for p in by.values() if p is not None]
    if not found_plans:
        raise RaceError("no plan is possible with the stints solved (allow more stops, or a longer --lengths)")
    best = min(found_plans, key=lambda p: p.race_time)
    every = sorted({p.stints: p for p in [*found_plans, *nearby_plans(curves, race_laps, best)]}.values(),
                   key=lambda p: p.race_time)
    losses = sorted({max(0.0, pit_loss * f) for f in PIT_LOSS_FACTORS})
    sens = pit_loss_sensitivity(curves, race_laps, losses, max_stops=max_stops, two_compounds=two_compounds)
    return StrategyResult(race_laps, float(pit_loss), max_stops, float(options.ds), float(options.wear_scale),
                          curves, every, sens, _search_record(found, searcher, settings), two_compounds, car_info)


def _search_record(found: SearchResult, searcher: StintSearch, settings: SearchSettings) -> dict:
    st = found.status
    return {"mode": "fixed lengths" if settings.fixed else "adaptive",
            "settled": bool(st["settled"]), "tolerance_s": settings.tolerance,
            "best_upper_s": None if st["best"] is None else float(st["best_upper_s"]),
            "lowest_bound_unsolved_s": None if st["threat_lower_s"] is None else float(st["threat_lower_s"]),
            "stints_solved": sum(1 for r in found.records if r.time is not None),
            "laps_solved": int(sum(r.laps for r in found.records if r.time is not None)),
            "failed": [{"compound": r.compound, "laps": r.laps, "error": r.error} for r in found.records
                       if r.time is None],
            "solved": {c: sorted(int(L) for L in searcher.solved[c]) for c in searcher.compounds},
            "seconds": found.seconds, "workers": found.workers,
            "stint_seconds": float(sum(r.seconds for r in found.records)),
            "stints": [{"compound": r.compound, "laps": r.laps, "seconds": r.seconds, "iterations": r.iterations}
                       for r in found.records]}


def write_strategy(result: StrategyResult, folder: str | Path) -> list[Path]:
    """Write :data:`STRATEGY_FILES` into ``folder`` (each atomically)."""
    from ..report.plots import save
    from ..report.race import strategy_figure

    out = output_folder(folder, "-o")
    atomic_write_text(out / "stints.csv", csv_text(result.stint_table()))
    atomic_write_text(out / "plans.csv", csv_text(result.plan_table()))
    atomic_write_text(out / "sensitivity.csv", csv_text(result.sensitivity))
    atomic_write_text(out / "strategy.yaml", yaml.safe_dump(result.to_dict(), sort_keys=False, width=120))
    tables = one_stop_tables(result.curves, result.race_laps, result.pit_loss)
    save(strategy_figure(result.curves, tables, result.pit_loss, result.sensitivity), out / "strategy.png")
    return [out / name for name in STRATEGY_FILES]


__all__ = ["StrategyResult", "run_strategy", "write_strategy", "STRATEGY_FILES"]
