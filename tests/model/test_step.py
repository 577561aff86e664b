"""Simulator.step: one step from a given state is the fit's own RK4 step (the simulation loop's numbers), and
its Jacobians are those of the discrete step (central differences), compiled and in the CasADi VM alike."""

import numpy as np
import pytest

from tyrefit.model import effects
from tyrefit.model.model import ThermalModel
from tyrefit.model.simulator import Simulator
from tyrefit.model.stepper import step_kernel

U0 = np.array([60.0, 60.5, 2000.0, -3000.0, 4000.0, 0.05, 0.02, 25.0, 35.0])
U1 = np.array([62.0, 62.5, 1500.0, -3500.0, 4300.0, 0.06, 0.01, 25.0, 35.0])


@pytest.fixture(scope="module")
def sim():
    return Simulator(ThermalModel().build())


def _p(sim, corner="FL"):
    return sim.model.param_vector(sim.model.default_parameters(corner))


def test_steps_chained_are_the_simulation_loop(sim):
    m = sim.model
    rng = np.random.default_rng(4)
    U = np.ascontiguousarray(U0 + rng.normal(0, 1, (50, m.nu)) * np.r_[1, 1, 300, 300, 200, 0.01, 0.005, 0, 0])
    dt = np.full(49, 0.05)
    p = _p(sim)
    X, Y = m.kernels.simulate(U, dt, p, m.constants("FL"), m.initial_state(80.0, 85.0))
    x = m.initial_state(80.0, 85.0)
    for k in range(49):
        s = sim.step("FL", x, U[k], U[k + 1], p, dt[k])
        x = s.x1
        assert s.y == pytest.approx(Y[k + 1], abs=1e-12)
    np.testing.assert_allclose(x, X[-1], rtol=0, atol=1e-11)


def test_the_jacobians_are_the_discrete_steps(sim):
    m = sim.model
    x, p, dt = m.initial_state(80.0, 85.0), _p(sim, "RR"), 0.05
    s = sim.step("RR", x, U0, U1, p, dt)
    for i in range(m.nx):
        e = np.zeros(m.nx)
        e[i] = 1e-4
        up, dn = sim.step("RR", x + e, U0, U1, p, dt), sim.step("RR", x - e, U0, U1, p, dt)
        np.testing.assert_allclose(s.dx_dx[:, i], (up.x1 - dn.x1) / 2e-4, rtol=1e-6, atol=1e-10)
    for j in range(m.np):
        h = 1e-6 * max(abs(p[j]), 1.0)
        e = np.zeros(m.np)
        e[j] = h
        up, dn = sim.step("RR", x, U0, U1, p + e, dt), sim.step("RR", x, U0, U1, p - e, dt)
        np.testing.assert_allclose(s.dx_dp[:, j], (up.x1 - dn.x1) / (2 * h), rtol=1e-5, atol=1e-7)
    # the discrete step differs from the continuous linearisation by the step's second-order terms
    J = np.asarray(m.state_jacobian(x, U0, p, m.constants("RR")))
    assert not np.allclose(s.dx_dx, np.eye(m.nx) + dt * J, rtol=0, atol=1e-6)


def test_the_output_jacobian_is_at_the_new_state(sim):
    m = ThermalModel().add(effects.get("sensor_lag")).build()
    simu = Simulator(m)
    p = m.param_vector(m.default_parameters("FL"))
    x = m.initial_state(80.0, 85.0)
    x[2] = 78.0
    s = simu.step("FL", x, U0, U1, p, 0.05)
    y = float(m.output(s.x1, U1, p, m.constants("FL")))
    assert s.y == pytest.approx(y, abs=1e-12)
    for i in range(m.nx):
        e = np.zeros(m.nx)
        e[i] = 1e-4
        yp = float(m.output(s.x1 + e, U1, p, m.constants("FL")))
        yn = float(m.output(s.x1 - e, U1, p, m.constants("FL")))
        assert s.dy_dx[i] == pytest.approx((yp - yn) / 2e-4, abs=1e-7)


def test_the_vm_gives_the_compiled_numbers():
    compiled = ThermalModel().build(compile=True)
    vm = ThermalModel().build(compile=False)
    assert step_kernel(compiled).compiled and not step_kernel(vm).compiled
    p = compiled.param_vector(compiled.default_parameters("FR"))
    a = Simulator(compiled).step("FR", compiled.initial_state(80, 85), U0, U1, p, 0.05)
    b = Simulator(vm).step("FR", vm.initial_state(80, 85), U0, U1, p, 0.05)
    for f in ("x1", "dx_dx", "dx_dp", "dy_dx", "dy_dp"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-14)
    assert a.y == pytest.approx(b.y, abs=1e-12)
