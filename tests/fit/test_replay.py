"""The one replay: one rule for the initial state, and a held-out lap before the fitted laps scored fairly."""

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.compare import compare, verdict
from tyrefit.exceptions import FitSetupError
from tyrefit.fitting import fit, replay
from tyrefit.model import ThermalModel, effects
from tyrefit.model.data import DataContext

MYSTERY = "telemetry/mystery_5laps.mcap"


@pytest.fixture(scope="module")
def stint(synth_cache):
    path, _ = synth_cache(3, seed=51)
    tel = tio.load(path)
    return tel, fit(tel, corners=["FL"], laps=[1, 2])


def test_on_the_fitted_laps_the_replay_is_the_fit(stint):
    tel, res = stint
    rep = replay(res.fitted, tel.select_laps([1, 2]), "FL")
    assert rep.initial == "fitted" and rep.estimated_on == ()
    np.testing.assert_allclose(rep.fit.residuals["residual"], res["FL"].residuals["residual"], rtol=0, atol=1e-12)
    assert rep.stats.rmse == pytest.approx(res["FL"].rmse, rel=1e-12)
    assert rep.fitted == res["FL"].stats


def test_elsewhere_the_state_is_estimated_on_the_fitted_laps_at_the_start_of_the_span(stint):
    tel, res = stint
    rep = replay(res.fitted, tel, "FL")  # laps 1-3: the fitted laps estimate, lap 3 is scored only
    assert rep.initial == "estimated" and rep.estimated_on == (1, 2)
    assert set(rep.fit.residuals["lap"]) == {1, 2, 3}
    # same physics, 0.5 degC sensor noise: the unseen lap is within noise
    assert rep.rmse_on([3]) == pytest.approx(0.5, abs=0.05)
    later = replay(res.fitted, tel, "FL", laps=[2, 3])  # the span starts at lap 2: so does the state
    assert later.estimated_on == (2,)
    assert later.fit.residuals["lap"].min() == 2


def test_a_given_state_and_the_errors(stint):
    tel, res = stint
    rep = replay(res.fitted, tel, "FL", initial={"carcass_temp_C": 70.0})
    assert rep.initial == "given" and rep.initial_state["carcass_temp_C"] == 70.0
    with pytest.raises(FitSetupError, match=r"the fitted initial state belongs to the recording and laps \[1, 2\]"):
        replay(res.fitted, tel, "FL", initial="fitted")
    with pytest.raises(FitSetupError, match="initial state 'guess': use one of auto, fitted, estimate"):
        replay(res.fitted, tel, "FL", initial="guess")
    with pytest.raises(FitSetupError, match="initial carcass temperature 500: give a temperature from"):
        replay(res.fitted, tel, "FL", initial={"carcass_temp_C": 500})


@pytest.fixture(scope="module")
def mystery():
    """The README's mystery stint, the baseline and the track-temperature model fitted on laps 2-5 and 1-4."""
    tel = tio.load(MYSTERY)
    extended = ThermalModel().add(effects.get("track_temp_profile").configure(DataContext.of(tel)))
    out = {}
    for laps, held in (([2, 3, 4, 5], [1]), ([1, 2, 3, 4], [5])):
        models = [fit(tel, laps=laps).fitted, fit(tel, laps=laps, model=extended).fitted]
        out[held[0]] = compare(models, tel, holdout=held)
    return out


def test_a_held_out_first_lap_scores_like_a_held_out_last_lap(mystery):
    """Lap 1 held out (laps 2-5 fitted) within 10 % of lap 5 held out (laps 1-4 fitted), every corner."""
    first, last = mystery[1], mystery[5]
    for c in ("FL", "FR", "RL", "RR"):
        for a, b in zip(first[c], last[c]):
            assert a.rmse_holdout == pytest.approx(b.rmse_holdout, rel=0.10), (c, a.label)
        # the extended model reaches the sensor noise (0.5 degC) on the held-out lap, before or after
        assert first[c][-1].rmse_holdout == pytest.approx(0.5, abs=0.03), c


def test_the_verdict_prints_the_gain_as_a_fall(mystery):
    rows = mystery[1]["RR"]
    a, b = rows[0].rmse_holdout, rows[-1].rmse_holdout
    text = verdict(rows)
    assert f"held-out RMSE {a:.3f} → {b:.3f} °C ({100 * (b - a) / a:+.1f} %)" in text
    assert f"({100 * (b - a) / a:+.1f} %)".startswith("(-")
