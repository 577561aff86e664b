"""Where the error lives (issue 14, item 5): regimes of the residual and where the missing heat sits.

Hidden effects are defined here only (test terms and a test sensor), generated into 3-lap synthetic
stints, fitted with the baseline model and diagnosed.  False alarms: on clean data no regime may be
significant at a Bonferroni-corrected p < 0.01 (the correction runs over the variables and the two
ways each is tested).
"""

from __future__ import annotations

import json

import casadi as ca
import pytest

import tyrefit.io as tio
from tyrefit.outputs import jsonable as _jsonable
from tyrefit.diagnostics import diagnose
from tyrefit.diagnostics.regimes import CARCASS, SENSOR, TREAD
from tyrefit.fitting import fit
from tyrefit.model import Parameter, Term
from tyrefit.model.sensor import Sensor
from tyrefit.report.html import _regimes_section

CORNER = "FL"
LAPS = 3
SEED = 3
ALPHA = 0.01
#: slip-angle threshold [rad] and strength [W rad^-2 kN^-1] of the hidden slip heat
ALPHA_0 = 0.1
K_SLIP = 1e6
#: the hot stretch of track [m] and its heat [W]
PATCH = (1500.0, 2100.0)
K_PATCH = 1500.0
#: the speed [m/s] above which the test sensor reads high, and by how much [degC]
FAST = 65.0
K_FAST = 1.5
#: variables that carry a slip/load heat
SLIP_VARIABLES = {"slip_angle", "fz", "sliding_power", "Q_friction"}


class SlipLoadHeat(Term):
    """Heat beyond a slip-angle threshold, growing with the load: k max(|alpha| - 0.1, 0)^2 Fz."""

    name = "test_regime_slip_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_regime_slip", 0.0, (0.0, 1e8), "W rad^-2 kN^-1", "strength"),)

    def heat(self, x):
        ramp = x.smooth_pos(x.q("alpha_abs") - ALPHA_0, 1e-3)
        return x.p("k_regime_slip") * ramp**2 * x.q("fz_pos") / 1000.0


class HotPatch(Term):
    """A hot stretch of track between two distances."""

    name = "test_regime_hot_patch"
    into = {"tread": +1}
    parameters = (Parameter("k_regime_patch", 0.0, (0.0, 1e5), "W", "heat on the stretch"),)

    def heat(self, x):
        s = x.u("distance")
        return x.p("k_regime_patch") * 0.5 * (ca.tanh((s - PATCH[0]) / 5.0) - ca.tanh((s - PATCH[1]) / 5.0))


class FastOffset(Sensor):
    """The reading is offset when the car is fast (the tread's heat balance is untouched)."""

    name = "test_regime_fast_offset"
    parameters = (Parameter("k_regime_fast", 0.0, (-50.0, 50.0), "degC", "offset above the speed"),)

    def output(self, x, signal):
        return signal + x.p("k_regime_fast") * 0.5 * (1.0 + ca.tanh((x.u("speed") - FAST) / 2.0))


def _diagnosed(synth_cache, extra):
    path, _ = synth_cache(LAPS, seed=SEED, extra_terms=extra)
    tel = tio.load(path)
    return diagnose(tel, fit(tel, corners=[CORNER]), stability=False)


@pytest.fixture(scope="module")
def slip(synth_cache):
    return _diagnosed(synth_cache, [(SlipLoadHeat(), {"k_regime_slip": K_SLIP})])


@pytest.fixture(scope="module")
def patch(synth_cache):
    return _diagnosed(synth_cache, [(HotPatch(), {"k_regime_patch": K_PATCH})])


def _table(cd) -> list[tuple]:
    return [(g.channel, g.text, round(g.share, 3), g.p_value, g.way) for g in cd.regimes]


def test_slip_heat_lives_beyond_the_slip_threshold(slip):
    cd = slip[CORNER]
    top = cd.regimes[:2]
    hits = [g for g in top if g.channel in SLIP_VARIABLES]
    assert hits, _table(cd)
    g = hits[0]
    assert g.p_value < ALPHA and g.share > 0.3, _table(cd)
    if g.channel == "slip_angle":
        lo, hi = g.range
        assert lo is not None and lo >= ALPHA_0 - 0.01 and hi is None, g.text
        assert g.text.startswith("|slip_angle| >")
    assert cd.missing_heat_location == TREAD, (cd.regime_analysis.summary(), _table(cd))


def test_hot_stretch_lives_on_its_distance(patch):
    cd = patch[CORNER]
    top = {g.channel: g for g in cd.regimes[:2]}
    assert "distance" in top, _table(cd)
    g = top["distance"]
    lo, hi = g.range
    lo = -float("inf") if lo is None else lo
    hi = float("inf") if hi is None else hi
    assert lo < PATCH[1] and hi > PATCH[0], g.text
    assert g.p_value < ALPHA and g.share > 0.5
    assert cd.missing_heat_location in (TREAD, CARCASS)


def test_sensor_offset_at_speed_is_put_in_the_sensor_reading(synth_cache):
    cd = _diagnosed(synth_cache, [(FastOffset(), {"k_regime_fast": K_FAST})])[CORNER]
    top = {g.channel: g for g in cd.regimes[:2]}
    assert {"speed", "wheel_vx"} & set(top), _table(cd)
    g = top.get("speed") or top["wheel_vx"]
    assert g.way == SENSOR and g.p_value < ALPHA
    lo, hi = g.range
    assert hi is None and lo == pytest.approx(FAST, abs=3.0), g.text
    assert cd.missing_heat_location == SENSOR, cd.regime_analysis.summary()


def test_clean_data_has_no_significant_regime(synth_cache):
    cd = _diagnosed(synth_cache, [])[CORNER]
    assert cd.regimes, "the analysis runs on clean data too"
    assert min(g.p_value for g in cd.regimes) >= ALPHA, _table(cd)
    assert cd.missing_heat_location is None


def test_json_and_report_carry_the_regimes(slip):
    summary = json.loads(json.dumps(_jsonable(slip.to_dict())))
    corner = summary["corners"][CORNER]
    regs = corner["regimes"]
    assert regs and {"channel", "range", "share", "p_value"} <= set(regs[0])
    assert [r["share"] for r in regs] == sorted((r["share"] for r in regs), reverse=True)
    assert corner["missing_heat_location"] == TREAD
    assert corner["missing_heat_location_evidence"]["rule"]
    html = _regimes_section(slip[CORNER])
    assert "Where the error lives" in html and "<img" in html and regs[0]["text"] in html.replace("&gt;", ">")
