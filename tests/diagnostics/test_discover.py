"""Discovery (issue 14, items 6 and 7): sparse regressions of the missing tread heat and of the
missed reading, written as a Term or a Sensor.

Hidden effects are user terms and sensors defined here (not in the library).  The generator's
tread sensor noise is 0.5 degC; a discovered term that is right brings the held-out RMSE within
10 % of it.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import tyrefit.io as tio
import tyrefit.params as tparams
from tyrefit.cli import main
from tyrefit.diagnostics.discover import (CLASS_NAME, FILE_NAME, Discovery, TermSpec, discover, discover_corners,
                                          module_source, term_source)
from tyrefit.diagnostics.features import Feature, FeatureTerm, feature_library
from tyrefit.diagnostics.reading import reading_library
from tyrefit.diagnostics.sparse import stlsq
from tyrefit.exceptions import TyrefitError
from tyrefit.fitting import FitOptions, fit
from tyrefit.model import Parameter, Sensor, Term, ThermalModel
from tyrefit.model.effects import resolve
from tyrefit.model.simulate import model_inputs

NOISE = 0.5
CORNER = "FL"
FIT_LAPS = [1, 2, 3]
HOLDOUT = [4]
#: slip-angle threshold and strength of the hidden slip heat [rad], [W rad^-2 kN^-1]
ALPHA_0 = 0.1
K_SLIP = 1e6
#: the hot stretch of track [m] and its heat [W]
PATCH = (1500.0, 2100.0)
K_PATCH = 1500.0
#: strength of the hidden load-squared heat [W kN^-2]
K_LOAD = 30.0
#: the IR sensor reads high above this speed [m/s], by this much per m/s [K s m^-1]
V_GLARE = 55.0
K_GLARE = 0.08


class SlipLoadHeat(Term):
    """Heat beyond a slip-angle threshold, growing with the load: k max(|alpha| - 0.1, 0)^2 Fz."""

    name = "test_slip_load_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_slip_test", 0.0, (0.0, 1e8), "W rad^-2 kN^-1", "strength"),)

    def heat(self, x):
        ramp = x.smooth_pos(x.q("alpha_abs") - ALPHA_0, 1e-3)
        return x.p("k_slip_test") * ramp ** 2 * x.q("fz_pos") / 1000.0


class LoadSquaredHeat(Term):
    """Heat growing with the square of the vertical load: k (Fz / 1 kN)^2."""

    name = "test_load_squared_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_load_test", 0.0, (0.0, 1e4), "W kN^-2", "strength"),)

    def heat(self, x):
        return x.p("k_load_test") * (x.u("fz") / 1000.0) ** 2


class HotPatch(Term):
    """A hot stretch of track between two distances."""

    name = "test_hot_patch"
    into = {"tread": +1}
    parameters = (Parameter("k_patch_test", 0.0, (0.0, 1e5), "W", "heat on the stretch"),)

    def heat(self, x):
        s = x.u("distance")
        return x.p("k_patch_test") * 0.5 * (ca.tanh((s - PATCH[0]) / 5.0) - ca.tanh((s - PATCH[1]) / 5.0))


class SpeedGlare(Sensor):
    """The IR sensor reads high at speed: y = T + k max(speed - 55 m/s, 0) (an effect in the reading)."""

    name = "test_speed_glare"
    parameters = (Parameter("k_glare_test", 0.0, (0.0, 1.0), "K s m^-1", "reading error per m/s above 55 m/s"),)

    def output(self, x, signal):
        return signal + x.p("k_glare_test") * x.smooth_pos(x.u("speed") - V_GLARE, 0.5)


def _stint(synth_cache, extra):
    path, syn = synth_cache(4, seed=3, extra_terms=extra)
    tel = tio.load(path)
    base = fit(tel, corners=[CORNER], laps=FIT_LAPS)
    return path, tel, base


def _discovered(synth_cache, tmp_path_factory, extra, label):
    """(path, telemetry, Discovery) of FL on a 4-lap stint hiding ``extra``, discovered.py in a fresh folder."""
    path, tel, base = _stint(synth_cache, extra)
    out = tmp_path_factory.mktemp(f"discover_{label}")
    return path, tel, discover(tel, base, CORNER, fit_laps=FIT_LAPS, holdout_laps=HOLDOUT, out_dir=out)


@pytest.fixture(scope="module")
def slip_case(synth_cache, tmp_path_factory):
    return _discovered(synth_cache, tmp_path_factory, [(SlipLoadHeat(), {"k_slip_test": K_SLIP})], "slip")


def test_slip_load_heat_is_discovered_refitted_and_kept(slip_case):
    _, _, d = slip_case
    assert isinstance(d, Discovery)
    assert d.kept, d.why
    assert {"slip_angle", "fz"} <= set(d.channels), d.expression
    assert "alpha_abs" in d.expression and "fz_pos" in d.expression
    assert d.holdout_rmse_C <= 1.1 * NOISE, d
    assert d.baseline_holdout_rmse_C > 1.5 * NOISE
    assert d.features == ("alpha_ramp2_sq_load",), d.features
    # a heat-balance effect stays a tread heat: its heat explains the reading better than any sensor form
    assert d.kind == "term", d.form_cv_error_C
    assert d.form_cv_error_C["term"] < d.form_cv_error_C["sensor"]
    assert d.coefficients["k_alpha_ramp2_sq_load"] == pytest.approx(K_SLIP, rel=0.1)
    assert d.coefficients["alpha_ramp2_sq_load_th"] == pytest.approx(ALPHA_0, abs=0.005)
    summary = d.summary()
    for key in ("expression", "file", "class", "refit_rmse_C", "holdout_rmse_C"):
        assert key in summary
    assert summary["class"] == CLASS_NAME


def _fit_with_cli(path, d, tmp_path, capsys):
    """``tyrefit fit PATH --laps 1-3 --add FILE:Discovered -o p.yaml`` with p.yaml in the folder above the
    term's (a parameter file loads terms from its folder or below): must exit 0; the parameter file."""
    out = Path(d.file).parent.parent / f"{tmp_path.name}.yaml"
    try:
        main(["fit", str(path), "--corners", CORNER, "--laps", "1-3", "--add", f"{d.file}:{CLASS_NAME}",
              "-o", str(out)])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    _, err = capsys.readouterr()
    assert code == 0, err
    return out


def test_written_term_loads_and_fits_through_the_cli(slip_case, tmp_path, capsys):
    path, tel, d = slip_case
    assert d.file is not None and d.file.endswith(FILE_NAME)
    term = resolve(f"{d.file}:{CLASS_NAME}")
    assert isinstance(term, Term) and not isinstance(term, Sensor) and term.name == f"discovered_{CORNER}"
    # the written defaults are the refitted values
    assert {p.name: p.value for p in term.parameters} == pytest.approx(d.coefficients)
    out = _fit_with_cli(path, d, tmp_path, capsys)
    assert out.is_file()


@pytest.fixture(scope="module")
def glare_case(synth_cache, tmp_path_factory):
    return _discovered(synth_cache, tmp_path_factory, [(SpeedGlare(), {"k_glare_test": K_GLARE})], "glare")


def test_sensor_reading_effect_is_discovered_as_a_sensor(glare_case):
    """An IR sensor reading high by k (speed - v0)+: the sensor form wins the lap-wise cross-validation,
    its coefficient and threshold come back, and the held-out laps fall to the noise floor."""
    _, _, d = glare_case
    assert d.kind == "sensor", d.form_cv_error_C
    assert d.form_cv_error_C["sensor"] < d.form_cv_error_C["term"] < d.form_cv_error_C["none"]
    assert d.kept, d.why
    assert d.channels == ("speed",), d.expression
    assert d.features == ("speed_ramp1",), d.features
    assert d.coefficients["k_speed_ramp1"] == pytest.approx(K_GLARE, rel=0.1)
    assert d.coefficients["speed_ramp1_th"] == pytest.approx(V_GLARE, abs=1.0)
    assert d.baseline_holdout_rmse_C > 1.5 * NOISE
    assert d.holdout_rmse_C <= 1.1 * d.noise_floor_C, d
    assert d.holdout_rmse_C <= 1.1 * NOISE, d
    summary = d.summary()
    for key in ("expression", "file", "class", "refit_rmse_C", "holdout_rmse_C", "kept", "why"):
        assert key in summary
    assert summary["kind"] == "sensor" and summary["class"] == CLASS_NAME
    assert d.describe().startswith(f"corner {CORNER}: reading = T_tread + k_speed_ramp1")


def test_written_sensor_loads_through_add_and_fits(glare_case, tmp_path, capsys):
    """DIR/discovered.py holds a Sensor that ``--add`` (resolve) loads and ``tyrefit fit`` refits."""
    path, tel, d = glare_case
    assert d.file is not None and d.file.endswith(FILE_NAME)
    sensor = resolve(f"{d.file}:{CLASS_NAME}")
    assert isinstance(sensor, Sensor) and sensor.name == f"discovered_{CORNER}"
    assert {p.name: p.value for p in sensor.parameters} == pytest.approx(d.coefficients)
    res = fit(tel, model=ThermalModel().add(sensor), corners=[CORNER], laps=FIT_LAPS)[CORNER]
    assert res.converged
    assert res.params["k_speed_ramp1"].value == pytest.approx(K_GLARE, rel=0.1)
    assert res.rmse <= 1.1 * NOISE
    out = _fit_with_cli(path, d, tmp_path, capsys)
    pf = tparams.load(out, trust_terms=True)
    assert [s.name for s in pf.model.sensors] == [f"discovered_{CORNER}"]
    assert pf.parameters(CORNER)["k_speed_ramp1"].value == pytest.approx(K_GLARE, rel=0.1)


def test_load_squared_heat_is_discovered(synth_cache):
    _, tel, base = _stint(synth_cache, [(LoadSquaredHeat(), {"k_load_test": K_LOAD})])
    d = discover(tel, base, CORNER, fit_laps=FIT_LAPS, holdout_laps=HOLDOUT)
    assert d.kept, d.why
    assert d.channels == ("fz",), d.expression
    assert d.features == ("load_sq",)
    assert d.coefficients["k_load_sq"] == pytest.approx(K_LOAD, rel=0.1)
    assert d.holdout_rmse_C <= 1.1 * NOISE, d


def test_several_corners_share_one_file(synth_cache, tmp_path):
    path, _ = synth_cache(4, seed=3, extra_terms=[(SlipLoadHeat(), {"k_slip_test": K_SLIP})])
    tel = tio.load(path)
    base = fit(tel, corners=["FL", "RR"], laps=FIT_LAPS)
    found = discover_corners(tel, base, ["FL", "RR"], fit_laps=FIT_LAPS, holdout_laps=HOLDOUT, out_dir=tmp_path)
    assert set(found) == {"FL", "RR"}
    for c, d in found.items():
        assert d.kept, (c, d.why)
        assert d.file == str(tmp_path / FILE_NAME)
        assert d.class_name == f"{CLASS_NAME}{c}"
        term = resolve(f"{d.file}:{d.class_name}")
        assert term.name == f"discovered_{c}"
        assert d.summary()["class"] == d.class_name
        assert "Q_discovered" in d.describe()


def test_hot_stretch_of_track_is_discovered_by_position(synth_cache, tmp_path):
    _, tel, base = _stint(synth_cache, [(HotPatch(), {"k_patch_test": K_PATCH})])
    d = discover(tel, base, CORNER, fit_laps=FIT_LAPS, holdout_laps=HOLDOUT, out_dir=tmp_path)
    assert d.kept, d.why
    assert d.kind == "term", d.form_cv_error_C
    assert d.channels == ("distance",), d.expression
    assert d.holdout_rmse_C <= 1.1 * NOISE, d
    (name,) = d.features
    assert name.startswith("patch")
    assert d.coefficients[f"{name}_from"] == pytest.approx(PATCH[0], abs=30.0)
    assert d.coefficients[f"{name}_to"] == pytest.approx(PATCH[1], abs=30.0)
    assert d.coefficients[f"k_{name}"] == pytest.approx(K_PATCH, rel=0.1)


def test_clean_data_keeps_nothing_and_held_out_laps_refuse_a_forced_term(synth_cache):
    _, tel, base = _stint(synth_cache, [])
    d = discover(tel, base, CORNER, fit_laps=FIT_LAPS, holdout_laps=HOLDOUT)
    assert not d.kept
    assert d.why
    forced = discover(tel, base, CORNER, fit_laps=FIT_LAPS, holdout_laps=HOLDOUT, min_cv_share=0.0)
    assert not forced.kept
    assert forced.features, "with no cross-validation gate the best support is refitted"
    assert "held-out" in forced.why
    assert forced.file is None


N_STATES = 500
#: tread and carcass temperatures the written classes are compared at [degC]
STATES = np.column_stack([np.full(N_STATES, 90.0), np.full(N_STATES, 85.0)])


def _along(built, tel, fn="flows"):
    """``built.flows`` (or ``built.output``) along the first samples of ``tel`` at ``STATES``."""
    params = built.default_parameters(CORNER)
    U = model_inputs(built, tel, CORNER)[:N_STATES]
    return np.asarray(getattr(built, fn).map(N_STATES)(STATES.T, U.T, built.param_vector(params),
                                                        built.constants(CORNER))).T


def _unit_spec(features, kind):
    coef = {f"k_{f.name}": 1.0 for f in features}
    values = {**coef, **{sp.name: sp.value for f in features for sp in f.shape}}
    return TermSpec(CORNER, tuple(features), values, {k: (-10.0, 10.0) for k in coef}, kind)


def _summed(features, tel):
    """The sum of the features (unit coefficients) as the regression evaluates them (FeatureTerm flows)."""
    built = ThermalModel().add(*[FeatureTerm(f) for f in features]).build(compile=False)
    return _along(built, tel)[:, [built.term_names.index(FeatureTerm(f).name) for f in features]].sum(axis=1)


def test_feature_values_are_the_written_terms_values(synth_cache, tmp_path):
    """The regression's numbers are what the generated term computes (same flows call), and what the
    generated sensor adds to the reading; one file holds both kinds."""
    path, _ = synth_cache(1, seed=5)
    tel = tio.load(path)
    lib = {f.name: f for f in feature_library(4572.87)}
    rlib = {f.name: f for f in reading_library(4572.87)}
    heat = _unit_spec([lib["alpha_ramp1_sq_load"], lib["patch3w2"], lib["conv_loss"]], "term")
    reading = _unit_spec([rlib["speed_ramp1"], rlib["track_diff"], rlib["kappa_ramp0"]], "sensor")
    file = tmp_path / FILE_NAME
    file.write_text(term_source(CORNER, heat.features, heat.values, heat.bounds, "test"))
    written = resolve(f"{file}:{CLASS_NAME}")
    disc = ThermalModel().add(written).build(compile=False)
    np.testing.assert_allclose(_along(disc, tel)[:, disc.term_names.index(written.name)],
                               _summed(heat.features, tel), rtol=1e-12, atol=1e-9)
    both = tmp_path / "both.py"
    both.write_text(module_source([(heat, "DiscoveredFL"), (reading, "DiscoveredFR")], "test"))
    term, sensor = resolve(f"{both}:DiscoveredFL"), resolve(f"{both}:DiscoveredFR")
    assert isinstance(term, Term) and isinstance(sensor, Sensor)
    offset = _along(ThermalModel().add(sensor).build(compile=False), tel, "output")[:, 0] - STATES[:, 0]
    np.testing.assert_allclose(offset, _summed(reading.features, tel), rtol=1e-12, atol=1e-9)


def test_tread_response_is_the_tread_lag_and_the_form_margin():
    """The tread form's answer in the reading: a heat step through m c T' = Q - G T is Q/G (1 - exp(-G t/(m c)));
    a form whose error is more than FORM_MARGIN times the other's is not a contender."""
    from types import SimpleNamespace

    from tyrefit.diagnostics.reading import FORM_MARGIN, FormChoice, tread_response

    t = np.arange(0.0, 20.0, 0.02)
    G, mc = 50.0, 150.0
    fake = SimpleNamespace(t=t, conductance=np.full(t.size, G), heat_capacity=mc, carcass_conductance=0.0,
                           carcass_capacity=1e4, segs=[np.arange(t.size)])
    dT = tread_response(fake, np.full((t.size, 1), 100.0))[:, 0]
    np.testing.assert_allclose(dT, 100.0 / G * (1.0 - np.exp(-G * t / mc)), atol=1e-9)
    assert FormChoice("sensor", {"term": 2.2 * FORM_MARGIN, "sensor": 2.0}, 5.0).contenders() == ("sensor",)
    assert FormChoice("term", {"term": 1.0, "sensor": 1.2 * FORM_MARGIN}, 5.0).contenders() == ("term",)
    assert FormChoice("term", {"term": 1.0, "sensor": 0.9 * FORM_MARGIN}, 5.0).contenders() == ("term", "sensor")
    three = FormChoice("carcass", {"term": 1.4 * FORM_MARGIN, "carcass": 1.0, "sensor": 0.9 * FORM_MARGIN}, 5.0)
    assert three.contenders() == ("carcass", "sensor")
    assert three.summary() == {"term": 1.4 * FORM_MARGIN, "carcass": 1.0, "sensor": 0.9 * FORM_MARGIN, "none": 5.0}


def test_stlsq_recovers_a_sparse_law():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(2000, 12))
    truth = np.zeros(12)
    truth[[2, 7]] = [1.5, -0.8]
    b = A @ truth + rng.normal(0, 0.05, 2000)
    coef = stlsq(A, b, 0.1)
    assert np.flatnonzero(coef).tolist() == [2, 7]
    np.testing.assert_allclose(coef[[2, 7]], truth[[2, 7]], atol=0.01)


def test_feature_source_and_bad_expression():
    f = Feature("ramp", 'x.smooth_pos(x.q("alpha_abs") - {th}, 0.005)', "rad", "slip_load", ("slip_angle",),
                (Parameter("th", 0.1, (0.0, 0.4), "rad"),))
    assert f.source() == 'x.smooth_pos(x.q("alpha_abs") - 0.1, 0.005)'
    assert f.source(symbolic=True) == 'x.smooth_pos(x.q("alpha_abs") - x.p("th"), 0.005)'
    bad = Feature("bad", "open('x')", "1", "flow", ())
    with pytest.raises(TyrefitError, match="feature expression"):
        ThermalModel().add(FeatureTerm(bad)).build(compile=False)


@pytest.mark.parametrize("fit_laps, holdout, phrase", [
    ([1, 2], [2], "both fitted and held out"),
    ([1], [], "at least one"),
    ([1], [9], "not in the recording"),
    ([2], [1], "after the first fit lap"),
])
def test_bad_lap_choices_are_refused(synth_cache, fit_laps, holdout, phrase):
    path, _ = synth_cache(2, seed=6)
    tel = tio.load(path)
    base = fit(tel, corners=[CORNER])
    with pytest.raises(TyrefitError, match=phrase):
        discover(tel, base, CORNER, fit_laps=fit_laps, holdout_laps=holdout)


def test_diagnose_discover_writes_the_term_json_and_report(synth_cache, tmp_path, capsys):
    """``tyrefit diagnose --discover DIR``: the JSON carries corners.FL.discovered, the report shows it,
    and the class it names is the one written to DIR/discovered.py."""
    import json

    path, _, _ = _stint(synth_cache, [(HotPatch(), {"k_patch_test": K_PATCH})])
    params = tmp_path / "base.yaml"
    for args in (["fit", str(path), "--corners", CORNER, "--laps", "1-3", "-o", str(params)],
                 ["diagnose", str(path), "--params", str(params), "--no-stability", "--discover",
                  str(tmp_path / "found"), "--json", str(tmp_path / "d.json"), "--report", str(tmp_path / "r.html")]):
        try:
            main(args)
        except SystemExit as exc:
            assert exc.code in (0, None), capsys.readouterr().err
    out = capsys.readouterr().out
    disc = json.loads((tmp_path / "d.json").read_text())["corners"][CORNER]["discovered"]
    assert disc["kept"] is True and disc["fit_laps"] == FIT_LAPS and disc["holdout_laps"] == HOLDOUT
    assert disc["kind"] == "term"
    assert 'x.u("distance")' in disc["expression"]
    assert disc["holdout_rmse_C"] <= 1.1 * NOISE
    assert disc["file"] == str(tmp_path / "found" / FILE_NAME) and disc["class"] == f"Discovered{CORNER}"
    assert resolve(f"{disc['file']}:{disc['class']}").name == f"discovered_{CORNER}"
    assert f"--add {disc['file']}:{disc['class']}" in " ".join(out.split())
    assert "<b>Discovery</b>" in (tmp_path / "r.html").read_text()


def test_held_out_laps_that_leave_none_to_fit_are_named():
    from types import SimpleNamespace

    from tyrefit.diagnostics.diagnose import discovery_laps

    tel = SimpleNamespace(meta=SimpleNamespace(laps=[SimpleNamespace(lap=k, complete=True) for k in (1, 2, 3)]),
                          lap_numbers=[1, 2, 3])
    assert discovery_laps(tel, [3]) == ([1, 2], [3])
    assert discovery_laps(tel) == ([1, 2], [3])
    with pytest.raises(TyrefitError, match=r"--holdout-laps 1, 2, 3: no lap is left to fit \(discovery fits the "
                                           r"complete laps before the first held-out one; the recording's complete "
                                           r"laps: 1, 2, 3\); hold out fewer or later laps, e\.g\. --holdout-laps 3"):
        discovery_laps(tel, [1, 2, 3])


class RunawayHeat(Term):
    """A tread heat that grows exponentially with the tread temperature: at k = 1e4 W the model leaves
    its range within a second (non-finite temperatures), at k = 0 it is the baseline."""

    name = "test_runaway_heat"
    into = {"tread": +1}
    parameters = (Parameter("k_runaway", 0.0, (-1e6, 1e6), "W", "strength"),)

    def heat(self, x):
        return x.p("k_runaway") * ca.exp(x.T_tread / 2.0)


def test_a_refit_whose_start_leaves_the_model_range_starts_again_smaller(synth_cache):
    from tyrefit.diagnostics.judge import START_SCALES, refit
    from tyrefit.exceptions import FitSetupError

    _, tel, base = _stint(synth_cache, [])
    fm = base.fitted
    start = {"k_runaway": 1e4}
    with pytest.raises(FitSetupError, match="non-finite temperatures at the starting values"):
        fit(tel, model=fm.model.add(RunawayHeat()).build(), corners=[CORNER], laps=FIT_LAPS,
            options=FitOptions(fix=fm.held(CORNER), start={**fm.values(CORNER), **start}, estimate_tread0=True))
    assert START_SCALES[-1] == 0.0
    values, _, rmse, hold, _, series = refit(tel, fm, CORNER, RunawayHeat(), start, FIT_LAPS, HOLDOUT, {"k_runaway"})
    # from a start of 0 the solver keeps the heat small and the fit near the baseline's, instead of failing
    assert abs(values["k_runaway"]) * math.exp(120.0 / 2.0) < 1e3
    assert rmse < 1.1 * base[CORNER].rmse
    assert math.isfinite(hold) and len(series["time"]) == len(series["residual"]) > 0


def test_forms_that_explain_the_reading_equally_well_go_to_the_simpler():
    """choose_form: a later form (carcass, then sensor) wins only when its cross-validated error is FORM_TIE
    below the form chosen before it; the errors are those of a least-squares fit of each form's feature."""
    from types import SimpleNamespace

    from tyrefit.diagnostics.reading import FORM_TIE, choose_form
    from tyrefit.diagnostics.sparse import RegressionData

    rng = np.random.default_rng(4)
    n = 3000
    laps = np.repeat([1, 2, 3], n // 3)
    signal = np.sin(np.linspace(0.0, 40.0, n))
    target = signal + rng.normal(0.0, 0.1, n)
    reading = SimpleNamespace(target=target, laps=laps, absorbed=np.zeros((n, 0)))

    def form(noise: float):
        column = (signal + rng.normal(0.0, noise, n))[:, None] if noise >= 0 else np.zeros((n, 1))
        return SimpleNamespace(data=lambda feats: RegressionData(column, target, laps, np.zeros((n, 0)))), ["f"]

    near = choose_form(reading, {"term": form(0.02), "carcass": form(0.0), "sensor": form(0.5)})
    assert near.errors["carcass"] < near.errors["term"] < (1 + FORM_TIE) * near.errors["carcass"]
    assert near.kind == "term"
    far = choose_form(reading, {"term": form(0.3), "carcass": form(0.0), "sensor": form(0.5)})
    assert far.errors["carcass"] < (1 - FORM_TIE) * far.errors["term"]
    assert far.kind == "carcass"
    assert far.errors["sensor"] > far.errors["term"] and far.cv_error_empty_C > far.errors["sensor"]
