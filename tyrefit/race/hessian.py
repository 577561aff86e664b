"""A convexified Hessian of the race NLP's Lagrangian, handed to IPOPT instead of the exact one.

Why
    The Lagrangian is not convex where a cold tyre is at its friction limit: there the
    frictional heat rises steeply with speed and the tread-temperature multipliers value that
    heat (``benchmarks/race_curvature.py``: every node block has a negative eigenvalue, down
    to -68).  IPOPT then adds ``delta * I`` to the *whole* Hessian in nearly every iteration
    (``delta`` 1e-3 to 0.3), which damps the Newton step in every direction and at every node:
    15 laps at 5 m needed 144 iterations, with the race time crawling for the last ~100.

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

Measured (benchmarks/bench_race.py, docs/race.md): 15 laps at 5 m, race stage 144 -> 46
iterations; one periodic lap at 5 m 64 + 98 -> 37 + 46.

The node blocks come from one CasADi function (the Hessian of ``w_f . f + w_h . h`` for one
node, compiled and cached like the NLP); the eigen-decompositions are batched in NumPy.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["ConvexifiedHessian", "node_hessian_function"]


def node_hessian_function(model) -> tuple[ca.Function, np.ndarray]:
    """``(xs, us, q, wf, wh) -> vec(B)`` and the variable indices ``S`` of ``B``: the Hessian, in
    the scaled node variables ``z = (xs, us)``, of ``wf . fs(xs, us, q) + wh . h(xs, us, q)``
    (``fs``: scaled ``dx/ds``, ``h``: path constraints of :attr:`RaceModel.node_function`),
    restricted to the variables that enter it nonlinearly (``B`` is dense ``len(S) x len(S)``;
    the time state, for one, enters linearly)."""
    nx = model.nx
    xs, us, q = ca.SX.sym("xs", nx), ca.SX.sym("us"), ca.SX.sym("q", 4)
    fs, h = model.node_function(xs, us, q)
    wf, wh = ca.SX.sym("wf", nx), ca.SX.sym("wh", h.shape[0])
    B, _ = ca.hessian(ca.dot(wf, fs) + ca.dot(wh, h), ca.vertcat(xs, us))
    S = np.array(sorted(set(B.sparsity().row())), dtype=np.int64)
    sub = ca.densify(B[S.tolist(), S.tolist()])
    fn = ca.Function("race_node_hess", [xs, us, q, wf, wh], [ca.reshape(sub, S.size ** 2, 1)],
                     ["xs", "us", "q", "wf", "wh"], ["b"])
    return fn, S


class ConvexifiedHessian(ca.Callback):
    """IPOPT's ``hess_lag``: ``(x, p, lam_f, lam_g) -> triu(H)`` with every node block convexified.

    Layout (that of :func:`tyrefit.race.ocp.solve_nlp`): variables ``(nx+1, K+1)`` column-major
    (node-major in ``x``); constraints start with the ``nx x K`` defects (interval-major) then
    the ``nh x (K+1)`` path constraints (node-major); the rest is linear.  ``node_hess, S``: as
    returned by :func:`node_hessian_function` (compiled or not); ``mrow`` (nx, K) is 1 where a
    defect row follows the ODE and 0 on a pit stop's jump rows (linear); ``q`` (4, K+1) the node
    parameters; ``rate`` the Hessian coefficient ``2 w ds a^2`` of the control-rate penalty
    ``w ds sum((a dU)^2)`` on the control (the last node variable).
    """

    def __init__(self, node_hess: ca.Function, S: np.ndarray, nx: int, nh: int, K: int, ds: float,
                 q: np.ndarray, mrow: np.ndarray, rate: float, n_p: int, ng: int, *, threads: int = 1,
                 floor: float = 1e-8) -> None:
        ca.Callback.__init__(self)
        self.nx, self.nh, self.K, self.ds = nx, nh, K, float(ds)
        self.nv = nv = nx + 1
        self.S = S = np.asarray(S, dtype=np.int64)
        m = S.size
        self.q, self.mrow, self.rate = np.asarray(q, float), np.asarray(mrow, float), float(rate)
        self.n, self.n_p, self.ng = nv * (K + 1), int(n_p), int(ng)
        self.floor = float(floor)
        self._map = node_hess.map(K + 1, "thread", threads) if threads > 1 else node_hess.map(K + 1)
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

    # the numbers
    def blocks(self, x: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """The exact node blocks ``(K+1, m, m)`` (rows and columns ``S`` of each node's variables)
        of the constraints' part of the Hessian."""
        nx, nh, K, nv, m = self.nx, self.nh, self.K, self.nv, self.S.size
        W = x.reshape(K + 1, nv).T
        lam = lam_g[:nx * K].reshape(K, nx).T * self.mrow
        wf = np.zeros((nx, K + 1))
        wf[:, :-1] += lam
        wf[:, 1:] += lam
        wf *= -0.5 * self.ds
        wh = lam_g[nx * K:nx * K + nh * (K + 1)].reshape(K + 1, nh).T
        b = np.asarray(self._map(W[:nx], W[nx:], self.q, wf, wh))
        B = b.T.reshape(K + 1, m, m)
        return 0.5 * (B + B.transpose(0, 2, 1))

    def convexify(self, B: np.ndarray) -> np.ndarray:
        """Each block with its eigenvalues reflected to ``max(|lambda|, floor * max(1, max |lambda|))``
        (positive definite blocks whose eigenvalues are all above the floor are returned as they are)."""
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
