"""The honest verdict (issue 14, items 3 and 4): noise floor, explained share, signs and bounds.

Every expected value is known independently of the diagnostics: the generator's sensor
noise, the effects hidden in the data, and two effects written here only (not in the
library), so the tool cannot know them.
"""

import json
import math

import casadi as ca
import pytest

import tyrefit.io as tio
from tyrefit.cli import main
from tyrefit.outputs import jsonable as _jsonable
from tyrefit.diagnostics import diagnose
from tyrefit.fitting.noise import noise_floor
from tyrefit.fitting import fit
from tyrefit.model import Parameter, Sensor, Term
from tyrefit.synth.generator import SensorSpec

CORNERS = ("FL", "FR", "RL", "RR")
NOISE = 0.5


class GustHeat(Term):
    """Heat from gusts that come and go every 23 s, not locked to the lap: Q = q sin(2 pi t / 23 s)."""

    name = "gust_heat"
    into = {"tread": +1}
    parameters = (Parameter("q_gust", 0.0, (-1e4, 1e4), "W", "amplitude of the gust heat"),)

    def heat(self, x):
        return x.p("q_gust") * ca.sin(2 * ca.pi * x.u("time") / 23.0)


class LeadingSensor(Sensor):
    """A sensor that reads ahead of the tread: y = 2 T - z, tau dz/dt = T - z, so y ~ T + tau dT/dt."""

    name = "leading_sensor"
    parameters = (Parameter("tau_lead", 0.4, (1e-3, 5.0), "s", "lead time"),)
    states = ("z",)

    def derivatives(self, x, signal):
        return [(signal - x.state("z")) / x.p("tau_lead")]

    def discrete_update(self, x, signal0, signal1, dt):
        tau = x.p("tau_lead")
        e = ca.exp(-dt / tau)
        return [signal1 + (x.state("z") - signal0) * e - (signal1 - signal0) * tau / dt * (1 - e)]

    def output(self, x, signal):
        return 2.0 * signal - x.state("z")


def _diagnose(synth_cache, **kw):
    path, syn = synth_cache(3, **kw)
    tel = tio.load(path)
    return diagnose(tel, fit(tel), stability=False, refit_top=2), syn


@pytest.mark.parametrize("noise", [0.3, 0.8])
def test_noise_floor_recovers_the_generator_noise(synth_cache, noise):
    path, _ = synth_cache(3, seed=21, sensor=SensorSpec(noise_C=noise))
    tel = tio.load(path)
    res = fit(tel)
    for c in CORNERS:
        r = res[c].residuals
        got = noise_floor(r["residual"].to_numpy(), r["time"].to_numpy())
        assert got == pytest.approx(noise, rel=0.1), (c, got)


@pytest.mark.parametrize("seed", [31, 32])
def test_clean_data_is_clean(synth_cache, seed):
    diag, _ = _diagnose(synth_cache, seed=seed)
    for c in CORNERS:
        cd = diag[c]
        assert cd.verdict == "clean", (c, cd.reasoning)
        assert not cd.missing_effect
        assert cd.noise_floor_C == pytest.approx(NOISE, rel=0.1)


def test_library_effect_is_explained_and_an_underflowing_p_keeps_its_statistic(synth_cache):
    diag, _ = _diagnose(synth_cache, seed=33, effects={"track_temp_offset": None})
    summary = json.loads(json.dumps(_jsonable(diag.to_dict())))
    for c in CORNERS:
        cd = diag[c]
        assert cd.verdict == "explained", (c, cd.reasoning)
        assert cd.missing_effect
        assert cd.judgement.best_effect == "track_temp_offset"
        assert cd.explained_share > 0.9, (c, cd.explained_share)
        s = summary["corners"][c]
        assert s["verdict"] == "explained" and s["noise_floor_C"] == pytest.approx(NOISE, rel=0.1)
        # the effect's p-value underflows to 0; its statistic stays finite and ranks it
        best = next(x for x in s["candidates"] if x["name"] == "track_temp_offset")
        assert best["p_value"] == 0.0
        assert best["statistic"] is not None and math.isfinite(best["statistic"]) and best["statistic"] > 1e3
        assert best["log10_p_value"] < -300


def test_effect_outside_the_library_is_not_explained(synth_cache):
    diag, _ = _diagnose(synth_cache, seed=34, extra_terms=((GustHeat(), (("q_gust", 1000.0),)),))
    for c in CORNERS:
        cd = diag[c]
        assert cd.verdict in ("partly_explained", "unexplained"), (c, cd.reasoning, cd.explained_share)
        assert cd.rmse_C > 2 * cd.noise_floor_C
        assert cd.explained_share is None or cd.explained_share < 0.3
        assert "not explained by any effect in the library" in cd.advice[0], cd.advice


def test_leading_reading_puts_sensor_lag_outside_its_bounds(synth_cache):
    diag, _ = _diagnose(synth_cache, seed=35, extra_terms=((LeadingSensor(), (("tau_lead", 0.4),)),))
    summary = _jsonable(diag.to_dict())
    for c in CORNERS:
        cd = diag[c]
        lag = next(x for x in cd.candidates if x.name == "sensor_lag")
        assert lag.direction == "outside bounds", (c, lag.estimate)
        assert lag.estimate["tau_sensor"] < 0
        assert "the reading leads the model" in lag.bound_reading
        assert lag.refit is None
        # not offered as an improvement: its reachable error is the baseline's
        assert lag.predicted_rmse_C >= cd.rmse_C * (1 - 1e-6)
        assert lag.unbounded_rmse_C < cd.rmse_C
        assert cd.judgement.best_effect != "sensor_lag"
        text = " ".join(cd.advice)
        assert "add sensor_lag" not in text
        assert "sensor_lag points outside its bounds" in text and "the reading leads the model" in text
        js = next(x for x in summary["corners"][c]["candidates"] if x["name"] == "sensor_lag")
        assert js["direction"] == "outside bounds"


def _run(args, capsys) -> tuple[int, str]:
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    return code, " ".join(capsys.readouterr().out.split())


def test_cli_and_html_show_verdict_floor_and_share(synth_cache, tmp_path, capsys):
    path, _ = synth_cache(3, seed=33, effects={"track_temp_offset": None})
    params, html = tmp_path / "p.yaml", tmp_path / "d.html"
    assert _run(["fit", str(path), "--corners", "FL", "-o", str(params)], capsys)[0] == 0
    code, out = _run(["diagnose", str(path), "--params", str(params), "--corners", "FL", "--no-stability",
                      "--report", str(html)], capsys)
    assert code == 0
    assert "FL: explained" in out and "noise floor of 0." in out and "of the structured variance" in out
    page = html.read_text()
    assert "explained</span>" in page and "noise floor of" in page and "explaining <b>" in page
