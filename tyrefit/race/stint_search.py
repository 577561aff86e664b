"""Which stint lengths to solve: a sparse start, then only those that can still change the plan.

:class:`StintSearch` holds the decision and no solver.  It asks first for a sparse set of lengths
per compound (:func:`initial_lengths`); with every result it rebuilds each compound's
:class:`~tyrefit.race.stint_plan.StintCurve` and asks for

1. the unsolved stints of the fastest plan by the estimates (so the chosen plan is made of solved
   stints), then
2. the unsolved stints of the plan that could still beat it: the fastest by the convexity lower
   bounds among the plans with an unsolved stint.

It is done when the fastest plan is solved and no plan with an unsolved stint has a lower bound more
than ``tolerance`` below it: under convexity, no stint left unsolved can change the choice by more
than that.

:func:`search` drives it on a :class:`StintPool` (solves in flight, one per worker, each started from
the compound's periodic lap and the nearest solved stint).  :class:`DaskStintPool` is the pool on
``dask.distributed``: one task per stint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Optional, Protocol, Sequence

import numpy as np

from ..extras import require
from ..fitting import FittedModel
from ..vehicle import Track
from . import limits
from .errors import RaceError
from .grip import Compound
from .solve import RaceOptions, WarmStart, solve_race
from .stint_plan import Plan, StintCurve, best_split

__all__ = ["SearchSettings", "StintSolve", "StintSearch", "StintPool", "DaskStintPool", "initial_lengths",
           "search", "solve_stint"]


#: a stint longer than any solved for its compound is asked for at most this many times as long
GROWTH = 1.5


@dataclass(frozen=True)
class SearchSettings:
    """``initial``: lengths solved first (default :func:`initial_lengths`); ``tolerance`` [s]: plans this
    close are not told apart; ``max_solves``: at most this many stints in all (default: every length of
    every compound)."""

    initial: tuple[int, ...] | None = None
    tolerance: float = 0.1
    max_solves: int | None = None
    #: solve exactly the ``initial`` lengths and no others (``--lengths``)
    fixed: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise RaceError(f"the tolerance must be a number of seconds >= 0, got {self.tolerance!r}")


def initial_lengths(race_laps: int, max_stops: int) -> tuple[int, ...]:
    """1, 2 and 3 laps (the warm-up, where the stint time is not convex), and the quarter, half and
    whole of the shortest longest stint any plan needs, ``ceil(R / (max_stops + 1))``."""
    m = math.ceil(race_laps / (max_stops + 1))
    return tuple(sorted({v for v in (1, 2, 3, math.ceil(m / 4), math.ceil(m / 2), m) if 1 <= v <= race_laps}))


@dataclass(frozen=True)
class StintSolve:
    """One solved (or failed) stint: its driving time, lap times, the solver's record, and what the
    next stints of the compound can start from."""

    compound: str
    laps: int
    time: float | None
    lap_times: np.ndarray | None
    iterations: int
    seconds: float
    error: str | None = None
    warm: WarmStart | None = None


def solve_stint(pf: FittedModel, compound: Compound, laps: int, options: RaceOptions, track: Track | None,
                warm: WarmStart | None) -> StintSolve:
    """Solve one stint on new tyres (a Dask task): the optimal ``laps``-lap stint with wear."""
    t0 = time.perf_counter()
    try:
        sol = solve_race(pf, replace(options, laps=laps, wear=True, periodic=False, pit_laps=()),
                         compound=compound, track=track, warm=warm)
    except RaceError as exc:
        return StintSolve(compound.name, laps, None, None, 0, time.perf_counter() - t0, str(exc))
    return StintSolve(compound.name, laps, sol.total_time, np.asarray(sol.lap_times),
                      sum(s.iterations for s in sol.stages),
                      time.perf_counter() - t0, None, sol.warm_start(with_stint=True))


class StintSearch:
    """The adaptive choice of stint lengths (see the module docstring); no solver inside."""

    def __init__(self, compounds: Sequence[str], race_laps: int, pit_loss: float, *, max_stops: int,
                 two_compounds: bool = False, settings: SearchSettings = SearchSettings()) -> None:
        limits.race_laps(race_laps)
        if not (math.isfinite(pit_loss) and pit_loss >= 0):
            raise RaceError(f"the pit loss must be a number of seconds >= 0, got {pit_loss!r}")
        self.compounds = list(compounds)
        self.R, self.pit_loss, self.max_stops, self.two = race_laps, float(pit_loss), max_stops, two_compounds
        self.settings = settings
        init = settings.initial or initial_lengths(race_laps, max_stops)
        bad = [L for L in init if not (isinstance(L, (int, np.integer)) and 1 <= L <= race_laps)]
        if bad:
            raise RaceError(f"initial stint lengths must be whole laps within 1..{race_laps}, got {bad}")
        self._queue = [(c, int(L)) for L in sorted(set(init)) for c in self.compounds]
        self.solved: dict[str, dict[int, float]] = {c: {} for c in self.compounds}
        self.failed: dict[str, set[int]] = {c: set() for c in self.compounds}
        self.records: list[StintSolve] = []

    @property
    def pending(self) -> list[tuple[str, int]]:
        """Initial lengths not yet asked for."""
        return list(self._queue)

    # --- state -------------------------------------------------------------------------------------
    def record(self, result: StintSolve) -> None:
        self.records.append(result)
        if result.time is None:
            self.failed[result.compound].add(result.laps)
        else:
            self.solved[result.compound][result.laps] = float(result.time)

    def curves(self) -> dict[str, StintCurve]:
        return {c: StintCurve(c, dict(self.solved[c]), failed=frozenset(self.failed[c])) for c in self.compounds}

    def _known(self, c: str, L: int) -> bool:
        return L in self.solved[c] or L in self.failed[c]

    @property
    def budget_left(self) -> int:
        cap = self.settings.max_solves or self.R * len(self.compounds)
        return cap - len(self.records)

    def _arrays(self):
        est, lo, hi = {}, {}, {}
        for c, curve in self.curves().items():
            est[c], lo[c], hi[c] = curve.bounds(self.R)
        return est, lo, hi

    def best(self) -> Plan | None:
        """The fastest plan by the estimates."""
        est, _, _ = self._arrays()
        return best_split(est, self.R, self.pit_loss, max_stops=self.max_stops, two_compounds=self.two)

    def _threat(self, lo, excluded: set) -> Plan | None:
        """The fastest plan by the lower bounds among those with a stint neither solved nor in ``excluded``."""
        open_ = {c: np.array([L >= 1 and not self._known(c, L) and (c, L) not in excluded for L in range(self.R + 1)])
                 for c in self.compounds}
        if not any(o.any() for o in open_.values()):
            return None
        return best_split(lo, self.R, self.pit_loss, max_stops=self.max_stops, two_compounds=self.two, open_=open_)

    def _upper(self, hi, plan: Plan) -> float:
        return sum(hi[c][L] for c, L in plan.stints) + plan.stops * self.pit_loss

    def status(self) -> dict:
        """The best plan's time, the lowest bound of any plan with an unsolved stint, and whether the
        choice is settled (to the tolerance)."""
        est, lo, hi = self._arrays()
        best = best_split(est, self.R, self.pit_loss, max_stops=self.max_stops, two_compounds=self.two)
        if best is None:
            return {"best": None, "best_upper_s": math.inf, "threat_lower_s": None, "settled": False}
        upper = self._upper(hi, best)
        threat = self._threat(lo, set())
        t = None if threat is None else threat.race_time
        solved = all(L in self.solved[c] for c, L in best.stints)
        settled = solved and (t is None or t >= upper - self.settings.tolerance)
        return {"best": best, "best_upper_s": upper, "threat_lower_s": t, "settled": settled}

    # --- requests ------------------------------------------------------------------------------------
    def _step_out(self, c: str, L: int, busy: set) -> int:
        """``L``, or -- beyond the compound's longest stint solved or in flight -- at most half as long
        again: a long stint on worn tyres is the dearest solve, and a shorter one already raises the
        lower bound of every stint beyond it."""
        reach = max([*self.solved[c], *(k[1] for k in busy if k[0] == c), 1])
        return min(L, max(reach + 2, math.ceil(reach * GROWTH))) if L > reach else L

    def next_requests(self, in_flight: set, slots: int, *, waiting: frozenset = frozenset()) -> list[tuple[str, int]]:
        """Up to ``slots`` stints to solve next (none already solved, failed or in flight; none of the
        compounds in ``waiting``, whose first stint is still being solved)."""
        out: list[tuple[str, int]] = []
        busy = set(in_flight)
        cap = max(0, min(slots, self.budget_left - len(in_flight)))

        def take(items, step: bool = True) -> None:
            for c, L in items:
                L = self._step_out(c, L, busy) if step else L
                if len(out) < cap and c not in waiting and (c, L) not in busy and not self._known(c, L):
                    out.append((c, L))
                    busy.add((c, L))

        take(self._queue, step=not self.settings.fixed)
        self._queue = [q for q in self._queue if q not in busy and not self._known(*q)]
        if self.settings.fixed or len(out) >= cap or self._queue:
            return out
        est, lo, hi = self._arrays()
        best = best_split(est, self.R, self.pit_loss, max_stops=self.max_stops, two_compounds=self.two)
        if best is None:  # no plan possible yet: double the longest solved stint of each compound
            take((c, min(self.R, 2 * max(self.solved[c] or {1: 0}))) for c in self.compounds)
            return out
        take(best.stints)
        upper = self._upper(hi, best)
        while len(out) < cap:
            threat = self._threat(lo, busy)
            if threat is None or threat.race_time >= upper - self.settings.tolerance:
                break
            before = len(out)
            take(threat.stints)
            if len(out) == before:
                break
        return out


class StintPool(Protocol):
    """Where stints are solved: ``submit`` one, ``next_done`` blocks until one finishes and returns it."""

    workers: int

    def submit(self, compound: str, laps: int, warm: WarmStart | None) -> None: ...

    def next_done(self) -> StintSolve: ...

    def cancel_all(self) -> None: ...


class DaskStintPool:
    """Stints as tasks on a ``dask.distributed`` client (one per stint; results arrive as they finish)."""

    def __init__(self, client, pf: FittedModel, compounds: Mapping[str, Compound], options: RaceOptions,
                 track: Track | None) -> None:
        as_completed = require("batch", "distributed").as_completed

        self.client = client
        self.workers = max(1, sum(client.nthreads().values()))
        self._pf = client.scatter(pf, broadcast=True)
        self._compounds, self._options, self._track = dict(compounds), options, track
        self._done = as_completed()
        self._futures: dict = {}   # future -> (compound, laps)

    def submit(self, compound: str, laps: int, warm: WarmStart | None) -> None:
        fut = self.client.submit(solve_stint, self._pf, self._compounds[compound], laps, self._options, self._track,
                                 warm, pure=False, key=f"tyrefit-stint-{compound}-{laps}-{time.monotonic_ns()}")
        self._futures[fut] = (compound, laps)
        self._done.add(fut)

    def next_done(self) -> StintSolve:
        fut = next(self._done)
        name, laps = self._futures.pop(fut)
        if fut.status != "finished":
            exc = fut.exception()
            why = (f"the workers solving it died ({exc})" if type(exc).__name__ == "KilledWorker"
                   else f"internal error (a bug in tyrefit): {type(exc).__name__}: {exc}")
            return StintSolve(name, laps, None, None, 0, 0.0, why)
        res = fut.result()
        fut.release()
        return res

    def cancel_all(self) -> None:
        for fut in list(self._futures):
            fut.cancel()
        self._futures.clear()
        self._done.clear()


@dataclass(frozen=True)
class SearchResult:
    """What :func:`search` found: every stint solved (in the order they finished) and the final status."""

    records: list[StintSolve]
    status: dict
    seconds: float
    workers: int
    extra: dict = field(default_factory=dict)


def search(pool: StintPool, searcher: StintSearch,
           progress: Optional[Callable[[dict], None]] = None) -> SearchResult:
    """Solve stints on ``pool`` as ``searcher`` asks, keeping every worker busy, until the plan is settled
    (or the budget is spent, or nothing more can be asked)."""
    t0 = time.perf_counter()
    in_flight: set[tuple[str, int]] = set()
    laps_warm: dict[str, WarmStart] = {}
    stints: dict[tuple[str, int], WarmStart] = {}

    def warm_for(c: str, L: int) -> WarmStart | None:
        lap = laps_warm.get(c)
        if lap is None:
            return None
        near = [k for k in stints if k[0] == c]
        if not near:
            return lap
        nearest = min(near, key=lambda k: (abs(k[1] - L), k[1]))
        return stints[nearest]

    def fill() -> None:
        slots = pool.workers - len(in_flight)
        if slots <= 0:
            return
        waiting = frozenset(c for c in searcher.compounds if c not in laps_warm and any(k[0] == c for k in in_flight))
        for c, L in searcher.next_requests(in_flight, slots, waiting=waiting):
            pool.submit(c, L, warm_for(c, L))
            in_flight.add((c, L))

    # one stint per compound first: it solves the periodic lap the compound's other stints start from
    first = sorted(searcher.pending, key=lambda q: q[1])
    for c in searcher.compounds:
        L = next(q[1] for q in first if q[0] == c)
        pool.submit(c, L, None)
        in_flight.add((c, L))
    fill()
    status = searcher.status()
    while in_flight:
        res = pool.next_done()
        in_flight.discard((res.compound, res.laps))
        searcher.record(res)
        if res.warm is not None:
            laps_warm.setdefault(res.compound, WarmStart(res.warm.lap, res.warm.nx))
            stints[(res.compound, res.laps)] = res.warm
        status = searcher.status()
        if progress:
            progress({"solved": len(searcher.records), "running": len(in_flight), "status": status,
                      "last": res})
        if status["settled"] and not searcher.pending and not searcher.settings.fixed:
            pool.cancel_all()
            in_flight.clear()
            break
        fill()
    return SearchResult(list(searcher.records), status, time.perf_counter() - t0, pool.workers)
