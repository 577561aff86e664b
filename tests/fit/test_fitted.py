"""The one fitted model: a fit's and a parameter file's are the same FittedModel, text and all."""

import pytest
import yaml

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.exceptions import ParamsFileError
from tyrefit.fitting import FittedModel, fit
from tyrefit.model import ThermalModel, effects


@pytest.fixture(scope="module")
def fitted(synth_cache, tmp_path_factory):
    path, _ = synth_cache(2, seed=41, effects={"sensor_offset": None})
    tel = tio.load(path)
    res = fit(tel, model=ThermalModel().add(effects.get("sensor_offset")), corners=["FL", "RR"], laps=[1, 2])
    out = tmp_path_factory.mktemp("fitted") / "p.yaml"
    P.write(res, out, command="tyrefit fit test")
    return tel, res, out


def test_a_fit_and_its_file_print_the_same_text(fitted):
    _, res, out = fitted
    back = P.load(out)
    assert isinstance(back, FittedModel) and isinstance(res.fitted, FittedModel)
    text = res.fit_report()
    assert back.fit_report() == text
    assert res.fitted.fit_report() == text
    for c in ("FL", "RR"):
        assert res[c].fit_report() in text
    # what the text says is what the fit found
    assert f"evaluations: {res['FL'].nfev}" in text
    assert f"RMSE:       {res['FL'].rmse:.3f} degC" in text


def test_the_file_is_dumps_and_loads_round_trips(fitted):
    _, res, out = fitted
    fm = res.fitted.with_command("tyrefit fit test")
    text = out.read_text()
    # the written file is dumps() of the fitted model (the time stamp is the fit's, so it matches too)
    assert text == fm.dumps(base=out.parent)
    again = FittedModel.loads(text, base=out.parent, where=str(out))
    assert again.to_dict() == P.load(out).to_dict()
    assert again.dumps(base=out.parent) == text
    assert again.source == str(out)
    for c in ("FL", "RR"):
        assert again.corners[c].stats == res[c].stats
        assert again.values(c) == pytest.approx(res[c].params.valuesdict(), rel=1e-15)
        assert again.corners[c].initial_states[0] == pytest.approx(res[c].initial_states[0], rel=1e-15)


def test_a_file_written_before_nfev_was_recorded_still_loads(fitted, tmp_path):
    _, res, out = fitted
    data = yaml.safe_load(out.read_text())
    for block in data["corners"].values():
        del block["fit"]["nfev"], block["fit"]["message"]
    del data["skipped"]
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump(data))
    fm = P.load(old)
    assert fm.corners["FL"].stats.nfev is None
    assert fm.corners["FL"].stats.rmse == res["FL"].rmse
    assert "evaluations: None" in fm.fit_report()


def test_keys_it_does_not_know_are_kept(fitted, tmp_path):
    """Room for what other parts record: a car block, per-parameter spreads, a noise floor."""
    _, _, out = fitted
    data = yaml.safe_load(out.read_text())
    data["car"] = {"name": "sample", "mass_kg": 798.0}
    data["corners"]["FL"]["noise_floor_C"] = 0.49
    data["corners"]["FL"]["fit"]["holdout_rmse_C"] = 0.51
    data["corners"]["FL"]["parameters"]["p1"]["input_spread"] = 0.004
    extended = tmp_path / "ext.yaml"
    extended.write_text(yaml.safe_dump(data, sort_keys=False))
    fm = P.load(extended)
    assert fm.extras == {"car": {"name": "sample", "mass_kg": 798.0}}
    assert fm.corners["FL"].extras == {"noise_floor_C": 0.49}
    assert fm.corners["FL"].stats.extras == {"holdout_rmse_C": 0.51}
    assert fm.corners["FL"].param_extras == {"p1": {"input_spread": 0.004}}
    back = yaml.safe_load(fm.dumps(base=tmp_path))
    assert back["car"] == data["car"]
    assert back["corners"]["FL"]["noise_floor_C"] == 0.49
    assert back["corners"]["FL"]["fit"]["holdout_rmse_C"] == 0.51
    assert back["corners"]["FL"]["parameters"]["p1"]["input_spread"] == 0.004


@pytest.mark.parametrize("change, message", [
    (lambda d: d["corners"]["FL"].update(runs="two"), "corners.FL.runs: expected a list of initial states"),
    (lambda d: d["corners"]["FL"]["fit"].update(nfev="many"), "corners.FL.fit.nfev: 'many' is not a whole number"),
    (lambda d: d["provenance"].update(laps_used="1-2"), "provenance.laps_used must be a list of lap numbers"),
    (lambda d: d["corners"]["FL"]["correlation"].update(matrix=[[1.0]]),
     "corners.FL.correlation: names and a square matrix of the same size are needed"),
])
def test_what_the_file_now_checks(fitted, tmp_path, change, message):
    _, _, out = fitted
    data = yaml.safe_load(out.read_text())
    change(data)
    with pytest.raises(ParamsFileError) as err:
        FittedModel.loads(yaml.safe_dump(data), where="p.yaml")
    assert str(err.value).startswith("p.yaml: ") and message in str(err.value)


def test_fitted_on_knows_its_recording_and_laps(fitted, synth_cache):
    tel, res, _ = fitted
    fm = res.fitted
    assert fm.laps == (1, 2)
    assert fm.fitted_on(tel.select_laps([1, 2]))
    assert not fm.fitted_on(tel.select_laps([2]))
    other, _ = synth_cache(1, seed=43)
    assert not fm.fitted_on(tio.load(other))


def test_the_noise_floor_is_a_fit_statistic_and_round_trips(fitted):
    from tyrefit.fitting.noise import pooled_noise_floor

    _, res, out = fitted
    back = P.load(out)
    for c in ("FL", "RR"):
        floor = pooled_noise_floor(res[c].residuals)
        assert floor > 0 and res[c].stats.noise_floor == floor == res[c].noise_floor
        assert back.corners[c].stats.noise_floor == floor
        assert yaml.safe_load(out.read_text())["corners"][c]["fit"]["noise_floor_C"] == floor


def test_the_car_and_the_input_spread_travel_with_the_fitted_model(fitted, tmp_path):
    import dataclasses

    from tyrefit.vehicle import Car
    from tyrefit.vehicle.record import car_record

    _, res, _ = fitted
    car = Car(mass=760.0)
    sources = [{**s, "derived": {"fz_FL": "car model"}, "car": car_record(car)} for s in res.sources]
    fm = dataclasses.replace(res, sources=sources).fitted
    assert res.fitted.car() is None and fm.car() == car
    report = {"perturbations": {"mass": 0.02}, "refits": 3, "combined_slip": {"described": "similarity", "others": []},
              "corners": {"FL": {"parameters": {"p1": {"input_spread": 0.1, "input_worst": 0.2,
                                                       "input_dominant": "mass", "value": 0.7}}}}}
    out = tmp_path / "p.yaml"
    P.write(fm, out, input_uncertainty=report)
    back = P.load(out)
    assert back.car() == car
    assert back.extras["car"]["derived_channels"] == ["fz_FL"]
    assert back.extras["car"]["input_uncertainty"] == {"perturbations": {"mass": 0.02}, "combined_slip":
                                                       {"described": "similarity", "others": []}, "refits": 3}
    assert back.corners["FL"].param_extras == {"p1": {"input_spread": 0.1, "input_worst": 0.2,
                                                      "input_dominant": "mass"}}
    assert back.corners["RR"].param_extras == {}
    assert back.values("FL") == pytest.approx(res["FL"].params.valuesdict(), rel=1e-15)
