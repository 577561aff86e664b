"""The Gauss-Newton covariance of a least-squares solution, and what it says about each unknown.

``s^2 (J^T J)^-1`` over the free unknowns that did not end on a bound, with ``s^2`` the residual variance
per degree of freedom.  The Jacobian's columns are scaled to unit norm before the inverse, through a
singular value decomposition, so that a confounded pair is recognised by its singular values rather than
by a failed inversion.  An unknown on a bound, or one the data carry no information on, gets no
standard error and a note that says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Covariance", "covariance", "on_bounds"]

#: an unknown within this share of its bound's span (at least 1) is read as on the bound
BOUND_TOL = 1e-6
#: a scaled Jacobian whose singular values span more than this ratio is read as confounded
RANK_TOL = 1e-12


@dataclass(frozen=True)
class Covariance:
    """The covariance over the unknowns ``names`` (NaN where none is estimated), its correlation matrix,
    the correlation's condition number over the estimated unknowns, and a note per unestimable unknown."""

    names: tuple[str, ...]
    matrix: np.ndarray
    correlation: np.ndarray
    condition_number: float
    notes: dict

    @property
    def stderr(self) -> np.ndarray:
        return np.sqrt(np.diag(self.matrix))


def on_bounds(theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which entries of ``theta`` lie on their lower and their upper bound."""
    span = np.maximum(1.0, np.abs(hi - lo))
    tol = BOUND_TOL * np.where(np.isfinite(span), span, 1.0)
    return (theta - lo) <= tol, (hi - theta) <= tol


def _scaled_inverse(J: np.ndarray, s2: float, names, inside: np.ndarray, cov: np.ndarray, notes: dict) -> None:
    """Fill ``cov`` over the columns ``inside`` of ``J`` and note the unknowns that cannot be estimated."""
    d = np.sqrt(np.einsum("ij,ij->j", J[:, inside], J[:, inside]))
    zero = d == 0
    for i in inside[zero]:
        notes[names[i]] = "not estimable: the data carry no information on it"
    ok = inside[~zero]
    if not ok.size:
        return
    _, sv, vt = np.linalg.svd(J[:, ok] / d[~zero], full_matrices=False)
    if sv[-1] <= sv[0] * RANK_TOL:
        for i in ok:
            notes.setdefault(names[i], "not estimable: confounded with other parameters")
        return
    inv = (vt.T / sv**2) @ vt
    cov[np.ix_(ok, ok)] = s2 * inv / np.outer(d[~zero], d[~zero])


def covariance(J: np.ndarray, r: np.ndarray, names, active: np.ndarray) -> Covariance:
    """The covariance of the unknowns ``names`` at a solution with residual ``r`` and Jacobian ``J``;
    ``active``: the unknowns on a bound (no standard error for them)."""
    names = tuple(names)
    dof = max(1, r.size - len(names))
    s2 = float(r @ r) / dof
    cov = np.full((len(names), len(names)), np.nan)
    notes: dict = {}
    inside = np.flatnonzero(~np.asarray(active, bool))
    if inside.size:
        _scaled_inverse(J, s2, names, inside, cov, notes)
    std = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    np.fill_diagonal(corr, [1.0 if math.isfinite(s) else math.nan for s in std])
    good = np.isfinite(std)
    if good.sum() >= 1:
        ev = np.linalg.eigvalsh(corr[np.ix_(good, good)])
        cond = float(ev[-1] / ev[0]) if ev[0] > 0 else math.inf
    else:
        cond = math.nan
    return Covariance(names, cov, corr, cond, notes)
