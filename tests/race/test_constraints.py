"""Declared race constraints and the declared layout: a user's constraint is an object, not an edit of the solver."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tyrefit.race.grip import load_compound
from tyrefit.race import (NODE_PARAMS, WHEEL_OUTPUTS, Grid, NodeConstraint, RaceError, RaceLayout, RaceModel,
                          RaceOptions, solve_race)
from tyrefit.vehicle import Track

from .conftest import FAST

GRID = 25.0  # m: the coarse periodic lap the other race tests use


def test_layout_names_the_blocks():
    lay = RaceLayout(wear=True)
    assert lay.state_names[:3] == ["v", "t", "tread_FL"] and lay.nx == 14 and lay.nv == 15 and lay.u == 14
    assert lay.rows("tread") == [2, 3, 4, 5] and lay.rows("carcass") == [6, 7, 8, 9]
    assert lay.tyre_rows == list(range(2, 14)) and lay.temperature_rows == list(range(2, 10))
    assert lay.index("wear_RR") == 13 and lay.x_scale[lay.index("t")] == 100.0
    no_wear = RaceLayout(wear=False)
    assert no_wear.nx == 10 and no_wear.rows("wear") == [] and not no_wear.has("wear")
    assert lay.nq == len(NODE_PARAMS) and lay.wheel_rows("share") == slice(24, 28)
    x = np.arange(14.0)
    assert lay.stack(lay.split(x)) == list(x)
    grid = Grid(Track.catalunya(), 40, 2)
    q = lay.params(grid.node_params(2.0))
    np.testing.assert_array_equal(q["lap"], grid.lap)
    assert np.all(q["wear_scale"] == 2.0)
    qm = lay.params(grid.midpoint_params())
    np.testing.assert_allclose(qm["distance"], grid.distance[:-1] + 0.5 * grid.ds)
    assert len(WHEEL_OUTPUTS) * lay.nw == 36


def test_where_bounds_and_checks(pf):
    """A constraint at one point of the lap holds there only; bad declarations are clear errors."""
    grid = Grid(Track.catalunya(), 40, 2)
    at = NodeConstraint("min_speed_at_1km", lambda n: n.x["v"], lower=40.0, upper=np.inf,
                        where=lambda g: np.abs(g.distance - 1000.0) < 0.5 * g.ds)
    model = RaceModel(pf, load_compound("supersoft"), wear=False, constraints=(at,))
    assert model.nh == 6  # four friction circles, the power, the speed
    lo, hi = model.path_bounds(grid)
    sel = np.flatnonzero(np.isfinite(lo[-1]))
    assert sel.size == 2 and np.all(np.abs(grid.distance[sel] - 1000.0) < grid.ds)  # once per lap
    assert np.all(lo[-1, sel] == 40.0) and np.all(np.isinf(hi[-1]))
    assert np.all(hi[:5] == 0.0) and np.all(lo[:5] == -np.inf)
    lo_m, _ = model.path_bounds(grid, midpoints=True)
    assert lo_m.shape == (6, grid.K) and np.all(np.isinf(lo_m[-1]))  # no two neighbouring nodes selected
    with pytest.raises(RaceError, match="distinct names"):
        RaceModel(pf, load_compound("supersoft"), wear=False,
                  constraints=(replace(at, name="power"),)).node_function
    with pytest.raises(RaceError, match="lower <= upper"):
        replace(at, lower=50.0, upper=10.0).bounds(1)
    with pytest.raises(RaceError, match="one boolean per node"):
        replace(at, where=lambda g: np.ones(3, bool)).active(grid)
    with pytest.raises(RaceError, match="NodeConstraint"):
        RaceOptions(constraints=("tread < 100",))


def test_a_declared_tread_cap_binds(pf):
    """A cap on the tread temperature, declared as an object and passed in the options: the
    optimal lap keeps every tread under it, touches it, and is slower than the free lap."""
    free = solve_race(pf, RaceOptions(laps=1, ds=GRID, wear=False, periodic=True, ipopt=FAST))
    hot = float(free.x[free.model.layout.rows("tread")].max())
    cap = hot - 3.0
    capped = solve_race(pf, RaceOptions(laps=1, ds=GRID, wear=False, periodic=True, ipopt=FAST,
                                        constraints=(NodeConstraint("tread_cap", lambda n: n.x["tread"],
                                                                    upper=cap),)))
    model = capped.model
    tread = capped.x[model.layout.rows("tread")]
    assert tread.max() <= cap + 1e-3
    assert tread.max() >= cap - 0.05  # it binds ...
    assert capped.lap_times[0] > free.lap_times[0] + 1e-3  # ... and costs time
    # the cap's rows (the last four of the path constraints) carry multipliers
    nx, K, nh = model.nx, capped.grid.K, model.nh
    lam = capped.final.lam_g[nx * K:nx * K + nh * (K + 1)].reshape(K + 1, nh)
    assert nh == 9 and lam[:, 5:].max() > 1e-6
