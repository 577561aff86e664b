"""The race model takes its thermal model from the parameter file, extra effects included."""

from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np
import pytest
import yaml

from tyrefit import params
from tyrefit.race.grip import load_compound
from tyrefit.race import RaceError, RaceModel

USER_TERM = '''
from tyrefit.model.terms import Term
from tyrefit.model.parameters import Parameter

class BrakeTempHeat(Term):
    "Heat from the brake disc temperature (needs a brake_temp channel)."
    name = "brake_temp_heat"
    into = {"carcass": +1}
    parameters = (Parameter("k_bt", 0.1, (0, 1), "W K^-1", "gain"),)

    def heat(self, x):
        return x.p("k_bt") * x.u("brake_temp")
'''


def _with_effect(fitted_params, tmp_path, name, params_values, source=None):
    doc = yaml.safe_load(fitted_params.read_text())
    doc["model"]["terms"].append(name)
    entry = {"name": name}
    if source:
        entry["source"] = source
        entry["sha256"] = hashlib.sha256((tmp_path / source.rpartition(":")[0]).read_bytes()).hexdigest()
    if name == "track_temp_profile":
        entry["config"] = {"lap_length": 4572.9}
    doc["model"]["effects"].append(entry)
    for c in doc["corners"].values():
        for k, v in params_values.items():
            c["parameters"][k] = {"value": v}
    out = tmp_path / f"{name}.yaml"
    out.write_text(yaml.safe_dump(doc))
    return params.load(out, trust_terms=source is not None)


def _dtread(model: RaceModel) -> float:
    f = model.diagnostics_function
    x = np.zeros(model.nx)
    x[0], x[1] = 50.0, 10.0
    x[2:10] = 80.0
    _, dx = f(x, -2e4, [0.01, 1000.0, 1.0, 1.0])
    return float(np.asarray(dx).ravel()[6])  # carcass FL


def test_extra_effect_changes_the_race_model(fitted_params, tmp_path, pf):
    comp = load_compound("supersoft")
    base = RaceModel(pf, comp, wear=False)
    pf_b = _with_effect(fitted_params, tmp_path, "brake_heat", {"k_brake": 0.02})
    with_brake = RaceModel(pf_b, comp, wear=False)
    assert "brake_heat" in with_brake.built.term_names
    assert _dtread(with_brake) > _dtread(base)   # brake heat warms the carcass under braking
    # an effect needing the lap distance is supplied by the race model too
    pf_t = _with_effect(fitted_params, tmp_path, "track_temp_profile", {"track_cos": 6.0, "track_sin": 0.0})
    RaceModel(pf_t, comp, wear=True).node_function


def test_input_the_optimiser_cannot_supply(fitted_params, tmp_path):
    src = tmp_path / "user_term.py"
    src.write_text(USER_TERM)
    # the term file beside the parameter file, named relative to it (a parameter file loads terms only there)
    pf_u = _with_effect(fitted_params, tmp_path, "brake_temp_heat", {"k_bt": 0.1}, source=f"{src.name}:BrakeTempHeat")
    with pytest.raises(RaceError, match="brake_temp"):
        RaceModel(pf_u, load_compound("supersoft"))


def test_missing_corner(fitted_params, tmp_path):
    doc = yaml.safe_load(fitted_params.read_text())
    del doc["corners"]["RR"]
    p = tmp_path / "three.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(RaceError, match="missing RR"):
        RaceModel(params.load(p), load_compound("supersoft"))
