"""Rank candidate effects by the error each would remove, without refitting.

For a candidate with coefficients beta (neutral beta0: the effect switched
off), the model's output sensitivity ``g = dy/dbeta`` at the fitted baseline
solution is computed exactly (forward sensitivities).  The part of ``g`` the
fitted parameters could already produce is projected out,
``g_perp = (I - J J^+) g`` with ``J`` the sensitivities to the fitted
parameters and initial states.  Regressing the residual on ``g_perp`` gives
the Gauss-Newton step of the extended fit and the reduction of the sum of
squares it predicts; under the null hypothesis (no effect, white noise of
variance s^2) ``reduction / s^2`` is chi-square with ``k = len(beta)``
degrees of freedom: a score (Lagrange-multiplier) test.

``surviving_share = |g_perp|^2 / |g|^2`` is the share of the candidate's
signal a refit of the baseline parameters leaves; a small share means the data
cannot separate it from p1-p3 (it is absorbed).  The same projection with a
(hypothetical) carcass-temperature measurement says whether one would help.

All library effects are put into one model at their neutral values, so one
compiled model and one simulation per corner give every candidate's
sensitivities at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy import stats as _st
from scipy.optimize import lsq_linear

from ..model import effects as fx
from ..model.data import DataContext, NotApplicable
from ..model.model import ThermalModel
from ..model.sensor import Sensor
from ..model.simulator import GapPolicy, Simulator
from ..model.terms import Term
from .stats import log10_chi2_sf
from .verdict import OUTSIDE_BOUNDS, WITHIN_BOUNDS, bound_reading

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


def plausible_steps(effects) -> dict[str, np.ndarray]:
    """Coefficient changes (from neutral) of each library effect at its plausible magnitude."""
    out = {}
    for e in effects:
        primary = getattr(e, "primary", "")
        if not primary:
            continue
        step = np.zeros(len(e.parameters))
        for i, p in enumerate(e.parameters):
            if p.name == primary:
                step[i] = float(e.default_magnitude) - float(getattr(e, "neutral", p.value))
        out[e.name] = step
    return out


def library(tel: "Telemetry", names: Sequence[str] | None = None,
            extra: Sequence[Term | Sensor | str] = ()) -> list[Term | Sensor]:
    """Candidate effects for a recording: the library (or ``names``) plus user terms."""
    out: list[Term | Sensor] = []
    data = DataContext.of(tel)
    for name in (names if names is not None else fx.names()):
        try:
            out.append(fx.get(name).configure(data))
        except NotApplicable:
            continue  # e.g. a lap-position effect on a recording without distance
    for e in extra:
        out.append((fx.resolve(e) if isinstance(e, str) else e).configure(data))
    return out


@dataclass(frozen=True)
class Candidate:
    """A candidate effect's score test on one corner."""

    name: str
    parameters: list[str]
    #: Gauss-Newton estimate of the coefficients (neutral + step), unconstrained
    estimate: dict[str, float]
    #: the RMSE a refit can reach at first order, the coefficients kept within their bounds
    predicted_rmse_C: float
    #: score-test chi-square statistic (finite where the p-value underflows to 0)
    statistic: float
    dof: int
    p_value: float
    p_value_corrected: float
    surviving_share: float
    #: largest |correlation| of a coefficient with a fitted parameter (or initial state)
    max_correlation: float
    correlated_with: str
    #: surviving share if a carcass temperature were measured too (None if not computed)
    surviving_share_with_carcass: float | None = None
    refit: dict | None = None
    identifiable: bool = True
    #: the statistic an effect of plausible magnitude would give on this data (None: no magnitude known)
    noncentrality: float | None = None
    #: its coefficient is too correlated with a fitted parameter to be told apart
    absorbed: bool = False
    #: at its plausible magnitude it would leave a significant trace on this data
    detectable: bool = True
    #: "within bounds", or "outside bounds" when the unconstrained estimate leaves the bounds
    direction: str = WITHIN_BOUNDS
    #: the RMSE at the unconstrained estimate (not reachable when outside bounds)
    unbounded_rmse_C: float | None = None
    #: what an outside-bounds direction means physically ("" within bounds)
    bound_reading: str = ""
    #: log10 of the (uncorrected) p-value, finite where the p-value underflows
    log10_p_value: float | None = None
    #: "effect" (missing physics) or "input" (an error of a derived input, :mod:`.input_candidates`)
    kind: str = "effect"

    def to_dict(self) -> dict:
        return {
            "name": self.name, "kind": self.kind, "parameters": self.parameters, "estimate": self.estimate,
            "predicted_rmse_C": self.predicted_rmse_C, "direction": self.direction,
            "unbounded_rmse_C": self.unbounded_rmse_C, "bound_reading": self.bound_reading,
            "statistic": self.statistic, "dof": self.dof, "log10_p_value": self.log10_p_value,
            "p_value": self.p_value, "p_value_corrected": self.p_value_corrected,
            "surviving_share": self.surviving_share, "max_correlation": self.max_correlation,
            "correlated_with": self.correlated_with,
            "surviving_share_with_carcass": self.surviving_share_with_carcass,
            "identifiable": self.identifiable, "absorbed": self.absorbed, "detectable": self.detectable,
            "noncentrality": self.noncentrality, "refit": self.refit,
        }


@dataclass
class Sensitivities:
    """Residual and sensitivities of one corner at the fitted baseline solution."""

    resid: np.ndarray          #: model - measured, on the reading rows
    J: np.ndarray              #: d y / d fitted unknowns
    J_names: list[str]
    G: dict[str, np.ndarray]   #: candidate -> d y / d its coefficients
    G_params: dict[str, list[str]]
    J_carc: np.ndarray         #: carcass-state sensitivities to fitted unknowns (all rows, subsampled)
    G_carc: dict[str, np.ndarray]
    neutral: dict[str, float]
    carcass: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: candidate coefficient -> its (lower, upper) bounds
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)


def sensitivities(tel: "Telemetry", corner: str, base_values: dict[str, float], free: Sequence[str],
                  carcass0: float, tread0: float, candidates: Sequence[Term | Sensor],
                  base_model: ThermalModel | None = None, gaps: GapPolicy | None = None) -> Sensitivities:
    """Simulate the baseline + all candidates (neutral) once, with sensitivities, through the one
    :class:`~tyrefit.model.simulator.Simulator` (so across gaps exactly as the fit)."""
    base_model = base_model or ThermalModel()
    super_model = base_model.add(*candidates) if candidates else base_model
    built = super_model.build()
    params = built.default_parameters(corner)
    neutral: dict[str, float] = {}
    bounds: dict[str, tuple[float, float]] = {}
    cand_params: dict[str, list[str]] = {}
    for cand in candidates:
        names = [p.name for p in cand.parameters]
        cand_params[cand.name] = names
        for p in cand.parameters:
            neutral[p.name] = p.value
            bounds[p.name] = (float(p.bounds[0]), float(p.bounds[1]))
    for k, v in base_values.items():
        params.set(k, value=v)
    p = np.ascontiguousarray(built.param_vector(params))
    sim = Simulator(built, gaps)
    trace = sim.trace(tel, corner, params)
    S = np.zeros((built.nx, built.ntheta))
    S[:, built.np:] = np.eye(built.nx)
    out = sim.run(trace, p, built.initial_state(tread0, carcass0), S)
    DY, SX, Y, Xc = out.output_sens, out.state_sens[:, 1, :], out.output, out.states[:, 1]
    N = len(Y)
    rows, meas = trace.reading_rows, trace.readings
    pidx = {n: i for i, n in enumerate(built.param_names)}
    cols = [pidx[n] for n in free] + [built.np + 1]
    # tread0 moves the tread and every sensor state together
    t0cols = [built.np + 0] + [built.np + k for k in range(2, built.nx)]
    J = np.column_stack([DY[rows][:, cols], DY[rows][:, t0cols].sum(axis=1)])
    G = {name: DY[rows][:, [pidx[n] for n in names]] for name, names in cand_params.items()}
    sub = slice(None, None, max(1, N // 4000))  # a carcass sensor at a modest rate
    J_carc = np.column_stack([SX[sub][:, cols], SX[sub][:, t0cols].sum(axis=1)])
    G_carc = {name: SX[sub][:, [pidx[n] for n in names]] for name, names in cand_params.items()}
    return Sensitivities(Y[rows] - meas, J, list(free) + ["carcass0", "tread0"], G, cand_params, J_carc, G_carc,
                         neutral, Xc, bounds)


def _proj(J: np.ndarray):
    q, r = np.linalg.qr(J)
    keep = np.abs(np.diag(r)) > 1e-12 * max(1.0, np.abs(np.diag(r)).max())
    return q[:, keep]


def _extended_correlation(J: np.ndarray, g: np.ndarray) -> np.ndarray:
    """|corr| between each candidate coefficient and each fitted unknown, from (M^T M)^-1, M = [J g]."""
    M = np.hstack([J, g])
    scale = np.maximum(np.linalg.norm(M, axis=0), 1e-300)
    Ms = M / scale
    try:
        C = np.linalg.pinv(Ms.T @ Ms, rcond=1e-12)
    except np.linalg.LinAlgError:
        return np.ones((g.shape[1], J.shape[1]))
    d = np.sqrt(np.maximum(np.diag(C), 1e-300))
    R = C / np.outer(d, d)
    nj = J.shape[1]
    return np.clip(np.abs(R[nj:, :nj]), 0.0, 1.0)


def score_tests(sens: Sensitivities, n_tests: int, sigma2: float | None = None,
                carcass_sigma_ratio: float = 2.0, plausible: dict[str, np.ndarray] | None = None) -> list[Candidate]:
    """Score test of every candidate; ``n_tests`` is the Bonferroni family size.

    ``plausible``: candidate -> coefficient change (from neutral) of a plausible
    magnitude; gives ``noncentrality``, the statistic such an effect would
    produce here (its detectability on this data).
    """
    plausible = plausible or {}
    r = sens.resid
    n = r.size
    Q = _proj(sens.J)
    r_perp = r - Q @ (Q.T @ r)
    ssr = float(r @ r)
    if sigma2 is None:
        sigma2 = ssr / max(1, n - sens.J.shape[1])
    out = []
    for name, g in sens.G.items():
        k = g.shape[1]
        g_perp = g - Q @ (Q.T @ g)
        norm_g = float(np.sum(g**2))
        norm_perp = float(np.sum(g_perp**2))
        share = norm_perp / norm_g if norm_g > 0 else 0.0
        # least squares of (-r) on g_perp: step of the coefficients, predicted SSR reduction
        if norm_perp <= 1e-18 * max(norm_g, 1e-300):
            beta = np.zeros(k)
            red = 0.0
        else:
            beta, *_ = np.linalg.lstsq(g_perp, -r_perp, rcond=1e-10)
            red = float(np.sum((g_perp @ beta) ** 2))
        stat = red / sigma2
        p = float(_st.chi2.sf(stat, k))
        pred = float(np.sqrt(max(ssr - red, 0.0) / n))
        # correlation of the candidate's coefficients with the fitted unknowns in the extended fit
        corr = _extended_correlation(sens.J, g)
        i, j = np.unravel_index(np.argmax(corr), corr.shape) if corr.size else (0, 0)
        with_carc = None
        if sens.J_carc.size:
            Jb = np.vstack([sens.J, sens.J_carc / carcass_sigma_ratio])
            gb = np.vstack([g, sens.G_carc[name] / carcass_sigma_ratio])
            Qb = _proj(Jb)
            gbp = gb - Qb @ (Qb.T @ gb)
            nb = float(np.sum(gb**2))
            with_carc = float(np.sum(gbp**2) / nb) if nb > 0 else 0.0
        est = {pn: float(sens.neutral[pn] + b) for pn, b in zip(sens.G_params[name], beta)}
        direction, reading, bounded = _direction(sens, name, beta, g_perp, r_perp, red)
        pred_bounded = pred if bounded is None else float(np.sqrt(max(ssr - bounded, 0.0) / n))
        # power: the test statistic the effect would give at its plausible magnitude
        plaus = plausible.get(name)
        lam = None
        if plaus is not None:
            lam = float(np.sum((g_perp @ plaus) ** 2) / sigma2)
        out.append(Candidate(
            name=name, parameters=list(sens.G_params[name]), estimate=est, predicted_rmse_C=pred_bounded,
            statistic=float(stat), dof=k, p_value=p, p_value_corrected=float(min(1.0, p * n_tests)),
            surviving_share=float(share), max_correlation=float(corr[i, j]) if corr.size else 0.0,
            correlated_with=sens.J_names[j] if corr.size else "", surviving_share_with_carcass=with_carc,
            noncentrality=lam, direction=direction, unbounded_rmse_C=pred, bound_reading=reading,
            log10_p_value=log10_chi2_sf(stat, k),
        ))
    # the reachable error first; the statistic breaks ties (p-values underflow to 0 together)
    out.sort(key=lambda c: (c.predicted_rmse_C, -c.statistic))
    return out


def _direction(sens: Sensitivities, name: str, beta: np.ndarray, g_perp: np.ndarray, r_perp: np.ndarray,
               reduction: float) -> tuple[str, str, float | None]:
    """Whether the score-test step leaves the coefficients' bounds.

    Returns the direction, its physical reading, and the sum-of-squares reduction
    reachable within the bounds (None when the step stays within them).
    """
    names = sens.G_params[name]
    lo = np.array([sens.bounds.get(pn, (-np.inf, np.inf))[0] - sens.neutral[pn] for pn in names])
    hi = np.array([sens.bounds.get(pn, (-np.inf, np.inf))[1] - sens.neutral[pn] for pn in names])
    outside = (beta < lo) | (beta > hi)
    if reduction <= 0 or not outside.any():
        return WITHIN_BOUNDS, "", None
    i = int(np.flatnonzero(outside)[0])
    pn = names[i]
    side = "below" if beta[i] < lo[i] else "above"
    reading = bound_reading(name, pn, side, float(sens.neutral[pn] + beta[i]), sens.bounds[pn])
    # on the QR triangle of g_perp: the part of r_perp outside g_perp's span cancels in the reduction
    q, R = np.linalg.qr(g_perp)
    qr = q.T @ r_perp
    sol = lsq_linear(R, -qr, bounds=(np.minimum(lo, 0.0), np.maximum(hi, np.nextafter(0.0, 1.0))))
    left = R @ sol.x + qr
    bounded = float(max(0.0, qr @ qr - left @ left))
    return OUTSIDE_BOUNDS, reading, bounded
