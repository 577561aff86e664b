"""``tyrefit diagnose``: where the model fails, and which physical effect is missing.

:func:`diagnose` takes a recording and fitted parameters (a parameter file or
a :class:`~tyrefit.fitting.FitResult`) and returns a frozen :class:`Diagnosis`
with, per corner: residual statistics and whiteness, repeatability over the
lap, residuals by driving phase, lags, parameter stability lap by lap, the
heat the tread balance is missing, where the error lives (:mod:`.regimes`), and the ranking of candidate effects
(score tests, the best few confirmed by refitting).

Verdict (``verdict``, :mod:`.verdict`): ``clean`` when the baseline RMSE is
within 10 % of the noise floor estimated from the data, the residual is white
(Ljung-Box p >= ``whiteness_alpha`` = 1e-6) and no candidate is significant
(Bonferroni-corrected score-test p < ``candidate_alpha`` = 1e-4, the correction
running over candidates and corners); otherwise ``explained``,
``partly_explained`` or ``unexplained`` by how much of the structured variance
the best refit removes.  ``missing_effect`` is ``verdict != "clean"``.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy import stats as _st

from ..exceptions import TyrefitError
from ..fitting import CornerFit, FitOptions, FitResult, FittedModel, fit, replay
from ..fitting.noise import noise_floor
from ..io.schema import CORNERS
from ..model.sensor import Sensor
from ..model.terms import Term
from . import stats as S
from .heat import missing_heat, smooth, smoothing_window
from .candidates import Candidate, library, plausible_steps, score_tests, sensitivities
from .input_candidates import input_candidates, marked, with_input_reading
from .regimes import EMPTY, RegimeAnalysis, flows_and_quantities, regimes as _regimes
from .verdict import CLEAN, FLOOR_MARGIN, MEANINGFUL_SHARE, WITHIN_BOUNDS, Verdict, decide

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry
    from .discover import Discovery


@dataclass(frozen=True)
class StabilityRow:
    lap: int
    values: dict[str, float]
    stderr: dict[str, float | None]
    rmse_C: float


@dataclass(frozen=True)
class CornerDiagnosis:
    corner: str
    rmse_C: float
    bias_C: float
    max_error_C: float
    per_lap_rmse_C: dict[int, float]
    n_samples: int
    whiteness_q: float
    whiteness_p: float
    autocorrelation: list[float]
    repeatability: float
    repeat_profile: dict
    worst_sections: list[dict]
    phases: dict
    lag: dict
    channel_correlations: list[dict]
    stability: list[StabilityRow]
    drift: dict[str, dict]
    missing_heat: dict
    candidates: list[Candidate]
    missing_effect: bool
    reasoning: list[str]
    advice: list[str]
    judgement: Verdict
    baseline: CornerFit = field(repr=False)
    #: the term found by sparse regression (``diagnose(..., discover=DIR)``), kept or not
    discovered: "Discovery | None" = None
    #: where the error lives: the residual binned against every variable (:mod:`.regimes`)
    regime_analysis: RegimeAnalysis = EMPTY

    @property
    def regimes(self) -> list:
        """The variables that explain the structured error, best first (:class:`~.regimes.Regime`)."""
        return self.regime_analysis.regimes

    @property
    def missing_heat_location(self) -> str | None:
        """``tread``, ``carcass`` or ``sensor``: where the missing heat sits (None if nowhere significant)."""
        return self.regime_analysis.location

    @property
    def verdict(self) -> str:
        """``clean``, ``explained``, ``partly_explained`` or ``unexplained``."""
        return self.judgement.verdict

    @property
    def noise_floor_C(self) -> float:
        """The sensor noise estimated from the residual's second differences [degC]."""
        return self.judgement.noise_floor_C

    @property
    def explained_share(self) -> float | None:
        """Share of the structured variance the best refit removes (None without a refit)."""
        return self.judgement.explained_share

    def to_dict(self) -> dict:
        return {
            "rmse_C": self.rmse_C, "bias_C": self.bias_C, "max_error_C": self.max_error_C,
            "per_lap_rmse_C": dict(self.per_lap_rmse_C), "n_samples": self.n_samples,
            "whiteness_p": self.whiteness_p, "whiteness_q": self.whiteness_q,
            "repeatability": self.repeatability, "worst_sections": self.worst_sections,
            "phases": self.phases, "lag": self.lag, "channel_correlations": self.channel_correlations,
            "stability": [{"lap": r.lap, "values": r.values, "stderr": r.stderr, "rmse_C": r.rmse_C}
                          for r in self.stability],
            "drift": self.drift, "missing_heat": self.missing_heat,
            "candidates": [c.to_dict() for c in self.candidates],
            "missing_effect": self.missing_effect, "verdict": self.verdict, "noise_floor_C": self.noise_floor_C,
            "structured_variance_C2": self.judgement.structured_variance_C2,
            "explained_share": self.explained_share, "best_effect": self.judgement.best_effect,
            "best_refit_rmse_C": self.judgement.best_refit_rmse_C,
            "reasoning": list(self.reasoning), "advice": list(self.advice),
            "discovered": (None if self.discovered is None else
                           dict(self.discovered.summary(), text=self.discovered.describe())),
            "regimes": [g.summary() for g in self.regimes], "missing_heat_location": self.missing_heat_location,
            "missing_heat_location_evidence": self.regime_analysis.summary(),
        }


@dataclass(frozen=True)
class Diagnosis:
    corners: dict[str, CornerDiagnosis]
    source: str
    params_source: str
    thresholds: S.Thresholds
    n_tests: int

    def __getitem__(self, corner: str) -> CornerDiagnosis:
        return self.corners[corner]

    def to_dict(self) -> dict:
        return {"source": self.source, "params": self.params_source,
                "thresholds": {"whiteness_alpha": self.thresholds.whiteness_alpha,
                               "candidate_alpha": self.thresholds.candidate_alpha,
                               "bonferroni_tests": self.n_tests,
                               "floor_margin": FLOOR_MARGIN, "meaningful_share": MEANINGFUL_SHARE},
                "corners": {c: d.to_dict() for c, d in self.corners.items()}}


# ----------------------------------------------------------------- pieces
def _replay(tel, base: FittedModel, corner: str) -> CornerFit:
    """The fitted model along ``tel`` (:func:`tyrefit.fitting.replay`): on the recording and laps it was
    fitted on, exactly the fit's trajectory; elsewhere from an estimated initial state."""
    return replay(base, tel, corner).fit


def _stability(tel, base: FittedModel, corner: str) -> tuple[list[StabilityRow], dict]:
    rows: list[StabilityRow] = []
    laps = [lp.lap for lp in tel.meta.laps if lp.complete] or tel.lap_numbers
    if len(laps) < 2:
        return rows, {}
    fixed = base.held(corner)
    for lap in laps:
        try:
            f = fit(tel, model=base.model, corners=[corner], laps=[lap], options=FitOptions(
                fix=fixed, start=base.values(corner), gaps=base.gaps))[corner]
        except TyrefitError:
            continue
        rows.append(StabilityRow(lap, {n: f.params[n].value for n in base.free(corner)},
                                 {n: f.params[n].stderr for n in base.free(corner)}, f.rmse))
    drift = {}
    for n in base.free(corner):
        v = np.array([r.values[n] for r in rows])
        se = np.array([r.stderr[n] if r.stderr[n] else np.nan for r in rows])
        ok = np.isfinite(se) & (se > 0)
        if ok.sum() < 2:
            drift[n] = {"p_value": None, "trend_per_lap": None, "spread": float(np.ptp(v)) if v.size else None}
            continue
        w = 1 / se[ok] ** 2
        mean = float(np.sum(w * v[ok]) / np.sum(w))
        chi2 = float(np.sum(w * (v[ok] - mean) ** 2))
        p = float(_st.chi2.sf(chi2, ok.sum() - 1))
        lapn = np.array([r.lap for r in rows])[ok]
        trend = float(np.polyfit(lapn, v[ok], 1)[0]) if ok.sum() >= 2 else None
        drift[n] = {"p_value": p, "weighted_mean": mean, "trend_per_lap": trend, "spread": float(np.ptp(v[ok]))}
    return rows, drift


def _missing_heat(tel, base: FittedModel, corner: str, cf: CornerFit, cand_effects) -> dict:
    """The heat the tread balance misses (:func:`.heat.missing_heat`), and its correlation with each
    candidate heat flow.

    Candidate flows (at their plausible magnitude, along the measured tread temperature) are
    smoothed alike before correlating.
    """
    from ..model.simulate import model_inputs

    rows = np.flatnonzero(tel.mask("tread_temp", corner))
    if rows.size < 25:
        return {}
    t = tel.time[rows]
    meas = tel.channel("tread_temp", corner)[rows]
    dt = float(np.median(np.diff(t)))
    if smoothing_window(dt) >= rows.size:
        return {}
    tread = smooth(meas, dt)
    terms = [e for e in cand_effects if isinstance(e, Term) and e.name not in base.model.term_names]
    model = base.model.add(*terms) if terms else base.model
    built = model.build()
    params = built.default_parameters(corner)
    for k, v in base.values(corner).items():
        params.set(k, value=v)
    for e in terms:
        primary = getattr(e, "primary", "")
        if primary:
            params.set(primary, value=float(e.default_magnitude))
    U = model_inputs(built, tel, corner)[rows]
    p = built.param_vector(params)
    cvec = built.constants(corner)
    carc = cf.residuals["carcass"].to_numpy()
    X = np.column_stack([tread, carc] + [tread] * (built.nx - 2))
    both = flows_and_quantities(built, X, U, p, cvec)
    Q = both[:, :len(built.terms)]
    names = built.term_names
    base_idx = [names.index(n) for n in base.model.term_names]
    sign = np.array([built.terms[i].into.get("tread", 0) for i in base_idx])
    net = Q[:, base_idx] @ sign
    G = both[:, len(built.terms) + built.quantity_names.index("G_tread")]
    missing = missing_heat(meas - cf.residuals["modelled"].to_numpy(), dt, built.tread_heat_capacity(corner), G)
    corr = {}
    for e in terms:
        q = smooth(Q[:, names.index(e.name)] * (e.into.get("tread", 0) or e.into.get("carcass", 0)), dt)
        if np.std(q) > 0 and np.std(missing) > 0:
            corr[e.name] = float(np.corrcoef(missing, q)[0, 1])
    ranked = sorted(corr.items(), key=lambda kv: -abs(kv[1]))
    return {"rms_W": float(np.sqrt(np.mean(missing**2))), "mean_W": float(np.mean(missing)),
            "net_modelled_rms_W": float(np.sqrt(np.mean(net**2))),
            "correlation_with_candidates": dict(ranked)}


def _lags(tel, corner: str, cf: CornerFit, max_lag_s: float = 2.0) -> tuple[dict, list[dict]]:
    res = cf.residuals
    r = res["residual"].to_numpy()
    t = res["time"].to_numpy()
    if r.size < 50:
        return {}, []
    dt = float(np.median(np.diff(t)))
    k = int(round(max_lag_s / dt))
    model = res["modelled"].to_numpy()
    rate = np.gradient(model, t)
    lags, cc = S.cross_correlation(r, rate, k)
    i = int(np.argmax(np.abs(cc)))
    lag = {"with": "d(modelled tread)/dt", "peak_correlation": float(cc[i]), "peak_lag_s": float(lags[i] * dt),
           "zero_lag_correlation": float(cc[k]), "lags_s": (lags * dt).tolist(), "correlation": cc.tolist()}
    rows = np.searchsorted(tel.time, t)
    out = []
    for col in tel.data.columns:
        if col.startswith(("tread_temp", "carcass_temp")) or col == "lap":
            continue
        if "_" in col and col.rsplit("_", 1)[1] in CORNERS and not col.endswith(corner):
            continue
        v = tel.data[col].to_numpy(dtype=float)[rows]
        if not np.all(np.isfinite(v)) or np.ptp(v) == 0:
            continue
        lg, c2 = S.cross_correlation(r, v, k)
        j = int(np.argmax(np.abs(c2)))
        out.append({"channel": col, "peak_correlation": float(c2[j]), "peak_lag_s": float(lg[j] * dt)})
    out.sort(key=lambda d: -abs(d["peak_correlation"]))
    return lag, out


def _refit(tel, base: FittedModel, corner: str, cand: Candidate, effect, holdout: Sequence[int] | None) -> dict:
    fixed = base.held(corner)
    start = base.values(corner)
    for n, v in cand.estimate.items():
        lo, hi = next(p.bounds for p in effect.parameters if p.name == n)
        start[n] = float(np.clip(v, lo + 1e-9 * (abs(lo) + 1), hi - 1e-9 * (abs(hi) + 1)))
    model = base.model.add(effect)
    laps = None
    if holdout:
        laps = [lp for lp in tel.lap_numbers if lp not in set(holdout)]
    try:
        res = fit(tel, model=model, corners=[corner], laps=laps,
                  options=FitOptions(fix=fixed, start=start, gaps=base.gaps))
    except TyrefitError as exc:
        return {"error": str(exc)}
    f = res[corner]
    out = {"rmse_C": f.rmse, "converged": f.converged,
           "parameters": {n: {"value": f.params[n].value, "stderr": f.params[n].stderr, "unit": f.params[n].unit,
                              "note": f.params[n].note} for n in cand.parameters},
           "baseline_parameters": {n: f.params[n].value for n in base.free(corner)}}
    return out


# ----------------------------------------------------------------- main
def _diagnose_corner(tel, corner, base, cand_effects, by_name, n_tests, L, refit_top, stability, th, n_user=0):
    cf = _replay(tel, base, corner)
    res = cf.residuals
    r = res["residual"].to_numpy()
    q, pw = S.ljung_box(r, lags=20)
    acf = S.autocorrelation(r, 50).tolist()
    rep = S.repeatability(r, res["distance"].to_numpy(), L)
    worst = S.worst_sections(rep, top=3, min_abs=2 * float(np.std(r)) / math.sqrt(max(1, r.size / 100)))
    rows = np.searchsorted(tel.time, res["time"].to_numpy())
    phase = S.driving_phase(tel.channel("fx", corner)[rows], tel.channel("fy", corner)[rows],
                            tel.channel("fz", corner)[rows])
    phases = S.phase_table(r, phase)
    lag, chans = _lags(tel, corner, cf)
    sens = sensitivities(tel, corner, base.values(corner), base.free(corner), cf.initial_states[0]["carcass_temp_C"],
                         cf.initial_states[0]["tread_temp_C"], [e for e in cand_effects
                                                                if e.name not in base.model.term_names],
                         base_model=base.model, gaps=base.gaps)
    ranked = marked(score_tests(sens, n_tests, plausible=plausible_steps(cand_effects)))
    # identifiability: how much of the candidate's signal survives a refit of p1-p3
    ranked = [_with_identifiability(c) for c in ranked]
    confirmed = []
    n_refit = 0
    best_refit = math.inf
    for cand in ranked:
        # a candidate whose predicted error is 20 % above an error a refit already reached cannot
        # take the lead at first order: it is not refitted (saves the slowest part of diagnose)
        # one whose direction leaves its bounds has nothing a refit can reach
        worth = cand.predicted_rmse_C < 1.2 * best_refit and cand.direction == WITHIN_BOUNDS
        if n_refit < refit_top and worth and cand.identifiable and cand.p_value_corrected < th.report_alpha:
            refit = _refit(tel, base, corner, cand, by_name[cand.name], None)
            cand = _replace(cand, refit=refit)
            n_refit += 1
            if "rmse_C" in refit:
                best_refit = min(best_refit, refit["rmse_C"])
        confirmed.append(cand)
    # the refitted candidates, best refit first, lead the ranking
    refitted = sorted([c for c in confirmed if c.refit and "rmse_C" in c.refit], key=lambda c: c.refit["rmse_C"])
    confirmed = refitted + [c for c in confirmed if c not in refitted]
    stab, drift = _stability(tel, base, corner) if stability else ([], {})
    mheat = _missing_heat(tel, base, corner, cf, cand_effects)
    floor = noise_floor(r, res["time"].to_numpy())
    judgement, reasoning, advice = decide(pw, rep["share"], cf.rmse, floor, confirmed, drift, th,
                                          user_candidates=n_user > 0)
    reasoning, advice = with_input_reading(confirmed, reasoning, advice, th.candidate_alpha)
    return CornerDiagnosis(
        corner=corner, rmse_C=cf.rmse, bias_C=cf.bias, max_error_C=cf.max_error,
        per_lap_rmse_C=dict(cf.per_lap_rmse), n_samples=cf.n_samples, whiteness_q=q, whiteness_p=pw,
        autocorrelation=acf, repeatability=rep["share"], repeat_profile=rep, worst_sections=worst,
        phases=phases, lag=lag, channel_correlations=chans[:8], stability=stab, drift=drift,
        missing_heat=mheat, candidates=confirmed, missing_effect=judgement.verdict != CLEAN, reasoning=reasoning,
        advice=advice, judgement=judgement, baseline=cf, regime_analysis=_regimes(tel, corner, cf, floor))


def diagnose(tel: "Telemetry", params: FittedModel | FitResult, *, corners: Sequence[str] | None = None,
             candidates: Sequence[str] | None = None, extra: Sequence[Term | Sensor | str] = (),
             refit_top: int = 3, stability: bool = True, thresholds: S.Thresholds | None = None,
             progress=None, discover: "str | os.PathLike | None" = None,
             holdout_laps: Sequence[int] | None = None) -> Diagnosis:
    """Diagnose a fit on a recording (see the module docstring).

    ``discover``: a folder; sparse regression then looks for the missing term of every corner
    (:mod:`tyrefit.diagnostics.discover`), writes ``DIR/discovered.py`` and refits it, judged on
    ``holdout_laps`` (default: the last complete lap, the other complete laps fitted).
    """
    th = thresholds or S.Thresholds()
    wanted = [c for c in (corners or CORNERS) if c in tel.corners]
    fm = params.fitted if isinstance(params, FitResult) else params
    bases = {c: fm for c in wanted if c in fm.corners}
    if not bases:
        raise TyrefitError("no corner of the parameter file matches a usable corner of the recording")
    cand_effects = library(tel, candidates, extra) + input_candidates(tel)
    by_name = {e.name: e for e in cand_effects}
    n_tests = max(1, len(cand_effects) * len(bases))
    L = tel.lap_length()
    # discovery's workers fork now, before this process starts threads, and run while the corners are diagnosed
    jobs = _start_discovery(tel, fm, list(bases), holdout_laps) if discover is not None else None
    # compile the shared models once, before the threads start
    cand_list = [e for e in cand_effects]
    fm.model.add(*[e for e in cand_list if e.name not in fm.model.term_names]).build().kernels

    def one(item):
        corner, base = item
        d = _diagnose_corner(tel, corner, base, cand_effects, by_name, n_tests, L, refit_top, stability, th,
                             len(extra))
        if progress:
            progress(corner)
        return d

    items = list(bases.items())
    threads = min(len(items), os.cpu_count() or 1)
    try:
        if threads > 1:
            with ThreadPoolExecutor(threads) as pool:
                done = list(pool.map(one, items))
        else:
            done = [one(i) for i in items]
    except BaseException:
        if jobs is not None:
            jobs.close()
        raise
    out = {d.corner: d for d in done}
    if jobs is not None:
        out = _with_discovery(tel, out, discover, jobs, th.candidate_alpha)
    return Diagnosis(out, tel.meta.source, fm.source, th, n_tests)


def discovery_laps(tel: "Telemetry", holdout_laps: Sequence[int] | None = None) -> tuple[list[int], list[int]]:
    """(fit laps, held-out laps) for discovery: by default the last complete lap is held out and
    the other complete laps are fitted; TyrefitError when fewer than two laps can be used."""
    complete = [lap.lap for lap in tel.meta.laps if lap.complete] or list(tel.lap_numbers)
    if holdout_laps:
        held = sorted({int(v) for v in holdout_laps})
        fit_laps = [lap for lap in complete if lap not in held and lap < max(held)]
    else:
        held, fit_laps = complete[-1:], complete[:-1]
    laps = ", ".join(map(str, complete)) or "none"
    if holdout_laps and not fit_laps and len(complete) >= 2:
        raise TyrefitError(f"--holdout-laps {', '.join(map(str, held))}: no lap is left to fit (discovery fits the "
                           f"complete laps before the first held-out one; the recording's complete laps: {laps}); "
                           f"hold out fewer or later laps, e.g. --holdout-laps {complete[-1]}")
    if not fit_laps or not held:
        raise TyrefitError(f"discovery needs at least two complete laps, one fitted and one held out; the "
                           f"recording has {len(complete)} ({laps})")
    return fit_laps, held


def _start_discovery(tel, fm: FittedModel, corners: list[str], holdout_laps):
    """Discovery of every corner started in worker processes (:func:`~.discover.start_discovery`)."""
    from .discover import start_discovery

    fit_laps, held = discovery_laps(tel, holdout_laps)
    return start_discovery(tel, fm, corners, fit_laps=fit_laps, holdout_laps=held)


def _with_discovery(tel, out: dict[str, CornerDiagnosis], folder, jobs, alpha):
    """The discoveries of the corners whose error no input candidate explains (a heat term written for
    an input error would be wrong physics); the others say so and which inputs were estimated, and
    what discovery found there is dropped, never written."""
    from dataclasses import replace

    from .discover import write_discoveries

    by_input = {c for c, cd in out.items() if cd.candidates and cd.candidates[0].kind == "input"
                and cd.candidates[0].p_value_corrected < alpha}
    everything = jobs.results()
    first = next(iter(everything.values()))
    found = write_discoveries({c: d for c, d in everything.items() if c not in by_input}, folder,
                              first.fit_laps, first.holdout_laps)
    estimated = ", ".join(sorted({n.rsplit("_", 1)[0] for n in tel.meta.derived})) or "none"
    skipped = {c: replace(out[c], advice=[*out[c].advice, f"discovery skipped: {out[c].candidates[0].name}, an "
                                          f"input candidate, explains the error (estimated inputs: {estimated})"])
               for c in by_input}
    return {c: skipped.get(c, replace(cd, discovered=found.get(c))) for c, cd in out.items()}


def _replace(c: Candidate, **kw) -> Candidate:
    from dataclasses import replace

    return replace(c, **kw)


#: an effect of plausible magnitude must give at least this score statistic (5 sigma) to be
#: detectable on the data
DETECTABLE_STATISTIC = 25.0
#: a coefficient correlated this strongly with a fitted parameter cannot be told apart from it
ABSORBED_CORRELATION = 0.95


def _with_identifiability(c: Candidate) -> Candidate:
    absorbed = c.max_correlation >= ABSORBED_CORRELATION
    if c.noncentrality is None:  # user terms: no plausible magnitude known
        detectable = c.surviving_share >= 1e-3
    else:
        detectable = c.noncentrality >= DETECTABLE_STATISTIC
    return _replace(c, identifiable=bool(detectable and not absorbed), absorbed=bool(absorbed),
                    detectable=bool(detectable))
