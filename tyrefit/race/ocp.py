"""The minimum-time optimal control problem over N laps, transcribed and solved with IPOPT.

Transcription: a fixed arc-length grid of ``n`` nodes per lap (step ``ds =
lap length / n``), states and control at every node, trapezoidal collocation
between nodes (implicit, second order)::

    x_{k+1} - x_k = ds/2 (f(x_k, F_k, q_k) + f(x_{k+1}, F_{k+1}, q_{k+1}))

and the path constraints ``lower <= h(x_k, F_k, q_k) <= upper`` at every node (the declared
:class:`~tyrefit.race.constraints.NodeConstraint` objects of the model, see
:mod:`tyrefit.race.constraints`).  The node function is one CasADi SX function
mapped over all nodes, so building the problem costs the same for 1 or 15
laps and its derivatives are generated once.

Objective: race time ``t_K`` plus a small penalty on the rate of change of the
control, ``rate_weight * sum(ds * (dF/ds / 1 kN/m)^2)`` [s], which keeps the
controls smooth between nodes (its share of the objective is reported).

Boundary conditions
    one lap, periodic (``periodic=True``): speed, temperatures and control
    equal at the start and end of the lap; time starts at 0; wear starts at
    its given value (it is not periodic);
    race (``periodic=False``): temperatures and wear start at the given
    values, time at 0; speed and control at the start equal those at the
    finish (a flying start at the speed the car has when it crosses the line
    at the end).

The NLP is assembled from parts, each a function of this module: the variables
(:func:`variables`: states and control at every node, and the parameters of the compiled
problem), their bounds (:func:`bounds`, from the :class:`~tyrefit.race.layout.RaceLayout`), the
objective (:func:`objective`), the constraints (:func:`constraints`: a list of named
:class:`ConstraintBlock` rows, the path constraints among them declared by the model) and the
solver's options (:func:`tyrefit.race.ipopt.ipopt_options`, and the convexified Hessian).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Callable, Optional

import casadi as ca
import numpy as np

from .compiled import nlp_solver
from .errors import InfeasibleError, RaceError
from .grid import Grid
from .hessian import ConvexifiedHessian
from .ipopt import IpoptSettings, IterationMonitor, ipopt_options
from .layout import CONTROL
from .model import RaceModel

__all__ = ["NlpResult", "solve_nlp", "problem_key", "ConstraintBlock", "Variables",
           "variables", "bounds", "objective", "constraints", "parameter_values"]

#: the control-rate penalty measures dF/ds in kN/m
_RATE_UNIT = 1000.0


@dataclass(frozen=True)
class NlpResult:
    """Raw solution of one NLP: scaled variables (nv, K+1), multipliers and IPOPT statistics."""

    grid: Grid
    W: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    objective: float
    penalty: float
    status: str
    success: bool
    iterations: int
    seconds: float
    build_seconds: float
    periodic: bool
    stats: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ConstraintBlock:
    """Rows ``lower <= expression <= upper`` of the NLP's constraint vector."""

    name: str
    expression: ca.MX
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class Variables:
    """The NLP's symbols: ``w`` all variables (node-major: variable index = node * nv + row), ``X``
    (nx, K+1) and ``U`` (1, K+1) views of it; the parameters of the compiled problem: node
    parameters ``Q`` (nq, K+1) and ``Qm`` (nq, K) between the nodes (midpoints only), the reset mask
    ``M`` (1, K: 0 over the interval before a pit stop), the new tyres' state ``x_new`` (nx), ``mp``
    (1: periodic temperatures, 0: fixed to ``T0``) and ``T0``."""

    w: ca.MX
    X: ca.MX
    U: ca.MX
    Q: ca.MX
    Qm: ca.MX | None
    M: ca.MX
    x_new: ca.MX
    mp: ca.MX
    T0: ca.MX

    def parameters(self) -> ca.MX:
        q = [ca.vec(self.Q)] + ([ca.vec(self.Qm)] if self.Qm is not None else [])
        return ca.vertcat(*q, ca.vec(self.M), self.x_new, self.mp, self.T0)


def variables(model: RaceModel, grid: Grid, midpoints: bool = False) -> Variables:
    lay, K = model.layout, grid.K
    w = ca.MX.sym("w", lay.nv * (K + 1))
    W = ca.reshape(w, lay.nv, K + 1)
    return Variables(w, W[:lay.nx, :], W[lay.u, :], ca.MX.sym("q", lay.nq, K + 1),
                     ca.MX.sym("qm", lay.nq, K) if midpoints else None, ca.MX.sym("m", 1, K),
                     ca.MX.sym("xnew", lay.nx), ca.MX.sym("mp"), ca.MX.sym("T0", len(lay.temperature_rows)))


def parameter_values(model: RaceModel, grid: Grid, v: Variables, mask: np.ndarray, x_new: np.ndarray,
                     periodic: bool) -> np.ndarray:
    """Numbers for :meth:`Variables.parameters`."""
    q = [grid.node_params(model.wear_scale).T.ravel()]
    if v.Qm is not None:
        q.append(grid.midpoint_params(model.wear_scale).T.ravel())
    return np.concatenate([*q, mask, x_new, [1.0 if periodic else 0.0], x_new[model.layout.temperature_rows]])


def bounds(model: RaceModel, grid: Grid, x0: Optional[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Scaled lower and upper bounds ``(nv, K+1)``: the layout's at every node; at the start, time 0
    and the wear of ``x0``."""
    lay, K = model.layout, grid.K
    xs = lay.x_scale
    lo, hi = lay.x_bounds()
    lbx, ubx = np.empty((lay.nv, K + 1)), np.empty((lay.nv, K + 1))
    lbx[:lay.nx, :], ubx[:lay.nx, :] = (lo / xs)[:, None], (hi / xs)[:, None]
    lbx[lay.u, :], ubx[lay.u, :] = CONTROL.lower / CONTROL.scale, CONTROL.upper / CONTROL.scale
    it = lay.index("t")
    lbx[it, 0] = ubx[it, 0] = 0.0
    wears = lay.rows("wear")
    if wears and x0 is None:
        raise ValueError("x0 is needed to fix the initial wear")
    for i in wears:
        lbx[i, 0] = ubx[i, 0] = x0[i] / xs[i]
    return lbx, ubx


def _mapped(fn: ca.Function, n: int, threads: int) -> ca.Function:
    return fn.map(n, "thread", threads) if threads > 1 else fn.map(n)


def constraints(model: RaceModel, grid: Grid, v: Variables, node: ca.Function,
                settings: IpoptSettings) -> list[ConstraintBlock]:
    """The NLP's constraints, in the order the Hessian callback expects (:mod:`.hessian`):

    ``defects`` (nx x K, interval-major): trapezoidal collocation -- or, over the interval before
    a pit stop (``M = 0``), the tyre states' jump to ``x_new``; ``path`` (nh x (K+1), node-major):
    the model's declared node constraints; ``midpoints`` (``settings.midpoints``): the same
    between the nodes at the mean state and control; ``boundary``: speed and control periodic,
    temperatures periodic (``mp = 1``) or fixed to ``T0`` (``mp = 0``)."""
    lay, K, ds = model.layout, grid.K, grid.ds
    X, U = v.X, v.U
    Fs, H = _mapped(node, K + 1, settings.threads)(X, U, v.Q)
    defects = X[:, 1:] - X[:, :-1] - 0.5 * ds * (Fs[:, :-1] + Fs[:, 1:])
    follow = 1.0 - ca.DM(lay.tyre_column) @ (1.0 - v.M)
    jump = X[:, 1:] - ca.repmat(v.x_new, 1, K)
    nd = lay.nx * K
    out = [ConstraintBlock("defects", ca.vec(follow * defects + (1.0 - follow) * jump), np.zeros(nd), np.zeros(nd))]
    lo, hi = model.path_bounds(grid)
    out.append(ConstraintBlock("path", ca.vec(H), lo.T.ravel(), hi.T.ravel()))
    if v.Qm is not None:
        Hm = _mapped(model.path_function, K, settings.threads)(0.5 * (X[:, 1:] + X[:, :-1]), 0.5 * (U[1:] + U[:-1]),
                                                              v.Qm)
        lo, hi = model.path_bounds(grid, midpoints=True)
        out.append(ConstraintBlock("midpoints", ca.vec(Hm), lo.T.ravel(), hi.T.ravel()))
    iv, temps = lay.index("v"), lay.temperature_rows
    temp_rows = v.mp * (X[temps, K] - X[temps, 0]) + (1.0 - v.mp) * (X[temps, 0] - v.T0)
    nb = 2 + len(temps)
    out.append(ConstraintBlock("boundary", ca.vertcat(X[iv, K] - X[iv, 0], U[K] - U[0], temp_rows),
                               np.zeros(nb), np.zeros(nb)))
    return out


def objective(model: RaceModel, grid: Grid, v: Variables, settings: IpoptSettings) -> tuple[ca.MX, ca.MX]:
    """``(J, penalty)``: race time [s] plus the control-rate penalty
    ``rate_weight * sum(ds * (dF/ds in kN/m)^2)`` [s]."""
    lay, ds = model.layout, grid.ds
    it = lay.index("t")
    dU = (v.U[1:] - v.U[:-1]) * (CONTROL.scale / _RATE_UNIT) / ds
    penalty = settings.rate_weight * ds * ca.sumsqr(dU)
    return v.X[it, grid.K] * lay.x_scale[it] + penalty, penalty


def _reset_mask(grid: Grid, resets: tuple[int, ...]) -> np.ndarray:
    mask = np.ones(grid.K)
    for k in resets:
        if not 0 < k < grid.K:
            raise RaceError(f"a pit stop must be between two laps of the race, got node {k} of {grid.K}")
        mask[k - 1] = 0.0
    return mask


def _convexified_hessian(model: RaceModel, grid: Grid, settings: IpoptSettings, mode: str, mask: np.ndarray,
                         n_p: int, ng: int) -> ConvexifiedHessian:
    """IPOPT's ``hess_lag``: the exact node blocks, each made positive definite (see :mod:`.hessian`),
    and the control-rate band; the defect rows of a pit stop's jump (mask 0) are linear."""
    lay = model.layout
    a = CONTROL.scale / _RATE_UNIT / grid.ds
    kernel, S = model.node_hessian(None if mode == "none" else settings.opt_level, settings.threads)
    follow = 1.0 - lay.tyre_column @ (1.0 - mask[None, :])
    return ConvexifiedHessian(kernel, S, lay.nx, model.nh, grid.K, grid.ds, grid.node_params(model.wear_scale), follow,
                              2.0 * settings.rate_weight * grid.ds * a * a, n_p, ng, floor=settings.hessian_floor)


def _outcome(stats: dict, cb: IterationMonitor | None, label: str) -> tuple[str, bool, int]:
    """IPOPT's status (``Objective_Stalled`` when the stall rule stopped it), success and
    iterations; an infeasible problem raises :class:`InfeasibleError`."""
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
    if cb is not None and cb.stalled_at is not None and status == "User_Requested_Stop":
        status, success = "Objective_Stalled", True
    iters = int(stats.get("iter_count", cb.iteration if cb else -1))
    if status in ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"):
        raise InfeasibleError(
            f"the race problem{(' (' + label + ')') if label else ''} is infeasible for IPOPT ({status} after "
            f"{iters} iterations): the car cannot drive the track within the tyres' friction circles from the given "
            "state. Check the initial temperatures, the wear scale and the grid.")
    return status, success, iters


def problem_key(model: RaceModel, grid: Grid, settings: IpoptSettings) -> str:
    """A fingerprint of everything the NLP's expressions depend on: the node function (the model,
    its parameters, compound and car, serialised), the code that assembles the problem (this module,
    the model's and the layout), and the sizes and constants built into it (nodes, step, control-rate weight,
    midpoints, threads).  Everything else (curvature, bounds, initial state, pit stops) is a
    parameter or a bound of the compiled problem."""
    import hashlib
    from pathlib import Path

    from . import layout as _layout
    from . import model as _model

    h = hashlib.sha256(model.node_function.serialize().encode())
    for path in (Path(__file__), Path(_model.__file__), Path(_layout.__file__)):
        h.update(path.read_bytes())
    h.update(repr((model.nx, grid.K, float(grid.ds), settings.rate_weight, settings.midpoints,
                   settings.threads)).encode())
    return h.hexdigest()


def solve_nlp(model: RaceModel, grid: Grid, guess: np.ndarray, *, x0: Optional[np.ndarray] = None,
              periodic: bool = False, settings: IpoptSettings = IpoptSettings(),
              lam: tuple[np.ndarray, np.ndarray] | None = None,
              progress: Optional[Callable[[int, float, float], None]] = None, label: str = "",
              warm: bool = False, resets: tuple[int, ...] = (), mu_strategy: str = "adaptive") -> NlpResult:
    """Build and solve one NLP on ``grid``.

    ``guess``: scaled variables (nv, K+1) (states then control per node).
    ``x0``: unscaled initial state (nx,) -- temperatures and wear are fixed to it
    (speed and time entries are ignored); for ``periodic`` only its wear is used.
    ``lam``: multipliers (lam_x, lam_g) of a problem of the same size to warm-start from.
    ``resets``: nodes where new tyres are fitted (a pit stop at the end of a lap): over the
    interval before such a node the tyre states jump to their values in ``x0`` instead of
    following the ODE (speed and time stay continuous).  The resets are parameters of the
    compiled problem, so every choice of pit laps reuses one compiled library.  ``mu_strategy``:
    IPOPT's barrier strategy (``"adaptive"`` or ``"monotone"``).
    """
    t_build = _time.perf_counter()
    lay, K = model.layout, grid.K
    nv = lay.nv
    if guess.shape != (nv, K + 1):
        raise ValueError(f"guess must have shape {(nv, K + 1)}, got {guess.shape}")
    mode = settings.compile_mode(K + 1, grid.laps)
    exact_hessian = settings.hessian == "exact" or settings.midpoints
    node = (model.compiled_node_function(settings.opt_level, second_derivatives=exact_hessian) if mode == "node"
            else model.node_function)
    var = variables(model, grid, settings.midpoints)
    J, penalty = objective(model, grid, var, settings)
    blocks = constraints(model, grid, var, node, settings)
    g = ca.vertcat(*(b.expression for b in blocks))
    lbg, ubg = np.concatenate([b.lower for b in blocks]), np.concatenate([b.upper for b in blocks])
    lbx, ubx = bounds(model, grid, x0)
    mask = _reset_mask(grid, resets)
    x_new = np.zeros(lay.nx) if x0 is None else np.asarray(x0, float) / lay.x_scale
    pars = var.parameters()

    opts = ipopt_options(settings, mu_strategy=mu_strategy, lam=lam is not None, warm=warm)
    cb = None
    if progress is not None or settings.stall_iter > 0:
        cb = IterationMonitor(nv * (K + 1), g.shape[0], lbg, ubg, progress, settings.stall_iter,
                              settings.stall_tol * grid.laps, settings.stall_viol, lbx.T.ravel(), ubx.T.ravel(),
                              settings.stall_gap * grid.laps)
        opts["iteration_callback"] = cb
    hess = None if exact_hessian else _convexified_hessian(model, grid, settings, mode, mask, pars.shape[0],
                                                           g.shape[0])
    if hess is not None:
        opts["hess_lag"] = hess
    solver, compiled = nlp_solver({"x": var.w, "p": pars, "f": J, "g": g}, opts, compile=mode == "nlp",
                                   opt_level=settings.opt_level,
                                   key=problem_key(model, grid, settings) if mode == "nlp" else None)
    pen_fn = ca.Function("pen", [var.w], [penalty])
    stats_extra = {"compiled": compiled or (mode == "node" and node is not model.node_function), "compile_mode": mode,
                   "hessian": "convexified" if hess is not None else "exact"}
    build_s = _time.perf_counter() - t_build
    # column-major reshape: variable index = node * nv + row
    args = dict(x0=np.asarray(guess, float).T.ravel(), p=parameter_values(model, grid, var, mask, x_new, periodic),
                lbx=lbx.T.ravel(), ubx=ubx.T.ravel(), lbg=lbg, ubg=ubg)
    if lam is not None:
        args["lam_x0"], args["lam_g0"] = lam
    t0 = _time.perf_counter()
    sol = solver(**args)  # (``hess`` -- a Python callback inside the solver -- lives until here)
    seconds = _time.perf_counter() - t0
    stats = solver.stats()
    Wopt = np.asarray(sol["x"]).ravel().reshape(K + 1, nv).T
    status, success, iters = _outcome(stats, cb, label)
    if cb is not None:
        stats_extra["duality_gap"] = cb.gap
    return NlpResult(grid, Wopt, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel(),
                     float(sol["f"]), float(pen_fn(sol["x"])), status, success, iters, seconds, build_s,
                     periodic, {**stats_extra, **{k: v for k, v in stats.items() if isinstance(v, (int, float, str))}})
