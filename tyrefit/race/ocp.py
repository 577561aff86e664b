"""The minimum-time optimal control problem over N laps, transcribed and solved with IPOPT.

Transcription: a fixed arc-length grid of ``n`` nodes per lap (step ``ds =
lap length / n``), states and control at every node, trapezoidal collocation
between nodes (implicit, second order)::

    x_{k+1} - x_k = ds/2 (f(x_k, F_k, q_k) + f(x_{k+1}, F_{k+1}, q_{k+1}))

and the path constraints ``h(x_k, F_k, q_k) <= 0`` at every node (see
:mod:`tyrefit.race.model`).  The node function is one CasADi SX function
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
"""

from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass, field
from typing import Callable, Optional

import casadi as ca
import numpy as np

from ..io.schema import CORNERS
from ..synth.track import Track
from .errors import InfeasibleError, RaceError
from .compiled import nlp_solver
from .hessian import ConvexifiedHessian
from .model import F_SCALE, RaceModel

__all__ = ["Grid", "NlpResult", "solve_nlp", "IpoptSettings"]

#: bounds of the unscaled variables
V_MIN, V_MAX = 5.0, 110.0
F_MIN, F_MAX = -9.0e4, 3.0e4
T_MIN, T_MAX = -20.0, 300.0


@dataclass(frozen=True, eq=False)
class Grid:
    """Nodes ``k = 0..K`` (``K = n * laps``) along ``laps`` laps of ``track``."""

    track: Track
    n: int
    laps: int

    @classmethod
    def for_step(cls, track: Track, ds: float, laps: int) -> "Grid":
        if not (np.isfinite(ds) and ds > 0):
            raise RaceError(f"grid step must be a positive number of metres, got {ds!r}")
        n = int(round(track.length / ds))
        if n < 20:
            raise RaceError(f"a grid step of {ds} m leaves {n} nodes on a {track.length:.0f} m lap; use <= "
                            f"{track.length / 20:.0f} m")
        return cls(track, n, int(laps))

    @property
    def ds(self) -> float:
        return self.track.length / self.n

    @property
    def K(self) -> int:
        return self.n * self.laps

    @property
    def s(self) -> np.ndarray:
        """Distance from the start of the race [m] at each node."""
        return np.arange(self.K + 1) * self.ds

    @property
    def lap(self) -> np.ndarray:
        """Lap number (from 1) of each node; the last node ends the last lap."""
        k = np.arange(self.K + 1)
        return np.minimum(k // self.n, self.laps - 1) + 1

    @property
    def distance(self) -> np.ndarray:
        """Distance into the lap [m]."""
        return self.s - (self.lap - 1) * self.track.length

    @property
    def kappa(self) -> np.ndarray:
        """Track curvature at the nodes [1/m]."""
        return self.track.curvature_at(self.s)

    def node_params(self, wear_scale: float = 1.0) -> np.ndarray:
        """(4, K+1): curvature, distance into the lap, lap number, wear scale."""
        return np.vstack([self.kappa, self.distance, self.lap.astype(float), np.full(self.K + 1, wear_scale)])

    def refined(self, factor: int) -> "Grid":
        return Grid(self.track, self.n * int(factor), self.laps)

    def with_laps(self, laps: int) -> "Grid":
        return Grid(self.track, self.n, int(laps))


def _default_opt_level() -> str:
    """``$TYREFIT_RACE_OPT`` (e.g. ``-O0`` for quick compiles in tests), default ``-O1``."""
    return os.environ.get("TYREFIT_RACE_OPT", "-O1")


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT and build settings: tolerances, iteration limit, control-rate weight [s per (kN/m)^2 m],
    threads of the mapped node function, whether to compile (and at which optimisation level),
    midpoint checks of the path constraints, barrier parameter of warm starts."""

    tol: float = 1e-6
    acceptable_tol: float = 1e-5
    max_iter: int = 1500
    rate_weight: float = 1e-5
    threads: int = 2
    print_level: int = 0
    compile: bool | str = "auto"
    opt_level: str = field(default_factory=_default_opt_level)
    midpoints: bool = False
    warm_mu: float = 1e-3
    #: IPOPT's barrier strategy for races with wear: on stints of 12 laps the adaptive strategy
    #: drives the barrier parameter to 1e-9 long before the multipliers settle and then creeps
    #: (still 25 s off after 360 iterations); the monotone one solves the stint in 160
    wear_mu_strategy: str = "monotone"
    #: stop early once the objective has stalled: over the last ``stall_iter`` iterations it moved
    #: less than ``stall_tol`` seconds per lap while the constraints held to ``stall_viol`` (scaled)
    #: and the duality gap of the inequalities and bounds (sum of multiplier x distance to the
    #: bound, about what the barrier still costs) is below ``stall_gap`` seconds per lap -- without
    #: that guard the rule also fires on the plateau of one barrier subproblem (monotone strategy at
    #: mu = 1e-4: 5 laps at 5 m stopped 0.08 s per lap slow, at a gap of 5.4 s; adaptive, 15 laps at
    #: 10 m: a plateau at a gap of 0.3-0.5 s, 24 ms above the optimum, while the stall that follows
    #: comes at 0.05 s); IPOPT's own tolerance is reached much later, after many iterations that
    #: change the race time by a few milliseconds (``stall_iter=0``: off)
    stall_iter: int = 6
    stall_tol: float = 2.5e-4
    stall_viol: float = 1e-5
    stall_gap: float = 1e-2
    #: "auto" compiles the whole NLP only for one-lap problems of at most this many nodes (the
    #: periodic laps every race and stint starts from: one size per grid step); races of several
    #: laps, whose sizes vary, compile only the node function and its Jacobian, once per model (3
    #: laps at 10 m: 6.2 s of IPOPT against 5.8 s with the whole NLP compiled, which costs 17 s of
    #: gcc and 10-50 MB of cache for every number of laps)
    node_jit_above: int = 3000
    #: IPOPT's sparse linear solver: MUMPS (bundled).  SPRAL is bundled too but was 4x slower here
    #: (one lap at 5 m); "ma27"/"ma57" need a separately installed HSL library
    linear_solver: str = "mumps"
    #: Hessian of the Lagrangian given to IPOPT: "convexified" -- every node block made positive
    #: definite by reflecting its negative eigenvalues (:mod:`tyrefit.race.hessian`; 15 laps at 5 m:
    #: 46 instead of 144 iterations) -- or "exact" (IPOPT regularises it when it has the wrong
    #: inertia).  With ``midpoints`` the path constraints couple neighbouring nodes and the exact
    #: Hessian is used.  ``hessian_floor``: smallest eigenvalue of a block, relative to its largest
    hessian: str = "convexified"
    hessian_floor: float = 1e-8

    def __post_init__(self) -> None:
        if self.hessian not in ("convexified", "exact"):
            raise RaceError(f'hessian must be "convexified" or "exact", got {self.hessian!r}')
        if not (np.isfinite(self.hessian_floor) and 0.0 < self.hessian_floor < 1.0):
            raise RaceError(f"hessian_floor must be between 0 and 1, got {self.hessian_floor!r}")

    def compile_mode(self, nodes: int, laps: int = 1) -> str:
        """``"nlp"`` (whole NLP compiled and cached on disk), ``"node"`` (only the node function and
        its Jacobian compiled and cached -- just in time with the exact Hessian -- so the NLP's size
        does not enter the compiled code; see :meth:`RaceModel.compiled_node_function`) or
        ``"none"`` (CasADi virtual machine)."""
        from ..model.compile import find_compiler

        c = self.compile
        if c is False or c == "none" or find_compiler() is None:
            return "none"
        if c is True or c == "nlp":
            return "nlp"
        if c == "node":
            return "node"
        return "nlp" if laps == 1 and nodes <= self.node_jit_above else "node"


@dataclass
class NlpResult:
    """Raw solution of one NLP: scaled variables (nx+1, K+1), multipliers and IPOPT statistics."""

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


#: the stall rule never stops IPOPT before this many iterations
_STALL_MIN_ITER = 10


class _Progress(ca.Callback):
    """IPOPT iteration callback: reports (iteration, objective, constraint violation) to ``fn`` and
    asks IPOPT to stop once the objective has stalled (see :class:`IpoptSettings`)."""

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray, fn: Optional[Callable],
                 stall_iter: int = 0, stall_tol: float = 0.0, stall_viol: float = 0.0,
                 lbx: np.ndarray | None = None, ubx: np.ndarray | None = None, stall_gap: float = np.inf) -> None:
        ca.Callback.__init__(self)
        self._nx, self._ng = nx, ng
        self._lbg, self._ubg = lbg, ubg
        self._lbx = np.full(nx, -np.inf) if lbx is None else np.asarray(lbx, float)
        self._ubx = np.full(nx, np.inf) if ubx is None else np.asarray(ubx, float)
        #: the duality gap at the last iteration [objective units] (see :meth:`duality_gap`)
        self.gap = float("nan")
        self._fn = fn
        self._stall = (int(stall_iter), float(stall_tol), float(stall_viol))
        self._stall_gap = float(stall_gap)
        self._history: list[float] = []
        self.iteration = 0
        #: the iteration at which the stall rule stopped IPOPT (None: it did not)
        self.stalled_at: int | None = None
        self.construct("race_progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    @staticmethod
    def _gap(value, lam, lb, ub) -> float:
        """Sum over the finite, non-fixed bounds of |multiplier| x distance to its bound (the
        multiplier's sign says which bound it belongs to: negative lower, positive upper)."""
        free = lb < ub
        lo = free & np.isfinite(lb) & (lam < 0)
        hi = free & np.isfinite(ub) & (lam > 0)
        return float(np.sum(-lam[lo] * (value[lo] - lb[lo])) + np.sum(lam[hi] * (ub[hi] - value[hi])))

    def duality_gap(self, x, g, lam_x, lam_g) -> float:
        return self._gap(x, lam_x, self._lbx, self._ubx) + self._gap(g, lam_g, self._lbg, self._ubg)

    def eval(self, arg):
        g = np.asarray(arg[2]).ravel() if self._ng else np.zeros(0)
        viol = float(np.max(np.maximum(self._lbg - g, g - self._ubg), initial=0.0))
        f = float(arg[1])
        x = np.asarray(arg[0]).ravel()
        lam_x = np.asarray(arg[3]).ravel()
        lam_g = np.asarray(arg[4]).ravel() if self._ng else np.zeros(0)
        self.gap = self.duality_gap(x, g, lam_x, lam_g)
        if self._fn is not None:
            self._fn(self.iteration, f, viol)
        self.iteration += 1
        n, tol, vtol = self._stall
        self._history.append(f)
        if n > 0 and viol <= vtol and self.gap <= self._stall_gap and self.iteration >= _STALL_MIN_ITER \
                and len(self._history) > n:
            recent = np.array(self._history[-(n + 1):])
            if recent.max() - recent.min() <= tol:
                self.stalled_at = self.iteration - 1
                return [1]  # non-zero: IPOPT stops with User_Requested_Stop and returns this iterate
        return [0]


def _parameters(grid: Grid, midpoints: bool, wear_scale: float) -> np.ndarray:
    q = grid.node_params(wear_scale)
    out = [q.T.ravel()]
    if midpoints:
        h = grid.ds
        s_mid = grid.s[:-1] + 0.5 * h
        qm = np.vstack([grid.track.curvature_at(s_mid), q[1, :-1] + 0.5 * h, q[2:, :-1]])
        out.append(qm.T.ravel())
    return np.concatenate(out)


def problem_key(model: RaceModel, grid: Grid, settings: IpoptSettings) -> str:
    """A fingerprint of everything the NLP's expressions depend on: the node function (the model,
    its parameters, compound and car, serialised), the code that assembles the problem (this module
    and the model's), and the sizes and constants built into it (nodes, step, control-rate weight,
    midpoints, threads).  Everything else (curvature, bounds, initial state, pit stops) is a
    parameter or a bound of the compiled problem."""
    import hashlib
    from pathlib import Path

    from . import model as _model

    h = hashlib.sha256(model.node_function.serialize().encode())
    for path in (Path(__file__), Path(_model.__file__)):
        h.update(path.read_bytes())
    h.update(repr((model.nx, grid.K, float(grid.ds), settings.rate_weight, settings.midpoints,
                   settings.threads)).encode())
    return h.hexdigest()


def solve_nlp(model: RaceModel, grid: Grid, guess: np.ndarray, *, x0: Optional[np.ndarray] = None,
              periodic: bool = False, settings: IpoptSettings = IpoptSettings(),
              lam: tuple[np.ndarray, np.ndarray] | None = None,
              progress: Optional[Callable[[int, float, float], None]] = None, label: str = "",
              warm: bool = False, resets: tuple[int, ...] = (), pit_loss: float = 0.0,
              mu_strategy: str = "adaptive") -> NlpResult:
    """Build and solve one NLP on ``grid``.

    ``guess``: scaled variables (nx+1, K+1) (states then control per node).
    ``x0``: unscaled initial state (nx,) -- temperatures and wear are fixed to it
    (speed and time entries are ignored); for ``periodic`` only its wear is used.
    ``lam``: multipliers (lam_x, lam_g) of a problem of the same size to warm-start from.
    ``resets``: nodes where new tyres are fitted (a pit stop at the end of a lap): over the
    interval before such a node the tyre states jump to their values in ``x0`` instead of
    following the ODE (speed and time stay continuous); ``pit_loss`` [s] per reset is added
    to the reported objective.  The resets are parameters of the compiled problem, so every
    choice of pit laps reuses one compiled library.  ``mu_strategy``: IPOPT's barrier strategy
    (``"adaptive"`` or ``"monotone"``).
    """
    t_build = _time.perf_counter()
    nx, K = model.nx, grid.K
    nv = nx + 1
    if guess.shape != (nv, K + 1):
        raise ValueError(f"guess must have shape {(nv, K + 1)}, got {guess.shape}")
    Wsym = ca.MX.sym("w", nv * (K + 1))
    W = ca.reshape(Wsym, nv, K + 1)
    X, U = W[:nx, :], W[nx, :]
    Q = ca.MX.sym("q", 4, K + 1)
    mode = settings.compile_mode(K + 1, grid.laps)
    exact_hessian = settings.hessian == "exact" or settings.midpoints
    node = (model.compiled_node_function(settings.opt_level, second_derivatives=exact_hessian) if mode == "node"
            else model.node_function)
    mapped = node.map(K + 1, "thread", settings.threads) if settings.threads > 1 else node.map(K + 1)
    Fs, H = mapped(X, U, Q)
    ds = grid.ds
    defects = X[:, 1:] - X[:, :-1] - 0.5 * ds * (Fs[:, :-1] + Fs[:, 1:])
    xs = model.x_scale
    i_t = model.index("t")
    # control-rate penalty [s]: rate_weight * sum(ds * (dF/ds in kN/m)^2)
    dU = (U[1:] - U[:-1]) * (F_SCALE / 1000.0) / ds
    penalty = settings.rate_weight * ds * ca.sumsqr(dU)
    time_end = X[i_t, K] * xs[i_t]
    j_scale = 1.0  # objective in seconds: per-node gradients of order 0.1, so the tolerances mean something
    J = (time_end + penalty) / j_scale

    temps = [model.index(f"{k}_{c}") for k in ("tread", "carcass") for c in CORNERS]
    wears = [model.index(f"wear_{c}") for c in CORNERS] if model.wear else []
    # pit stops as parameters (so that one compiled problem serves every pit lap): over an
    # interval with reset mask m_k = 0 the tyre states jump to x_new instead of following the ODE
    Mk = ca.MX.sym("m", 1, K)
    Xnew = ca.MX.sym("xnew", nx)
    tyre = np.zeros((nx, 1))
    tyre[temps + wears] = 1.0
    Mrow = 1.0 - ca.DM(tyre) @ (1.0 - Mk)
    jump = X[:, 1:] - ca.repmat(Xnew, 1, K)
    dvec = ca.vec(Mrow * defects + (1.0 - Mrow) * jump)
    nd = dvec.shape[0]
    g_list = [dvec, ca.vec(H)]
    lbg = [np.zeros(nd), np.full(H.shape[0] * (K + 1), -np.inf)]
    ubg = [np.zeros(nd), np.zeros(H.shape[0] * (K + 1))]
    if settings.midpoints:
        # friction circles and power also midway between nodes (mean state and control, curvature there)
        Qm = ca.MX.sym("qm", 4, K)
        pmap = model.path_function.map(K, "thread", settings.threads) if settings.threads > 1 \
            else model.path_function.map(K)
        Hm = pmap(0.5 * (X[:, 1:] + X[:, :-1]), 0.5 * (U[1:] + U[:-1]), Qm)
        g_list.append(ca.vec(Hm))
        lbg.append(np.full(Hm.shape[0] * K, -np.inf))
        ubg.append(np.zeros(Hm.shape[0] * K))
    # boundary conditions
    # speed and control: periodic always; temperatures: periodic (mp = 1) or fixed to x0 (mp = 0),
    # a parameter, so that the periodic lap and a lap from given temperatures share one compiled problem
    iv = model.index("v")
    mp = ca.MX.sym("mp")
    T0 = ca.MX.sym("T0", len(temps))
    temp_rows = mp * (X[temps, K] - X[temps, 0]) + (1.0 - mp) * (X[temps, 0] - T0)
    g_list.append(ca.vertcat(X[iv, K] - X[iv, 0], U[K] - U[0], temp_rows))
    lbg.append(np.zeros(2 + len(temps)))
    ubg.append(np.zeros(2 + len(temps)))
    g = ca.vertcat(*g_list)
    lbg_a, ubg_a = np.concatenate(lbg), np.concatenate(ubg)

    lbx = np.empty((nv, K + 1))
    ubx = np.empty((nv, K + 1))
    lbx[:nx, :] = -np.inf
    ubx[:nx, :] = np.inf
    lbx[0, :], ubx[0, :] = V_MIN / xs[0], V_MAX / xs[0]
    lbx[i_t, :], ubx[i_t, :] = 0.0, np.inf
    for i in temps:
        lbx[i, :], ubx[i, :] = T_MIN / xs[i], T_MAX / xs[i]
    for i in wears:
        lbx[i, :], ubx[i, :] = -1.0, np.inf
    lbx[nx, :], ubx[nx, :] = F_MIN / F_SCALE, F_MAX / F_SCALE
    lbx[i_t, 0] = ubx[i_t, 0] = 0.0
    fixed = wears
    if fixed:
        if x0 is None:
            raise ValueError("x0 is needed to fix the initial temperatures / wear")
        for i in fixed:
            lbx[i, 0] = ubx[i, 0] = x0[i] / xs[i]
    mask = np.ones(K)
    for k in resets:
        if not 0 < k < K:
            raise RaceError(f"a pit stop must be between two laps of the race, got node {k} of {K}")
        mask[k - 1] = 0.0
    x_new = np.zeros(nx) if x0 is None else np.asarray(x0, float) / xs

    opts = {
        "ipopt.tol": settings.tol, "ipopt.acceptable_tol": settings.acceptable_tol,
        "ipopt.acceptable_iter": 15, "ipopt.max_iter": settings.max_iter,
        "ipopt.print_level": settings.print_level, "print_time": False,
        "ipopt.mu_strategy": mu_strategy, "ipopt.linear_solver": settings.linear_solver,
        "ipopt.sb": "yes",
        "ipopt.print_timing_statistics": "yes" if settings.print_level >= 5 else "no",
    }
    if lam is not None:
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                     "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-4})
    elif warm:
        opts.update({"ipopt.mu_init": settings.warm_mu, "ipopt.bound_push": 1e-4, "ipopt.bound_frac": 1e-4})
    cb = None
    if progress is not None or settings.stall_iter > 0:
        cb = _Progress(nv * (K + 1), g.shape[0], lbg_a, ubg_a, progress, settings.stall_iter,
                       settings.stall_tol * grid.laps, settings.stall_viol, lbx.T.ravel(), ubx.T.ravel(),
                       settings.stall_gap * grid.laps)
        opts["iteration_callback"] = cb
    pars = ca.vertcat(ca.vec(Q), ca.vec(Qm)) if settings.midpoints else ca.vec(Q)
    pars = ca.vertcat(pars, ca.vec(Mk), Xnew, mp, T0)
    hess = None
    if not exact_hessian:
        # the exact node blocks, each made positive definite (see .hessian); the defect rows of a
        # pit stop's jump (mask 0) are linear
        a = F_SCALE / 1000.0 / ds
        hess = ConvexifiedHessian(*model.node_hessian(None if mode == "none" else settings.opt_level, settings.threads),
                                  nx, H.shape[0], K, ds, grid.node_params(model.wear_scale),
                                  1.0 - tyre @ (1.0 - mask[None, :]), 2.0 * settings.rate_weight * ds * a * a,
                                  pars.shape[0], g.shape[0], floor=settings.hessian_floor)
        opts["hess_lag"] = hess
    solver, compiled = nlp_solver({"x": Wsym, "p": pars, "f": J, "g": g}, opts, compile=mode == "nlp",
                                   opt_level=settings.opt_level,
                                   key=problem_key(model, grid, settings) if mode == "nlp" else None)
    pen_fn = ca.Function("pen", [Wsym], [penalty])
    stats_extra = {"compiled": compiled or (mode == "node" and node is not model.node_function), "compile_mode": mode,
                   "hessian": "convexified" if hess is not None else "exact"}
    build_s = _time.perf_counter() - t_build
    args = dict(x0=np.asarray(guess, float).T.ravel(), p=np.concatenate([_parameters(grid, settings.midpoints, model.wear_scale),
                                                                         mask, x_new, [1.0 if periodic else 0.0],
                                                                         x_new[temps]]),
                lbx=lbx.T.ravel(), ubx=ubx.T.ravel(), lbg=lbg_a, ubg=ubg_a)
    # column-major reshape: variable index = node * nv + row
    if lam is not None:
        args["lam_x0"], args["lam_g0"] = lam
    t0 = _time.perf_counter()
    sol = solver(**args)  # (``hess`` -- a Python callback inside the solver -- lives until here)
    seconds = _time.perf_counter() - t0
    stats = solver.stats()
    Wopt = np.asarray(sol["x"]).ravel().reshape(K + 1, nv).T
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
    if cb is not None and cb.stalled_at is not None and status == "User_Requested_Stop":
        status, success = "Objective_Stalled", True
    if cb is not None:
        stats_extra["duality_gap"] = cb.gap
    iters = int(stats.get("iter_count", cb.iteration if cb else -1))
    if status in ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"):
        raise InfeasibleError(
            f"the race problem{(' (' + label + ')') if label else ''} is infeasible for IPOPT ({status} after "
            f"{iters} iterations): the car cannot drive the track within the tyres' friction circles from the given "
            "state. Check the initial temperatures, the wear scale and the grid.")
    return NlpResult(grid, Wopt, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel(),
                     float(sol["f"]) * j_scale + pit_loss * len(resets), float(pen_fn(sol["x"])), status, success, iters, seconds, build_s,
                     periodic, {**stats_extra, **{k: v for k, v in stats.items() if isinstance(v, (int, float, str))}})
