"""Discovery: a sparse regression of the heat the tread balance misses, written out as a ``Term``.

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
   nothing is written unless it explains ``MIN_CV_SHARE`` of the missing heat;
4. refine the shape values (slip thresholds, edges of a stretch of track) by variable
   projection with the flows' exact Jacobian, and drop features the refined fit does
   not need (``PARSIMONY``);
5. write ``Discovered`` (one ``Parameter`` per coefficient and shape value), refit it
   with the baseline's free parameters on the fit laps, drop features left with less
   than ``MIN_CONTRIBUTION_SHARE`` of the heat, and replay the held-out laps.

The term is kept only when its held-out RMSE is at least ``MIN_HOLDOUT_GAIN`` below
the baseline's and the baseline's held-out RMSE is above the noise floor by more than
``FLOOR_MARGIN``; ``why`` says which test decided.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..exceptions import TyrefitError
from ..fit import CornerFit, FitOptions, fit
from ..model.effects import resolve
from ..model.terms import Term
from ..outputs import atomic_write_text, output_folder
from .candidates import lap_length
from .diagnose import Baseline, baselines
from .features import Feature, FeatureSampler, feature_library
from .sparse import physical_coefficients, project_out, prune, sparse_regression
from .verdict import FLOOR_MARGIN, noise_floor

if TYPE_CHECKING:  # pragma: no cover
    from ..fit import FitResult
    from ..io.telemetry import Telemetry
    from ..params import ParamsFile

#: file name of the discovered term in the output folder
FILE_NAME = "discovered.py"
#: class name of the discovered term
CLASS_NAME = "Discovered"
#: a discovered term is kept when it lowers the held-out RMSE by at least this share
MIN_HOLDOUT_GAIN = 0.05
#: the regression must explain this share of the missing heat's variance (lap-wise cross-validated)
#: before a term is written and refitted
MIN_CV_SHARE = 0.01
#: solver tolerance of the refit (the discovered term is a proposal: ``tyrefit fit --add`` refits it)
REFIT_TOL = 1e-6
#: a coefficient's bounds in the written term: this many times its estimate either side
BOUND_FACTOR = 10.0
#: most evaluations of the shape refinement
REFINE_EVALUATIONS = 20
#: relative tolerances of the shape refinement (on the shape values and on what the fit leaves)
REFINE_XTOL = 1e-4
REFINE_FTOL = 1e-5
#: share of a shape value's range taken as its typical step in the refinement
REFINE_STEP_SHARE = 0.05
#: a feature whose refitted heat is below this share of the largest one's (RMS) is dropped
MIN_CONTRIBUTION_SHARE = 0.05


@dataclass(frozen=True)
class TermSpec:
    """What a discovered term's class is written from."""

    corner: str
    features: tuple[Feature, ...]
    values: dict[str, float]
    bounds: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class Discovery:
    """What :func:`discover` found for one corner (``summary()`` is its JSON block)."""

    corner: str
    #: the heat flow with named coefficients, e.g. ``k_load_sq * ((x.q("fz_pos") / 1000.0) ** 2)``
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
    #: what the class is written from (None when nothing was refitted)
    spec: TermSpec | None = field(default=None, repr=False, compare=False)

    def describe(self) -> str:
        """Plain text: the expression, its named coefficients and the held-out verdict."""
        if not self.features:
            return f"corner {self.corner}: nothing discovered ({self.why})"
        units = {}
        if self.spec is not None:
            for f in self.spec.features:
                units[coefficient_name(f)] = f"W per {f.unit}"
                units.update({sp.name: sp.unit for sp in f.shape})
        values = ", ".join(f"{k} = {v:.6g} {units.get(k, '')}".rstrip() for k, v in self.coefficients.items())
        verdict = "kept" if self.kept else "NOT kept"
        return (f"corner {self.corner}: Q_discovered = {self.expression}\n  {values}\n"
                f"  refit RMSE {self.refit_rmse_C:.3f} degC (baseline {self.baseline_rmse_C:.3f}), held-out "
                f"{self.holdout_rmse_C:.3f} degC (baseline {self.baseline_holdout_rmse_C:.3f}, noise floor "
                f"{self.noise_floor_C:.3f}): {verdict}: {self.why}")

    def summary(self) -> dict:
        return {"expression": self.expression, "file": self.file, "class": self.class_name,
                "refit_rmse_C": self.refit_rmse_C, "holdout_rmse_C": self.holdout_rmse_C,
                "baseline_holdout_rmse_C": self.baseline_holdout_rmse_C, "noise_floor_C": self.noise_floor_C,
                "kept": self.kept, "why": self.why, "features": list(self.features),
                "coefficients": dict(self.coefficients), "fit_laps": list(self.fit_laps),
                "holdout_laps": list(self.holdout_laps)}


def refine_shapes(sampler: FeatureSampler, features: Sequence[Feature]) -> dict[str, float]:
    """Shape values (thresholds, edges) that let ``features`` best explain the missing heat.

    Variable projection: for given shape values the coefficients are a least-squares
    fit, and the shape values minimise what that fit leaves, with the flows' exact
    Jacobian.  A feature with shape values may read no baseline parameter (every
    shaped feature of the library reads only channels, quantities and its own shape).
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


# ----------------------------------------------------------------- the written term
def coefficient_name(feature: Feature) -> str:
    return f"k_{feature.name}"


def class_source(spec: TermSpec, class_name: str = CLASS_NAME) -> str:
    """The text of the ``Term`` class of a discovered term."""
    params = []
    for f in spec.features:
        k = coefficient_name(f)
        lo, hi = spec.bounds[k]
        params.append(f'        Parameter("{k}", {spec.values[k]!r}, ({lo!r}, {hi!r}), "W per {f.unit}", '
                      f'"{f.note}"),')
        for sp in f.shape:
            params.append(f'        Parameter("{sp.name}", {spec.values[sp.name]!r}, ({sp.bounds[0]!r}, '
                          f'{sp.bounds[1]!r}), "{sp.unit}", "{sp.description}"),')
    body = "\n            + ".join(f'x.p("{coefficient_name(f)}") * ({f.source(symbolic=True)})'
                                    for f in spec.features)
    summary = " + ".join(coefficient_name(f) + " * " + f.name for f in spec.features)
    return f'''class {class_name}(Term):
    """Discovered tread heat of corner {spec.corner}: {summary}."""

    name = "discovered_{spec.corner}"
    into = {{"tread": +1}}
    parameters = (
{chr(10).join(params)}
    )

    def heat(self, x):
        return ({body})
'''


def module_source(classes: Sequence[tuple[TermSpec, str]], header: str) -> str:
    """The text of a ``discovered.py`` holding the given (spec, class name) pairs."""
    blocks = "\n\n".join(class_source(spec, name) for spec, name in classes)
    return f'''"""{header}"""

import casadi as ca

from tyrefit.model import Parameter, Term


{blocks}'''


def term_source(corner: str, features: Sequence[Feature], values: dict[str, float],
                bounds: dict[str, tuple[float, float]], header: str, class_name: str = CLASS_NAME) -> str:
    """The text of a ``discovered.py`` holding one class, ``Discovered`` unless named."""
    return module_source([(TermSpec(corner, tuple(features), dict(values), dict(bounds)), class_name)], header)


def expression(features: Sequence[Feature]) -> str:
    """The heat flow with named coefficients and shape values."""
    return " + ".join(f"{coefficient_name(f)} * ({f.source(symbolic=True)})" for f in features)


def _bounds(features: Sequence[Feature], coef: np.ndarray) -> dict[str, tuple[float, float]]:
    out = {}
    for f, c in zip(features, coef):
        half = BOUND_FACTOR * max(abs(float(c)), 1e-12)
        out[coefficient_name(f)] = (-half, half)
    return out


# ----------------------------------------------------------------- held-out replay
def _replay(tel: "Telemetry", model, values: dict[str, float], corner: str, laps: Sequence[int]) -> CornerFit:
    return fit(tel, model=model, corners=[corner], laps=list(laps),
               options=FitOptions(fix=dict(values), estimate_tread0=True))[corner]


def holdout_rmse(tel: "Telemetry", model, values: dict[str, float], cf: CornerFit, fit_laps: Sequence[int],
                 holdout_laps: Sequence[int]) -> float:
    """RMSE on the held-out laps with every parameter and the fitted initial state held.

    The stint is simulated from the start of the first fit lap through the last
    held-out lap, so the held-out laps start from the state the model carries there.
    """
    init = cf.initial_states[0]
    first = min(fit_laps)
    span = [lp for lp in tel.lap_numbers if first <= lp <= max([*fit_laps, *holdout_laps])]
    fixed = {**values, "carcass0": init["carcass_temp_C"], "tread0": init["tread_temp_C"]}
    whole = fit(tel, model=model, corners=[cf.corner], laps=span, options=FitOptions(fix=fixed))[cf.corner]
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
             min_cv_share: float = MIN_CV_SHARE) -> Discovery:
    """Discover a missing tread heat flow for ``corner``, refit it and judge it on held-out laps.

    ``params``: the fitted baseline (a parameter file, a fit result or a
    :class:`~tyrefit.diagnostics.diagnose.Baseline`).  ``out_dir``: the folder that
    receives ``discovered.py`` (default: a temporary folder, ``file`` is then None).
    ``features``: the library (default :func:`~.features.feature_library` for the
    recording's lap length).  ``min_cv_share``: the share of the missing heat's
    variance the regression must explain in lap-wise cross-validation before a term is
    written and refitted (0: always refit the best support and let the held-out laps decide).
    """
    if isinstance(max_terms, bool) or not isinstance(max_terms, int) or max_terms < 1:
        raise TyrefitError(f"max_terms {max_terms!r}: give a whole number of at least 1")
    if isinstance(min_cv_share, bool) or not isinstance(min_cv_share, (int, float)) or not 0 <= min_cv_share < 1:
        raise TyrefitError(f"min_cv_share {min_cv_share!r}: give a share from 0 to below 1")
    fl, hl = _check_laps(tel, fit_laps, holdout_laps)
    base = _base(params, corner)
    if f"discovered_{corner}" in base.model.term_names:
        raise TyrefitError(f"the baseline already has a term discovered_{corner}: discover on a baseline without "
                           "it (the new term would replace it, not add to it)")
    lib = list(features) if features is not None else feature_library(lap_length(tel))
    base_model = base.model.build()
    cf = _replay(tel, base_model, base.values, corner, fl)
    floor = noise_floor(cf.residuals["residual"].to_numpy(), cf.residuals["time"].to_numpy())
    base_hold = holdout_rmse(tel, base_model, base.values, cf, fl, hl)
    sampler = FeatureSampler(tel, base, corner, cf)
    support, _, cv_err, cv_empty = sparse_regression(sampler.data(lib), max_terms, min_cv_share)
    common = dict(corner=corner, class_name=CLASS_NAME, baseline_rmse_C=cf.rmse,
                  baseline_holdout_rmse_C=base_hold, noise_floor_C=floor, cv_error_empty_W=cv_empty,
                  fit_laps=tuple(fl), holdout_laps=tuple(hl))
    if not support:
        return Discovery(expression="", file=None, features=(), channels=(), coefficients={},
                         regression_coefficients={}, refit_rmse_C=cf.rmse, holdout_rmse_C=base_hold, kept=False,
                         cv_error_W=cv_err, why=f"no set of at most {max_terms} features explains more than "
                         f"{100 * min_cv_share:g} % of the missing heat in lap-wise cross-validation", **common)
    chosen = [lib[j] for j in support]
    shape = refine_shapes(sampler, chosen)
    keep, cv_err = prune(sampler.data(chosen, shape))
    # the shapes of the features kept stay as refined together: the refit moves them on
    chosen = [chosen[j] for j in keep]
    chosen = [_with_shape(f, shape) for f in chosen]
    coef = physical_coefficients(sampler.data(chosen))
    common["cv_error_W"] = cv_err
    start = {coefficient_name(f): float(c) for f, c in zip(chosen, coef)}
    for f in chosen:
        start.update({sp.name: sp.value for sp in f.shape})
    regression = dict(start)
    header = (f"Discovered by tyrefit (sparse regression of the missing tread heat), corner {corner}, "
              f"fit laps {fl}, held-out laps {hl}.")
    folder = output_folder(out_dir, "discovery folder") if out_dir is not None else None
    dropped: list[str] = []
    with _TermFile(folder) as path:
        bounds = _bounds(chosen, [start[coefficient_name(f)] for f in chosen])
        atomic_write_text(path, term_source(corner, chosen, start, bounds, header))
        values, refit_rmse, hold, converged = _refit(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"), start,
                                                     fl, hl)
        share = _contribution_shares(sampler, chosen, values)
        small = [f for f, sh in zip(chosen, share) if sh < MIN_CONTRIBUTION_SHARE]
        if small and len(small) < len(chosen):
            # a feature the refit leaves with a negligible share of the heat is dropped; the others
            # keep their refitted values, replayed without it
            dropped = [f.name for f in small]
            chosen = [_with_shape(f, values) for f in chosen if f not in small]
            start = {k: values[k] for f in chosen for k in [coefficient_name(f), *(sp.name for sp in f.shape)]}
            bounds = {coefficient_name(f): bounds[coefficient_name(f)] for f in chosen}
            atomic_write_text(path, term_source(corner, chosen, values, bounds, header))
            refit_rmse, hold = _replay_values(tel, base, corner, resolve(f"{path}:{CLASS_NAME}"), values, fl, hl)
        spec = TermSpec(corner, tuple(chosen), {k: values[k] for k in start}, bounds)
        if folder is not None:
            atomic_write_text(path, module_source([(spec, CLASS_NAME)], header))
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
    channels = tuple(sorted({ch for f in chosen for ch in f.channels}))
    return Discovery(expression=expression(chosen), file=str(path) if folder is not None else None,
                     features=tuple(f.name for f in chosen), channels=channels,
                     coefficients={k: values[k] for k in start}, regression_coefficients=regression,
                     refit_rmse_C=refit_rmse, holdout_rmse_C=hold, kept=kept, why=why, dropped=tuple(dropped),
                     spec=spec, **common)


def _refit(tel: "Telemetry", base: Baseline, corner: str, term: Term, start: dict[str, float],
           fit_laps: list[int], holdout_laps: list[int]) -> tuple[dict[str, float], float, float, bool]:
    """Refit the baseline's free parameters with the discovered term; its values, RMSEs, convergence."""
    fixed = {n: v for n, v in base.values.items() if n not in base.free}
    model = base.model.add(term).build()
    res = fit(tel, model=model, corners=[corner], laps=fit_laps,
              options=FitOptions(fix=fixed, start={**base.values, **start}, estimate_tread0=True,
                                 tol=REFIT_TOL, threads=1))[corner]
    values = {n: e.value for n, e in res.params.items()}
    hold = holdout_rmse(tel, model, values, res, fit_laps, holdout_laps)
    return values, res.rmse, hold, res.converged


def _replay_values(tel: "Telemetry", base: Baseline, corner: str, term: Term, values: dict[str, float],
                   fit_laps: list[int], holdout_laps: list[int]) -> tuple[float, float]:
    """RMSE on the fit laps and on the held-out laps of the baseline plus ``term``, every value held."""
    built = base.model.add(term).build()
    held = {n: v for n, v in values.items() if n in built.param_names}
    cf = _replay(tel, built, held, corner, fit_laps)
    return cf.rmse, holdout_rmse(tel, built, held, cf, fit_laps, holdout_laps)


def _contribution_shares(sampler: FeatureSampler, features: Sequence[Feature], values: dict[str, float]
                         ) -> list[float]:
    """Each feature's RMS heat (refitted coefficient x feature) over the largest one's."""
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
    """The path of ``discovered.py``: in ``folder``, or in a temporary folder removed afterwards."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self._tmp = None

    def __enter__(self) -> Path:
        if self.folder is not None:
            return self.folder / FILE_NAME
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="tyrefit-discover-")
        return Path(self._tmp.name) / FILE_NAME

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
    ...) for every corner whose regression found a term, kept or not (``kept`` says which
    passed the held-out check); each Discovery's ``file`` and ``class_name`` name it.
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
    path = folder / FILE_NAME
    named = [(c, d, f"{CLASS_NAME}{c}") for c, d in found.items() if d.spec is not None]
    if not named:
        return found
    header = (f"Discovered by tyrefit (sparse regression of the missing tread heat), corners "
              f"{', '.join(c for c, _, _ in named)}, fit laps {sorted(fit_laps)}, "
              f"held-out laps {sorted(holdout_laps)}.")
    atomic_write_text(path, module_source([(d.spec, name) for _, d, name in named], header))
    for c, d, name in named:
        resolve(f"{path}:{name}")
        found[c] = replace(d, file=str(path), class_name=name)
    return found
