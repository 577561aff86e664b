"""Refit and judge a discovered effect: the refit through the model, the held-out replay, the verdict.

A proposal of the sparse regression is a class written to a file (:mod:`.discovered_source`); here
it is refitted with the baseline's free parameters on the fit laps (exact Jacobians, the fit's own
solver), replayed on the held-out laps from the state the fit laps leave, and kept only when the
held-out laps improve by ``MIN_HOLDOUT_GAIN`` and the baseline was above the noise floor.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..exceptions import FitSetupError
from ..fitting import CornerFit, FitOptions, FittedModel, fit, replay
from ..model.sensor import Sensor
from ..model.terms import Term
from .discovered_source import coefficient_name
from .features import Feature, FeatureSampler
from .verdict import FLOOR_MARGIN

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry

__all__ = ["MIN_HOLDOUT_GAIN", "bounds_for", "contribution_shares", "holdout", "holdout_rmse", "judge",
           "refit", "replay_laps", "replay_values"]

#: a discovered term is kept when it lowers the held-out RMSE by at least this share
MIN_HOLDOUT_GAIN = 0.05
#: solver tolerance of the refit (the discovered term is a proposal: ``tyrefit fit --add`` refits it)
REFIT_TOL = 1e-6
#: a coefficient's bounds in the written term: this many times its estimate either side
BOUND_FACTOR = 10.0
#: the refit starts from the regression's coefficients times these, in turn, until the model stays finite
START_SCALES = (1.0, 0.3, 0.0)
#: most points of the held-out series kept for the report's figure
SERIES_POINTS = 3000


def bounds_for(features: Sequence[Feature], coef: np.ndarray) -> dict[str, tuple[float, float]]:
    """Each coefficient's bounds in the written class: ``BOUND_FACTOR`` times its estimate either side."""
    out = {}
    for f, c in zip(features, coef):
        half = BOUND_FACTOR * max(abs(float(c)), 1e-12)
        out[coefficient_name(f)] = (-half, half)
    return out


def replay_laps(tel: "Telemetry", fm: FittedModel, corner: str, laps: Sequence[int]) -> CornerFit:
    """The fitted model over ``laps``, its initial state estimated on them."""
    return replay(fm, tel, corner, laps=laps, initial="estimate", estimate_on=laps).fit


def holdout(tel: "Telemetry", fm: FittedModel, cf: CornerFit, fit_laps: Sequence[int],
            holdout_laps: Sequence[int]) -> tuple[float, dict[str, list[float]]]:
    """RMSE on the held-out laps with every parameter of ``fm`` and the initial state of ``cf`` held, and
    the held-out laps' residual (model - measured) against time, at most ``SERIES_POINTS`` points (the
    report's figure of the same replay).

    The stint is simulated from the start of the first fit lap through the last
    held-out lap, so the held-out laps start from the state the model carries there.
    """
    first = min(fit_laps)
    span = [lp for lp in tel.lap_numbers if first <= lp <= max([*fit_laps, *holdout_laps])]
    rep = replay(fm, tel, cf.corner, laps=span, initial=dict(cf.initial_states[0]))
    rmse = rep.rmse_on(holdout_laps)
    res = rep.fit.residuals
    keep = np.isin(res["lap"].to_numpy(), list(holdout_laps))
    t, r = res["time"].to_numpy()[keep], res["residual"].to_numpy()[keep]
    step = max(1, t.size // SERIES_POINTS)
    series = {"time": [float(v) for v in t[::step]], "residual": [float(v) for v in r[::step]]}
    return (math.nan if rmse is None else rmse), series


def holdout_rmse(tel: "Telemetry", fm: FittedModel, cf: CornerFit, fit_laps: Sequence[int],
                 holdout_laps: Sequence[int]) -> float:
    """The held-out RMSE of :func:`holdout`."""
    return holdout(tel, fm, cf, fit_laps, holdout_laps)[0]


def judge(converged: bool, base_hold: float, hold: float, floor: float) -> tuple[bool, str]:
    """Whether a refitted discovery is kept, and why (the held-out laps and the noise floor decide)."""
    gain = (base_hold - hold) / base_hold if base_hold > 0 else 0.0
    structured = base_hold > (1.0 + FLOOR_MARGIN) * floor if math.isfinite(floor) else True
    kept = bool(converged and gain >= MIN_HOLDOUT_GAIN and structured)
    if not converged:
        why = "the refit with the discovered term did not converge"
    elif not structured:
        why = (f"the baseline's held-out RMSE {base_hold:.3f} degC is within {100 * FLOOR_MARGIN:.0f} % of the "
               f"noise floor {floor:.3f} degC: nothing to discover")
    elif gain < MIN_HOLDOUT_GAIN:
        why = (f"held-out RMSE {base_hold:.3f} -> {hold:.3f} degC ({-100 * gain:+.1f} %), less than the "
               f"{100 * MIN_HOLDOUT_GAIN:.0f} % a kept term must gain: overfitting the fit laps")
    else:
        why = f"held-out RMSE {base_hold:.3f} -> {hold:.3f} degC ({-100 * gain:+.1f} %)"
    return kept, why


def refit(tel: "Telemetry", base: FittedModel, corner: str, term: Term | Sensor, start: dict[str, float],
          fit_laps: list[int], holdout_laps: list[int], coefficients: set[str]
          ) -> tuple[dict[str, float], dict[str, float | None], float, float, bool, dict]:
    """Refit the baseline's free parameters with the discovered term (or sensor); its values, their standard
    errors, the RMSEs, convergence and the held-out residual series (:func:`holdout`); not converged, with
    the start's values, NaN RMSEs and no series, when the model leaves its range from every start.  ``coefficients``: the names in ``start`` that scale the term."""
    fixed = base.held(corner)
    model = base.model.add(term).build()
    for scale in START_SCALES:
        scaled = {k: v * scale if k in coefficients else v for k, v in start.items()}
        try:
            res = fit(tel, model=model, corners=[corner], laps=fit_laps,
                      options=FitOptions(fix=fixed, start={**base.values(corner), **scaled}, estimate_tread0=True,
                                         gaps=base.gaps, tol=REFIT_TOL, threads=1))[corner]
            break
        except FitSetupError:
            # the regression's coefficients may drive the nonlinear model out of its range (a heat that
            # feeds back through the tread temperature); a smaller start lets the solver find them
            if scale == START_SCALES[-1]:
                return dict(start), {}, math.nan, math.nan, False, {}
    values = {n: e.value for n, e in res.params.items()}
    stderr = {n: e.stderr for n, e in res.params.items()}
    hold, series = holdout(tel, base.with_corner(corner, model.model, values), res, fit_laps, holdout_laps)
    return values, stderr, res.rmse, hold, res.converged, series


def replay_values(tel: "Telemetry", base: FittedModel, corner: str, term: Term | Sensor, values: dict[str, float],
                   fit_laps: list[int], holdout_laps: list[int]) -> tuple[float, float, dict]:
    """RMSE on the fit laps and on the held-out laps of the baseline plus ``term``, every value held, and the
    held-out residual series (:func:`holdout`)."""
    fm = base.with_corner(corner, base.model.add(term), values)
    cf = replay_laps(tel, fm, corner, fit_laps)
    return (cf.rmse, *holdout(tel, fm, cf, fit_laps, holdout_laps))


def contribution_shares(sampler: FeatureSampler, features: Sequence[Feature], values: dict[str, float]
                         ) -> list[float]:
    """Each feature's RMS effect (refitted coefficient x feature: heat, or reading) over the largest one's."""
    Phi = sampler.evaluate(features, values)
    rms = [abs(values[coefficient_name(f)]) * float(np.sqrt(np.mean(Phi[:, i] ** 2))) for i, f in enumerate(features)]
    top = max(rms) if rms else 0.0
    return [r / top if top > 0 else 0.0 for r in rms]
