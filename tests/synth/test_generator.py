"""The synthetic generator: calibrated tread temperatures, reproducibility, effects, the bundled lap."""

from pathlib import Path

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.model import effects
from tyrefit.model.simulate import simulate
from tyrefit.synth.generator import SensorSpec, generate, parse_effects

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def stint():
    return generate(3, seed=1)


def test_push_laps_run_the_treads_in_the_calibrated_range(stint):
    f = stint.truth["figures"]
    means = {c: np.mean(v) for c, v in f["tread_lap_mean_C"].items()}
    # FL, RL, RR run at about 80 degC lap means; Catalunya runs clockwise, so FR (mostly the inside
    # front) is cooler
    outer = [means[c] for c in ("FL", "RL", "RR")]
    assert 75.0 <= np.mean(outer) <= 100.0, means
    assert all(70.0 <= m <= 100.0 for m in outer), means
    assert 50.0 <= means["FR"] <= 100.0
    assert 110.0 <= max(f["tread_peak_C"].values()) <= 130.0, f["tread_peak_C"]


def test_f1_like_lap(stint):
    f = stint.truth["figures"]
    assert all(75.0 <= t <= 85.0 for t in f["lap_times_s"])
    assert 3.5 <= f["peak_lateral_g"] <= 5.0
    assert 300.0 <= f["top_speed_kmh"] <= 360.0


def test_reproducible_from_the_seed_and_different_across_seeds():
    a = generate(1, seed=7)
    b = generate(1, seed=7)
    c = generate(1, seed=8)
    np.testing.assert_array_equal(a.frame["tread_temp_FL"].to_numpy(), b.frame["tread_temp_FL"].to_numpy())
    assert not np.allclose(np.nan_to_num(a.frame["tread_temp_FL"].to_numpy()[:500]),
                           np.nan_to_num(c.frame["tread_temp_FL"].to_numpy()[:500]))


def test_sensor_rate_noise_and_dropouts():
    syn = generate(1, seed=3, sensor=SensorSpec(noise_C=0.5, rate_hz=20.0, dropout_share=0.05))
    col = syn.frame["tread_temp_RR"].to_numpy()
    have = np.isfinite(col)
    assert have.sum() == pytest.approx(len(col) / 5 * 0.95, rel=0.02)
    truth = syn.states["RR"]["sensor"].to_numpy()
    noise = col[have] - truth[have]
    assert np.std(noise) == pytest.approx(0.5, rel=0.05) and abs(np.mean(noise)) < 0.05


def test_effect_magnitudes_and_names():
    assert parse_effects(["sensor_lag=0.25", "brake_heat"]) == {"sensor_lag": 0.25, "brake_heat": 0.01}
    from tyrefit.exceptions import ModelError

    with pytest.raises(ModelError, match="did you mean sensor_lag"):
        parse_effects(["sensor_lug"])
    syn = generate(1, seed=2, effects={"sensor_offset": 2.0})
    assert syn.truth["effects"]["sensor_offset"]["parameters"]["sensor_offset"] == 2.0
    diff = syn.states["FL"]["sensor"] - syn.states["FL"]["tread"]
    np.testing.assert_allclose(diff.to_numpy(), 2.0, atol=1e-9)


def test_every_library_effect_is_neutral_by_default_and_acts_at_its_magnitude():
    base = generate(1, seed=5)
    for name in effects.names():
        syn = generate(1, seed=5, effects={name: effects.effect_class(name).neutral or 0.0})
        d0 = np.abs(syn.states["RL"]["sensor"] - base.states["RL"]["sensor"]).max()
        assert d0 < 0.01, name  # switched off: the baseline (sensor lag at 0.1 ms: not quite zero)
        on = generate(1, seed=5, effects=[name])
        assert np.abs(on.states["RL"]["sensor"] - base.states["RL"]["sensor"]).max() > 0.1, name


def test_bundled_lap_simulates_in_a_plausible_range():
    tel = tio.load(REPO / "telemetry" / "lap.mcap")
    for c in ("FL", "FR", "RL", "RR"):
        sim = simulate(tel, c)  # Table 1 parameters, carcass starting at the first tread reading
        assert 40.0 < sim.tread.min() and sim.tread.max() < 140.0, c
        rate = np.abs(np.diff(sim.carcass) / np.diff(sim.time))
        assert rate.max() < 1.0 and np.ptp(sim.carcass) < 20.0, c
