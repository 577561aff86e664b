"""Pit-stop strategy: plan enumeration on known curves, and agreement with the brute force."""

from __future__ import annotations

import numpy as np
import pytest

from tyrefit.race import RaceError, RaceOptions
from tyrefit.race import strategy as S
from tyrefit.race.stint_plan import StintCurve
from tyrefit.report.race import strategy_figure

from .conftest import FAST


def _curve(name, base, deg):
    L = np.arange(1, 21)
    # first lap slow (cold tyres), then degradation growing quadratically with the stint length
    times = np.array([1.0 + base * n + deg * n * n for n in L])
    return StintCurve(name, dict(zip(L.tolist(), times)), {int(n): np.diff(times) for n in L})


def test_plans_pick_the_fastest_split():
    curves = {"soft": _curve("soft", 80.0, 0.05), "hard": _curve("hard", 80.5, 0.01)}
    best = S.best_plan(curves, 20, pit_loss=10.0)
    allp = S.plans(curves, 20, 10.0)
    # brute enumeration by hand
    manual = min(
        [curves[c].time(20) for c in curves]
        + [curves[a].time(p) + curves[b].time(20 - p) + 10.0 for a in curves for b in curves for p in range(1, 20)]
        + [curves[a].time(p) + curves[b].time(q - p) + curves[c].time(20 - q) + 20.0
           for a in curves for b in curves for c in curves for p in range(1, 19) for q in range(p + 1, 20)])
    assert best.race_time == pytest.approx(manual)
    assert allp[0] == best and all(a.race_time <= b.race_time for a, b in zip(allp, allp[1:]))
    assert sum(n for _, n in best.stints) == 20 and best.pit_laps == tuple(np.cumsum([n for _, n in best.stints])[:-1])


def test_pit_loss_moves_the_choice():
    curves = {"soft": _curve("soft", 80.0, 0.08)}
    sens = S.pit_loss_sensitivity(curves, 20, [0.0, 5.0, 20.0, 100.0])
    stops = sens["stops"].tolist()
    assert stops[0] == 2 and stops[-1] == 0 and stops == sorted(stops, reverse=True)
    assert S.best_plan(curves, 20, 5.0, stops=1).pit_laps == (10,)


def test_two_compound_rule_and_errors():
    curves = {"soft": _curve("soft", 80.0, 0.05), "hard": _curve("hard", 80.5, 0.01)}
    p = S.best_plan(curves, 20, 10.0, two_compounds=True)
    assert len({c for c, _ in p.stints}) == 2
    with pytest.raises(RaceError, match="pit loss"):
        S.plans(curves, 20, -1.0)


def test_strategy_agrees_with_brute_force(pf):
    """A 4-lap race, one stop: stint curves and whole-race re-solves pick the same pit lap."""
    R, loss = 4, 2.0
    opts = RaceOptions(laps=1, ds=50.0, wear=True, wear_scale=4.0, ipopt=FAST)
    curves = S.stint_curves(pf, R, ["supersoft"], options=opts, lengths=range(1, R))
    plan = S.best_plan(curves, R, loss, stops=1)
    brute = S.brute_force_pit_lap(pf, R, loss, compound="supersoft", options=opts)
    assert int(brute.loc[brute["race_time_s"].idxmin(), "pit_lap"]) == plan.pit_laps[0]
    one = S.one_stop_table(curves, R, loss, "supersoft")
    # the two estimates of each one-stop race agree closely (the stints are nearly independent)
    assert np.max(np.abs(one["race_time_s"].to_numpy() - brute["race_time_s"].to_numpy())) < 0.5
    fig = strategy_figure(curves, S.one_stop_tables(curves, R, loss), loss,
                          S.pit_loss_sensitivity(curves, R, [0.0, loss], max_stops=1))
    stint_ax, one_stop_ax, loss_ax = fig.axes
    # the figure shows these races: each stint's mean lap, the one-stop race time by pit lap (that of
    # the whole-race re-solves, to the same 0.5 s), and the best one-stop race, which is faster by
    # exactly the pit loss when the stop costs nothing
    (stints,) = stint_ax.get_lines()
    np.testing.assert_allclose(stints.get_xdata() * stints.get_ydata(), curves["supersoft"].times)
    (by_pit_lap,) = one_stop_ax.get_lines()
    np.testing.assert_array_equal(by_pit_lap.get_xdata(), brute["pit_lap"])
    assert np.max(np.abs(by_pit_lap.get_ydata() - brute["race_time_s"].to_numpy())) < 0.5
    (best,) = [line for line in loss_ax.get_lines() if line.get_label() == "1 stop"]
    np.testing.assert_allclose(best.get_xdata(), [0.0, loss])
    best_at_loss = by_pit_lap.get_ydata().min()
    np.testing.assert_allclose(best.get_ydata(), [best_at_loss - loss, best_at_loss], rtol=1e-12)


def test_sparse_lengths_pick_the_dense_plan(pf):
    """A 7-lap race, both compounds, on a local Dask cluster of two worker processes: the adaptive
    lengths choose the same stops, pit laps and compounds as solving every length, from fewer stints."""
    from tyrefit.race.stint_search import SearchSettings
    from tyrefit.race.strategy_run import run_strategy

    R, loss = 7, 4.0
    opts = RaceOptions(laps=1, ds=50.0, wear=True, wear_scale=6.0, ipopt=FAST)
    kw = dict(options=opts, max_stops=2, workers=2, settings=SearchSettings(tolerance=0.05))
    sparse = run_strategy(pf, R, ["supersoft", "medium"], loss, **kw)
    dense = run_strategy(pf, R, ["supersoft", "medium"], loss, lengths=range(1, R + 1), **kw)
    assert dense.search["stints_solved"] == 2 * R and dense.search["mode"] == "fixed lengths"
    assert sparse.search["settled"] and sparse.search["mode"] == "adaptive"
    assert sparse.search["stints_solved"] < dense.search["stints_solved"]
    assert sorted(sparse.best.stints) == sorted(dense.best.stints)
    assert sparse.best.stops == dense.best.stops
    # the sparse plan's stints were solved, and their times agree with the dense solves (warm starts differ)
    for c, n in sparse.best.stints:
        assert n in sparse.search["solved"][c]
    assert sparse.best.race_time == pytest.approx(dense.best.race_time, abs=0.05)
    # the dense plan the sparse search passed over are no faster than its bound allows
    others = S.best_by_stops(dense.curves, R, loss, max_stops=2)
    assert min(p.race_time for p in others.values() if p) == pytest.approx(dense.best.race_time)
