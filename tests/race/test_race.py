"""The race optimiser end to end on coarse grids (the 5 m / 15-lap figures are in benchmarks/bench_race.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from tyrefit.race import RaceError, RaceOptions, resimulate, solve_race, write_results

from .conftest import FAST

GRID = 25.0  # m: coarse, for speed


@pytest.fixture(scope="module")
def no_wear_race(pf):
    return solve_race(pf, RaceOptions(laps=4, ds=GRID, wear=False, ipopt=FAST))


def test_uses_the_fitted_model(pf, no_wear_race):
    m = no_wear_race.model
    assert m.built.term_names == pf.model().term_names
    for c in ("FL", "RR"):
        assert list(m.params[c]) == [pf.parameters(c)[n].value for n in m.built.param_names]


def test_cold_first_lap_is_slowest(no_wear_race):
    sol = no_wear_race
    lt = sol.lap_times
    assert lt[0] > lt[1:].max() + 0.05, lt
    # each lap takes the time the car needs at its speeds: the trapezoidal integral of ds / v (the
    # collocation's own rule), computed here from the speeds and not from the time state
    s, v = sol.grid.s, sol.speed
    by_hand = [np.sum(np.diff(s[sl]) * 0.5 * (1.0 / v[sl][1:] + 1.0 / v[sl][:-1]))
               for sl in (sol.lap_slice(k) for k in range(1, sol.grid.laps + 1))]
    np.testing.assert_allclose(lt, by_hand, rtol=1e-7)
    assert all(st.success for st in sol.stages)
    # tread starts at 60 degC and warms up
    assert sol.state("tread_FL")[0] == pytest.approx(60.0)
    assert sol.state("carcass_RL")[-1] > 65.0
    # the solution respects the friction circles and the power limit at the nodes
    assert sol.wheels["share"].max() < 1.0 + 1e-6
    assert np.max(sol.force * sol.speed) <= sol.model.car.power * (1 + 1e-6)


def test_results_files(no_wear_race, tmp_path):
    chk = resimulate(no_wear_race, 5)
    files = write_results(no_wear_race, tmp_path, chk)
    names = {p.name for p in files}
    assert {"laps.csv", "race.yaml", "traces.csv", "temperatures.png", "lap_times.png", "speed.png",
            "wear.png"} <= names
    doc = yaml.safe_load((tmp_path / "race.yaml").read_text())
    assert doc["race"]["laps"] == 4
    assert len(doc["laps"]) == 4 and "tread_peak_C_FL" in doc["laps"][0]
    # the files hold the solution's laps (race.yaml rounds to 4 decimals, laps.csv to 6 digits), and
    # the race time is their sum
    lt = no_wear_race.lap_times
    assert [lap["time_s"] for lap in doc["laps"]] == pytest.approx(lt, abs=5.1e-5)
    assert doc["result"]["total_time_s"] == pytest.approx(lt.sum(), abs=1e-6)
    assert doc["result"]["fastest_lap"] == int(np.argmin(lt)) + 1
    csv = pd.read_csv(tmp_path / "laps.csv")
    np.testing.assert_allclose(csv["time_s"], lt, rtol=1e-5)
    np.testing.assert_allclose(csv["delta_s"], lt - lt.min(), atol=1e-4)
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_fine_grid_check_at_5m(pf):
    """Re-simulating on a 5x finer grid: lap time within 0.05 s, friction circles within 3 %."""
    sol = solve_race(pf, RaceOptions(laps=1, ds=5.0, wear=False, periodic=True, ipopt=FAST))
    chk = resimulate(sol, 5)
    assert np.max(np.abs(chk.lap_time_diff)) < 0.05
    assert chk.ellipse_violation < 0.03
    assert chk.max_speed_diff < 0.5


def test_resimulation_fits_new_tyres_at_a_pit_stop(pf):
    """A two-lap race with a stop after lap 1: the re-simulation restarts the tyres at the stop, as
    the optimiser does, so the second stint's temperatures and wear track the solution as closely as
    the first stint's (without the reset they would carry on from the worn, hot tyres)."""
    opts = RaceOptions(laps=2, ds=50.0, wear=True, wear_scale=4.0, pit_laps=(1,), pit_loss=20.0, ipopt=FAST)
    sol = solve_race(pf, opts)
    chk = resimulate(sol, 5)
    lay, n = sol.model.layout, sol.grid.n
    x0 = opts.initial_state(sol.model)
    np.testing.assert_array_equal(chk.x[lay.tyre_rows, 5 * n], x0[lay.tyre_rows])
    assert sol.race_time == pytest.approx(sol.total_time + 20.0)
    tyre = chk.x[lay.tyre_rows, ::5] - sol.x[lay.tyre_rows]
    first, second = np.abs(tyre[:, :n + 1]).max(axis=1), np.abs(tyre[:, n:]).max(axis=1)
    np.testing.assert_allclose(second, first, rtol=0.1, atol=0.1)  # without the reset: 2.4 mm of wear off
    assert np.max(np.abs(chk.lap_time_diff)) < 0.5


def test_artificial_wear_slows_the_car(pf):
    """Wear scaled so that the tyre would be worn out within one lap: the car slows to make it last."""
    base = solve_race(pf, RaceOptions(laps=1, ds=GRID, wear=True, wear_scale=1.0, ipopt=FAST))
    life = base.model.compound.grip.life_mm
    worn = max(base.state(f"wear_{c}")[-1] for c in ("FL", "FR", "RL", "RR"))
    scale = life / worn
    fast_wear = solve_race(pf, RaceOptions(laps=1, ds=GRID, wear=True, wear_scale=scale, ipopt=FAST))
    assert fast_wear.lap_times[0] > base.lap_times[0] + 0.3
    assert fast_wear.speed.mean() < base.speed.mean()
    assert fast_wear.speed.max() < base.speed.max()


def test_nominal_wear_lap_times_keep_rising(pf):
    """A stint with wear: after the fastest lap the lap times rise every lap, faster and faster (no plateau;
    the paper's Fig. 9)."""
    sol = solve_race(pf, RaceOptions(laps=6, ds=GRID, wear=True, ipopt=FAST))
    lt = sol.lap_times
    best = int(np.argmin(lt))
    assert best <= 2
    rise = np.diff(lt[best:])
    assert np.all(rise > 0), lt
    assert rise[-1] > rise[0], lt   # the rise grows as the tyre wears: no plateau


@pytest.mark.parametrize("kw, match", [
    (dict(laps=0), "laps"), (dict(ds=0.1), "grid step"), (dict(wear_scale=-1), "wear scale"),
    (dict(laps=3, pit_laps=(3,)), "pit laps"), (dict(tread0=float("nan")), "tread0"),
])
def test_bad_options(kw, match):
    with pytest.raises(RaceError, match=match):
        RaceOptions(**kw)


def test_unknown_compound_is_a_clear_error(pf):
    from tyrefit.race.grip import CompoundError

    with pytest.raises(CompoundError, match="unknown compound"):
        solve_race(pf, RaceOptions(laps=1, ds=GRID), compound="hypersoft")


def test_stall_rule_stops_near_the_converged_race(pf):
    """Stopping once the race time has stalled gives the race time of the fully converged solve to a few ms,
    with the dynamics still satisfied (checked independently by re-simulation)."""
    from dataclasses import replace

    full = solve_race(pf, RaceOptions(laps=3, ds=GRID, wear=False, ipopt=replace(FAST, stall_iter=0)))
    quick = solve_race(pf, RaceOptions(laps=3, ds=GRID, wear=False, ipopt=FAST))
    assert full.final.status == "Solve_Succeeded"
    assert quick.final.status in ("Objective_Stalled", "Solve_Succeeded")
    assert quick.final.iterations <= full.final.iterations
    assert quick.total_time == pytest.approx(full.total_time, abs=3 * 2.5e-4 * 6 + 1e-3)
    np.testing.assert_allclose(quick.lap_times, full.lap_times, atol=5e-3)
    chk = resimulate(quick, 5)
    assert np.max(np.abs(chk.lap_time_diff)) < 0.05
