"""Parameter recovery from synthetic stints whose truth is known (issue 4 acceptance)."""

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.fitting import fit
from tyrefit.model import TABLE1

P2_0006 = {c: {"p2": 0.006} for c in ("FL", "FR", "RL", "RR")}


def _check(res, truth, noise=0.5):
    for c, f in res.corners.items():
        tp = truth["parameters"][c]
        assert f.converged, (c, f.message)
        assert f.value("p1") == pytest.approx(tp["p1"], rel=0.02), c
        assert f.value("p3") == pytest.approx(tp["p3"], rel=0.05), c
        assert abs(f.value("p2") - tp["p2"]) <= 0.003, c
        assert abs(f.value("carcass0") - truth["initial_state"]["carcass_temp_C"]) <= 2.0, c
        assert abs(f.rmse - noise) <= 0.05 * noise, c


def _wrong_start(corner, truth_p2):
    t = TABLE1[corner]
    return {"p1": t["p1"] / 3, "p3": t["p3"] * 3, "p2": 0.01 if truth_p2 == 0 else truth_p2 * 3}


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("truth", ["table1", "p2=0.006"])
def test_recovery_from_table1_and_from_3x_wrong_starts(synth_cache, seed, truth):
    params = P2_0006 if truth == "p2=0.006" else None
    path, syn = synth_cache(3, seed=seed, params=params)
    tel = tio.load(path)
    res = fit(tel)
    assert sorted(res.corners) == ["FL", "FR", "RL", "RR"]
    _check(res, syn.truth)
    for c in ("FL", "FR", "RL", "RR"):
        start = _wrong_start(c, syn.truth["parameters"][c]["p2"])
        res_c = fit(tel, corners=[c], start=start)
        _check(res_c, syn.truth)


def test_csv_and_mcap_copies_give_the_same_fit(synth_cache):
    mcap_path, _ = synth_cache(1, seed=5, suffix=".mcap")
    csv_path, _ = synth_cache(1, seed=5, suffix=".csv")
    a = fit(tio.load(mcap_path))
    b = fit(tio.load(csv_path))
    for c in a.corners:
        for name in ("p1", "p2", "p3", "carcass0"):
            va, vb = a[c].value(name), b[c].value(name)
            if va == 0 or vb == 0:
                assert abs(va - vb) <= 1e-9, (c, name)
            else:
                assert va == pytest.approx(vb, rel=1e-6), (c, name)
        assert a[c].rmse == pytest.approx(b[c].rmse, rel=1e-6)


def test_at_bound_parameter_has_no_stderr_and_says_why(synth_cache):
    path, syn = synth_cache(3, seed=1)
    res = fit(tio.load(path), corners=["FR"])  # Table 1: p2 = 0 on FR
    est = res["FR"].params["p2"]
    if est.at_bound:
        assert est.stderr is None and est.note == "at lower bound"
        assert est.value == 0.0
    else:  # noise may leave it just inside; then it must carry a standard error
        assert est.stderr is not None
    assert res["FR"].params["p1"].stderr > 0


def test_fixed_parameter_is_held(synth_cache):
    path, syn = synth_cache(3, seed=1)
    res = fit(tio.load(path), corners=["FL"], fix={"p2": 0.0})
    est = res["FL"].params["p2"]
    assert est.value == 0.0 and not est.vary and est.note == "fixed"
    assert "p2" not in res["FL"].correlation_names


def test_laps_selection_and_per_lap_rmse(synth_cache):
    path, syn = synth_cache(3, seed=2)
    tel = tio.load(path)
    res = fit(tel, laps=[2, 3], corners=["RL"])
    assert sorted(res["RL"].per_lap_rmse) == [2, 3]
    assert res.laps == [2, 3]
