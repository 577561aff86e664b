"""The C code (system compiler) and the CasADi function, replayed along lap 1 against tyrefit.simulate."""

from __future__ import annotations

import json
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from tyrefit import params as P
from tyrefit.export import fitted_model
from tyrefit.model.inputs import model_inputs

from .conftest import reference

CORNERS = ("FL", "FR", "RL", "RR")
#: the C code and the CasADi function against tyrefit.simulate [degC] (same step, same input interpolation)
CODE_TOL_C = 1e-6


@pytest.fixture(scope="session")
def c_program(exports):
    """The example program, built once with the Makefile (or the compiler alone when make is missing)."""
    from tyrefit.codegen import find_compiler

    folder = exports["c"]
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    if shutil.which("make"):
        proc = subprocess.run(["make", "-C", str(folder), f"CC={cc}"], capture_output=True, text=True)
    else:
        proc = subprocess.run([cc, "-O2", "-o", "tyre", "main.c", "tyre.c", "tyre_model.c", "-lm"], cwd=folder,
                              capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return folder / "tyre"


def test_c_example_integrates_a_lap_as_tyrefit_does(tmp_path, stint, lap1, fitted, c_program):
    model = fitted_model(fitted["base"])
    inputs = model.built.input_names
    for c in CORNERS:
        csv = tmp_path / f"lap_{c}.csv"
        U = model_inputs(model.built, stint, c)[lap1]
        np.savetxt(csv, np.column_stack([stint.time[lap1], U]), delimiter=",", fmt="%.17g",
                   header="time," + ",".join(inputs), comments="")
        run = subprocess.run([str(c_program), c, str(csv)], capture_output=True, text=True, check=True)
        got = np.loadtxt(run.stdout.splitlines(), delimiter=",")
        ref = reference(stint, fitted["base"], c, lap1)
        assert got.shape == (lap1.size, 4)
        np.testing.assert_allclose(got[:, 0], stint.time[lap1], atol=1e-12)
        for k, key in enumerate(("tread", "carcass", "sensor"), start=1):
            assert np.abs(got[:, k] - ref[key]).max() < CODE_TOL_C, (c, key)
    bad = subprocess.run([str(c_program), "XX", str(csv)], capture_output=True, text=True)
    assert bad.returncode == 2 and "usage" in bad.stderr


def test_c_header_carries_the_fitted_values(fitted, exports):
    pf = P.load(fitted["base"])
    header = (exports["c"] / "tyre.h").read_text()
    for c in CORNERS:
        p = ", ".join(repr(pf.parameters(c)[n].value) for n in ("p1", "p2", "p3"))
        assert f"static const double TYRE_P_{c}[TYRE_NP] = {{{p}}};" in header
    assert '#define TYRE_INPUT_LIST "speed,wheel_vx,fx,fy,fz,slip_angle,slip_ratio,ambient_temp,track_temp"' in header
    model = (exports["c"] / "tyre_model.h").read_text()
    for fn in ("tyre_rhs", "tyre_jac_x", "tyre_jac_u", "tyre_jac_p", "tyre_output", "tyre_flows", "tyre_step"):
        assert f"int {fn}(const casadi_real** arg" in model


def _rk4_lap(f: ca.Function) -> ca.Function:
    """Classical RK4 written here on the loaded function, inputs linear over each step (the midpoint
    stages at the mean), accumulated over a lap: (x0, U0, U1, p, c, dt) -> states after each step."""
    x, p, c, dt = ca.MX.sym("x", f.size1_in(0)), ca.MX.sym("p", f.size1_in(2)), ca.MX.sym("c", f.size1_in(3)), \
        ca.MX.sym("dt")
    u0, u1 = ca.MX.sym("u0", f.size1_in(1)), ca.MX.sym("u1", f.size1_in(1))
    um = 0.5 * (u0 + u1)
    k1 = f(x, u0, p, c)[0]
    k2 = f(x + 0.5 * dt * k1, um, p, c)[0]
    k3 = f(x + 0.5 * dt * k2, um, p, c)[0]
    k4 = f(x + dt * k3, u1, p, c)[0]
    step = ca.Function("rk4", [x, u0, u1, p, c, dt], [x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step


def test_casadi_function_integrates_a_lap_as_tyrefit_does(stint, lap1, fitted, exports):
    f = ca.Function.load(str(exports["casadi"]))
    assert f.name_in() == ["x", "u", "p", "c"] and f.name_out() == ["xdot", "y", "Q"]
    meta = json.loads((exports["casadi"].parent / (exports["casadi"].name + ".json")).read_text())
    pf = P.load(fitted["base"])
    model = fitted_model(fitted["base"])
    assert meta["u"]["names"] == model.built.input_names and meta["Q"]["names"] == model.built.term_names
    assert meta["provenance"]["parameter_file_sha256"] == model.sha256
    for c in CORNERS:
        corner = meta["corners"][c]
        assert corner["p"] == [pf.parameters(c)[n].value for n in ("p1", "p2", "p3")]
        assert corner["x0"] == [pf.initial_state(c)["tread_temp_C"], pf.initial_state(c)["carcass_temp_C"]]
        U = model_inputs(model.built, stint, c)[lap1]
        t = stint.time[lap1]
        lap = _rk4_lap(f).mapaccum("lap", t.size - 1)
        steps = lap(corner["x0"], U[:-1].T, U[1:].T, corner["p"], corner["c"], np.diff(t)[None, :])
        X = np.vstack([corner["x0"], np.asarray(steps).T])
        Y = np.asarray(f.map(t.size)(X.T, U.T, np.tile(corner["p"], (t.size, 1)).T,
                                     np.tile(corner["c"], (t.size, 1)).T)[1]).ravel()
        ref = reference(stint, fitted["base"], c, lap1)
        assert np.abs(X[:, 0] - ref["tread"]).max() < CODE_TOL_C
        assert np.abs(X[:, 1] - ref["carcass"]).max() < CODE_TOL_C
        assert np.abs(Y - ref["sensor"]).max() < CODE_TOL_C
