"""The fitter's Jacobian is exact: compare with central differences, including the chain
through the initial tread temperature inverted from the first reading."""

import numpy as np
import pytest

import tyrefit.io as tio
from tyrefit.fit import FitOptions, _CornerProblem, _prepare_run
from tyrefit.model import ThermalModel, effects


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
    prob = _CornerProblem(built, "RL", [_prepare_run(built, tel, "RL")], params, opts)
    theta = prob.start()
    r, J, _ = prob.evaluate(theta)
    for j, name in enumerate(prob.names):
        h = 1e-6 * max(1.0, abs(theta[j]))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        fd = (prob.evaluate(tp, with_jac=False)[0] - prob.evaluate(tm, with_jac=False)[0]) / (2 * h)
        scale = np.abs(fd).max()
        assert np.abs(J[:, j] - fd).max() <= 1e-5 * scale + 1e-9, name
