"""Fit options: several runs sharing parameters, a measured carcass temperature, a robust loss."""

import numpy as np
import pytest
import yaml

import tyrefit.io as tio
from tyrefit import params as P
from tyrefit.fitting import fit
from tyrefit.synth.generator import SensorSpec


def test_two_runs_share_parameters_each_with_its_own_initial_carcass(synth_cache, tmp_path):
    a, sa = synth_cache(1, seed=41, carcass0=70.0)
    b, sb = synth_cache(1, seed=42, carcass0=95.0)
    res = fit([tio.load(a), tio.load(b)], corners=["FL", "RL"])
    for c in ("FL", "RL"):
        f = res[c]
        assert [round(s["carcass_temp_C"]) for s in f.initial_states] == pytest.approx([70, 95], abs=2)
        assert f.value("p1") == pytest.approx(sa.truth["parameters"][c]["p1"], rel=0.02)
        assert f.correlation_names[-2:] == ["carcass0[1]", "carcass0[2]"]
    out = tmp_path / "p.yaml"
    P.write(res, out)
    data = yaml.safe_load(out.read_text())
    assert len(data["corners"]["FL"]["runs"]) == 2
    assert len(data["provenance"]["inputs"]) == 2


def test_measured_carcass_temperature_joins_the_residual(synth_cache):
    spec = SensorSpec(carcass=True, carcass_rate_hz=10.0, carcass_noise_C=1.0)
    path, syn = synth_cache(1, seed=43, sensor=spec, carcass0=90.0, params={"FR": {"p2": 0.006}})
    tel = tio.load(path)
    assert tel.has("carcass_temp", "FR")
    with_c = fit(tel, corners=["FR"])["FR"]
    # without the carcass channel the initial carcass is far less certain
    tel_no = tio.load(path)
    tel_no.data = tel_no.data.drop(columns=[c for c in tel_no.data.columns if c.startswith("carcass_temp")])
    tel_no.measured = tel_no.measured.drop(columns=[c for c in tel_no.measured.columns
                                                    if c.startswith("carcass_temp")])
    without = fit(tel_no, corners=["FR"])["FR"]
    i = with_c.correlation_names.index("carcass0")
    j = without.correlation_names.index("carcass0")
    se_with = np.sqrt(with_c.covariance[i, i])
    se_without = np.sqrt(without.covariance[j, j])
    assert se_with < 0.5 * se_without
    assert with_c.value("carcass0") == pytest.approx(90.0, abs=1.0)
    assert abs(with_c.value("p2") - 0.006) < 0.003


def test_robust_loss_resists_sensor_spikes(synth_cache):
    path, syn = synth_cache(1, seed=44)
    tel = tio.load(path)
    rows = np.flatnonzero(tel.mask("tread_temp", "RL"))
    rng = np.random.default_rng(0)
    spikes = rng.choice(rows, size=rows.size // 50, replace=False)  # 2 % of readings: +40 degC glitches
    col = tel.data.columns.get_loc("tread_temp_RL")
    tel.data.iloc[spikes, col] += 40.0
    truth = syn.truth["parameters"]["RL"]
    plain = fit(tel, corners=["RL"])["RL"]
    robust = fit(tel, corners=["RL"], loss="soft_l1", f_scale=1.0)["RL"]
    err_plain = abs(plain.value("p1") / truth["p1"] - 1)
    err_robust = abs(robust.value("p1") / truth["p1"] - 1)
    assert err_robust < 0.02 and err_robust < 0.5 * err_plain


def test_fit_carries_the_state_across_a_cut_gap(synth_cache, tmp_path):
    """A 3 s hole in the force channels cuts the recording in two segments; the fit carries the
    thermal state across the cut and still recovers the parameters."""
    from tyrefit.exceptions import TelemetryWarning
    from tyrefit.io import write_mcap
    from tyrefit.synth.generator import quantized

    _, syn = synth_cache(2, seed=45)
    frame = quantized(syn.frame)
    hole = (frame["time"] > 100.0) & (frame["time"] < 103.0)
    for col in [c for c in frame.columns if c.startswith(("fx_", "fy_", "fz_", "slip_", "wheel_vx_"))] + ["speed"]:
        frame.loc[hole, col] = np.nan
    path = tmp_path / "gap.mcap"
    write_mcap(frame, path)
    with pytest.warns(TelemetryWarning, match="gap"):
        tel = tio.load(path)
    assert len(tel.meta.segments) == 2
    res = fit(tel, corners=["FL", "RR"])
    for c in ("FL", "RR"):
        truth = syn.truth["parameters"][c]
        assert res[c].value("p1") == pytest.approx(truth["p1"], rel=0.02)
        assert res[c].value("p3") == pytest.approx(truth["p3"], rel=0.05)
        # 3 s of unmodelled evolution leave a short transient after the cut: RMSE stays near the noise
        assert res[c].rmse < 0.6
