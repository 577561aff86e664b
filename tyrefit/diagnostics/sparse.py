"""Sparse regression for :mod:`.discover`: STLSQ, greedy forward supports, lap-wise cross-validation,
and the refinement of the features' shape values by variable projection.

pysindy's STLSQ would fit (sequentially thresholded least squares is the SINDy
optimiser), but pysindy 2 needs numpy >= 2 and pulls scikit-learn, joblib,
``derivative`` and narwhals, while the library, the derivative and the target here
are the model's own: the optimiser is the only part used, and it is 20 lines.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
from scipy.optimize import least_squares

#: the smallest support that explains all but this share of the variance the best support
#: explains (in lap-wise cross-validation), and whose error is within ``PARSIMONY_ERROR`` of the best
#: one's, wins: two supports that close explain the held-out laps equally well, within the
#: cross-validated error's own uncertainty (a few per cent for thousands of correlated rows)
PARSIMONY = 0.05
PARSIMONY_ERROR = 0.05
#: STLSQ thresholds on the standardised coefficients
THRESHOLDS = tuple(np.logspace(-3, 0, 25))
#: ridge weight of the STLSQ least-squares steps (on standardised features)
RIDGE = 1e-6
#: supports of each size the cross-validated beam search keeps
BEAM_WIDTH = 6
#: relative ridge of the beam search's fold solves (on standardised features)
BEAM_RIDGE = 1e-9
#: STLSQ iterations at one threshold
STLSQ_ITERATIONS = 25
#: a feature keeping less than this share of its spread once the absorbed directions are
#: projected out is one a refit of the baseline already provides
ABSORBED_SHARE = 1e-3
#: most evaluations of the shape refinement
REFINE_EVALUATIONS = 20
#: relative tolerances of the shape refinement (on the shape values and on what the fit leaves)
REFINE_XTOL = 1e-4
REFINE_FTOL = 1e-5
#: share of a shape value's range taken as its typical step in the refinement
REFINE_STEP_SHARE = 0.05


@dataclass(frozen=True)
class RegressionData:
    """What the sparse regression sees, one row per usable residual sample of the fit laps."""

    Phi: np.ndarray  #: (n, m) smoothed feature values [feature units]
    #: (n,) what is missing: the tread heat [W], or the reading the model misses [degC]
    target: np.ndarray
    laps: np.ndarray  #: (n,) lap of each row
    #: (n, k) what a refit of the baseline's free parameters moves the target by, per unit change of
    #: each (the net tread heat [W], or the reading [degC]): projected out of the target and the features
    absorbed: np.ndarray


def stlsq(A: np.ndarray, b: np.ndarray, threshold: float, ridge: float = RIDGE,
          iterations: int = STLSQ_ITERATIONS) -> np.ndarray:
    """Sequentially thresholded (ridge) least squares: coefficients below ``threshold`` are zeroed."""
    return _stlsq_gram(A.T @ A, A.T @ b, A.shape[0], threshold, ridge, iterations)


def _stlsq_gram(AtA: np.ndarray, Atb: np.ndarray, n: int, threshold: float, ridge: float = RIDGE,
                iterations: int = STLSQ_ITERATIONS, full: np.ndarray | None = None) -> np.ndarray:
    """STLSQ from the normal equations; ``full``: the solution on every column (the same at every threshold)."""
    m = AtA.shape[0]
    active = np.ones(m, dtype=bool)
    coef = np.zeros(m)
    for it in range(iterations):
        coef = np.zeros(m)
        if not active.any():
            break
        if it == 0 and full is not None:
            coef = full.copy()
        else:
            sub = np.ix_(active, active)
            coef[active] = np.linalg.solve(AtA[sub] + ridge * n * np.eye(int(active.sum())), Atb[active])
        keep = np.abs(coef) >= threshold
        if np.array_equal(keep, active):
            break
        active = keep
    coef[~active] = 0.0
    return coef


def _forward(A: np.ndarray, b: np.ndarray, max_terms: int) -> list[tuple[int, ...]]:
    """Supports reached by greedy forward selection (each prefix)."""
    chosen: list[int] = []
    out = []
    for _ in range(max_terms):
        best, best_sse = None, math.inf
        for j in range(A.shape[1]):
            if j in chosen or not np.any(A[:, j]):
                continue
            cols = chosen + [j]
            coef, *_ = np.linalg.lstsq(A[:, cols], b, rcond=None)
            sse = float(np.sum((b - A[:, cols] @ coef) ** 2))
            if sse < best_sse:
                best, best_sse = j, sse
        if best is None:
            break
        chosen.append(best)
        out.append(tuple(sorted(chosen)))
    return out


def _beam(A: np.ndarray, b: np.ndarray, folds: list[np.ndarray], max_terms: int, width: int = BEAM_WIDTH
          ) -> list[tuple[int, ...]]:
    """Supports reached by a beam search scored by lap-wise cross-validation (``width`` kept per size).

    Greedy forward selection by the fit's error can start from a feature that correlates best
    alone and then miss the pair that explains the target; the beam keeps the best few supports of
    each size by their held-out error, computed from per-fold Gram matrices.
    """
    G = [A[m].T @ A[m] for m in folds]
    g = [A[m].T @ b[m] for m in folds]
    yy = [float(b[m] @ b[m]) for m in folds]
    Gt, gt = sum(G), sum(g)
    live = np.array([j for j in range(A.shape[1]) if Gt[j, j] > 0], dtype=int)

    def grown(S: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Every support ``S + (j,)`` (rows) and its lap-wise cross-validated squared error."""
        new = live[~np.isin(live, S)]
        idx = np.column_stack([np.tile(np.array(S, dtype=int), (new.size, 1)), new])
        sse = np.zeros(new.size)
        r, c = idx[:, :, None], idx[:, None, :]
        for Gf, gf, yf in zip(G, g, yy):
            Gtr = Gt[r, c] - Gf[r, c]
            ridge = BEAM_RIDGE * np.trace(Gtr, axis1=1, axis2=2)[:, None, None] / idx.shape[1]
            coef = np.linalg.solve(Gtr + ridge * np.eye(idx.shape[1]), (gt[idx] - gf[idx])[..., None])[..., 0]
            sse += yf - 2.0 * np.sum(coef * gf[idx], axis=1) + np.einsum("si,sij,sj->s", coef, Gf[r, c], coef)
        return idx, sse

    beam: list[tuple[int, ...]] = [()]
    out: list[tuple[int, ...]] = []
    for _ in range(max_terms):
        scored: dict[tuple[int, ...], float] = {}
        for S in beam:
            idx, sse = grown(S)
            for row, e in zip(idx, sse):
                scored.setdefault(tuple(sorted(int(v) for v in row)), float(e))
        if not scored:
            break
        beam = sorted(scored, key=scored.get)[:width]
        out.extend(beam)
    return out


def _folds(laps: np.ndarray) -> list[np.ndarray]:
    """Test masks: one per lap, or the two halves when there is one lap."""
    uniq = np.unique(laps)
    if uniq.size >= 2:
        return [laps == lp for lp in uniq]
    half = np.arange(laps.size) < laps.size // 2
    return [half, ~half]


def _cv_error(A: np.ndarray, b: np.ndarray, support: tuple[int, ...], folds: list[np.ndarray]) -> float:
    sse = 0.0
    for test in folds:
        train = ~test
        if support:
            cols = list(support)
            coef, *_ = np.linalg.lstsq(A[train][:, cols], b[train], rcond=None)
            pred = A[test][:, cols] @ coef
        else:
            pred = np.zeros(int(test.sum()))
        sse += float(np.sum((b[test] - pred) ** 2))
    return math.sqrt(sse / b.size)


def project_out(D: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``M`` less its least-squares fit on the columns of ``D``."""
    if D.shape[1] == 0:
        return M
    coef, *_ = np.linalg.lstsq(D, M, rcond=None)
    return M - D @ coef


@dataclass(frozen=True)
class SparseChoice:
    """What :func:`sparse_choice` chose: the support, its coefficients and cross-validated errors, and the
    runner-up (the best support sharing no feature with the chosen one, and its error)."""

    support: tuple[int, ...]
    coef: np.ndarray
    cv_error: float
    cv_error_empty: float
    runner_up: tuple[int, ...] = ()
    runner_up_error: float = math.nan


def sparse_regression(data: RegressionData, max_terms: int, min_cv_share: float = 0.0
                      ) -> tuple[tuple[int, ...], np.ndarray, float, float]:
    """Support, physical coefficients, cross-validated RMS error and that of the empty model
    (:func:`sparse_choice`)."""
    c = sparse_choice(data, max_terms, min_cv_share)
    return c.support, c.coef, c.cv_error, c.cv_error_empty


def sparse_choice(data: RegressionData, max_terms: int, min_cv_share: float = 0.0) -> SparseChoice:
    """The support chosen by STLSQ and greedy forward selection, scored by lap-wise cross-validation.

    Nothing is chosen unless the best support explains more than ``min_cv_share`` of the
    target's variance in cross-validation.  The directions a refit of the baseline
    absorbs are projected out of the features and the target
    first (Frisch-Waugh-Lovell), so a feature the baseline already has is not chosen.  Of the
    supports that explain all but ``PARSIMONY`` of the best one's explained variance, the
    smallest wins (the simpler of two equally good explanations).
    """
    laps = data.laps
    raw_scale = np.sqrt(np.mean(data.Phi ** 2, axis=0))
    Phi, target = _projected(data)
    scale = np.sqrt(np.mean(Phi ** 2, axis=0))
    usable = scale > ABSORBED_SHARE * raw_scale
    A = np.zeros_like(Phi)
    A[:, usable] = Phi[:, usable] / scale[usable]
    A_raw = np.where(usable, Phi, 0.0)
    b_scale = float(np.sqrt(np.mean(target ** 2))) or 1.0
    supports: set[tuple[int, ...]] = set()
    AtA, Atb = A.T @ A, A.T @ (target / b_scale)
    full = np.linalg.solve(AtA + RIDGE * A.shape[0] * np.eye(AtA.shape[0]), Atb)
    for th in THRESHOLDS:
        coef = _stlsq_gram(AtA, Atb, A.shape[0], th, full=full)
        s = tuple(int(j) for j in np.flatnonzero(coef))
        if 0 < len(s) <= max_terms:
            supports.add(s)
    supports.update(_forward(A, target / b_scale, max_terms))
    folds = _folds(laps)
    supports.update(_beam(A, target / b_scale, folds, max_terms))
    empty = _cv_error(A_raw, target, (), folds)
    scored = sorted((_cv_error(A_raw, target, s, folds), len(s), s) for s in supports)
    if not scored or empty ** 2 - scored[0][0] ** 2 <= min_cv_share * empty ** 2:
        return SparseChoice((), np.zeros(0), scored[0][0] if scored else empty, empty)
    best = scored[0][0]
    enough = _enough(empty, best)
    err, support = min(((e, s) for e, n, s in scored if e ** 2 <= enough), key=lambda es: (len(es[1]), es[0]))
    coef, *_ = np.linalg.lstsq(A_raw[:, list(support)], target, rcond=None)
    # the runner-up: the best explanation without any of the chosen features
    A_other = A.copy()
    A_other[:, list(support)] = 0.0
    others = [(_cv_error(A_raw, target, s, folds), s) for s in _forward(A_other, target / b_scale, len(support))]
    other = min(others, default=(math.nan, ()))
    return SparseChoice(support, coef, err, empty, other[1], other[0])


def _enough(empty: float, best: float) -> float:
    """The largest squared cross-validated error of a support as good as the best (see ``PARSIMONY``)."""
    return min(empty ** 2 - (1.0 - PARSIMONY) * (empty ** 2 - best ** 2), ((1.0 + PARSIMONY_ERROR) * best) ** 2)


def _projected(data: RegressionData) -> tuple[np.ndarray, np.ndarray]:
    """The features and the target of ``data`` with the absorbed directions projected out."""
    return project_out(data.absorbed, data.Phi), project_out(data.absorbed, data.target[:, None])[:, 0]


def cv_errors(data: RegressionData) -> tuple[float, float]:
    """Lap-wise cross-validated RMS error of a fit on every column of ``data``, and that of the empty model.

    The absorbed directions are projected out first, as in :func:`sparse_regression`.
    """
    Phi, target = _projected(data)
    folds = _folds(data.laps)
    return _cv_error(Phi, target, tuple(range(Phi.shape[1])), folds), _cv_error(Phi, target, (), folds)


def prune(data: RegressionData) -> tuple[tuple[int, ...], float]:
    """The smallest subset of the columns of ``data`` that explains enough (see ``PARSIMONY``)."""
    Phi, target = _projected(data)
    folds = _folds(data.laps)
    m = Phi.shape[1]
    empty = _cv_error(Phi, target, (), folds)
    scored = [(_cv_error(Phi, target, sub, folds), sub) for n in range(1, m + 1)
              for sub in itertools.combinations(range(m), n)]
    best = min(e for e, _ in scored)
    enough = _enough(empty, best)
    err, sub = min(((e, sub) for e, sub in scored if e ** 2 <= enough), key=lambda es: (len(es[1]), es[0]))
    return sub, err


def physical_coefficients(data: RegressionData) -> np.ndarray:
    """Least-squares coefficients of every column of ``data`` (absorbed directions projected out)."""
    Phi, target = _projected(data)
    coef, *_ = np.linalg.lstsq(Phi, target, rcond=None)
    return coef


class ShapeSampler(Protocol):
    """What :func:`refine_shapes` needs of a sampler (:class:`~.features.FeatureSampler`)."""

    target: np.ndarray
    absorbed: np.ndarray

    def evaluate(self, features: Sequence, shape: dict[str, float] | None = None) -> np.ndarray: ...

    def evaluate_with_jacobian(self, features: Sequence, shape: dict[str, float]
                               ) -> tuple[np.ndarray, np.ndarray]: ...


def refine_shapes(sampler: ShapeSampler, features: Sequence) -> dict[str, float]:
    """Shape values (thresholds, edges) that let ``features`` best explain the sampler's target.

    Variable projection: for given shape values the coefficients are a least-squares
    fit, and the shape values minimise what that fit leaves, with the features' exact
    Jacobian.  A feature with shape values may read no baseline parameter (every
    shaped feature of the libraries reads only channels, quantities, states and its own shape).
    """
    shape = [sp for f in features for sp in f.shape]
    if not shape:
        return {}
    names = [sp.name for sp in shape]
    lo = np.array([sp.bounds[0] for sp in shape], dtype=float)
    hi = np.array([sp.bounds[1] for sp in shape], dtype=float)
    x0 = np.clip([sp.value for sp in shape], lo, hi)
    target = project_out(sampler.absorbed, sampler.target[:, None])[:, 0]
    scale = float(np.sqrt(np.mean(target ** 2))) or 1.0

    shaped = [i for i, f in enumerate(features) if f.shape]
    sub = [features[i] for i in shaped]
    Phi = project_out(sampler.absorbed, sampler.evaluate(features))
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def at(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = np.asarray(theta, dtype=float).tobytes()
        if key not in cache:
            cache.clear()
            values, d_values = sampler.evaluate_with_jacobian(sub, dict(zip(names, theta)))
            Phi[:, shaped] = project_out(sampler.absorbed, values)
            coef, *_ = np.linalg.lstsq(Phi, target, rcond=None)
            r = (target - Phi @ coef) / scale
            # variable projection (Kaufman): d r / d theta_j = -P_perp (d Phi / d theta_j) coef
            J = np.empty((target.size, len(names)))
            for j in range(len(names)):
                col = project_out(sampler.absorbed, d_values[:, :, j] @ coef[shaped])
                J[:, j] = -project_out(Phi, col[:, None])[:, 0] / scale
            cache[key] = (r, J)
        return cache[key]

    r0 = at(x0)[0].copy()
    sol = least_squares(lambda th: at(th)[0], x0, jac=lambda th: at(th)[1], bounds=(lo, hi),
                        max_nfev=REFINE_EVALUATIONS, xtol=REFINE_XTOL, ftol=REFINE_FTOL,
                        x_scale=np.maximum(np.abs(x0), hi - lo) * REFINE_STEP_SHARE)
    best = sol.x if sol.cost <= 0.5 * float(np.sum(r0 ** 2)) else x0
    return dict(zip(names, (float(v) for v in best)))
