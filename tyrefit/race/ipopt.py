"""IPOPT settings of the race problem, and the iteration callback that reports progress and stops a stalled solve."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable, Optional

import casadi as ca
import numpy as np

from .. import codegen
from .errors import RaceError

__all__ = ["IpoptSettings", "IterationMonitor", "ipopt_options"]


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
    #: IPOPT's barrier strategy for races with wear (the adaptive one drives the barrier parameter
    #: down before the multipliers of a long stint settle; docs/race.md)
    wear_mu_strategy: str = "monotone"
    #: stop early once the objective has stalled: over the last ``stall_iter`` iterations it moved
    #: less than ``stall_tol`` seconds per lap while the constraints held to ``stall_viol`` (scaled)
    #: and the duality gap of the inequalities and bounds (sum of multiplier x distance to the
    #: bound, about what the barrier still costs) is below ``stall_gap`` seconds per lap -- the
    #: guard keeps the rule from firing on the plateau of one barrier subproblem (docs/race.md);
    #: IPOPT's own tolerance comes much later, after iterations that change the race time by a few
    #: milliseconds (``stall_iter=0``: off)
    stall_iter: int = 6
    stall_tol: float = 2.5e-4
    stall_viol: float = 1e-5
    stall_gap: float = 1e-2
    #: "auto" compiles the whole NLP only for one-lap problems of at most this many nodes (the
    #: periodic laps every race and stint starts from: one size per grid step); races of several
    #: laps, whose sizes vary, compile only the node function and its Jacobian, once per model (the
    #: whole NLP's C code grows with its size; docs/race.md)
    node_jit_above: int = 3000
    #: IPOPT's sparse linear solver: MUMPS (bundled; so is "spral"); "ma27"/"ma57" need a separately
    #: installed HSL library
    linear_solver: str = "mumps"
    #: Hessian of the Lagrangian given to IPOPT: "convexified" -- every node block made positive
    #: definite by reflecting its negative eigenvalues (:mod:`tyrefit.race.hessian`) -- or "exact"
    #: (IPOPT regularises it when it has the wrong inertia).  With ``midpoints`` the path constraints
    #: couple neighbouring nodes and the exact Hessian is used.  ``hessian_floor``: smallest
    #: eigenvalue of a block, relative to its largest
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
        c = self.compile
        if c is False or c == "none" or codegen.find_compiler() is None:
            return "none"
        if c is True or c == "nlp":
            return "nlp"
        if c == "node":
            return "node"
        return "nlp" if laps == 1 and nodes <= self.node_jit_above else "node"


#: the stall rule never stops IPOPT before this many iterations
_STALL_MIN_ITER = 10


class IterationMonitor(ca.Callback):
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


def ipopt_options(settings: IpoptSettings, *, mu_strategy: str = "adaptive", lam: bool = False,
                  warm: bool = False) -> dict:
    """``nlpsol`` options of one solve: tolerances, barrier strategy and linear solver from
    ``settings``; a warm start from multipliers (``lam``) or from a point near the solution (``warm``)."""
    opts = {
        "ipopt.tol": settings.tol, "ipopt.acceptable_tol": settings.acceptable_tol,
        "ipopt.acceptable_iter": 15, "ipopt.max_iter": settings.max_iter,
        "ipopt.print_level": settings.print_level, "print_time": False,
        "ipopt.mu_strategy": mu_strategy, "ipopt.linear_solver": settings.linear_solver,
        "ipopt.sb": "yes",
        "ipopt.print_timing_statistics": "yes" if settings.print_level >= 5 else "no",
    }
    if lam:
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                     "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-4})
    elif warm:
        opts.update({"ipopt.mu_init": settings.warm_mu, "ipopt.bound_push": 1e-4, "ipopt.bound_frac": 1e-4})
    return opts
