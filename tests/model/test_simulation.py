"""Integration accuracy, exact derivatives, time constants, and awkward telemetry rows."""

import numpy as np
import pytest

from tyrefit.model import ThermalModel, simulate_arrays


def lap_like_inputs(built, t, seed=0):
    """Smooth lap-like traces: speed 30-85 m/s, braking/traction, cornering, load transfer."""
    rng = np.random.default_rng(seed)
    U = np.zeros((t.size, built.nu))
    col = {n: i for i, n in enumerate(built.input_names)}
    w = 2 * np.pi / 90.0
    phase = rng.uniform(0, 2 * np.pi, 6)
    speed = 58 + 25 * np.sin(6 * w * t + phase[0]) * np.cos(w * t)
    lat = np.sin(9 * w * t + phase[1]) ** 3
    lon = np.cos(6 * w * t + phase[0])
    U[:, col["speed"]] = speed
    U[:, col["wheel_vx"]] = speed * (1 + 0.02 * lat)
    U[:, col["fx"]] = 6000 * np.clip(-lon, -0.4, 1.0) * 1.2
    U[:, col["fy"]] = 9000 * lat
    U[:, col["fz"]] = 4500 + 1500 * np.abs(lat) + 800 * lon
    U[:, col["slip_angle"]] = 0.09 * lat
    U[:, col["slip_ratio"]] = 0.08 * np.clip(-lon, -0.4, 1.0)
    U[:, col["ambient_temp"]] = 25.0
    U[:, col["track_temp"]] = 35.0
    return U


@pytest.fixture(scope="module")
def built():
    return ThermalModel().build()


def test_100hz_and_1khz_agree_within_005C(built):
    t100 = np.arange(0, 90.0 + 1e-9, 0.01)
    U100 = lap_like_inputs(built, t100)
    t1k = np.arange(0, 90.0 + 1e-9, 0.001)
    U1k = np.column_stack([np.interp(t1k, t100, U100[:, j]) for j in range(built.nu)])  # linear between samples
    p = built.default_parameters("FL")
    a = simulate_arrays(built, "FL", t100, U100, p, built.initial_state(60, 60))
    b = simulate_arrays(built, "FL", t1k, U1k, p, built.initial_state(60, 60))
    diff = np.abs(a.tread - b.tread[::10])
    assert diff.max() <= 0.05
    # the lap moves the tread by tens of degrees, so the comparison is not vacuous
    assert np.ptp(a.tread) > 15


def test_10hz_still_accurate(built):
    t100 = np.arange(0, 90.0 + 1e-9, 0.01)
    U100 = lap_like_inputs(built, t100, seed=3)
    p = built.default_parameters("RR")
    a = simulate_arrays(built, "RR", t100, U100, p, built.initial_state(60, 70))
    b = simulate_arrays(built, "RR", t100[::10], U100[::10], p, built.initial_state(60, 70))
    # 10 Hz sees coarser inputs; states stay within a fraction of a degree
    assert np.abs(a.tread[::10] - b.tread).max() < 1.0


def test_sensitivities_match_central_differences(built):
    t = np.arange(0, 30.0, 0.01)
    U = np.ascontiguousarray(lap_like_inputs(built, t, seed=1))
    p = built.param_vector(built.default_parameters("FL"))
    c = built.constants("FL")
    x0 = built.initial_state(70, 80)
    S0 = np.zeros((built.nx, built.ntheta))
    S0[:, built.np:] = np.eye(built.nx)
    k = built.kernels
    X, S, Y, DY = k.simulate_sens(U, np.diff(t), p, c, x0, S0)
    for j in range(built.ntheta):
        h = 1e-5 * max(1.0, abs(np.r_[p, x0][j]))
        pp, pm = p.copy(), p.copy()
        xp, xm = x0.copy(), x0.copy()
        if j < built.np:
            pp[j] += h
            pm[j] -= h
        else:
            xp[j - built.np] += h
            xm[j - built.np] -= h
        Yp = k.simulate(U, np.diff(t), pp, c, xp)[1]
        Ym = k.simulate(U, np.diff(t), pm, c, xm)[1]
        fd = (Yp - Ym) / (2 * h)
        scale = max(np.abs(fd).max(), 1e-12)
        assert np.abs(DY[:, j] - fd).max() <= 1e-5 * scale + 1e-9, built.param_names + ["tread0", "carcass0"]


def test_vm_and_compiled_agree():
    m_c = ThermalModel().build()
    m_v = ThermalModel().build(compile=False)
    t = np.arange(0, 20.0, 0.02)
    U = lap_like_inputs(m_c, t, seed=2)
    p = m_c.default_parameters("RL")
    a = simulate_arrays(m_c, "RL", t, U, p, m_c.initial_state(50, 50))
    b = simulate_arrays(m_v, "RL", t, U, p, m_v.initial_state(50, 50))
    np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-10)


def test_time_constants_carcass_minutes_tread_seconds(built):
    """-1 / the eigenvalues of the balances' Jacobian at the operating point, here by central
    differences of the public ``rhs``: the carcass mode minutes, the tread mode seconds."""
    op = dict(speed=55.0, wheel_vx=55.0, fz=4000.0, slip_angle=0.03, ambient_temp=25.0, track_temp=35.0)
    u = [op.get(n, 0.0) for n in built.input_names]
    x0 = built.initial_state(80.0, 80.0)  # the state time_constants linearises at by default
    for corner in ("FL", "FR", "RL", "RR"):
        tau = built.time_constants(corner, op)
        p, c = built.param_vector(built.default_parameters(corner)), built.constants(corner)

        def rhs(x):
            return np.asarray(built.rhs(list(x), u, p, c)).ravel()

        h = 1e-3
        J = np.column_stack([(rhs(x0 + h * e) - rhs(x0 - h * e)) / (2 * h) for e in np.eye(built.nx)])
        np.testing.assert_allclose(tau, np.sort(-1.0 / np.linalg.eigvals(J).real)[::-1], rtol=1e-6)
        assert 90.0 <= tau[0] <= 240.0  # about 1.5-4 min through the tread to air and track
        assert 1.0 <= tau[1] <= 10.0  # the tread: a few seconds


def test_plausible_temperatures_over_laps(built):
    t = np.arange(0, 270.0, 0.01)
    U = lap_like_inputs(built, t)
    for corner in ("FL", "FR", "RL", "RR"):
        sim = simulate_arrays(built, corner, t, U, built.default_parameters(corner), built.initial_state(60, 60))
        assert 40 < sim.tread.min() and sim.tread.max() < 140
        # the carcass changes slowly: under 1 K/s, and ten times slower than the tread
        carc_rate = np.abs(np.diff(sim.carcass) / 0.01).max()
        assert carc_rate < 1.0
        assert carc_rate < 0.1 * np.abs(np.diff(sim.tread) / 0.01).max()


def _one_row(built, **over):
    base = dict(speed=0.0, wheel_vx=0.0, fx=0.0, fy=0.0, fz=3000.0, slip_angle=0.0, slip_ratio=0.0,
                ambient_temp=25.0, track_temp=35.0)
    base.update(over)
    u = [base[n] for n in built.input_names]
    p = built.param_vector(built.default_parameters("FL"))
    x = [80.0, 80.0]
    xdot = np.asarray(built.rhs(x, u, p, built.constants("FL"))).ravel()
    q = np.asarray(built.flows(x, u, p, built.constants("FL"))).ravel()
    return xdot, dict(zip(built.term_names, q))


def test_standstill_and_slight_reverse_are_finite(built):
    for v in (0.0, -0.3):
        xdot, q = _one_row(built, speed=v, wheel_vx=v, slip_angle=1.5, slip_ratio=0.0)
        assert np.all(np.isfinite(xdot))
        assert q["friction"] >= 0 and q["deflection"] >= 0
        # nearly no forced convection at standstill (h_forc with |u| -> 0.1 m/s floor)
        assert q["convection"] < 0.05 * q["track_conduction"]


def test_wheel_off_the_ground_is_finite_and_cools_only_by_air(built):
    xdot, q = _one_row(built, speed=60.0, wheel_vx=60.0, fz=0.0, fx=0.0, fy=0.0)
    assert np.all(np.isfinite(xdot))
    assert abs(q["track_conduction"]) < 20.0  # no contact patch (0.2 % of a 4 kN wheel)
    assert q["deflection"] == pytest.approx(0.0, abs=1e-9)
    xdot, q = _one_row(built, speed=60.0, wheel_vx=60.0, fz=-200.0, fx=50.0)
    assert np.all(np.isfinite(xdot)) and q["deflection"] < 50.0


def test_wheelspin_at_low_speed_is_finite(built):
    # slip ratio 5 at 2 m/s: sliding speed u_n*kappa = 10 m/s, bounded heating
    xdot, q = _one_row(built, speed=2.0, wheel_vx=2.0, fx=6000.0, slip_ratio=5.0)
    assert np.all(np.isfinite(xdot))
    assert q["friction"] == pytest.approx(0.7291 * 2.0 * 6000.0 * 5.0, rel=1e-4)
