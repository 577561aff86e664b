"""The compiled node library of large race problems ("node" compile mode): the node function and its
Jacobian compiled once per model, cached on disk and loaded as a CasADi external."""

from __future__ import annotations

import subprocess
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

import tyrefit.codegen as cg
from tyrefit.race.grip import load_compound
from tyrefit.race import RaceOptions, solve_race
from tyrefit.race.model import RaceModel

from .conftest import FAST


def _node_inputs(model: RaceModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = 0.8 + 0.1 * rng.random((model.nx, n))
    U = 0.2 * rng.standard_normal((1, n))
    Q = np.vstack([0.01 * rng.standard_normal(n), 100.0 * np.arange(n), np.ones(n), np.ones(n)])
    return X, U, Q


def _mapped_jacobian(fn: ca.Function, nx: int, n: int) -> ca.Function:
    """``w -> (values, d values / d w)`` of ``fn`` mapped over ``n`` nodes, through CasADi's MX
    differentiation (what the NLP's constraint Jacobian is built from)."""
    w = ca.MX.sym("w", (nx + 1) * n)
    W = ca.reshape(w, nx + 1, n)
    q = ca.MX.sym("q", 4, n)
    fs, h = fn.map(n, "thread", 2)(W[:nx, :], W[nx, :], q)
    g = ca.vertcat(ca.vec(fs), ca.vec(h))
    return ca.Function("mj", [w, q], [g, ca.jacobian(g, w)])


def test_node_library_matches_the_model_and_is_compiled_once(pf, monkeypatch, tmp_path):
    from tyrefit.exceptions import TyrefitWarning

    monkeypatch.setenv("TYREFIT_CACHE", str(tmp_path))
    model = RaceModel(pf, load_compound("supersoft"), wear=True)
    ext = model.compiled_node_function("-O0")
    assert ext is not model.node_function and ext.class_name() == "External"
    assert len(list(tmp_path.rglob("tyrefit_race_node_k*.so"))) == 1

    n = 6
    X, U, Q = _node_inputs(model, n, seed=3)
    w = np.vstack([X, U]).T.ravel()
    g_ext, J_ext = _mapped_jacobian(ext, model.nx, n)(w, Q)
    g_ref, J_ref = _mapped_jacobian(model.node_function, model.nx, n)(w, Q)
    J_ext, J_ref = J_ext.full(), J_ref.full()
    assert np.abs(J_ref).max() > 1e-2
    np.testing.assert_allclose(g_ext.full(), g_ref.full(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(J_ext, J_ref, rtol=1e-10, atol=1e-10 * np.abs(J_ref).max())

    # a second model of the same parameters finds the library: the compiler is not run
    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler was run although the library is cached")

    monkeypatch.setattr(cg, "subprocess", type("NoCompiler", (), {"run": staticmethod(no_compiler)}))
    again = RaceModel(pf, load_compound("supersoft"), wear=True).compiled_node_function("-O0")
    assert again.class_name() == "External"
    np.testing.assert_allclose(again(X[:, 0], U[0, 0], Q[:, 0])[0].full(), g_ref.full()[:model.nx], rtol=1e-12)
    monkeypatch.setattr(cg, "subprocess", subprocess)

    # another compound is another node function: it needs the (failing) compiler, the VM is used
    other = RaceModel(pf, load_compound("medium"), wear=True)
    monkeypatch.setattr(cg, "find_compiler", lambda: "false")  # the shell's `false`: exits 1
    with pytest.warns(TyrefitWarning, match="compiling the race model's node function failed, using the CasADi "
                                            "VM instead") as rec:
        vm = other.compiled_node_function("-O0")
    assert "false exited with status 1" in str(rec[0].message)
    assert vm is other.node_function


def test_a_race_solved_with_the_node_library_equals_the_compiled_nlp(pf):
    """Same problem, compiled two ways (the whole NLP, or only the node function and its Jacobian):
    the same race to within rounding."""
    whole = solve_race(pf, RaceOptions(laps=3, ds=25.0, wear=False, ipopt=replace(FAST, compile="nlp")))
    node = solve_race(pf, RaceOptions(laps=3, ds=25.0, wear=False, ipopt=FAST))  # "auto": node for 3 laps
    assert whole.final.stats["compile_mode"] == "nlp"
    assert node.final.stats["compile_mode"] == "node" and node.final.stats["compiled"]
    assert [st.stats["compile_mode"] for st in node.stages[:2]] == ["nlp", "nlp"]  # the one-lap stages
    assert node.final.iterations == pytest.approx(whole.final.iterations, abs=2)
    np.testing.assert_allclose(node.lap_times, whole.lap_times, atol=1e-4)


def test_auto_compiles_the_whole_nlp_only_for_one_lap(monkeypatch):
    from tyrefit.race import IpoptSettings

    monkeypatch.setattr(cg, "find_compiler", lambda: "cc")
    auto = IpoptSettings()
    assert auto.compile_mode(916, 1) == "nlp"      # one lap at 5 m
    assert auto.compile_mode(3001, 1) == "node"    # one lap on a very fine grid
    assert auto.compile_mode(367, 2) == "node"     # two laps at 25 m: every race length would compile anew
    assert IpoptSettings(compile="nlp").compile_mode(13726, 15) == "nlp"
    assert IpoptSettings(compile="none").compile_mode(916, 1) == "none"
    monkeypatch.setattr(cg, "find_compiler", lambda: None)
    assert auto.compile_mode(916, 1) == "none"
