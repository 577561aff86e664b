"""Hidden effects in synthetic stints: the diagnostics must find them (issue 5 acceptance).

False-alarm odds: a corner is flagged when its residual fails the Ljung-Box test at
p < 1e-6 or a candidate's Bonferroni-corrected score-test p < 1e-4.  On clean data (white
noise) the chance per corner is below 1e-6 + 1e-4 / 4; over the 5 clean stints x 4 corners
here, below 6e-4.  Detection needs a corrected p < 0.01; the true effects at their default
magnitude give p-values below 1e-50, so the suite's miss odds are negligible too.
"""

import math

import pytest

import tyrefit.io as tio
from tyrefit.diagnostics import diagnose
from tyrefit.fitting import fit, replay
from tyrefit.model import ThermalModel, effects

from .user_terms import BrakeDuctHeat

NOISE = 0.5
CORNERS = ("FL", "FR", "RL", "RR")
IDENTIFIABLE = ["sensor_lag", "sensor_offset", "track_temp_offset", "track_temp_profile", "convection_scale"]


def _effect(name, tel):
    from tyrefit.model.data import DataContext

    return effects.get(name).configure(DataContext.of(tel))


def _magnitude(name, params):
    if name == "track_temp_profile":
        return math.hypot(params["track_cos"], params["track_sin"])
    return params[effects.effect_class(name).primary]


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("name", IDENTIFIABLE)
def test_identifiable_effect_is_found_refitted_and_recovered(synth_cache, name, seed):
    path, syn = synth_cache(3, seed=seed, effects={name: None})
    tel = tio.load(path)
    base = fit(tel)
    diag = diagnose(tel, base, stability=False, refit_top=2)
    truth = syn.truth["effects"][name]
    for c in CORNERS:
        cd = diag[c]
        assert cd.whiteness_p < 1e-6, (c, "baseline residual should be structured")
        assert cd.missing_effect, c
        best = cd.candidates[0]
        assert best.name == name, (c, [(x.name, x.p_value_corrected) for x in cd.candidates[:3]])
        assert best.p_value_corrected < 0.01
    # refit with the effect on laps 1-2, hold out lap 3
    model = ThermalModel().add(_effect(name, tel))
    ext = fit(tel, model=model, laps=[1, 2])
    for c in CORNERS:
        cf = ext[c]
        assert cf.converged, c
        assert cf.rmse <= 1.1 * NOISE, (c, cf.rmse)
        # the held-out lap, replayed from the state estimated on the fitted laps at the start of the stint
        assert replay(ext.fitted, tel, c).rmse_on([3]) <= 1.1 * NOISE, c
        got = _magnitude(name, {n: e.value for n, e in cf.params.items()})
        assert got == pytest.approx(truth["magnitude"], rel=0.15), (c, got)


@pytest.mark.parametrize("name", ["brake_heat", "hysteresis"])
def test_absorbed_carcass_effects_are_flagged(synth_cache, name):
    path, _ = synth_cache(3, seed=1, effects={name: None})
    tel = tio.load(path)
    diag = diagnose(tel, fit(tel), stability=False, refit_top=1)
    for c in CORNERS:
        cand = next(x for x in diag[c].candidates if x.name == name)
        assert cand.absorbed, (c, cand.max_correlation)
        assert cand.max_correlation >= 0.95 and cand.correlated_with in ("p2", "p3")
        assert cand.surviving_share < 0.05
        assert cand.surviving_share_with_carcass is not None
        text = " ".join(diag[c].advice)
        assert f"{name} cannot be separated from {cand.correlated_with}" in text
        assert "measured carcass temperature" in text and "different braking" in text
        # the fitted baseline still explains the tread to about the noise: p2/p3 soaked it up
        assert diag[c].rmse_C < 1.1 * NOISE


@pytest.mark.parametrize("seed", [11, 12, 13, 14, 15])
def test_clean_data_raises_no_false_alarm(synth_cache, seed):
    """Data from the printed equations, each lap driven differently (the generator's default
    LapVariation: grip, fuel, driver margins), five seeds: verdict clean on every corner."""
    path, _ = synth_cache(3, seed=seed)
    tel = tio.load(path)
    diag = diagnose(tel, fit(tel), stability=False)
    for c in CORNERS:
        cd = diag[c]
        assert cd.verdict == "clean", (c, cd.reasoning)
        assert not cd.missing_effect, (c, cd.reasoning)
        assert "nothing to add" in cd.advice[0]


def test_user_defined_term_is_ranked_found_and_fitted(synth_cache, tmp_path):
    path, syn = synth_cache(3, seed=4, extra_terms=((BrakeDuctHeat(), (("k_duct", 0.004),)),))
    tel = tio.load(path)
    diag = diagnose(tel, fit(tel), extra=[BrakeDuctHeat()], stability=False, refit_top=2)
    for c in CORNERS:
        best = diag[c].candidates[0]
        assert best.name == "brake_duct_heat" and best.p_value_corrected < 0.01
        assert best.refit["rmse_C"] <= 1.1 * NOISE
        assert best.refit["parameters"]["k_duct"]["value"] == pytest.approx(0.004, rel=0.15)


def test_stability_refits_each_lap(synth_cache):
    path, _ = synth_cache(3, seed=2, effects={"ambient_drift": 0.03})
    tel = tio.load(path)
    diag = diagnose(tel, fit(tel), corners=["RL"], refit_top=0)
    cd = diag["RL"]
    assert [r.lap for r in cd.stability] == [1, 2, 3]
    assert set(cd.drift) == {"p1", "p2", "p3"}
    # a strong drift of air and track temperature shows up as drifting parameters
    assert min(d["p_value"] for d in cd.drift.values() if d["p_value"] is not None) < 1e-3
