"""Discovery: sparse regressions of what the model misses, written out as a ``Term`` or a ``Sensor``.

:func:`discover` (one corner) and :func:`discover_corners` (several, one file):

1. replay the fitted baseline on the fit laps and compute the heat the tread balance
   misses from the residual ``e = measured - modelled``: ``m_t c_t de/dt + G e``, both
   smoothed by a 0.5 s Savitzky-Golay filter, ``G`` the tread's conductance to air,
   track and carcass (the formula of ``diagnose``'s missing heat);
2. evaluate the feature library of :mod:`.features` through the built model's ``flows``
   (one term per feature), so the regression sees what the written term computes;
3. project out what a refit of the baseline's free parameters absorbs, and choose a
   support of at most ``max_terms`` features by STLSQ over a path of thresholds plus
   greedy forward selection, scored by lap-wise cross-validation (:mod:`.sparse`);
   nothing is proposed unless it explains ``MIN_CV_SHARE`` of the missing heat;
4. refine the shape values (slip thresholds, edges of a stretch of track) by variable
   projection with the flows' exact Jacobian, and drop features the refined fit does
   not need (``PARSIMONY``);
5. do the same for the sensor form (:mod:`.reading`): regress what the reading misses,
   ``e`` itself, on sensor-side features, with the reading's exact sensitivities to the
   free parameters and initial states projected out; then choose the form whose features
   explain ``e`` better in lap-wise cross-validation (the tread form's through the tread's
   linearised answer to a heat; a form far behind at the library's shapes is not refined);
6. write ``Discovered`` (a ``Term`` adding the heat, or a ``Sensor`` adding the offset to the
   reading; one ``Parameter`` per coefficient and shape value), refit it with the baseline's
   free parameters on the fit laps, drop features left with less than
   ``MIN_CONTRIBUTION_SHARE`` of the effect, and replay the held-out laps.

The term (or sensor) is kept only when its held-out RMSE is at least ``MIN_HOLDOUT_GAIN``
below the baseline's and the baseline's held-out RMSE is above the noise floor by more
than ``FLOOR_MARGIN``; ``why`` says which test decided.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..exceptions import TyrefitError
from ..fitting import CornerFit, FitOptions, fit
from ..model.effects import resolve
from ..model.simulator import GapPolicy
from ..model.sensor import Sensor
from ..model.terms import Term
from ..outputs import atomic_write_text, output_folder
from .baseline import Baseline, baselines
from .discovered_file import FILE_NAME, term_file
from .discovered_source import (CLASS_NAME, TermSpec, class_source, coefficient_name, coefficient_unit, expression,
                                module_source, term_source)
from .features import Feature, FeatureSampler, feature_library
from .reading import FormChoice, choose_form, reading_library, reading_sampler
from .sparse import physical_coefficients, prune, refine_shapes, sparse_regression
from .verdict import FLOOR_MARGIN, noise_floor

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import FitResult
    from ..io.telemetry import Telemetry
    from ..params import ParamsFile

__all__ = ["CLASS_NAME", "FILE_NAME", "Discovery", "TermSpec", "class_source", "discover", "discover_corners",
           "expression", "holdout_rmse", "module_source", "term_source"]

#: a discovered term is kept when it lowers the held-out RMSE by at least this share
MIN_HOLDOUT_GAIN = 0.05
#: the regression must explain this share of the missing heat's variance (lap-wise cross-validated)
#: before a term is written and refitted
MIN_CV_SHARE = 0.01
#: solver tolerance of the refit (the discovered term is a proposal: ``tyrefit fit --add`` refits it)
REFIT_TOL = 1e-6
#: solver tolerance of the refit that gives the reading's sensitivities (only their span is used)
JACOBIAN_TOL = 1e-3
#: a coefficient's bounds in the written term: this many times its estimate either side
BOUND_FACTOR = 10.0
#: a feature whose refitted heat is below this share of the largest one's (RMS) is dropped
MIN_CONTRIBUTION_SHARE = 0.05


@dataclass(frozen=True)
class Discovery:
    """What :func:`discover` found for one corner (``summary()`` is its JSON block)."""

    corner: str
    #: the heat flow (``kind="term"``) or the reading's offset (``kind="sensor"``) with named
    #: coefficients, e.g. ``k_load_sq * ((x.q("fz_pos") / 1000.0) ** 2)``
    expression: str
    class_name: str
    file: str | None
    #: the selected features' names (library names)
    features: tuple[str, ...]
    #: channels the selected features read
    channels: tuple[str, ...]
    #: coefficients and shape values after the refit, by parameter name
    coefficients: dict[str, float]
    #: coefficients from the sparse regression (the refit's start)
    regression_coefficients: dict[str, float]
    refit_rmse_C: float
    holdout_rmse_C: float
    baseline_rmse_C: float
    baseline_holdout_rmse_C: float
    noise_floor_C: float
    kept: bool
    why: str
    cv_error_W: float = math.nan
    cv_error_empty_W: float = math.nan
    fit_laps: tuple[int, ...] = ()
    holdout_laps: tuple[int, ...] = ()
    #: features the regression chose that the refit left with a negligible share of the heat
    dropped: tuple[str, ...] = ()
    #: "term" (a tread heat) or "sensor" (an offset of the reading): the form written
    kind: str = "term"
    #: lap-wise cross-validated error of each form on what the reading misses [degC]:
    #: {"term": ..., "sensor": ..., "none": ...} (the lower of term and sensor is the form written)
    form_cv_error_C: dict[str, float] = field(default_factory=dict)
    #: what the class is written from (None when nothing was refitted)
    spec: TermSpec | None = field(default=None, repr=False, compare=False)
    #: when the folder had a ``discovered.py`` already: that it was kept, and where the term went instead
    file_note: str = ""

    def describe(self) -> str:
        """Plain text: the expression, its named coefficients and the held-out verdict."""
        if not self.features:
            return f"corner {self.corner}: nothing discovered ({self.why})"
        units = {}
        if self.spec is not None:
            for f in self.spec.features:
                units[coefficient_name(f)] = coefficient_unit(f, self.spec.kind)
                units.update({sp.name: sp.unit for sp in f.shape})
        values = ", ".join(f"{k} = {v:.6g} {units.get(k, '')}".rstrip() for k, v in self.coefficients.items())
        verdict = "kept" if self.kept else "NOT kept"
        lhs = "reading = T_tread + " if self.kind == "sensor" else "Q_discovered = "
        return (f"corner {self.corner}: {lhs}{self.expression}\n  {values}\n"
                f"  refit RMSE {self.refit_rmse_C:.3f} degC (baseline {self.baseline_rmse_C:.3f}), held-out "
                f"{self.holdout_rmse_C:.3f} degC (baseline {self.baseline_holdout_rmse_C:.3f}, noise floor "
                f"{self.noise_floor_C:.3f}): {verdict}: {self.why}")

    def summary(self) -> dict:
        return {"kind": self.kind, "expression": self.expression, "file": self.file, "class": self.class_name,
                "refit_rmse_C": self.refit_rmse_C, "holdout_rmse_C": self.holdout_rmse_C,
                "baseline_holdout_rmse_C": self.baseline_holdout_rmse_C, "noise_floor_C": self.noise_floor_C,
                "kept": self.kept, "why": self.why, "features": list(self.features),
                "coefficients": dict(self.coefficients), "fit_laps": list(self.fit_laps),
                "holdout_laps": list(self.holdout_laps), "form_cv_error_C": dict(self.form_cv_error_C),
                "file_note": self.file_note}


def _bounds(features: Sequence[Feature], coef: np.ndarray) -> dict[str, tuple[float, float]]:
    out = {}
    for f, c in zip(features, coef):
        half = BOUND_FACTOR * max(abs(float(c)), 1e-12)
        out[coefficient_name(f)] = (-half, half)
    return out


# ----------------------------------------------------------------- held-out replay
def _replay(tel: "Telemetry", model, values: dict[str, float], corner: str, laps: Sequence[int],
            gaps: GapPolicy) -> CornerFit:
    return fit(tel, model=model, corners=[corner], laps=list(laps),
               options=FitOptions(fix=dict(values), estimate_tread0=True, gaps=gaps))[corner]


def holdout_rmse(tel: "Telemetry", model, values: dict[str, float], cf: CornerFit, fit_laps: Sequence[int],
                 holdout_laps: Sequence[int], gaps: GapPolicy | None = None) -> float:
    """RMSE on the held-out laps with every parameter and the fitted initial state held.

    The stint is simulated from the start of the first fit lap through the last
    held-out lap, so the held-out laps start from the state the model carries there.
    """
    init = cf.initial_states[0]
    first = min(fit_laps)
    span = [lp for lp in tel.lap_numbers if first <= lp <= max([*fit_laps, *holdout_laps])]
    fixed = {**values, "carcass0": init["carcass_temp_C"], "tread0": init["tread_temp_C"]}
    whole = fit(tel, model=model, corners=[cf.corner], laps=span,
                options=FitOptions(fix=fixed, gaps=gaps or GapPolicy()))[cf.corner]
    res = whole.residuals
    r = res["residual"].to_numpy()[np.isin(res["lap"].to_numpy(), list(holdout_laps))]
    return float(np.sqrt(np.mean(r ** 2))) if r.size else math.nan


# ----------------------------------------------------------------- main
def _check_laps(tel: "Telemetry", fit_laps: Sequence[int], holdout_laps: Sequence[int]) -> tuple[list, list]:
    fl = sorted({int(v) for v in fit_laps})
    hl = sorted({int(v) for v in holdout_laps})
    known = set(tel.lap_numbers)
    missing = [lp for lp in fl + hl if lp not in known]
    if missing:
        raise TyrefitError(f"lap(s) {missing} are not in the recording; laps: {tel.lap_numbers}")
    if not fl or not hl:
        raise TyrefitError("discovery needs at least one fit lap and one held-out lap")
    if set(fl) & set(hl):
        raise TyrefitError(f"lap(s) {sorted(set(fl) & set(hl))} are both fitted and held out")
    if min(hl) < min(fl):
        raise TyrefitError("held-out laps must come after the first fit lap (they are replayed from its state)")
    return fl, hl


def _base(params: "ParamsFile | FitResult | Baseline", corner: str) -> Baseline:
    if isinstance(params, Baseline):
        return params
    found = baselines(params, [corner])
    if corner not in found:
        raise TyrefitError(f"corner {corner} is not in the fitted parameters")
    return found[corner]


def discover(tel: "Telemetry", params: "ParamsFile | FitResult | Baseline", corner: str, *,
             fit_laps: Sequence[int], holdout_laps: Sequence[int], out_dir: str | Path | None = None,
             max_terms: int = 3, features: Sequence[Feature] | None = None,
             reading_features: Sequence[Feature] | None = None, min_cv_share: float = MIN_CV_SHARE) -> Discovery:
    """Discover what ``corner``'s model misses (a tread heat or a sensor effect), refit it, judge it on held-out laps.

    ``params``: the fitted baseline (a parameter file, a fit result or a
    :class:`~tyrefit.diagnostics.diagnose.Baseline`).  ``out_dir``: the folder that
    receives ``discovered.py`` (default: a temporary folder, ``file`` is then None).
    ``features``: the heat library (default :func:`~.features.feature_library` for the
    recording's lap length); ``reading_features``: the sensor-side library (default
    :func:`~.reading.reading_library`; empty: no sensor form).  ``min_cv_share``: the share of
    the missing heat's (the missed reading's) variance a form's regression must explain in
    lap-wise cross-validation before it is proposed (0: always propose the best support and
    let the held-out laps decide).
    """
    if isinstance(max_terms, bool) or not isinstance(max_terms, int) or max_terms < 1:
        raise TyrefitError(f"max_terms {max_terms!r}: give a whole number of at least 1")
    if isinstance(min_cv_share, bool) or not isinstance(min_cv_share, (int, float)) or not 0 <= min_cv_share < 1:
        raise TyrefitError(f"min_cv_share {min_cv_share!r}: give a share from 0 to below 1")
    fl, hl = _check_laps(tel, fit_laps, holdout_laps)
    base = _base(params, corner)
    if f"discovered_{corner}" in [*base.model.term_names, *(s.name for s in base.model.sensors)]:
        raise TyrefitError(f"the baseline already has a term or sensor discovered_{corner}: discover on a baseline "
                           "without it (the new one would replace it, not add to it)")
    lib = list(features) if features is not None else feature_library(tel.lap_length())
    rlib = list(reading_features) if reading_features is not None else reading_library(tel.lap_length())
    base_model = base.model.build()
    cf = _replay(tel, base_model, base.values, corner, fl, base.gaps)
    floor = noise_floor(cf.residuals["residual"].to_numpy(), cf.residuals["time"].to_numpy())
    base_hold = holdout_rmse(tel, base_model, base.values, cf, fl, hl, base.gaps)
    sampler = FeatureSampler(tel, base, corner, cf)
    kind, chosen, smp, choice, cv_err, cv_empty = _propose(tel, base, corner, fl, sampler, lib, rlib, max_terms,
                                                           min_cv_share)
    common = dict(corner=corner, class_name=CLASS_NAME, baseline_rmse_C=cf.rmse, baseline_holdout_rmse_C=base_hold,
                  noise_floor_C=floor, cv_error_W=cv_err, cv_error_empty_W=cv_empty, fit_laps=tuple(fl),
                  holdout_laps=tuple(hl), kind=kind, form_cv_error_C=choice.summary() if choice else {})
    if not chosen:
        what = "the missing heat or the missed reading" if rlib else "the missing heat"
        return Discovery(expression="", file=None, features=(), channels=(), coefficients={},
                         regression_coefficients={}, refit_rmse_C=cf.rmse, holdout_rmse_C=base_hold, kept=False,
                         why=f"no set of at most {max_terms} features explains more than {100 * min_cv_share:g} % "
                         f"of {what} in lap-wise cross-validation", **common)
    coef = physical_coefficients(smp.data(chosen))
    start = {coefficient_name(f): float(c) for f, c in zip(chosen, coef)}
    for f in chosen:
        start.update({sp.name: sp.value for sp in f.shape})
    regression = dict(start)
    what = "the missed sensor reading" if kind == "sensor" else "the missing tread heat"
    header = (f"Discovered by tyrefit (sparse regression of {what}), corner {corner}, fit laps {fl}, "
              f"held-out laps {hl}.")
    folder = output_folder(out_dir, "discovery folder") if out_dir is not None else None
    dropped: list[str] = []
    with _TermFile(folder) as (path, note):
        bounds = _bounds(chosen, [start[coefficient_name(f)] for f in chosen])
        atomic_write_text(path, term_source(corner, chosen, start, bounds, header, kind=kind))
        values, refit_rmse, hold, converged = _refit(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"), start,
                                                     fl, hl)
        share = _contribution_shares(smp, chosen, values)
        small = [f for f, sh in zip(chosen, share) if sh < MIN_CONTRIBUTION_SHARE]
        if small and len(small) < len(chosen):
            # a feature the refit leaves with a negligible share of the effect is dropped; the others
            # keep their refitted values, replayed without it
            dropped = [f.name for f in small]
            chosen = [_with_shape(f, values) for f in chosen if f not in small]
            start = {k: values[k] for f in chosen for k in [coefficient_name(f), *(sp.name for sp in f.shape)]}
            bounds = {coefficient_name(f): bounds[coefficient_name(f)] for f in chosen}
            atomic_write_text(path, term_source(corner, chosen, values, bounds, header, kind=kind))
            refit_rmse, hold = _replay_values(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"), values, fl, hl)
        spec = TermSpec(corner, tuple(chosen), {k: values[k] for k in start}, bounds, kind)
        if folder is not None:
            atomic_write_text(path, module_source([(spec, CLASS_NAME)], header))
    kept, why = _judge(converged, base_hold, hold, floor)
    channels = tuple(sorted({ch for f in chosen for ch in f.channels}))
    return Discovery(expression=expression(chosen), file=str(path) if folder is not None else None,
                     features=tuple(f.name for f in chosen), channels=channels,
                     coefficients={k: values[k] for k in start}, regression_coefficients=regression,
                     refit_rmse_C=refit_rmse, holdout_rmse_C=hold, kept=kept, why=why, dropped=tuple(dropped),
                     spec=spec, file_note=note if folder is not None else "", **common)


def _propose(tel: "Telemetry", base: Baseline, corner: str, fit_laps: list[int], sampler: FeatureSampler,
             lib: list[Feature], rlib: list[Feature], max_terms: int, min_cv_share: float
             ) -> tuple[str, list[Feature], FeatureSampler, FormChoice | None, float, float]:
    """The form to write, its features (shapes refined), its sampler, the comparison of the forms
    (None without a sensor library) and the tread regression's cross-validated errors [W].

    The shapes are refined only for a form that may win (:meth:`~.reading.FormChoice.contenders`);
    when a form refined alone falls behind the other, the other is refined too and they are
    compared again.
    """
    heat, cv_err, cv_empty = _support(sampler, lib, max_terms, min_cv_share)
    if not rlib:
        heat, cv_err = _refine(sampler, heat, cv_err)
        return "term", heat, sampler, None, cv_err, cv_empty
    reading = reading_sampler(sampler, _reading_jacobian(tel, base, corner, fit_laps))
    found = {"term": heat, "sensor": _support(reading, rlib, max_terms, min_cv_share)[0]}
    samplers = {"term": sampler, "sensor": reading}
    choice = choose_form(reading, sampler, found["term"], found["sensor"])
    todo, refined = set(choice.contenders()), set()
    while todo:
        for kind in sorted(todo):
            found[kind], err = _refine(samplers[kind], found[kind], cv_err if kind == "term" else math.nan)
            cv_err = err if kind == "term" else cv_err
        refined |= todo
        choice = choose_form(reading, sampler, found["term"], found["sensor"])
        todo = {choice.kind} - refined
    return choice.kind, found[choice.kind], samplers[choice.kind], choice, cv_err, cv_empty


def _support(sampler: FeatureSampler, lib: Sequence[Feature], max_terms: int, min_cv_share: float
             ) -> tuple[list[Feature], float, float]:
    """The features the sparse regression of ``sampler``'s target chooses from ``lib``, its lap-wise
    cross-validated error and that of the empty model (in the target's unit)."""
    support, _, cv_err, cv_empty = sparse_regression(sampler.data(lib), max_terms, min_cv_share)
    return [lib[j] for j in support], cv_err, cv_empty


def _refine(sampler: FeatureSampler, chosen: list[Feature], cv_err: float) -> tuple[list[Feature], float]:
    """``chosen`` with its shapes refined and the set pruned, and the pruned set's cross-validated error
    (``cv_err`` when nothing was chosen)."""
    if not chosen:
        return [], cv_err
    shape = refine_shapes(sampler, chosen)
    keep, cv_err = prune(sampler.data(chosen, shape))
    # the shapes of the features kept stay as refined together: the refit moves them on
    return [_with_shape(chosen[j], shape) for j in keep], cv_err


def _reading_jacobian(tel: "Telemetry", base: Baseline, corner: str, fit_laps: list[int]) -> np.ndarray:
    """d reading / d (free parameters, initial states) on the fit laps, from the baseline refitted there."""
    fixed = {n: v for n, v in base.values.items() if n not in base.free}
    res = fit(tel, model=base.model.build(), corners=[corner], laps=fit_laps,
              options=FitOptions(fix=fixed, start=dict(base.values), estimate_tread0=True, tol=JACOBIAN_TOL, gaps=base.gaps,
                                 threads=1))[corner]
    return res.jacobian[: res.n_samples]


def _judge(converged: bool, base_hold: float, hold: float, floor: float) -> tuple[bool, str]:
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


def _refit(tel: "Telemetry", base: Baseline, corner: str, term: Term | Sensor, start: dict[str, float],
           fit_laps: list[int], holdout_laps: list[int]) -> tuple[dict[str, float], float, float, bool]:
    """Refit the baseline's free parameters with the discovered term (or sensor); its values, RMSEs, convergence."""
    fixed = {n: v for n, v in base.values.items() if n not in base.free}
    model = base.model.add(term).build()
    res = fit(tel, model=model, corners=[corner], laps=fit_laps,
              options=FitOptions(fix=fixed, start={**base.values, **start}, estimate_tread0=True, gaps=base.gaps,
                                 tol=REFIT_TOL, threads=1))[corner]
    values = {n: e.value for n, e in res.params.items()}
    hold = holdout_rmse(tel, model, values, res, fit_laps, holdout_laps, base.gaps)
    return values, res.rmse, hold, res.converged


def _replay_values(tel: "Telemetry", base: Baseline, corner: str, term: Term | Sensor, values: dict[str, float],
                   fit_laps: list[int], holdout_laps: list[int]) -> tuple[float, float]:
    """RMSE on the fit laps and on the held-out laps of the baseline plus ``term``, every value held."""
    built = base.model.add(term).build()
    held = {n: v for n, v in values.items() if n in built.param_names}
    cf = _replay(tel, built, held, corner, fit_laps, base.gaps)
    return cf.rmse, holdout_rmse(tel, built, held, cf, fit_laps, holdout_laps, base.gaps)


def _contribution_shares(sampler: FeatureSampler, features: Sequence[Feature], values: dict[str, float]
                         ) -> list[float]:
    """Each feature's RMS effect (refitted coefficient x feature: heat, or reading) over the largest one's."""
    Phi = sampler.evaluate(features, values)
    rms = [abs(values[coefficient_name(f)]) * float(np.sqrt(np.mean(Phi[:, i] ** 2))) for i, f in enumerate(features)]
    top = max(rms) if rms else 0.0
    return [r / top if top > 0 else 0.0 for r in rms]


def _with_shape(feature: Feature, shape: dict[str, float]) -> Feature:
    """``feature`` with its shape parameters starting at the values in ``shape``."""
    if not feature.shape:
        return feature
    new = tuple(sp.with_(value=float(np.clip(shape.get(sp.name, sp.value), *sp.bounds))) for sp in feature.shape)
    return replace(feature, shape=new)


class _TermFile:
    """The path of the term file and what was kept (:func:`~.discovered_file.term_file`) in ``folder``, or
    ``discovered.py`` in a temporary folder removed afterwards."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self._tmp = None

    def __enter__(self) -> tuple[Path, str]:
        if self.folder is not None:
            return term_file(self.folder)
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="tyrefit-discover-")
        return Path(self._tmp.name) / FILE_NAME, ""

    def __exit__(self, *exc) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


def discover_corners(tel: "Telemetry", params: "ParamsFile | FitResult", corners: Sequence[str], *,
                     fit_laps: Sequence[int], holdout_laps: Sequence[int], out_dir: str | Path | None = None,
                     max_terms: int = 3, threads: int = 1) -> dict[str, Discovery]:
    """:func:`discover` for several corners, one ``discovered.py`` for all of them.

    ``threads``: corners run at once; 1 (the default) is faster on two cores, where
    the refits' linear algebra and the CasADi evaluations contend for the same cores.

    With ``out_dir``, ``DIR/discovered.py`` holds a class ``Discovered<C>`` (``DiscoveredFL``,
    ...; a ``Term`` or a ``Sensor``, see ``kind``) for every corner whose regression found an
    effect, kept or not (``kept`` says which passed the held-out check); each Discovery's
    ``file`` and ``class_name`` name it.  An existing ``discovered.py`` is never replaced: the
    term then goes to the next free ``discovered-N.py`` and ``file_note`` says so
    (:func:`~.discovered_file.term_file`).
    """
    wanted = [c for c in corners if c in tel.corners]
    if not wanted:
        raise TyrefitError(f"none of the corners {list(corners)} is usable in the recording")
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise TyrefitError(f"threads {threads!r}: give a whole number of at least 1")
    n = min(len(wanted), threads)

    def one(c: str) -> Discovery:
        return discover(tel, params, c, fit_laps=fit_laps, holdout_laps=holdout_laps, max_terms=max_terms)

    if n > 1:
        with ThreadPoolExecutor(n) as pool:
            found = dict(zip(wanted, pool.map(one, wanted)))
    else:
        found = {c: one(c) for c in wanted}
    if out_dir is None:
        return found
    folder = output_folder(out_dir, "discovery folder")
    named = [(c, d, f"{CLASS_NAME}{c}") for c, d in found.items() if d.spec is not None]
    if not named:
        return found
    path, note = term_file(folder)
    header = (f"Discovered by tyrefit (sparse regressions of the missing tread heat and of the missed reading), "
              f"corners {', '.join(c for c, _, _ in named)}, fit laps {sorted(fit_laps)}, "
              f"held-out laps {sorted(holdout_laps)}.")
    atomic_write_text(path, module_source([(d.spec, name) for _, d, name in named], header))
    for c, d, name in named:
        resolve(f"{path}:{name}")
        found[c] = replace(d, file=str(path), class_name=name, file_note=note)
    return found
