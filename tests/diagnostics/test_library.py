"""The composed library of discovery: composition, units, the model's own flows as bases, the screen, and
the tread's answer to a heat."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pint
import pytest

import tyrefit.io as tio
from tyrefit.diagnostics.features import FeatureSampler
from tyrefit.diagnostics.library import (VARIABLES, Constant, Factor, HeatFlows, LapPosition, Linear, LibraryContext,
                                         Quantities, Ramps, Unity, composed_library, default_library, screen,
                                         unit_of)
from tyrefit.diagnostics.reading import tread_response
from tyrefit.exceptions import TyrefitError
from tyrefit.fitting import fit, replay
from tyrefit.model import ThermalModel
from tyrefit.model.parameters import Parameter

from .user_terms import BrakeDuctHeat

STATS = {v.name: (50.0, 10.0, 90.0, (30.0, 60.0), 30.0) for v in VARIABLES if v.name in ("speed", "load")}


def test_product_carries_names_symbols_units_and_renames_shared_shape_values():
    a = Factor("Q_friction", 'x.flow("friction")', "W", "Q_frict", "the friction heat")
    ramp = Factor("up0_speed", "x.smooth_pos(x.u(\"speed\") - {th}, {w})", "m/s", "max(u - {th} m/s, 0)",
                  "the speed above a threshold", ("speed",),
                  (Parameter("th", 50.0, (0.0, 90.0), "m/s"), Parameter("w", 1.0, (1.0, 10.0), "m/s")))
    one = Factor("one", "1.0", "1", "1", "1")
    assert a * one is a and one * a is a
    f = a * ramp
    assert f.name == "Q_friction_x_up0_speed"
    assert f.symbol == "Q_frict * max(u - {th} m/s, 0)"
    assert unit_of(f.unit) == "W*m/s" or unit_of(f.unit) == "m*W/s"
    assert unit_of("W", divide=f.unit) == "s/m"
    # a product with two ramps keeps both thresholds apart
    g = f * ramp
    assert len({sp.name for sp in g.shape}) == 4 and len(g.parts) == 3


def test_every_generated_feature_has_a_pint_unit_and_a_phrase():
    model = ThermalModel().add(BrakeDuctHeat())
    ctx = LibraryContext(model, "term", STATS, 4000.0)
    factors = default_library().factors(ctx)
    ureg = pint.UnitRegistry()
    for f in factors:
        ureg.Quantity(1.0, f.unit)  # parses
        assert f.phrase and f.symbol
    names = [f.name for f in factors]
    assert len(names) == len(set(names))
    # the model's own flows, the user's term included, are bases
    assert {"Q_friction", "Q_convection", "Q_brake_duct_heat", "Q_friction_x_lin_speed"} <= set(names)
    # bases x (1 + linear + 3 ramps per varied variable + 2 lap harmonics)
    n_bases = len((HeatFlows() + Quantities() + LapPosition() + Constant()).factors(ctx)) + 3 + 4
    assert len(factors) == n_bases * (1 + 2 * 4 + 2)


def test_the_sensor_form_reads_flows_through_the_papers_terms():
    model = ThermalModel().add(BrakeDuctHeat())
    ctx = LibraryContext(model, "sensor", STATS, None)
    flows = {f.name: f.expr for f in HeatFlows().factors(ctx)}
    assert flows["Q_friction"] == "Friction().heat(x)"
    assert "Q_brake_duct_heat" not in flows  # a sensor has no x.flow: only the paper's terms serve there
    assert not LapPosition().factors(ctx)
    assert [f.name for f in (Unity() + Linear()).factors(ctx)] == ["one", "lin_speed", "lin_load"]
    assert len(Ramps().factors(ctx)) == 2 * 3


def test_screen_keeps_the_feature_that_explains_the_target(synth_cache):
    path, _ = synth_cache(2, seed=7)
    tel = tio.load(path)
    base = fit(tel, corners=["FL"], laps=[1, 2]).fitted
    cf = replay(base, tel, "FL", laps=[1, 2], initial="estimate", estimate_on=[1, 2]).fit
    sampler = FeatureSampler(tel, base, "FL", cf)
    lib = composed_library(sampler)
    assert len(lib) > 500
    # a target made of one composed feature (plus noise): the screen ranks it first
    j = [f.name for f in lib].index("Q_friction_x_lin_speed")
    col = sampler.evaluate([lib[j]])[:, 0]
    rng = np.random.default_rng(1)
    sampler.target = col + 0.2 * np.std(col) * rng.normal(size=col.size)
    sampler.absorbed = np.zeros((col.size, 0))
    found = screen(sampler, lib, keep=10)
    assert found.generated == len(lib) and found.surviving == 10
    assert found.kept[0].name == "Q_friction_x_lin_speed"
    assert all(a >= b for a, b in zip(found.scores, found.scores[1:]))


def _sequential(fake, Q, into="tread"):
    """The linearised tread/carcass answer, one sample after the other (the reference)."""
    G, mc, gc, mcc = fake.conductance, fake.heat_capacity, fake.carcass_conductance, fake.carcass_capacity
    out = np.zeros_like(Q)
    for seg in fake.segs:
        h = np.diff(fake.t[seg], prepend=fake.t[seg[0]])
        decay = np.exp(-G[seg] * h / mc)
        dT = np.zeros(Q.shape[1])
        dC = np.zeros(Q.shape[1])
        for j, i in enumerate(seg):
            dT = decay[j] * dT + (1.0 - decay[j]) * (Q[i] * (into == "tread") + gc * dC) / G[i]
            dC = dC + h[j] * (gc * (dT - dC) + Q[i] * (into == "carcass")) / mcc
            out[i] = dT
    return out


@pytest.mark.parametrize("into", ["tread", "carcass"])
@pytest.mark.parametrize("columns", [1, 7, 130])
def test_blockwise_tread_response_is_the_sequential_recursion(columns, into):
    t = np.arange(0.0, 60.0, 0.02)
    fake = SimpleNamespace(t=t, conductance=50.0 + 10.0 * np.sin(t / 7.0), heat_capacity=150.0,
                           carcass_conductance=30.0, carcass_capacity=4000.0,
                           segs=[np.arange(0, 1000), np.arange(1000, 1003), np.arange(1003, t.size)])
    Q = np.random.default_rng(0).normal(size=(t.size, columns)).cumsum(axis=0)
    np.testing.assert_allclose(tread_response(fake, Q, into), _sequential(fake, Q, into), rtol=1e-10, atol=1e-10)


def test_a_steady_carcass_heat_warms_the_tread_by_q_over_the_conductance_to_air_and_track():
    """Steady state of m_t c_t dT' = -G dT + G_c dC, m_c c_c dC' = G_c (dT - dC) + Q: dT = Q / (G - G_c)."""
    t = np.arange(0.0, 4000.0, 0.05)
    G, gc = 80.0, 30.0
    fake = SimpleNamespace(t=t, conductance=np.full(t.size, G), heat_capacity=150.0, carcass_conductance=gc,
                           carcass_capacity=4000.0, segs=[np.arange(t.size)])
    dT = tread_response(fake, np.full((t.size, 1), 250.0), "carcass")[:, 0]
    assert dT[0] == 0.0
    np.testing.assert_allclose(dT[-1], 250.0 / (G - gc), rtol=1e-3)
    with pytest.raises(TyrefitError, match=r"^a heat enters the tread or the carcass, not 'rim'$"):
        tread_response(fake, np.zeros((t.size, 1)), "rim")
