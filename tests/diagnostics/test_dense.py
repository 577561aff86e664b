"""tyrefit.diagnostics.dense: a function buffer gives the same numbers as CasADi's DM conversion."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tyrefit.diagnostics.dense import call, dense_function


def test_buffer_results_equal_the_dm_results_with_shared_parameters_and_a_jacobian():
    x, p, c = ca.SX.sym("x", 3), ca.SX.sym("p", 2), ca.SX.sym("c", 0)
    q = ca.vertcat(x[0] * p[0], ca.sin(x[1]) + p[1] * x[2])
    n = 500
    fn = dense_function("f", [x, p, c], [q, ca.jacobian(q, p)], n)
    X = np.random.default_rng(0).normal(size=(n, 3))
    P = np.array([2.0, -0.5])
    Q, J = call(fn, X.T, P, np.zeros(0))
    np.testing.assert_allclose(Q, np.vstack([X[:, 0] * 2.0, np.sin(X[:, 1]) - 0.5 * X[:, 2]]), rtol=1e-15)
    # the Jacobian's structural zeros are written as zeros: d q0 / d p1 = 0, d q1 / d p0 = 0
    ref = np.asarray(ca.Function("g", [x, p, c], [q, ca.jacobian(q, p)]).map(n)(X.T, P, np.zeros(0))[1])
    np.testing.assert_array_equal(J, ref)
    np.testing.assert_array_equal(J.reshape(2, n, 2)[0, :, 1], 0.0)
    np.testing.assert_allclose(J.reshape(2, n, 2)[1, :, 1], X[:, 2])


def test_a_sparse_output_is_refused():
    x = ca.SX.sym("x", 2)
    fn = ca.Function("s", [x], [ca.jacobian(ca.vertcat(x[0], x[1] ** 2), x)])
    with pytest.raises(ValueError, match=r"^output 0 of s is sparse: build it with dense_function$"):
        call(fn, np.ones(2))
