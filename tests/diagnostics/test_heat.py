"""The missing heat, computed once: the model's total tread conductance and a known heat recovered."""

import numpy as np
import pytest

from tyrefit.diagnostics.heat import SMOOTH_S, missing_heat, smoothing_window
from tyrefit.model import ThermalModel, effects


def test_the_model_exposes_its_total_tread_conductance():
    """G_tread = G_conv + G_track + p3 A_tot (eqs. 9-11), A_tot = pi D W, added terms left out."""
    built = ThermalModel().add(effects.get("sensor_offset")).build()
    u = {"speed": 60.0, "fz": 4000.0, "fx": 500.0, "fy": 3000.0, "slip_angle": 0.04, "slip_ratio": 0.01,
         "ambient_temp": 25.0, "track_temp": 35.0}
    uvec = [u.get(n, 0.0) for n in built.input_names]
    params = built.default_parameters("FL")
    cvec = built.constants("FL")
    x = [90.0, 85.0] + [90.0] * (built.nx - 2)
    q = np.asarray(built.quantities(x, uvec, built.param_vector(params), cvec)).ravel()
    qv = dict(zip(built.quantity_names, q))
    cn = built.constant_names
    a_tot = np.pi * cvec[cn.index("D")] * cvec[cn.index("W")]
    assert qv["A_tot"] == pytest.approx(a_tot, rel=1e-12)
    assert qv["G_tread"] == pytest.approx(qv["G_conv"] + qv["G_track"] + params["p3"].value * a_tot, rel=1e-12)
    assert built.tread_heat_capacity("FL") == pytest.approx(cvec[cn.index("m_t")] * cvec[cn.index("c_t")])


def test_a_known_missing_heat_is_recovered():
    """A tread short of 400 W lags by e(t) = dQ/G (1 - exp(-G t / mc)); m c de/dt + G e gives back 400 W."""
    dt, mc, G, dq = 0.02, 2500.0, 60.0, 400.0
    t = np.arange(0, 60, dt)
    e = dq / G * (1 - np.exp(-G * t / mc))
    heat = missing_heat(e, dt, mc, G)
    inner = slice(smoothing_window(dt), -smoothing_window(dt))
    np.testing.assert_allclose(heat[inner], dq, rtol=1e-3)
    assert smoothing_window(dt) == 25 == round(SMOOTH_S / dt)
    # segments shorter than the window give no value rather than a wrong one
    short = missing_heat(e[:10], dt, mc, G)
    assert np.isnan(short).all()
