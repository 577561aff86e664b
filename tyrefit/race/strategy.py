"""Pit-stop strategy: stint-time curves per compound, and the stints that minimise the race time.

1. For each compound, the optimal stint of ``L`` laps on new tyres (from the
   given initial tyre state, with wear) is solved for every ``L`` in
   ``lengths``; its driving time is ``T_c(L)``.  Lengths not solved are
   interpolated by the shape-preserving cubic through the solved ones.  Which
   lengths to solve, by default, :mod:`.stint_search` decides (a sparse start,
   then only the lengths that can still change the plan), with the stints
   solved as Dask tasks (:func:`~tyrefit.race.strategy_run.run_strategy`).
2. A race of ``R`` laps is split into stints ``L_1 + ... + L_m = R`` with
   compounds ``c_i``; its time is ``sum T_ci(L_i) + (m - 1) * pit_loss``.
   The best split for each number of stops is found by dynamic programming
   (:func:`~tyrefit.race.stint_plan.best_split`); :func:`plans` enumerates
   every split, for short races.  Optionally at least two different compounds
   must be used (the F1 rule).
3. The choice is recomputed for a range of pit losses (sensitivity).

The stints are solved independently (each ends the race or the stint at the
line, with a flying start): the cost of the car's speed through the pit lane
is in ``pit_loss``.  :func:`brute_force_pit_lap` checks the choice by
re-solving the whole race as one problem for every pit lap of a one-stop race.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Callable, Optional, Sequence

import pandas as pd

from ..fitting import FittedModel
from ..vehicle import Track
from .errors import RaceError
from .grip import Compound, load_compound
from .limits import stint_lengths
from .solve import RaceOptions, WarmStart, solve_race
from .stint_plan import Plan, StintCurve, best_split

__all__ = ["stint_curves", "plans", "best_plan", "best_by_stops", "nearby_plans",
           "pit_loss_sensitivity", "brute_force_pit_lap", "one_stop_tables"]


def stint_curves(pf: FittedModel, race_laps: int, compounds: Sequence[str | Compound] = ("supersoft", "medium"),
                 *, options: RaceOptions = RaceOptions(), lengths: Sequence[int] | None = None,
                 track: Track | None = None, progress: Optional[Callable[[str], None]] = None) -> dict[str, StintCurve]:
    """Solve the optimal stint for each length and compound (wear on; the other options from ``options``)."""
    Ls = stint_lengths(race_laps, lengths if lengths is not None else range(1, race_laps + 1))
    out: dict[str, StintCurve] = {}
    for comp in compounds:
        c = load_compound(comp) if isinstance(comp, str) else comp
        times, laps_t = {}, {}
        warm: WarmStart | None = None
        for L in Ls:
            if progress:
                progress(f"{c.name}: stint of {L} lap(s)")
            sol = solve_race(pf, replace(options, laps=L, wear=True, periodic=False, pit_laps=()), compound=c,
                             track=track, warm=warm)
            warm = warm or sol.warm_start()
            times[L] = float(sol.total_time)
            laps_t[L] = sol.lap_times
        out[c.name] = StintCurve(c.name, times, laps_t)
    return out


def _compositions(total: int, parts: int):
    """All ordered splits of ``total`` laps into ``parts`` stints of >= 1 lap."""
    for cuts in itertools.combinations(range(1, total), parts - 1):
        bounds = (0, *cuts, total)
        yield tuple(b - a for a, b in zip(bounds[:-1], bounds[1:]))


def plans(curves: dict[str, StintCurve], race_laps: int, pit_loss: float, *, max_stops: int = 2,
          two_compounds: bool = False) -> list[Plan]:
    """Every plan with up to ``max_stops`` stops, fastest first (enumerated: for short races and few
    stops; :func:`best_plan` and :func:`best_by_stops` search any number)."""
    if pit_loss < 0 or not math.isfinite(pit_loss):
        raise RaceError(f"the pit loss must be a number of seconds >= 0, got {pit_loss!r}")
    names = list(curves)
    out = []
    for stops in range(0, max_stops + 1):
        for split in _compositions(race_laps, stops + 1):
            for comps in itertools.product(names, repeat=stops + 1):
                if two_compounds and len(set(comps)) < 2:
                    continue
                t = sum(curves[c].time(n) for c, n in zip(comps, split)) + stops * pit_loss
                if math.isfinite(t):
                    out.append(Plan(tuple(zip(comps, split)), t, pit_loss))
    if not out:
        raise RaceError("no plan is possible with these stint lengths (solve longer stints or allow more stops)")
    return sorted(out, key=lambda p: p.race_time)


def best_plan(curves, race_laps, pit_loss, *, max_stops: int = 2, two_compounds: bool = False,
              stops: int | None = None) -> Plan:
    """The fastest plan (with exactly ``stops`` stops if given), by dynamic programming over the stints."""
    if pit_loss < 0 or not math.isfinite(pit_loss):
        raise RaceError(f"the pit loss must be a number of seconds >= 0, got {pit_loss!r}")
    times = {name: c.array(race_laps) for name, c in curves.items()}
    plan = best_split(times, race_laps, pit_loss, max_stops=max_stops if stops is None else stops,
                      two_compounds=two_compounds, stops=stops)
    if plan is None:
        raise RaceError(f"no plan with {stops} stop(s)" if stops is not None else
                        "no plan is possible with these stint lengths (solve longer stints or allow more stops)")
    return plan


def best_by_stops(curves, race_laps: int, pit_loss: float, *, max_stops: int = 2,
                  two_compounds: bool = False) -> dict[int, Plan | None]:
    """The fastest plan with exactly ``k`` stops, for ``k = 0..max_stops`` (None: not possible)."""
    times = {name: c.array(race_laps) for name, c in curves.items()}
    return {k: best_split(times, race_laps, pit_loss, max_stops=k, two_compounds=two_compounds, stops=k)
            for k in range(max_stops + 1)}


def nearby_plans(curves, race_laps: int, plan: Plan, *, reach: int = 3) -> list[Plan]:
    """``plan`` with one pit stop moved by up to ``reach`` laps either way (the laps a stint gains, the
    next one loses), each timed on the curves: how much the choice of pit lap matters."""
    out = []
    stints = list(plan.stints)
    for i in range(len(stints) - 1):
        for d in range(-reach, reach + 1):
            if d == 0:
                continue
            (a, la), (b, lb) = stints[i], stints[i + 1]
            if la + d < 1 or lb - d < 1:
                continue
            new = stints[:i] + [(a, la + d), (b, lb - d)] + stints[i + 2:]
            t = sum(curves[c].time(n) for c, n in new) + plan.stops * plan.pit_loss
            if math.isfinite(t):
                out.append(Plan(tuple(new), t, plan.pit_loss))
    return out


def pit_loss_sensitivity(curves, race_laps, losses: Sequence[float], *, max_stops: int = 2,
                         two_compounds: bool = False) -> pd.DataFrame:
    """Best plan (and best plan with each number of stops) for each pit loss."""
    rows = []
    for loss in losses:
        by = best_by_stops(curves, race_laps, float(loss), max_stops=max_stops, two_compounds=two_compounds)
        found = [p for p in by.values() if p is not None]
        if not found:
            raise RaceError("no plan is possible with these stint lengths (solve longer stints or allow more stops)")
        best = min(found, key=lambda p: p.race_time)
        row = {"pit_loss_s": float(loss), "best": best.describe(), "stops": best.stops,
               "pit_laps": " ".join(map(str, best.pit_laps)), "race_time_s": best.race_time}
        for k in range(max_stops + 1):
            row[f"best_{k}_stop_s"] = by[k].race_time if by[k] is not None else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def one_stop_table(curves, race_laps: int, pit_loss: float, compound: str) -> pd.DataFrame:
    """Race time of a one-stop race on one compound for every pit lap."""
    c = curves[compound]
    rows = [{"pit_lap": p, "race_time_s": c.time(p) + c.time(race_laps - p) + pit_loss}
            for p in range(1, race_laps)]
    return pd.DataFrame(rows)


def brute_force_pit_lap(pf: FittedModel, race_laps: int, pit_loss: float, *, compound: str | Compound = "supersoft",
                        options: RaceOptions = RaceOptions(), track: Track | None = None,
                        progress: Optional[Callable[[str], None]] = None) -> pd.DataFrame:
    """Solve the whole one-stop race as one problem for every pit lap; race time per pit lap."""
    c = load_compound(compound) if isinstance(compound, str) else compound
    rows, warm = [], None
    for p in range(1, race_laps):
        if progress:
            progress(f"whole race, pit after lap {p}")
        sol = solve_race(pf, replace(options, laps=race_laps, wear=True, periodic=False, pit_laps=(p,),
                                     pit_loss=float(pit_loss)), compound=c, track=track, warm=warm)
        warm = warm or sol.warm_start()
        rows.append({"pit_lap": p, "race_time_s": sol.race_time, "driving_time_s": sol.total_time})
    return pd.DataFrame(rows)


def one_stop_tables(curves: dict[str, StintCurve], race_laps: int, pit_loss: float) -> dict[str, pd.DataFrame]:
    """Per compound, :func:`one_stop_table` (none for a one-lap race, which has no stop)."""
    return {name: one_stop_table(curves, race_laps, pit_loss, name) for name in curves} if race_laps > 1 else {}
