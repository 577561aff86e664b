"""A convexified Hessian of the race NLP's Lagrangian, handed to IPOPT instead of the exact one.

Why
    The Lagrangian is not convex where a cold tyre is at its friction limit: there the
    frictional heat rises steeply with speed and the tread-temperature multipliers value that
    heat (``benchmarks/race_curvature.py`` measures the negative eigenvalues of the node
    blocks).  IPOPT then adds ``delta * I`` to the *whole* Hessian in nearly every iteration,
    which damps the Newton step in every direction and at every node, and the race time crawls.

What
    The Hessian is block diagonal, one ``(nx+1) x (nx+1)`` block per node (the trapezoidal
    defects and the path constraints each involve one node's states and control; the
    control-rate penalty adds a constant, positive semi-definite band that couples neighbouring
    controls).  Each block ``B_k`` is replaced by ``V |Lambda| V^T``: its eigenvalues are
    reflected to their absolute values and floored at ``floor * max(1, max |lambda|)`` (the
    "eigen-reflect" convexification of SQP codes for optimal control).  The modified Hessian is
    positive definite, so IPOPT's inertia correction is rarely needed, and the change is local:
    only nodes and directions of negative curvature are touched.  The constraints, the
    Jacobian, the gradient and the convergence test are exact, so a converged point is a KKT
    point of the original problem; only the path to it changes.

What it changes in iterations and run time: docs/race.md (measured by benchmarks/bench_race.py).

The node blocks come from one CasADi function (the Hessian of ``w_f . f + w_h . h`` for one
node), evaluated by a compiled C loop cached like the NLP (:class:`NodeBlocks`); the
eigen-decompositions are batched in NumPy.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

from .. import codegen
from ..codegen import DOUBLES, LONG
from .compiled import FLAGS

__all__ = ["ConvexifiedHessian", "NodeBlocks", "node_hessian_function"]

#: C loop over the nodes: node k's inputs at X + k*NX, U + k, Q + k*NQ, WF + k*NX, WH + k*NH (row-major
#: (K+1, n) arrays), its dense m x m block (column-major) at B + k*M*M; the sizes are #defines written
#: from the race model's layout; ``tf_alloc``/``tf_free`` come from :func:`tyrefit.codegen.work_arrays_c`
_DRIVER = codegen.work_arrays_c("race_node_hess") + r"""
int tf_blocks(long long k0, long long k1, const double* X, const double* U, const double* Q,
              const double* WF, const double* WH, double* B) {
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0;
  if (tf_alloc(&arg, &res, &iw, &w)) return 1;
  for (k = k0; k < k1; ++k) {
    arg[0] = X + k * TF_NX; arg[1] = U + k; arg[2] = Q + k * TF_NQ; arg[3] = WF + k * TF_NX; arg[4] = WH + k * TF_NH;
    res[0] = B + k * TF_M * TF_M;
    flag |= race_node_hess(arg, res, iw, w, 0);
  }
  tf_free(arg, res, iw, w);
  return flag;
}
"""


def node_hessian_function(model) -> tuple[ca.Function, np.ndarray]:
    """``(xs, us, q, wf, wh) -> vec(B)`` and the variable indices ``S`` of ``B``: the Hessian, in
    the scaled node variables ``z = (xs, us)``, of ``wf . fs(xs, us, q) + wh . h(xs, us, q)``
    (``fs``: scaled ``dx/ds``, ``h``: path constraints of :attr:`RaceModel.node_function`),
    restricted to the variables that enter it nonlinearly (``B`` is dense ``len(S) x len(S)``;
    the time state, for one, enters linearly)."""
    nx = model.nx
    xs, us, q = ca.SX.sym("xs", nx), ca.SX.sym("us"), ca.SX.sym("q", model.layout.nq)
    fs, h = model.node_function(xs, us, q)
    wf, wh = ca.SX.sym("wf", nx), ca.SX.sym("wh", h.shape[0])
    B, _ = ca.hessian(ca.dot(wf, fs) + ca.dot(wh, h), ca.vertcat(xs, us))
    S = np.array(sorted(set(B.sparsity().row())), dtype=np.int64)
    sub = ca.densify(B[S.tolist(), S.tolist()])
    fn = ca.Function("race_node_hess", [xs, us, q, wf, wh], [ca.reshape(sub, S.size ** 2, 1)],
                     ["xs", "us", "q", "wf", "wh"], ["b"])
    return fn, S


class NodeBlocks:
    """``NodeBlocks(fn, S, nx, nh, nq)(X, U, Q, WF, WH) -> B (K+1, m, m)``: ``fn`` (see
    :func:`node_hessian_function`) evaluated at every node.  A C loop compiled and cached on disk
    and called through ctypes (which releases the GIL, so ``threads`` halves of the nodes run in
    parallel) -- CasADi's own map spends more time converting its 10^5-10^6 numbers between NumPy
    and CasADi than computing them.  Without a C compiler (or ``opt_level=None``) the mapped CasADi
    function."""

    def __init__(self, fn: ca.Function, S: np.ndarray, nx: int, nh: int, nq: int, *,
                 opt_level: str | None = "-O1", threads: int = 1) -> None:
        self.fn, self.m, self.nx, self.nh, self.nq = fn, int(np.size(S)), nx, nh, nq
        self.threads = max(1, int(threads))
        self.lib = None
        self._pool: ThreadPoolExecutor | None = None
        self._maps: dict[int, ca.Function] = {}
        cc = codegen.find_compiler() if opt_level is not None else None
        if cc is None:
            return

        def write(tmp: Path) -> Path:
            gen = ca.CodeGenerator("race_node_hess.c", {"with_header": False, "casadi_real": "double",
                                                        "casadi_int": "long long int"})
            gen.add(fn)
            gen.generate(str(tmp) + os.sep)
            c_file = tmp / "race_node_hess.c"
            sizes = "".join(f"#define TF_{k} {v}\n" for k, v in (("NX", nx), ("NH", nh), ("NQ", nq), ("M", self.m)))
            c_file.write_text(c_file.read_text() + "\n" + sizes + _DRIVER)
            return c_file

        lib = codegen.cached_library("race_node_hess", write, cc, [opt_level, *FLAGS],
                                     what=f"the race Hessian's node blocks with {cc}", stacklevel=2)
        if lib.path is not None:
            self.lib = codegen.load_library(lib.path, tf_blocks=[LONG, LONG] + [DOUBLES] * 6)

    def parallel_map(self, fn, parts: list) -> list:
        """``[fn(p) for p in parts]``, on ``threads`` threads of one pool kept for the solve (the
        callers -- ctypes, LAPACK -- release the GIL)."""
        if self.threads == 1 or len(parts) == 1:
            return [fn(p) for p in parts]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads)
        return list(self._pool.map(fn, parts))

    def __call__(self, X, U, Q, WF, WH) -> np.ndarray:
        """Row-major node arrays (K+1, nx), (K+1,), (K+1, nq), (K+1, nx), (K+1, nh)."""
        n = X.shape[0]
        m = self.m
        if self.lib is None:
            if n not in self._maps:
                self._maps[n] = self.fn.map(n, "thread", self.threads) if self.threads > 1 else self.fn.map(n)
            b = self._maps[n](X.T, U[None, :], Q.T, WF.T, WH.T).full()
            return b.T.reshape(n, m, m).transpose(0, 2, 1)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (X, U, Q, WF, WH)]
        B = np.empty((n, m, m))
        ptrs = [codegen.pointer(a) for a in (*arrays, B)]
        cuts = np.linspace(0, n, self.threads + 1).astype(int)
        flags = self.parallel_map(lambda ab: self.lib.tf_blocks(int(ab[0]), int(ab[1]), *ptrs),
                                  list(zip(cuts[:-1], cuts[1:])))
        if any(flags):
            raise RuntimeError("the compiled node-Hessian kernel reported an evaluation error")
        return B.transpose(0, 2, 1)  # each block was written column-major


class ConvexifiedHessian(ca.Callback):
    """IPOPT's ``hess_lag``: ``(x, p, lam_f, lam_g) -> triu(H)`` with every node block convexified.

    Layout (that of :func:`tyrefit.race.ocp.solve_nlp`): variables ``(nv, K+1)`` column-major
    (node-major in ``x``); constraints start with the ``nx x K`` defects (interval-major) then
    the ``nh x (K+1)`` path constraints (node-major); the rest is linear.  ``node_hess, S``: as
    returned by :func:`node_hessian_function` (compiled or not); ``mrow`` (nx, K) is 1 where a
    defect row follows the ODE and 0 on a pit stop's jump rows (linear); ``q`` (nq, K+1) the node
    parameters; ``rate`` the Hessian coefficient ``2 w ds a^2`` of the control-rate penalty
    ``w ds sum((a dU)^2)`` on the control (the last node variable).
    """

    def __init__(self, kernel: "NodeBlocks", S: np.ndarray, nx: int, nh: int, K: int, ds: float,
                 q: np.ndarray, mrow: np.ndarray, rate: float, n_p: int, ng: int, *, floor: float = 1e-8) -> None:
        ca.Callback.__init__(self)
        self.nx, self.nh, self.K, self.ds = nx, nh, K, float(ds)
        self.nv = nv = nx + 1
        self.S = S = np.asarray(S, dtype=np.int64)
        m = S.size
        self.q, self.mrow, self.rate = np.asarray(q, float), np.asarray(mrow, float), float(rate)
        self.n, self.n_p, self.ng = nv * (K + 1), int(n_p), int(ng)
        self.floor = float(floor)
        self._kernel = kernel
        self._qT = np.ascontiguousarray(self.q.T)
        if nx not in S:  # the control-rate band needs the control's diagonal
            raise ValueError("the control must enter the node Hessian")
        self._u = int(np.flatnonzero(S == nx)[0])
        iu, ju = np.triu_indices(m)
        self._iu, self._ju = iu, ju
        base = np.arange(K + 1)[:, None] * nv
        rows = np.concatenate([(base + S[iu]).ravel(), np.arange(K) * nv + nx])
        cols = np.concatenate([(base + S[ju]).ravel(), np.arange(1, K + 1) * nv + nx])
        self._sp = ca.Sparsity.triplet(self.n, self.n, rows.tolist(), cols.tolist())
        # position of each (row, col) above in the column-compressed nonzeros
        order = np.lexsort((rows, cols))
        self._pos = np.empty(order.size, dtype=np.int64)
        self._pos[order] = np.arange(order.size)
        self.regularised_blocks = 0  #: blocks with a negative eigenvalue at the last evaluation
        self.construct("race_hess_lag", {})

    # casadi.Callback interface
    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ("x", "p", "lam_f", "lam_g")[i]

    def get_name_out(self, i: int) -> str:
        return "triu_hess_gamma_x_x"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense((self.n, self.n_p, 1, self.ng)[i], 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._sp

    def eval(self, args):
        return [ca.DM(self._sp, self.values(np.asarray(args[0]).ravel(), float(args[2]),
                                            np.asarray(args[3]).ravel()))]

    # zero-copy evaluation (what IPOPT calls): CasADi's own conversions of the 10^5-10^6 numbers
    # between DM and NumPy would cost about as much as computing them
    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg, res) -> int:
        x = np.frombuffer(arg[0], dtype=np.float64)
        lam_f = float(np.frombuffer(arg[2], dtype=np.float64)[0])
        lam_g = np.frombuffer(arg[3], dtype=np.float64)
        np.frombuffer(res[0], dtype=np.float64)[:] = self.values(x, lam_f, lam_g)
        return 0

    # the numbers
    def blocks(self, x: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """The exact node blocks ``(K+1, m, m)`` (rows and columns ``S`` of each node's variables)
        of the constraints' part of the Hessian."""
        nx, nh, K, nv = self.nx, self.nh, self.K, self.nv
        W = x.reshape(K + 1, nv)  # node-major
        lam = lam_g[:nx * K].reshape(K, nx) * self.mrow.T
        wf = np.zeros((K + 1, nx))
        wf[:-1] += lam
        wf[1:] += lam
        wf *= -0.5 * self.ds
        wh = lam_g[nx * K:nx * K + nh * (K + 1)].reshape(K + 1, nh)
        B = self._kernel(W[:, :nx], W[:, nx], self._qT, wf, wh)
        return 0.5 * (B + B.transpose(0, 2, 1))

    def convexify(self, B: np.ndarray) -> np.ndarray:
        """Each block with its eigenvalues reflected to ``max(|lambda|, floor * max(1, max |lambda|))``
        (positive definite blocks whose eigenvalues are all above the floor are returned as they are)."""
        kernel = getattr(self, "_kernel", None)
        if kernel is not None and kernel.threads > 1 and B.shape[0] >= 1000:  # halves in parallel
            parts = kernel.parallel_map(np.linalg.eigh, np.array_split(B, kernel.threads))
            w, V = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        else:
            w, V = np.linalg.eigh(B)
        big = np.maximum(np.abs(w).max(axis=1), 1.0)
        bad = w.min(axis=1) < self.floor * big
        self.regularised_blocks = int(np.count_nonzero(w.min(axis=1) < 0.0))
        out = B.copy()
        if bad.any():
            wb = np.maximum(np.abs(w[bad]), self.floor * big[bad, None])
            Vb = V[bad]
            out[bad] = (Vb * wb[:, None, :]) @ Vb.transpose(0, 2, 1)
        return out

    def values(self, x: np.ndarray, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        """Nonzeros of the convexified upper triangle, in the order of the output sparsity."""
        B = self.convexify(self.blocks(x, lam_g))
        c = self.rate * lam_f
        diag = np.full(self.K + 1, 2.0 * c)
        diag[0] = diag[-1] = c
        B[:, self._u, self._u] += diag
        vals = np.concatenate([B[:, self._iu, self._ju].ravel(), np.full(self.K, -c)])
        out = np.empty_like(vals)
        out[self._pos] = vals
        return out
