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
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..exceptions import TyrefitError
from ..fitting import FitOptions, FitResult, FittedModel, fit
from ..fitting.noise import noise_floor
from ..model.effects import resolve
from ..outputs import atomic_write_text, output_folder
from .discovered_file import FILE_NAME, term_file
from .discovered_source import (CLASS_NAME, TARGET, TermSpec, class_source, coefficient_name, expression, module_source,
                                printed, term_source)
from .discovery import Discovery
from .judge import (bounds_for, contribution_shares, holdout, holdout_rmse, judge, refit,
                    replay_laps, replay_values)
from .features import Feature, FeatureSampler, feature_library
from .library import Screen, composed_library, screen
from .reading import FormChoice, ResponseSampler, choose_form, reading_library, reading_sampler
from .rounds import header, merged, named as named_classes, param_names, revalued, round_summary, with_shape
from .sparse import physical_coefficients, prune, refine_shapes, sparse_choice
from .verdict import FLOOR_MARGIN
from .workers import CornerJobs, default_workers

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry

__all__ = ["CLASS_NAME", "FILE_NAME", "Discovery", "TermSpec", "class_source", "discover", "discover_corners",
           "expression", "holdout_rmse", "module_source", "term_source"]

#: the regression must explain this share of the missing heat's variance (lap-wise cross-validated)
#: before a term is written and refitted
MIN_CV_SHARE = 0.01
#: solver tolerance of the refit that gives the reading's sensitivities (only their span is used)
JACOBIAN_TOL = 1e-3
#: a feature whose refitted heat is below this share of the largest one's (RMS) is dropped
MIN_CONTRIBUTION_SHARE = 0.05
#: most rounds of discovery on what the kept effects leave
MAX_ROUNDS = 3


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


def _base(params: FittedModel | FitResult, corner: str) -> FittedModel:
    fm = params.fitted if isinstance(params, FitResult) else params
    if corner not in fm.corners:
        raise TyrefitError(f"corner {corner} is not in the fitted parameters")
    return fm


def discover(tel: "Telemetry", params: FittedModel | FitResult, corner: str, *,
             fit_laps: Sequence[int], holdout_laps: Sequence[int], out_dir: str | Path | None = None,
             max_terms: int = 3, features: Sequence[Feature] | None = None,
             reading_features: Sequence[Feature] | None = None, min_cv_share: float = MIN_CV_SHARE,
             compose: bool = True, rounds: int = MAX_ROUNDS) -> Discovery:
    """Discover what ``corner``'s model misses (a tread heat or a sensor effect), refit it, judge it on held-out laps.

    When a kept effect leaves a structured residual (held-out RMSE more than ``FLOOR_MARGIN`` above
    the noise floor), discovery runs again on the baseline with the effect, up to ``rounds`` rounds;
    a round is kept only when it passes the same held-out rule against the previous round, and a
    kept round of the same form joins the written class (one class, the features of every kept
    round, all refitted together in the last round).  ``rounds`` lists every round.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise TyrefitError(f"rounds {rounds!r}: give a whole number of at least 1")
    kw = dict(fit_laps=fit_laps, holdout_laps=holdout_laps, max_terms=max_terms, features=features,
              reading_features=reading_features, min_cv_share=min_cv_share, compose=compose)
    result = _discover_round(tel, params, corner, out_dir=out_dir, **kw)
    history = [round_summary(1, result)]
    base = _base(params, corner)
    import tempfile

    companions: list[TermSpec] = []
    with tempfile.TemporaryDirectory(prefix="tyrefit-rounds-") as tmp:
        for r in range(2, rounds + 1):
            if not (result.kept and result.spec is not None and result.holdout_rmse_C > (1.0 + FLOOR_MARGIN)
                    * result.noise_floor_C):
                break
            path = Path(tmp) / f"round{r}.py"
            named = named_classes(result.spec, companions, CLASS_NAME)
            atomic_write_text(path, module_source(named, f"discovery round {r - 1}"))
            model = base.model.add(*[resolve(f"{path}:{n}") for _, n in named])
            nxt = _discover_round(tel, base.with_corner(corner, model, result.refit_values), corner, out_dir=None,
                                  name=f"discovered_{corner}_{r}", **kw)
            history.append(round_summary(r, nxt))
            taken = set().union(*(param_names(sp.features) for sp, _ in named))
            if not nxt.kept or nxt.spec is None or taken & param_names(nxt.spec.features):
                break
            companions = [revalued(sp, nxt.refit_values) for sp in companions]
            if nxt.kind == result.kind:
                result = merged(result, nxt, r)
            else:
                companions.append(nxt.spec)
                result = merged(result, nxt, r, join=False)
    result = replace(result, rounds=tuple(history), companions=tuple(companions))
    if companions or len(history) > 1:
        result = replace(result, coefficients={**result.coefficients, **{
            k: result.refit_values[k] for sp in companions for k in sp.values}})
    if len(history) > 1 and out_dir is not None and result.file is not None:
        atomic_write_text(Path(result.file), module_source(named_classes(result.spec, companions, CLASS_NAME),
                                                           header(result)))
    return result


def _discover_round(tel: "Telemetry", params: FittedModel | FitResult, corner: str, *,
                    fit_laps: Sequence[int], holdout_laps: Sequence[int], out_dir: str | Path | None = None,
                    max_terms: int = 3, features: Sequence[Feature] | None = None,
                    reading_features: Sequence[Feature] | None = None, min_cv_share: float = MIN_CV_SHARE,
                    compose: bool = True, name: str | None = None) -> Discovery:
    """One round of :func:`discover`: the effect (named ``name``, default ``discovered_<corner>``) found
    on ``params``, refitted and judged.

    ``params``: the fitted baseline (a :class:`~tyrefit.fitting.FittedModel`, as a parameter file
    loads, or a fit result).  ``out_dir``: the folder that
    receives ``discovered.py`` (default: a temporary folder, ``file`` is then None).
    ``features``: the heat library (default :func:`~.features.feature_library` for the
    recording's lap length); ``reading_features``: the sensor-side library (default
    :func:`~.reading.reading_library`; empty: no sensor form).  ``min_cv_share``: the share of
    the missing heat's (the missed reading's) variance a form's regression must explain in
    lap-wise cross-validation before it is proposed (0: always propose the best support and
    let the held-out laps decide).  ``compose``: add the composed library of :mod:`.library` (bases
    times modulations, screened lap-wise) to both libraries.
    """
    if isinstance(max_terms, bool) or not isinstance(max_terms, int) or max_terms < 1:
        raise TyrefitError(f"max_terms {max_terms!r}: give a whole number of at least 1")
    if isinstance(min_cv_share, bool) or not isinstance(min_cv_share, (int, float)) or not 0 <= min_cv_share < 1:
        raise TyrefitError(f"min_cv_share {min_cv_share!r}: give a share from 0 to below 1")
    fl, hl = _check_laps(tel, fit_laps, holdout_laps)
    base = _base(params, corner)
    name = name or f"discovered_{corner}"
    if name in [*base.model.term_names, *(s.name for s in base.model.sensors)]:
        raise TyrefitError(f"the baseline already has a term or sensor {name}: discover on a baseline "
                           "without it (the new one would replace it, not add to it)")
    # a feature whose parameters the model has already (an earlier round's) cannot be added again
    taken = set(base.model.default_parameters(corner).keys())
    lib = _free(list(features) if features is not None else feature_library(tel.lap_length()), taken)
    rlib = _free(list(reading_features) if reading_features is not None else reading_library(tel.lap_length()), taken)
    cf = replay_laps(tel, base, corner, fl)
    floor = noise_floor(cf.residuals["residual"].to_numpy(), cf.residuals["time"].to_numpy())
    base_hold, base_series = holdout(tel, base, cf, fl, hl)
    sampler = FeatureSampler(tel, base, corner, cf)
    screens: dict[str, Screen] = {}
    runners: dict[str, tuple[list[Feature], float]] = {}
    kind, chosen, smp, choice, cv_err, cv_empty = _propose(tel, base, corner, fl, sampler, lib, rlib, max_terms,
                                                           min_cv_share, screens if compose else None, runners)
    runner, runner_err = runners.get(kind, ([], math.nan))
    common = dict(corner=corner, class_name=CLASS_NAME, baseline_rmse_C=cf.rmse, baseline_holdout_rmse_C=base_hold,
                  noise_floor_C=floor, cv_error_W=cv_err, cv_error_empty_W=cv_empty, fit_laps=tuple(fl),
                  holdout_laps=tuple(hl), kind=kind, form_cv_error_C=choice.summary(),
                  library={k: {"generated": v.generated, "surviving": v.surviving} for k, v in screens.items()},
                  runner_up={"features": [f.name for f in runner], "law": " + ".join(printed(f) for f in runner),
                             "cv_error": runner_err} if runner else {},
                  estimated_inputs=tuple(sorted(tel.meta.derived)))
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
    header = (f"Discovered by tyrefit (sparse regression of {TARGET[kind]}), corner {corner}, fit laps {fl}, "
              f"held-out laps {hl}.")
    folder = output_folder(out_dir, "discovery folder") if out_dir is not None else None
    dropped: list[str] = []
    with _TermFile(folder) as (path, note):
        bounds = bounds_for(chosen, [start[coefficient_name(f)] for f in chosen])
        atomic_write_text(path, term_source(corner, chosen, start, bounds, header, kind=kind, name=name))
        values, stderr, refit_rmse, hold, converged, series = refit(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"),
                                                             start, fl, hl, {coefficient_name(f) for f in chosen})
        share = contribution_shares(smp, chosen, values)
        small = [f for f, sh in zip(chosen, share) if sh < MIN_CONTRIBUTION_SHARE]
        if small and len(small) < len(chosen):
            # a feature the refit leaves with a negligible share of the effect is dropped; the others
            # keep their refitted values, replayed without it
            dropped = [f.name for f in small]
            chosen = [with_shape(f, values) for f in chosen if f not in small]
            start = {k: values[k] for f in chosen for k in [coefficient_name(f), *(sp.name for sp in f.shape)]}
            bounds = {coefficient_name(f): bounds[coefficient_name(f)] for f in chosen}
            atomic_write_text(path, term_source(corner, chosen, values, bounds, header, kind=kind, name=name))
            refit_rmse, hold, series = replay_values(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"), values,
                                                     fl, hl)
        spec = TermSpec(corner, tuple(chosen), {k: values[k] for k in start}, bounds, kind, name)
        if folder is not None:
            atomic_write_text(path, module_source([(spec, CLASS_NAME)], header))
    kept, why = judge(converged, base_hold, hold, floor)
    channels = tuple(sorted({ch for f in chosen for ch in f.channels}))
    return Discovery(expression=expression(chosen), file=str(path) if folder is not None else None,
                     features=tuple(f.name for f in chosen), channels=channels,
                     coefficients={k: values[k] for k in start}, regression_coefficients=regression,
                     stderr={k: stderr.get(k) for k in start}, refit_values=dict(values), refit_stderr=dict(stderr),
                     refit_rmse_C=refit_rmse, holdout_rmse_C=hold, kept=kept, why=why, dropped=tuple(dropped),
                     spec=spec, file_note=note if folder is not None else "",
                     holdout_series={"baseline": base_series, "discovered": series}, **common)


def _free(features: list[Feature], taken: set[str]) -> list[Feature]:
    """``features`` without those whose coefficient or shape values are named in ``taken``."""
    return [f for f in features if not param_names([f]) & taken]


def _screened(sampler: FeatureSampler, lib: list[Feature], form: str, screens: dict[str, Screen],
              key: str | None = None, composed: dict[str, list[Feature]] | None = None) -> list[Feature]:
    """``lib`` and the composed features of ``form`` that pass the screen on ``sampler`` (recorded in
    ``screens[key]``, ``key`` the form's name by default; ``composed`` keeps each form's library for the
    next call)."""
    composed = {} if composed is None else composed
    if form not in composed:
        taken = set(sampler.base.model.default_parameters().keys())
        composed[form] = _free(composed_library(sampler, form), taken)
    found = screen(sampler, composed[form])
    screens[key or form] = found
    names = {f.name for f in lib}
    return lib + [f for f in found.kept if f.name not in names]


def _propose(tel: "Telemetry", base: FittedModel, corner: str, fit_laps: list[int], sampler: FeatureSampler,
             lib: list[Feature], rlib: list[Feature], max_terms: int, min_cv_share: float,
             screens: dict[str, Screen] | None = None, notes: dict | None = None
             ) -> tuple[str, list[Feature], FeatureSampler, FormChoice, float, float]:
    """The form to write, its features (shapes refined), its sampler, the comparison of the forms and
    the heat regression's cross-validated errors (of the form written, or the tread's; and the empty
    model's) [degC].  ``screens`` receives the screens of the composed libraries, ``notes`` each form's
    runner-up.

    Every form is regressed in the reading's space: a tread heat and a carcass heat through the
    tread's linearised answer (:func:`~.reading.tread_response`), a sensor offset as it is.  The
    shapes are refined only for a form that may win (:meth:`~.reading.FormChoice.contenders`); when a
    form refined alone falls behind another, that one is refined too and they are compared again.
    """
    reading = reading_sampler(sampler, _reading_jacobian(tel, base, corner, fit_laps))
    samplers = {"term": ResponseSampler(sampler, reading), "carcass": ResponseSampler(sampler, reading, "carcass")}
    libs = {"term": lib, "carcass": lib}
    if rlib:
        samplers["sensor"], libs["sensor"] = reading, rlib
    found: dict[str, list[Feature]] = {}
    errors: dict[str, float] = {}
    cv_empty = math.nan
    composed: dict[str, list[Feature]] = {}
    for kind, smp in samplers.items():
        form_lib = libs[kind]
        if screens is not None:
            form_lib = _screened(smp, form_lib, "sensor" if kind == "sensor" else "term", screens, kind, composed)
        found[kind], errors[kind], empty, runner = _support(smp, form_lib, max_terms, min_cv_share)
        cv_empty = empty if kind == "term" else cv_empty
        if notes is not None:
            notes[kind] = runner

    def proposals() -> dict:
        return {k: (samplers[k], found[k]) for k in samplers}

    choice = choose_form(reading, proposals())
    todo, refined = set(choice.contenders()), set()
    while todo:
        for kind in sorted(todo):
            found[kind], errors[kind] = _refine(samplers[kind], found[kind], errors[kind])
        refined |= todo
        choice = choose_form(reading, proposals())
        todo = {choice.kind} - refined
    heat = "term" if choice.kind == "sensor" else choice.kind
    return choice.kind, found[choice.kind], samplers[choice.kind], choice, errors[heat], cv_empty


def _support(sampler: FeatureSampler, lib: Sequence[Feature], max_terms: int, min_cv_share: float
             ) -> tuple[list[Feature], float, float, tuple[list[Feature], float]]:
    """The features the sparse regression of ``sampler``'s target chooses from ``lib``, its lap-wise
    cross-validated error, that of the empty model (in the target's unit) and the runner-up (its
    features and error)."""
    choice = sparse_choice(sampler.data(lib), max_terms, min_cv_share)
    runner = ([lib[j] for j in choice.runner_up], choice.runner_up_error)
    return [lib[j] for j in choice.support], choice.cv_error, choice.cv_error_empty, runner


def _refine(sampler: FeatureSampler, chosen: list[Feature], cv_err: float) -> tuple[list[Feature], float]:
    """``chosen`` with its shapes refined and the set pruned, and the pruned set's cross-validated error
    (``cv_err`` when nothing was chosen)."""
    if not chosen:
        return [], cv_err
    shape = refine_shapes(sampler, chosen)
    keep, cv_err = prune(sampler.data(chosen, shape))
    # the shapes of the features kept stay as refined together: the refit moves them on
    return [with_shape(chosen[j], shape) for j in keep], cv_err


def _reading_jacobian(tel: "Telemetry", base: FittedModel, corner: str, fit_laps: list[int]) -> np.ndarray:
    """d reading / d (free parameters, initial states) on the fit laps, from the baseline refitted there."""
    fixed = base.held(corner)
    res = fit(tel, model=base.model.build(), corners=[corner], laps=fit_laps,
              options=FitOptions(fix=fixed, start=base.values(corner), estimate_tread0=True, tol=JACOBIAN_TOL, gaps=base.gaps,
                                 threads=1))[corner]
    return res.jacobian[: res.n_samples]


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


def discover_corners(tel: "Telemetry", params: FittedModel | FitResult, corners: Sequence[str], *,
                     fit_laps: Sequence[int], holdout_laps: Sequence[int], out_dir: str | Path | None = None,
                     max_terms: int = 3, workers: int | None = None) -> dict[str, Discovery]:
    """:func:`discover` for several corners, one ``discovered.py`` for all of them.

    ``workers``: corners run at once, each in a process of its own (:mod:`.workers`); default one
    per core, at most one per corner; 1 runs them here in turn.  The results do not depend on it.

    With ``out_dir``, ``DIR/discovered.py`` holds a class ``Discovered<C>`` (``DiscoveredFL``,
    ...; a ``Term`` or a ``Sensor``, see ``kind``) for every corner whose regression found an
    effect, kept or not (``kept`` says which passed the held-out check); each Discovery's
    ``file`` and ``class_name`` name it.  An existing ``discovered.py`` is never replaced: the
    term then goes to the next free ``discovered-N.py`` and ``file_note`` says so
    (:func:`~.discovered_file.term_file`).
    """
    jobs = start_discovery(tel, params, corners, fit_laps=fit_laps, holdout_laps=holdout_laps, max_terms=max_terms,
                           workers=workers)
    return write_discoveries(jobs.results(), out_dir, fit_laps, holdout_laps)


def start_discovery(tel: "Telemetry", params: FittedModel | FitResult, corners: Sequence[str], *,
                    fit_laps: Sequence[int], holdout_laps: Sequence[int], max_terms: int = 3,
                    workers: int | None = None) -> CornerJobs:
    """:func:`discover` of ``corners`` started in worker processes (:class:`~.workers.CornerJobs`): the
    caller may go on and collect them later (``jobs.results()``, then :func:`write_discoveries`)."""
    wanted = [c for c in corners if c in tel.corners]
    if not wanted:
        raise TyrefitError(f"none of the corners {list(corners)} is usable in the recording")
    _check_laps(tel, fit_laps, holdout_laps)

    def one(c: str) -> Discovery:
        return discover(tel, params, c, fit_laps=fit_laps, holdout_laps=holdout_laps, max_terms=max_terms)

    return CornerJobs(one, wanted, default_workers(len(wanted)) if workers is None else workers)


def write_discoveries(found: dict[str, Discovery], out_dir: str | Path | None, fit_laps: Sequence[int],
                      holdout_laps: Sequence[int]) -> dict[str, Discovery]:
    """``found`` written to one ``discovered.py`` in ``out_dir`` (see :func:`discover_corners`), each
    Discovery naming its file and class; ``found`` unchanged without ``out_dir``."""
    if out_dir is None:
        return found
    folder = output_folder(out_dir, "discovery folder")
    named = [(c, d, f"{CLASS_NAME}{c}") for c, d in found.items() if d.spec is not None]
    if not named:
        return found
    classes = [pair for _, d, name in named for pair in named_classes(d.spec, d.companions, name)]
    path, note = term_file(folder)
    header = (f"Discovered by tyrefit (sparse regressions of the missing tread heat and of the missed reading), "
              f"corners {', '.join(c for c, _, _ in named)}, fit laps {sorted(fit_laps)}, "
              f"held-out laps {sorted(holdout_laps)}.")
    atomic_write_text(path, module_source(classes, header))
    for c, d, name in named:
        resolve(f"{path}:{name}")
        found[c] = replace(d, file=str(path), class_name=name, file_note=note)
    return found
