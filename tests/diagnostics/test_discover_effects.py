"""Discovery with the composed library on effects outside every library (issue 24's acceptance, in part).

The effects are written in ``discovery_effects.py`` beside this file, never in tyrefit/.  Each stint:
4 laps of the bundled generator (every lap driven differently), IR at 50 Hz with 0.5 degC noise,
the baseline fitted on laps 1-3, ``diagnose`` with discovery holding lap 4 out.  The suite runs a front
and a rear corner to keep its time; ``benchmarks/bench_discover_effects.py`` runs every effect on all
four corners, and five clean seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.diagnostics import diagnose
from tyrefit.fitting import fit
from tyrefit.report.plots import holdout_figure

from .discovery_effects import EFFECTS, GENERATOR

#: a front and a rear corner (the benchmark runs all four)
CORNERS = ("FL", "RR")
NOISE = 0.5
#: a discovered term must bring the held-out RMSE within this share of the noise floor
WITHIN = 0.12
SEED = 21
#: one effect of each family the hand-written lists missed, and the carcass-side one
SUITE_EFFECTS = ("speed_partition", "worn_conduction", "sqrt_flash", "carcass_flex")
CLEAN_SEEDS = (101, 102)


@pytest.fixture(scope="module")
def diagnosed(synth_cache, tmp_path_factory):
    """label -> Diagnosis, each stint generated once (session cache) and diagnosed once."""
    out = {}

    def get(label: str, seed: int, extra):
        if label not in out:
            path, _ = synth_cache(4, seed=seed, extra_terms=extra, **GENERATOR.get(label, {}))
            tel = tio.load(path)
            base = fit(tel, laps=[1, 2, 3], corners=CORNERS)
            out[label] = diagnose(tel, base, corners=CORNERS, stability=False,
                                  discover=tmp_path_factory.mktemp(label), holdout_laps=[4])
        return out[label]

    return get


@pytest.mark.parametrize("name", SUITE_EFFECTS)
def test_effect_outside_the_library_is_discovered_to_the_noise_floor(diagnosed, name):
    family, extra = EFFECTS[name]
    diag = diagnosed(name, SEED, extra)
    for c in CORNERS:
        cd = diag[c]
        d = cd.discovered
        assert cd.verdict != "clean", (c, cd.reasoning)
        assert d is not None and d.features, (c, cd.advice)
        # strong enough to matter
        assert d.baseline_holdout_rmse_C >= 1.5 * NOISE, (c, d.baseline_holdout_rmse_C)
        assert d.kept, (c, d.why)
        assert d.holdout_rmse_C <= (1 + WITHIN) * d.noise_floor_C, (c, d.describe())
        lib = d.library["term"]
        assert lib["generated"] > lib["surviving"] > 0, d.library
        summary = d.summary()
        assert set(summary["units"]) == set(d.coefficients)
        assert summary["law"][0].startswith(d.law_lhs)
        assert all(np.isfinite(v) for v in summary["coefficients"].values())
        # the report's figure: the held-out residual before and after
        before, after = (np.asarray(d.holdout_series[k]["residual"]) for k in ("baseline", "discovered"))
        assert np.sqrt(np.mean(after ** 2)) < np.sqrt(np.mean(before ** 2))
    assert holdout_figure(diag["FL"].discovered) is not None


def test_sensor_driven_by_a_flow_is_written_as_a_sensor_that_reads_the_flow(diagnosed):
    diag = diagnosed("sqrt_flash", SEED, EFFECTS["sqrt_flash"][1])
    kinds = {c: diag[c].discovered.kind for c in CORNERS}
    # the flash temperature is written as a sensor
    assert set(kinds.values()) == {"sensor"}, kinds
    d = diag["FL"].discovered
    assert d.summary()["classes"][0] == "DiscoveredFL"


def test_a_carcass_heat_with_the_carcass_measured_is_written_into_the_carcass(diagnosed):
    from tyrefit.model.effects import resolve

    diag = diagnosed("carcass_flex", SEED, EFFECTS["carcass_flex"][1])
    for c in CORNERS:
        d = diag[c].discovered
        assert d.kind == "carcass", (c, d.form_cv_error_C)
        # in the reading's space the carcass form beats a tread heat and a sensor offset
        errors = d.form_cv_error_C
        assert errors["carcass"] < min(errors["term"], errors["sensor"]) < errors["none"]
        assert d.law[0].startswith("Q_carcass = ")
        term = resolve(f"{d.file}:{d.class_name}")
        assert term.into == {"carcass": +1}


@pytest.mark.parametrize("seed", CLEAN_SEEDS)
def test_clean_data_discovers_nothing_and_stays_clean(diagnosed, seed):
    diag = diagnosed(f"clean_{seed}", seed, [])
    for c in CORNERS:
        cd = diag[c]
        assert cd.verdict == "clean", (c, cd.reasoning)
        d = cd.discovered
        assert d is not None and not d.kept, (c, d.describe())
