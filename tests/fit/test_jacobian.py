"""The fitter's Jacobian is exact: compare with central differences, including the chain
through the initial tread temperature inverted from the first reading."""

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.fitting import FitOptions
from tyrefit.fitting.problem import CornerProblem, prepare_run
from tyrefit.model import ThermalModel, effects
from tyrefit.model.simulator import Simulator


def _assert_jacobian_matches_central_differences(prob):
    theta = prob.start()
    r, J, _ = prob.evaluate(theta)
    for j, name in enumerate(prob.names):
        h = 1e-6 * max(1.0, abs(theta[j]))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        fd = (prob.evaluate(tp, with_jac=False)[0] - prob.evaluate(tm, with_jac=False)[0]) / (2 * h)
        assert np.abs(J[:, j] - fd).max() <= 1e-5 * np.abs(fd).max() + 1e-9, name


@pytest.mark.parametrize("extra", [None, "sensor_offset", "sensor_lag"])
@pytest.mark.parametrize("estimate_tread0", [False, True])
def test_fit_jacobian_matches_central_differences(synth_cache, extra, estimate_tread0):
    path, _ = synth_cache(1, seed=7)
    tel = tio.load(path)
    model = ThermalModel().add(effects.get(extra)) if extra else ThermalModel()
    built = model.build()
    params = built.default_parameters("RL")
    if extra == "sensor_offset":
        params.set("sensor_offset", value=1.5)
    if extra == "sensor_lag":
        params.set("tau_sensor", value=0.3)
    opts = FitOptions(estimate_tread0=estimate_tread0)
    sim = Simulator(built)
    prob = CornerProblem(sim, "RL", [prepare_run(sim, tel, "RL", params)], params, opts)
    _assert_jacobian_matches_central_differences(prob)


def test_jacobian_exact_across_a_cut(synth_cache, tmp_path):
    import warnings

    from tyrefit.io import write_mcap
    from tyrefit.synth.generator import quantized

    _, syn = synth_cache(1, seed=7)
    frame = quantized(syn.frame)
    hole = (frame["time"] > 30.0) & (frame["time"] < 32.0)
    frame.loc[hole, [c for c in frame.columns if c.startswith(("fx_", "fz_"))]] = np.nan
    path = tmp_path / "gap.mcap"
    write_mcap(frame, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the gap warning is tested elsewhere
        tel = tio.load(path)
    assert len(tel.meta.segments) == 2
    built = ThermalModel().add(effects.get("sensor_offset")).build()
    params = built.default_parameters("FL")
    params.set("sensor_offset", value=1.0)
    sim = Simulator(built)
    prob = CornerProblem(sim, "FL", [prepare_run(sim, tel, "FL", params)], params, FitOptions())
    _assert_jacobian_matches_central_differences(prob)
