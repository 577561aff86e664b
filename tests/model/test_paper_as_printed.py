"""The default model is the paper as printed; departures are named options (issue 14, item 1)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import yaml

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.exceptions import ModelError, ParamsFileError
from tyrefit.fitting import fit
from tyrefit.model import TABLE1, ModelOptions, ThermalModel
from tyrefit.model.constants import FRONT_CONSTANTS
from tyrefit.model.options import C_S_BEYOND_ALPHA_C, CS_LINE, CS_SATURATE, OPTIONS
from tyrefit.model.terms import Context
from tyrefit.synth.generator import generate
from tyrefit.synth.lapsim import LapVariation
from tyrefit.vehicle import Car, Tyre

CORNERS = ("FL", "FR", "RL", "RR")
SATURATE = {C_S_BEYOND_ALPHA_C: CS_SATURATE}
ALPHA_C = FRONT_CONSTANTS.alpha_c
CS1, CS2 = FRONT_CONSTANTS.c_s1, FRONT_CONSTANTS.c_s2
#: the smooth cap and the smooth |alpha| move c_s by at most this much from the printed value
CS_SMOOTHING_TOL = 2.5e-4

#: the recovery stint: a tyre whose lateral force peaks at 0.24 rad (Tyre allows (0, 0.5)), so that
#: the car at the limit runs beyond alpha_c = 0.14 rad, and lap-to-lap grip and driver variation
RECOVERY_SEED = 7
RECOVERY_LAPS = 4
RECOVERY_TYRE = Tyre(peak_slip_angle=0.24)
RECOVERY_VARIATION = LapVariation(grip_spread=0.03, lateral_margin=0.02, braking_margin=0.05)
MIN_SHARE_ABOVE_ALPHA_C = 0.10
P1_REL_TOL = 0.005
P3_REL_TOL = 0.02


def _c_s(alpha: float, options: dict | None = None) -> float:
    """c_s(alpha) of the model's eq. 10 for the front constants."""
    a = ca.SX.sym("alpha")
    inputs = {"slip_angle": a}
    consts = FRONT_CONSTANTS.as_dict()
    x = Context({}, lambda n: inputs[n], lambda n: ca.SX(0), lambda n: ca.SX(consts[n]), ModelOptions(options))
    return float(ca.Function("c_s", [a], [x.q("c_s")])(alpha))


def _printed(alpha: float) -> float:
    """Eq. 10 as printed (with |alpha|)."""
    return abs(alpha) / ALPHA_C * (CS2 - CS1) + CS1


# ------------------------------------------------------------ (a) eq. 10
@pytest.mark.parametrize("ratio, expected", [(0.5, 0.55), (1.0, 0.80), (1.2, 0.90), (-1.2, 0.90)])
def test_c_s_follows_the_printed_line_below_and_beyond_alpha_c(ratio, expected):
    assert _printed(ratio * ALPHA_C) == pytest.approx(expected)
    assert _c_s(ratio * ALPHA_C) == pytest.approx(expected, abs=CS_SMOOTHING_TOL)


@pytest.mark.parametrize("ratio", [1.5, 2.0, math.radians(30.0) / ALPHA_C, 1.2 / ALPHA_C])
def test_c_s_is_capped_smoothly_at_one_where_the_line_exceeds_it(ratio):
    assert _printed(ratio * ALPHA_C) > 1.0
    value = _c_s(ratio * ALPHA_C)
    assert 1.0 - CS_SMOOTHING_TOL * 2 <= value <= 1.0


def test_c_s_never_exceeds_one_and_is_monotone_in_abs_alpha():
    alphas = np.linspace(0.0, 1.5, 601)
    values = np.array([_c_s(a) for a in alphas])
    assert values.max() <= 1.0
    assert np.all(np.diff(values) >= 0.0)


@pytest.mark.parametrize("ratio, expected", [(0.5, 0.55), (1.2, 0.80), (1.5, 0.80), (-1.5, 0.80), (3.0, 0.80)])
def test_saturate_option_holds_c_s_at_c_s2_beyond_alpha_c(ratio, expected):
    assert _c_s(ratio * ALPHA_C, SATURATE) == pytest.approx(expected, abs=CS_SMOOTHING_TOL)


def test_option_reaches_the_built_model():
    a_cp = {}
    for name, opts in (("line", None), ("saturate", SATURATE)):
        built = ThermalModel(options=opts).build()
        u = {"speed": 50.0, "wheel_vx": 50.0, "fz": 4000.0, "slip_angle": 1.2 * ALPHA_C,
             "ambient_temp": 25.0, "track_temp": 35.0}
        uvec = [u.get(n, 0.0) for n in built.input_names]
        q = np.asarray(built.quantities([80.0, 80.0], uvec, built.param_vector(built.default_parameters("FL")),
                                        built.constants("FL"))).ravel()
        a_cp[name] = q[built.quantity_names.index("A_cp")]
    assert a_cp["line"] / a_cp["saturate"] == pytest.approx(0.90 / 0.80, rel=1e-3)


def test_options_are_validated_and_named():
    assert ThermalModel().options[C_S_BEYOND_ALPHA_C] == CS_LINE == OPTIONS[C_S_BEYOND_ALPHA_C].default
    with pytest.raises(ModelError, match="known: c_s_beyond_alpha_c"):
        ThermalModel(options={"cs_saturation": "on"})
    with pytest.raises(ModelError, match="choose one of line, saturate"):
        ThermalModel(options={C_S_BEYOND_ALPHA_C: "clip"})
    with pytest.raises(ModelError, match="NAME=VALUE"):
        ModelOptions.parse(["c_s_beyond_alpha_c"])
    assert ModelOptions.parse([f"{C_S_BEYOND_ALPHA_C}={CS_SATURATE}"]) == ModelOptions(SATURATE)


def test_options_are_part_of_the_model_identity_and_survive_add():
    from tyrefit.model import effects

    plain, sat = ThermalModel(), ThermalModel(options=SATURATE)
    assert plain.signature() != sat.signature()
    assert sat.add(effects.get("sensor_offset")).options == ModelOptions(SATURATE)
    assert plain.with_options(SATURATE).signature() == sat.signature()
    assert plain.build() is not sat.build()


# ------------------------------------------------------------ (b) parameter file
@pytest.fixture(scope="module")
def saturating_file(tmp_path_factory):
    syn = generate(1, seed=41, model_options=SATURATE)
    root = tmp_path_factory.mktemp("cs_params")
    path = root / "stint.mcap"
    syn.write(path)
    res = fit(tio.load(path), model=ThermalModel(options=SATURATE), corners=["FL"])
    out = root / "p.yaml"
    P.write(res, out)
    return res, out


def _rewrite(src, dst, change):
    data = yaml.safe_load(src.read_text())
    change(data["model"])
    dst.write_text(yaml.safe_dump(data))
    return dst


def test_non_default_option_is_recorded_and_rebuilt_on_load(saturating_file):
    res, out = saturating_file
    data = yaml.safe_load(out.read_text())
    assert data["model"]["version"] == "2"
    assert data["model"]["options"] == SATURATE
    pf = P.load(out)
    assert pf.model.options == ModelOptions(SATURATE)
    assert pf.model.signature() == res.model.model.signature()
    assert pf.parameters("FL")["p1"].value == pytest.approx(res["FL"].value("p1"))


def test_file_without_options_loads_as_the_paper(saturating_file, tmp_path):
    _, out = saturating_file
    p = _rewrite(out, tmp_path / "plain.yaml", lambda m: m.pop("options"))
    assert P.load(p).model.options == ModelOptions()
    assert P.load(p).model.signature() == ThermalModel().signature()


def test_version_1_file_loads_with_the_saturating_c_s_it_was_fitted_with(saturating_file, tmp_path):
    _, out = saturating_file

    def to_v1(m):
        m.pop("options")
        m["version"] = "1"

    p = _rewrite(out, tmp_path / "v1.yaml", to_v1)
    assert P.load(p).model.options == ModelOptions(SATURATE)


@pytest.mark.parametrize("change, message", [
    (lambda m: m.update(options={"warp": "on"}), "model.options: unknown model option"),
    (lambda m: m.update(options={C_S_BEYOND_ALPHA_C: "clip"}), "choose one of line, saturate"),
    (lambda m: m.update(options=["saturate"]), "model.options must be a mapping"),
    (lambda m: m.update(version="9"), "model.version '?9'? is not supported"),
])
def test_bad_options_or_version_are_named(saturating_file, tmp_path, change, message):
    _, out = saturating_file
    p = _rewrite(out, tmp_path / "bad.yaml", change)
    with pytest.raises(ParamsFileError, match=message):
        P.load(p)


# ------------------------------------------------------------ (c) recovery
@pytest.fixture(scope="module")
def printed_stint(tmp_path_factory):
    syn = generate(RECOVERY_LAPS, seed=RECOVERY_SEED, car=Car(tyre=RECOVERY_TYRE), variation=RECOVERY_VARIATION)
    path = tmp_path_factory.mktemp("printed") / "stint.mcap"
    syn.write(path)
    return syn, tio.load(path)


def test_front_tyres_spend_a_substantial_share_beyond_alpha_c(printed_stint):
    syn, _ = printed_stint
    for c in ("FL", "FR"):
        share = float(np.mean(np.abs(syn.frame[f"slip_angle_{c}"].to_numpy()) > ALPHA_C))
        assert share > MIN_SHARE_ABOVE_ALPHA_C, (c, share)


def test_fit_recovers_p1_and_p3_on_every_corner_from_the_printed_equations(printed_stint):
    syn, tel = printed_stint
    assert syn.truth["model"]["options"] == {}
    res = fit(tel)
    assert sorted(res.corners) == list(sorted(CORNERS))
    for c in CORNERS:
        f = res[c]
        assert f.converged, (c, f.message)
        assert f.value("p1") == pytest.approx(TABLE1[c]["p1"], rel=P1_REL_TOL), c
        assert f.value("p3") == pytest.approx(TABLE1[c]["p3"], rel=P3_REL_TOL), c


def test_saturating_c_s_does_not_fit_the_printed_data_as_well(printed_stint):
    _, tel = printed_stint
    line = fit(tel, corners=["FL"])
    sat = fit(tel, corners=["FL"], model=ThermalModel(options=SATURATE))
    assert sat["FL"].rmse > 1.2 * line["FL"].rmse
