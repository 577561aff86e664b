"""The convexified Hessian handed to IPOPT: its blocks are the exact Hessian's, convexified by hand's rule."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from tyrefit.race.grip import load_compound
from tyrefit.race import NODE_PARAMS, Grid, IpoptSettings, RaceError, RaceModel, RaceOptions, ocp
from tyrefit.race.guess import first_guess
from tyrefit.race.hessian import ConvexifiedHessian
from tyrefit.race.ocp import solve_nlp
from tyrefit.vehicle import Track

from .conftest import FAST


class _Recorder:
    """Stands in for ``nlp_solver``: keeps the NLP, its options and the call's arguments."""

    def __init__(self):
        self.seen = {}

    def __call__(self, nlp, opts, *, compile=True, opt_level="-O1", key=None):
        self.seen["nlp"], self.seen["opts"] = nlp, opts
        solver = ca.nlpsol("rec", "ipopt", nlp, {**{k: v for k, v in opts.items() if k != "iteration_callback"},
                                                  "ipopt.max_iter": 0, "ipopt.print_level": 0})
        seen = self.seen

        class _Solver:
            def __call__(self, **kw):
                seen["args"] = kw
                return solver(**kw)

            def stats(self):
                return solver.stats()

        return _Solver(), False


@pytest.mark.parametrize("resets", [(), (40,)])
def test_blocks_are_the_exact_hessian_of_the_lagrangian(pf, monkeypatch, resets):
    """With random multipliers, the callback's blocks plus the control-rate band equal CasADi's own
    Hessian of lam_f * f + lam_g . g of the assembled NLP -- also across a pit stop's jump rows."""
    model = RaceModel(pf, load_compound("supersoft"), wear=True)
    grid = Grid(Track.catalunya(), 40, 2)
    x0 = RaceOptions(laps=2).initial_state(model)
    guess = first_guess(model, grid, x0)
    rec = _Recorder()
    monkeypatch.setattr(ocp, "nlp_solver", rec)
    solve_nlp(model, grid, guess, x0=x0, settings=replace(FAST, stall_iter=0, compile="none"), resets=resets)
    nlp, hess, args = rec.seen["nlp"], rec.seen["opts"]["hess_lag"], rec.seen["args"]
    assert isinstance(hess, ConvexifiedHessian)
    x, p = nlp["x"], nlp["p"]
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", nlp["g"].shape[0])
    exact = ca.Function("h", [x, p, lf, lg], [ca.hessian(lf * nlp["f"] + ca.dot(lg, nlp["g"]), x)[0]])
    rng = np.random.default_rng(3)
    xv = np.asarray(args["x0"]).ravel() * (1.0 + 0.01 * rng.standard_normal(x.shape[0]))
    lam_g = rng.standard_normal(nlp["g"].shape[0])
    H = np.asarray(ca.DM(exact(xv, args["p"], 0.7, lam_g)).full())
    # the exact blocks, the band of the control-rate penalty added, no convexification
    B = hess.blocks(xv, lam_g)
    nv = hess.nv
    mine = np.zeros_like(H)
    assert 1 not in hess.S  # the time state enters linearly
    for k in range(grid.K + 1):
        idx = k * nv + hess.S
        mine[np.ix_(idx, idx)] = B[k]
    iu = np.arange(grid.K + 1) * nv + model.nx
    c = hess.rate * 0.7
    band = np.diag(np.r_[c, np.full(grid.K - 1, 2 * c), c]) - c * (np.eye(grid.K + 1, k=1) + np.eye(grid.K + 1, k=-1))
    mine[np.ix_(iu, iu)] += band
    assert np.abs(H).max() > 1.0  # the comparison is not between zeros
    np.testing.assert_allclose(mine, H, rtol=1e-9, atol=1e-9 * np.abs(H).max())


def test_convexify_reflects_negative_eigenvalues():
    """A block with eigenvalues (-2, 3, 0) in a rotated basis comes back with (2, 3, floor); a
    positive definite block is returned unchanged."""
    cb = ConvexifiedHessian.__new__(ConvexifiedHessian)  # only the arithmetic, no CasADi function
    cb.floor = 1e-6
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    A = R @ np.diag([-2.0, 3.0, 0.0]) @ R.T
    P = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    out = cb.convexify(np.stack([A, P]))
    np.testing.assert_allclose(out[0], R @ np.diag([2.0, 3.0, 3e-6]) @ R.T, atol=1e-12)
    np.testing.assert_allclose(out[1], P, atol=1e-12)
    assert cb.regularised_blocks == 1


def test_settings_check_the_hessian_choice():
    with pytest.raises(RaceError, match='hessian must be "convexified" or "exact", got \'newton\''):
        IpoptSettings(hessian="newton")
    with pytest.raises(RaceError, match="hessian_floor must be between 0 and 1, got 0.0"):
        IpoptSettings(hessian_floor=0.0)


def test_the_convexified_hessians_lap_is_a_stationary_point_for_the_exact_hessian(pf):
    """Same NLP, two Hessians. Two cold solves may stop at different nearby local optima (which one
    depends on the platform's floating point), so they are not compared. What must hold: the lap IPOPT
    reaches with the convexified Hessian is feasible and is a KKT point of the NLP, so IPOPT with the
    exact Hessian, started there with the same multipliers, stays there. Each solve stops by the stall
    rule once its duality gap is below ``stall_gap`` seconds per lap, so the two lap times may differ by
    at most ``stall_gap`` (plus the stall tolerance over ``stall_iter`` iterations)."""
    from tyrefit.race import solve_race

    sol = solve_race(pf, RaceOptions(laps=1, ds=25.0, wear=False, periodic=True, ipopt=FAST))
    conv = sol.final
    assert conv.stats["hessian"] == "convexified" and conv.success
    assert float(np.max(sol.wheels["share"])) < 1.0 + 1e-5
    settings = replace(FAST, hessian="exact")
    exact = solve_nlp(sol.model, conv.grid, conv.W, x0=RaceOptions(laps=1, wear=False).initial_state(sol.model),
                      periodic=True, settings=settings, lam=(conv.lam_x, conv.lam_g), warm=True)
    assert exact.stats["hessian"] == "exact" and exact.success
    allowed = settings.stall_gap + settings.stall_iter * settings.stall_tol
    assert exact.objective == pytest.approx(conv.objective, abs=allowed)
    assert exact.iterations <= 10


def test_compiled_node_blocks_match_the_virtual_machine_and_a_failing_compiler_falls_back(pf, monkeypatch,
                                                                                          tmp_path):
    """The C loop over the nodes (two threads) computes what CasADi's own map computes; when the
    compiler fails, a warning says so and the map is used."""
    import tyrefit.codegen as cg
    from tyrefit.exceptions import TyrefitWarning
    from tyrefit.race.hessian import NodeBlocks, node_hessian_function

    model = RaceModel(pf, load_compound("supersoft"), wear=True)
    fn, S = node_hessian_function(model)
    nx, nh, nq, n = model.nx, model.nh, model.layout.nq, 7
    rng = np.random.default_rng(5)
    X = 0.8 + 0.1 * rng.random((n, nx))
    U = 0.1 * rng.standard_normal(n)
    q = {"kappa": 0.01 * rng.standard_normal(n), "distance": 100.0 * np.arange(n), "lap": np.ones(n),
         "wear_scale": np.ones(n)}
    Q = np.column_stack([q[name] for name in NODE_PARAMS])
    WF, WH = rng.standard_normal((n, nx)), rng.standard_normal((n, nh))
    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    fast = NodeBlocks(fn, S, nx, nh, nq, threads=2)
    assert fast.lib is not None and len(list(tmp_path.rglob("tyrefit_race_node_hess_*.so"))) == 1
    vm = NodeBlocks(fn, S, nx, nh, nq, opt_level=None)
    B = fast(X, U, Q, WF, WH)
    assert B.shape == (n, S.size, S.size) and np.abs(B).max() > 1e-3
    np.testing.assert_allclose(B, vm(X, U, Q, WF, WH), rtol=1e-12, atol=1e-12 * np.abs(B).max())
    # node 3 by itself, straight from the CasADi function
    b3 = np.asarray(fn(X[3], U[3], Q[3], WF[3], WH[3])).reshape(S.size, S.size, order="F")
    np.testing.assert_allclose(B[3], b3, rtol=1e-12, atol=1e-12 * np.abs(b3).max())

    monkeypatch.setattr(cg, "find_compiler", lambda: "false")  # the shell's `false`: exits 1
    with pytest.warns(TyrefitWarning, match="compiling the race Hessian's node blocks with false failed, "
                                            "using the CasADi VM instead"):
        slow = NodeBlocks(fn, S, nx, nh, nq, opt_level="-O0")
    assert slow.lib is None
    np.testing.assert_allclose(slow(X, U, Q, WF, WH), B, rtol=1e-12, atol=1e-12 * np.abs(B).max())
