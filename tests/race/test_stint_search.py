"""Adaptive stint lengths: bounds that hold, the same plan as every length solved, far fewer solves.

The stint-time curves here are written in the test (warm-up, degradation growing with tyre age,
a wear cliff), so the search cannot know them; "dense" is every length solved.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tyrefit.race import RaceError
from tyrefit.race import strategy as S
from tyrefit.race.stint_plan import StintCurve, best_split
from tyrefit.race.stint_search import SearchSettings, StintSearch, StintSolve, initial_lengths, search


def _stint_time(L: int, base: float, deg: float, cliff: int, warm_up: float = 2.5) -> float:
    """Driving time of an L-lap stint: a cold first lap, wear costing deg per lap of age, and past
    ``cliff`` laps a steep loss of grip."""
    age = np.arange(L)
    laps = base + deg * age + 0.25 * np.maximum(age - cliff, 0) ** 2
    laps[0] += warm_up
    if L > 1:
        laps[1] += 0.3 * warm_up
    return float(laps.sum())


CURVES = {"soft": dict(base=80.0, deg=0.09, cliff=14), "hard": dict(base=80.8, deg=0.03, cliff=30)}


class FunctionPool:
    """A pool that 'solves' a stint by evaluating a known function, finishing in submission order."""

    def __init__(self, workers: int, curves=CURVES, fail=()):
        self.workers, self.curves, self.fail = workers, curves, set(fail)
        self.queue: list[tuple[str, int]] = []
        self.submitted: list[tuple[str, int]] = []

    def submit(self, compound, laps, warm):
        self.queue.append((compound, laps))
        self.submitted.append((compound, laps))

    def next_done(self):
        c, L = self.queue.pop(0)
        if (c, L) in self.fail:
            return StintSolve(c, L, None, None, 0, 0.0, "IPOPT did not solve it")
        return StintSolve(c, L, _stint_time(L, **self.curves[c]), None, 10, 0.0)

    def cancel_all(self):
        self.queue.clear()


def _dense(R, curves=CURVES):
    return {c: np.array([math.inf] + [_stint_time(L, **kw) for L in range(1, R + 1)]) for c, kw in curves.items()}


def test_convexity_bounds_bracket_the_true_curve():
    R = 66
    true = _dense(R)["soft"]
    solved = {L: true[L] for L in (1, 2, 3, 6, 11, 22, 30)}
    est, lo, hi = StintCurve("soft", solved).bounds(R)
    inside = np.arange(R + 1) <= 30
    inside[0] = False
    assert np.all(lo[inside] <= true[inside] + 1e-9) and np.all(true[inside] <= hi[inside] + 1e-9)
    beyond = np.arange(R + 1) > 30
    assert np.all(lo[beyond] <= true[beyond]) and np.all(np.isinf(hi[beyond]))
    for L, t in solved.items():
        assert est[L] == lo[L] == hi[L] == t


@pytest.mark.parametrize("R, max_stops, loss, two", [(66, 2, 20.0, False), (66, 5, 20.0, True), (66, 6, 8.0, True),
                                                      (30, 2, 25.0, False), (12, 2, 3.0, True), (66, 3, 60.0, True)])
def test_sparse_plan_is_the_dense_plan(R, max_stops, loss, two):
    dense = _dense(R)
    want = best_split(dense, R, loss, max_stops=max_stops, two_compounds=two)
    searcher = StintSearch(list(CURVES), R, loss, max_stops=max_stops, two_compounds=two,
                           settings=SearchSettings(tolerance=1e-6))
    pool = FunctionPool(workers=2)
    res = search(pool, searcher)
    got = res.status["best"]
    assert res.status["settled"]
    assert got.race_time == pytest.approx(want.race_time, abs=1e-9)
    assert sorted(got.stints) == sorted(want.stints)
    # the plan is made of solved stints, and far fewer stints were solved than the dense 2 x R
    assert all(L in searcher.solved[c] for c, L in got.stints)
    assert len(pool.submitted) < 0.6 * 2 * R if R >= 30 else len(pool.submitted) <= 2 * R
    assert len(set(pool.submitted)) == len(pool.submitted)  # nothing solved twice


def test_a_failed_stint_is_not_used_and_the_search_goes_on():
    R, loss = 40, 20.0
    dense = _dense(R)
    first = StintSearch(list(CURVES), R, loss, max_stops=2, settings=SearchSettings(tolerance=1e-6))
    search(FunctionPool(2), first)
    used = first.status()["best"].stints[0]
    searcher = StintSearch(list(CURVES), R, loss, max_stops=2, settings=SearchSettings(tolerance=1e-6))
    res = search(FunctionPool(2, fail={used}), searcher)
    dense[used[0]][used[1]] = math.inf
    want = best_split(dense, R, loss, max_stops=2)
    assert used in {(c, L) for c in searcher.failed for L in searcher.failed[c]}
    assert used not in res.status["best"].stints
    assert res.status["best"].race_time == pytest.approx(want.race_time, abs=1e-9)


def test_budget_stops_the_search_unsettled():
    searcher = StintSearch(list(CURVES), 66, 20.0, max_stops=2, settings=SearchSettings(tolerance=0.0, max_solves=8))
    pool = FunctionPool(2)
    res = search(pool, searcher)
    assert len(pool.submitted) == 8
    assert not res.status["settled"]


def test_initial_lengths_and_errors():
    assert initial_lengths(66, 2) == (1, 2, 3, 6, 11, 22)
    assert initial_lengths(66, 5) == (1, 2, 3, 6, 11)
    assert initial_lengths(3, 2) == (1, 2, 3)
    with pytest.raises(RaceError, match="initial stint lengths must be whole laps within 1..10"):
        StintSearch(["soft"], 10, 5.0, max_stops=1, settings=SearchSettings(initial=(0, 4)))
    with pytest.raises(RaceError, match="tolerance"):
        SearchSettings(tolerance=-1.0)


def test_dynamic_programme_matches_enumeration():
    rng = np.random.default_rng(3)
    R = 18
    for _ in range(20):
        curves = {c: dict(base=80 + rng.uniform(0, 1), deg=rng.uniform(0.01, 0.2), cliff=int(rng.integers(4, 18)))
                  for c in ("soft", "medium", "hard")}
        tabs = _dense(R, curves)
        sc = {c: StintCurve(c, {L: float(t[L]) for L in range(1, R + 1)}) for c, t in tabs.items()}
        loss, two = float(rng.uniform(0, 40)), bool(rng.integers(2))
        every = S.plans(sc, R, loss, max_stops=2, two_compounds=two)
        for k in range(3):
            want = min((p.race_time for p in every if p.stops == k), default=None)
            got = best_split(tabs, R, loss, max_stops=2, two_compounds=two, stops=k)
            assert (want is None and got is None) or got.race_time == pytest.approx(want, abs=1e-9)
