"""Parameter YAML: round trip, validation messages, the same model rebuilt."""

import numpy as np
import pytest
import yaml

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.exceptions import ParamsFileError
from tyrefit.fitting import fit
from tyrefit.model import effects
from tyrefit.model.simulate import simulate


@pytest.fixture(scope="module")
def written(synth_cache, tmp_path_factory):
    path, _ = synth_cache(1, seed=31, effects={"sensor_offset": None})
    tel = tio.load(path)
    from tyrefit.model import ThermalModel

    res = fit(tel, model=ThermalModel().add(effects.get("sensor_offset")), corners=["FL", "RR"])
    out = tmp_path_factory.mktemp("params") / "p.yaml"
    P.write(res, out, command="tyrefit fit test")
    return tel, res, out


def test_round_trip_values_model_and_simulation(written):
    tel, res, out = written
    pf = P.load(out)
    assert pf.model.term_names == res.model.term_names
    assert [s.name for s in pf.model.sensors] == ["sensor_offset"]
    for c in ("FL", "RR"):
        assert pf.parameters(c).valuesdict() == pytest.approx({n: e.value for n, e in res[c].params.items()})
        # the one value type: the file gives back the fit's Parameter, standard error and note included
        for n, e in res[c].params.items():
            back = pf.parameters(c)[n]
            assert (back.stderr, back.vary, back.note, back.unit) == (pytest.approx(e.stderr), e.vary, e.note, e.unit)
        st = pf.corners[c].initial_states[0]
        a = simulate(tel, c, pf.parameters(c), model=pf.model, tread0=st["tread_temp_C"],
                     carcass0=st["carcass_temp_C"])
        rows = tel.mask("tread_temp", c)
        r = a.output[rows] - tel.channel("tread_temp", c)[rows]
        assert np.sqrt(np.mean(r**2)) == pytest.approx(res[c].rmse, rel=1e-6)
    data = yaml.safe_load(out.read_text())
    assert data["schema"] == {"name": "tyrefit.params", "version": 1}
    assert data["provenance"]["command"] == "tyrefit fit test"
    assert data["provenance"]["utc"].endswith("Z")
    assert set(data["corners"]["FL"]["fit"]) >= {"rmse_C", "bias_C", "max_error_C", "per_lap_rmse_C", "n_samples",
                                                 "converged"}
    assert data["corners"]["FL"]["correlation"]["names"][-1] == "carcass0"


def _mutate(out, tmp_path, fn):
    data = yaml.safe_load(out.read_text())
    fn(data)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("change, message", [
    (lambda d: d["schema"].update(name="other"), "not a tyrefit parameter file"),
    (lambda d: d["schema"].update(version=7), "schema.version: 7 is not supported"),
    (lambda d: d.pop("provenance"), "missing key 'provenance'"),
    (lambda d: d["corners"]["FL"]["parameters"].pop("p3"), "corners.FL.parameters.p3: missing"),
    (lambda d: d["corners"]["FL"]["parameters"]["p1"].pop("value"), "corners.FL.parameters.p1: missing key 'value'"),
    (lambda d: d["corners"]["FL"]["parameters"]["p3"].update(unit="bogons"), "unknown unit 'bogons'"),
    (lambda d: d["corners"]["FL"]["parameters"]["p3"].update(unit="m/s"), "cannot be converted"),
    (lambda d: d["corners"]["FL"].pop("initial_state"), "corners.FL: missing key 'initial_state'"),
    (lambda d: d["model"].update(terms=["friction", "warp_drive"]), "unknown effect 'warp_drive'"),
    (lambda d: d["corners"]["FL"]["parameters"]["p2"].update(vary="no"),
     "corners.FL.parameters.p2.vary: 'no' is not true or false"),
])
def test_validation_messages(written, tmp_path, change, message):
    _, _, out = written
    with pytest.raises(ParamsFileError, match=None) as err:
        P.load(_mutate(out, tmp_path, change))
    assert message in str(err.value)


def test_unit_conversion_on_load(written, tmp_path):
    _, res, out = written

    def to_kw(d):
        e = d["corners"]["FL"]["parameters"]["p3"]
        e.update(value=e["value"] / 1000.0, unit="kW m^-2 K^-1")

    pf = P.load(_mutate(out, tmp_path, to_kw))
    assert pf.parameters("FL")["p3"].value == pytest.approx(res["FL"].params["p3"].value, rel=1e-12)


def test_not_yaml_and_missing_file(tmp_path):
    with pytest.raises(ParamsFileError, match="not found"):
        P.load(tmp_path / "none.yaml")
    bad = tmp_path / "x.yaml"
    bad.write_text("corners: [unclosed")
    with pytest.raises(ParamsFileError, match="not valid YAML"):
        P.load(bad)


def test_write_is_atomic(written, tmp_path, monkeypatch):
    _, res, _ = written
    target = tmp_path / "keep.yaml"
    target.write_text("old content")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(P.os, "replace", boom)
    with pytest.raises(RuntimeError):
        P.write(res, target)
    assert target.read_text() == "old content"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.yaml"]
