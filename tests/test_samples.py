"""The shipped sample files: what they hold, and the truth behind the mystery stint (kept here only)."""

import runpy
from pathlib import Path

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.diagnostics import diagnose
from tyrefit.fitting import fit

REPO = Path(__file__).resolve().parents[1]
#: the effect hidden in telemetry/mystery_5laps.mcap, at its default magnitude
MYSTERY_EFFECT = "track_temp_profile"
MYSTERY_SEED = 303


def test_mystery_file_says_nothing_of_the_effect():
    raw = (REPO / "telemetry" / "mystery_5laps.mcap").read_bytes()
    for word in (b"profile", b"effect", b"truth"):
        assert word not in raw
    tel = tio.load(REPO / "telemetry" / "mystery_5laps.mcap")
    assert tel.meta.provenance["seed"] == str(MYSTERY_SEED)
    assert "generator" in tel.meta.provenance


def test_mystery_is_what_the_generator_makes_with_the_hidden_effect():
    from tyrefit.synth.generator import generate, quantized

    syn = generate(5, seed=MYSTERY_SEED, effects={MYSTERY_EFFECT: None})
    tel = tio.load(REPO / "telemetry" / "mystery_5laps.mcap")
    q = quantized(syn.frame)
    for c in ("FL", "RR"):
        rows = tel.mask("tread_temp", c)
        want = q[f"tread_temp_{c}"].to_numpy()
        np.testing.assert_allclose(tel.channel("tread_temp", c)[rows], want[np.isfinite(want)], atol=1e-9)


def test_mystery_is_diagnosed():
    tel = tio.load(REPO / "telemetry" / "mystery_5laps.mcap")
    base = fit(tel, laps=[1, 2, 3, 4], corners=["FR", "RL"])
    diag = diagnose(tel, base, stability=False, refit_top=1)
    for c in ("FR", "RL"):
        assert diag[c].missing_effect
        assert diag[c].candidates[0].name == MYSTERY_EFFECT


def test_baseline_samples_fit_to_the_noise():
    for name in ("lap.mcap", "stint_5laps.mcap"):
        tel = tio.load(REPO / "telemetry" / name)
        res = fit(tel, corners=["FL"])
        assert abs(res["FL"].rmse - 0.5) < 0.03, name


def test_make_samples_script_is_importable():
    mod = runpy.run_path(str(REPO / "scripts" / "make_samples.py"), run_name="not_main")
    assert mod["MYSTERY_SEED"] == MYSTERY_SEED


#: the effect in telemetry/unknown_4laps.mcap is defined only in scripts/make_samples.py, outside the
#: library: a heat that grows with the slip angle beyond 0.1 rad and with the load
UNKNOWN_SEED = 404


def test_unknown_is_what_the_script_makes():
    mod = runpy.run_path(str(REPO / "scripts" / "make_samples.py"), run_name="not_main")
    assert mod["UNKNOWN_SEED"] == UNKNOWN_SEED
    assert tio.load(REPO / "telemetry" / "unknown_4laps.mcap").meta.provenance["seed"] == str(UNKNOWN_SEED)


def test_unknown_is_not_explained_by_the_library_and_discovery_finds_it(tmp_path):
    """No library effect reaches the noise floor; the discovered term uses the slip angle and the load,
    and brings the held-out lap to within 10 % of the floor."""
    tel = tio.load(REPO / "telemetry" / "unknown_4laps.mcap")
    base = fit(tel, laps=[1, 2, 3], corners=["FL", "RR"])
    diag = diagnose(tel, base, stability=False, refit_top=2, discover=tmp_path / "found")
    for c in ("FL", "RR"):
        cd = diag[c]
        assert cd.verdict in ("partly_explained", "unexplained"), (c, cd.verdict)
        assert any("not explained by any effect in the library" in a for a in cd.advice), cd.advice
        d = cd.discovered
        assert d.kept, d.why
        assert d.fit_laps == (1, 2, 3) and d.holdout_laps == (4,)
        assert 'x.q("alpha_abs")' in d.expression and 'x.q("fz_pos")' in d.expression, d.expression
        assert d.holdout_rmse_C <= 1.1 * cd.noise_floor_C, (d.holdout_rmse_C, cd.noise_floor_C)
    assert (tmp_path / "found" / "discovered.py").is_file()
