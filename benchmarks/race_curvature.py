"""Where the race problem's Lagrangian is not convex (issue 6: why IPOPT regularises its Hessian).

IPOPT needs the Hessian of the Lagrangian to be positive definite on the null space of the
constraints; when it is not, it adds ``delta * I`` and refactorises (the ``lg(rg)`` column of its
log), which costs time and damps the steps.  Because the trapezoidal defects couple neighbouring
nodes only linearly, that Hessian is block-diagonal (one block per node: the states and the
control), except for the control-rate penalty, which is convex.  This script solves one periodic
lap, weights the second derivatives of each part of the node function with the multipliers of the
solution, and reports for each part how many node blocks have a negative eigenvalue, the most
negative one, and which variables its eigenvectors point along (the contributions of the negative
eigenvalues, weighted by their size).  It then lists the nodes with the most negative curvature.

Run:  python benchmarks/race_curvature.py [--grid 10] [--params fitted.yaml] [--top 8]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

BUNDLED = Path(__file__).resolve().parents[1] / "telemetry" / "stint_5laps.mcap"


def block_hessians(model, grid, W, lam_g, part):
    """(K+1, n, n) Hessians of ``part(wf . f, wh . h)`` per node, weighted by the multipliers."""
    import casadi as ca

    lay = model.layout
    nx, nh, K, ds = lay.nx, model.nh, grid.K, grid.ds
    lam_def = lam_g[:nx * K].reshape(K, nx).T
    lam_h = lam_g[nx * K: nx * K + nh * (K + 1)].reshape(K + 1, nh).T
    # x_{k+1} - x_k - ds/2 (f_k + f_{k+1}): node k's f is weighted by -ds/2 (lam_{k-1} + lam_k)
    wf = np.zeros((nx, K + 1))
    wf[:, :-1] -= 0.5 * ds * lam_def
    wf[:, 1:] -= 0.5 * ds * lam_def
    xs, us, q = ca.SX.sym("x", nx), ca.SX.sym("u"), ca.SX.sym("q", lay.nq)
    wfs, whs = ca.SX.sym("wf", nx), ca.SX.sym("wh", nh)
    f, h = model.node_function(xs, us, q)
    z = ca.vertcat(xs, us)
    hess = ca.Function("H", [xs, us, q, wfs, whs], [ca.hessian(part(wfs, f, whs, h), z)[0]]).map(K + 1)
    out = np.asarray(hess(W[:nx], W[lay.u:lay.u + 1], grid.node_params(model.wear_scale), wf, lam_h))
    return out.reshape(lay.nv, K + 1, lay.nv).transpose(1, 0, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=float, default=10.0)
    ap.add_argument("--params")
    ap.add_argument("--top", type=int, default=8)
    a = ap.parse_args()

    import casadi as ca

    from tyrefit import params
    from tyrefit.fitting import fit
    from tyrefit.io import load
    from tyrefit.race.grip import load_compound
    from tyrefit.race import Grid, IpoptSettings, RaceModel, RaceOptions
    from tyrefit.race.guess import first_guess
    from tyrefit.race.layout import CONTROL
    from tyrefit.race.ocp import solve_nlp
    from tyrefit.vehicle import Track

    if a.params:
        pf = params.load(a.params)
    else:
        path = Path(tempfile.mkdtemp(prefix="race_curv_")) / "fitted.yaml"
        params.write(fit(load(BUNDLED)), path)
        pf = params.load(path)
    model = RaceModel(pf, load_compound("supersoft"), wear=False)
    lap = Grid.for_step(Track.catalunya(), a.grid, 1)
    lay = model.layout
    x0 = RaceOptions(laps=1, wear=False).initial_state(model)
    r = solve_nlp(model, lap, first_guess(model, lap, x0), x0=x0, periodic=True,
                  settings=IpoptSettings(stall_iter=0))
    print(f"periodic lap, {lap.ds:.2f} m grid: {r.status} after {r.iterations} iterations, {r.objective:.3f} s")
    names = model.state_names + ["F"]
    parts = {
        "whole node": lambda wf, f, wh, h: ca.dot(wf, f) + ca.dot(wh, h),
        "friction circles, power": lambda wf, f, wh, h: ca.dot(wh, h),
        "speed dynamics": lambda wf, f, wh, h: ca.dot(wf[lay.slice("v")], f[lay.slice("v")]),
        "time (1/v)": lambda wf, f, wh, h: ca.dot(wf[lay.slice("t")], f[lay.slice("t")]),
        "tread temperatures": lambda wf, f, wh, h: ca.dot(wf[lay.slice("tread")], f[lay.slice("tread")]),
        "carcass temperatures": lambda wf, f, wh, h: ca.dot(wf[lay.slice("carcass")], f[lay.slice("carcass")]),
    }
    print(f"{'part':26s} {'nodes < 0':>10s} {'min eig':>10s}  negative curvature along")
    worst = None
    for label, part in parts.items():
        H = block_hessians(model, lap, r.W, r.lam_g, part)
        e, v = np.linalg.eigh(H)
        neg = np.clip(-e, 0.0, None)
        along = np.einsum("kj,kij->i", neg, v ** 2)
        top = np.argsort(-along)[:3]
        desc = ", ".join(f"{names[i]} {along[i] / along.sum():.2f}" for i in top) if along.sum() > 0 else "-"
        print(f"{label:26s} {int(np.sum(e[:, 0] < -1e-9)):5d}/{lap.K + 1:<4d} {e[:, 0].min():10.3g}  {desc}")
        if worst is None:
            worst = e[:, 0]
    x = r.W[:lay.nx] * lay.x_scale[:, None]
    force = r.W[lay.u] * CONTROL.scale
    share = model.wheels(x, force, lap.node_params(model.wear_scale))["share"]
    v, tread = x[lay.index("v")], x[lay.slice("tread")]
    print("\nnodes with the most negative curvature (whole node, scaled variables):")
    print(f"{'s [m]':>7s} {'min eig':>9s} {'v [m/s]':>8s} {'F [N]':>8s}  share FL FR RL RR     tread FL FR RL RR [degC]")
    for k in np.argsort(worst)[:a.top]:
        print(f"{lap.s[k]:7.0f} {worst[k]:9.2f} {v[k]:8.1f} {force[k]:8.0f}  "
              + " ".join(f"{s:.3f}" for s in share[:, k]) + "    "
              + " ".join(f"{t:5.1f}" for t in tread[:, k]))


if __name__ == "__main__":
    main()
