"""Check a race solution by re-simulating its controls on a finer grid.

The optimal control ``F(s)`` is interpolated linearly between the nodes (as
the trapezoidal transcription assumes) and the states are integrated from the
solution's initial state with classical Runge-Kutta on a grid ``factor``
times finer, with the track curvature sampled on that grid; at a pit stop the
tyre states restart from the initial state, as in the optimisation.  Reported:

* per-lap time difference, re-simulated minus optimised [s];
* the worst friction-circle share between (and at) nodes minus 1 -- the
  violation of the friction ellipse, as a share of the circle [-];
* the largest speed and tread-temperature differences at the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import limits
from .grid import Grid

__all__ = ["CheckResult", "resimulate"]


@dataclass(frozen=True)
class CheckResult:
    factor: int
    lap_time_diff: np.ndarray      #: s, re-simulated minus optimised, per lap
    max_share: float               #: largest friction-circle share on the fine grid
    max_share_nodes: float         #: the same at the optimiser's nodes
    max_speed_diff: float          #: m/s at the nodes
    max_tread_diff: float          #: degC at the nodes
    s_worst: float                 #: distance of the worst share [m]
    x: np.ndarray | None = None    #: re-simulated states (nx, K+1) on the fine grid

    @property
    def ellipse_violation(self) -> float:
        """Worst violation of the friction ellipse on the fine grid, as a share (0.01 = 1 %)."""
        return max(0.0, self.max_share - 1.0)

    def to_dict(self) -> dict:
        return {"factor": self.factor, "lap_time_diff_s": [float(v) for v in self.lap_time_diff],
                "max_abs_lap_time_diff_s": float(np.max(np.abs(self.lap_time_diff))),
                "ellipse_violation": float(self.ellipse_violation), "max_share": float(self.max_share),
                "max_share_at_nodes": float(self.max_share_nodes), "max_speed_diff_ms": float(self.max_speed_diff),
                "max_tread_diff_C": float(self.max_tread_diff), "s_worst_m": float(self.s_worst)}


def _step_function(model) -> ca.Function:
    nx, nq = model.nx, model.layout.nq
    x = ca.SX.sym("x", nx)
    F0, F1 = ca.SX.sym("F0"), ca.SX.sym("F1")
    q0, qm, q1 = ca.SX.sym("q0", nq), ca.SX.sym("qm", nq), ca.SX.sym("q1", nq)
    h = ca.SX.sym("h")
    f = model.diagnostics_function
    Fm = 0.5 * (F0 + F1)

    def rhs(xx, FF, qq):
        return f(xx, FF, qq)[1]

    k1 = rhs(x, F0, q0)
    k2 = rhs(x + 0.5 * h * k1, Fm, qm)
    k3 = rhs(x + 0.5 * h * k2, Fm, qm)
    k4 = rhs(x + h * k3, F1, q1)
    x1 = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4", [x, F0, F1, q0, qm, q1, h], [x1])


def simulate_controls(model, grid: Grid, x_start: np.ndarray, force: np.ndarray,
                      resets: tuple[int, ...] = ()) -> np.ndarray:
    """States (nx, K+1) from ``x_start`` under the control ``force`` (K+1 nodes, linear between
    them), one RK4 step per grid interval; at the nodes in ``resets`` the tyre states (the
    layout's tyre blocks) restart from ``x_start`` (new tyres)."""
    step = _step_function(model)
    q = grid.node_params(model.wear_scale)
    q_mid = grid.midpoint_params(model.wear_scale)
    h = grid.ds
    tyre = model.layout.tyre_rows
    x_start = np.asarray(x_start, float)
    bounds = [0, *sorted(resets), grid.K]
    X = np.empty((model.nx, grid.K + 1))
    x = x_start.copy()
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a:
            x[tyre] = x_start[tyre]
        X[:, a] = x
        sim = step.mapaccum("sim", b - a)
        seg = np.asarray(sim(x, force[None, a:b], force[None, a + 1:b + 1], q[:, a:b], q_mid[:, a:b],
                             q[:, a + 1:b + 1], h))
        X[:, a + 1:b + 1] = seg
        x = seg[:, -1].copy()
    return X


def resimulate(solution, factor: int = 5) -> CheckResult:
    """Re-simulate ``solution`` (a :class:`~tyrefit.race.solve.RaceSolution`) on a grid ``factor`` x finer,
    with its pit stops."""
    limits.check_factor(factor)
    model, grid = solution.model, solution.grid
    fine = grid.refined(factor)
    F_fine = np.interp(fine.s, grid.s, solution.force)
    X = simulate_controls(model, fine, solution.x[:, 0], F_fine, solution.options.pit_nodes(fine))
    share = model.wheels(X, F_fine, fine.node_params(model.wear_scale))["share"]
    worst = np.unravel_index(int(np.argmax(share)), share.shape)
    t_fine = X[model.index("t"), :: fine.n]
    lap_diff = np.diff(t_fine) - solution.lap_times
    nodes = X[:, ::factor]
    iv, it = model.index("v"), model.layout.rows("tread")
    return CheckResult(
        factor=factor, lap_time_diff=lap_diff, max_share=float(share.max()),
        max_share_nodes=float(solution.wheels["share"].max()),
        max_speed_diff=float(np.max(np.abs(nodes[iv] - solution.x[iv]))),
        max_tread_diff=float(np.max(np.abs(nodes[it] - solution.x[it]))),
        s_worst=float(fine.s[worst[1]]), x=X)
