"""Least-squares estimation of the thermal parameters, per corner.

For each corner the free parameters (p1, p2, p3 and those of any extra term or
sensor) and the unmeasured initial carcass temperature of each run are chosen
to minimise the squared error between the modelled and the measured tread
temperature on the rows that hold a real reading.  A measured carcass (or TPMS
gas) temperature joins the residual with its own noise weight.

The Jacobian is exact: the model integrates its forward sensitivities
alongside the states (see :mod:`tyrefit.model.compile`).  The solver is
scipy's bounded trust-region reflective least squares with Gauss-Newton
steps, optionally with a robust loss.  Corners are independent problems and
are solved in parallel threads.

Uncertainty: the Gauss-Newton covariance ``s^2 (J^T J)^-1`` over the free
parameters that did not end on a bound, with ``s^2`` the residual variance
(:mod:`tyrefit.fitting.covariance`).  A parameter on its bound gets no
standard error, and the result says so.
"""

from __future__ import annotations

import math
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..exceptions import FitSetupError, FitWarning
from ..io.schema import CORNERS
from ..model.model import BuiltModel, ThermalModel
from ..model.parameters import Parameters
from ..model.simulator import Simulator
from .covariance import Covariance, covariance, on_bounds
from .fitted import FitStats, finite_or_none
from .noise import pooled_noise_floor
from .options import FitOptions, check_options
from .problem import CornerProblem, NoSolve, prepare_run
from .result import CornerFit, FitResult

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


def _start_parameters(model: BuiltModel, corner: str, options: FitOptions) -> Parameters:
    """The model's default parameters for ``corner`` with the options' starting values and fixed values."""
    params = model.default_parameters(corner)
    for name, value in options.start.items():
        if name in params:
            params.set(name, value=float(value))
    for name, value in options.fix.items():
        if name in params:
            params.set(name, value=float(value), vary=False)
    return params


def _solve(prob: CornerProblem, corner: str, options: FitOptions):
    """Run the bounded least squares from the problem's start (or evaluate, when nothing is free)."""
    lo, hi = prob.bounds()
    theta0 = prob.start()
    if prob.n_tread < len(prob.names) + 1:
        raise FitSetupError(f"corner {corner}: {prob.n_tread} tread readings are too few for "
                            f"{len(prob.names)} unknowns ({', '.join(prob.names)})")

    def fun(th):
        return prob.evaluate(th)[0]

    def jac(th):
        return prob.evaluate(th)[1]

    with np.errstate(all="ignore"):
        r0 = fun(theta0)
    if not np.all(np.isfinite(r0)):
        shown = ", ".join(f"{n}={v:.4g}" for n, v in zip(prob.names, theta0))
        raise FitSetupError(f"corner {corner}: the model gives non-finite temperatures at the starting values "
                            f"({shown}); check the added terms and the --start values")
    if not len(theta0):  # nothing to estimate: evaluate the model as it is
        return NoSolve(theta0)
    with np.errstate(all="ignore"):
        return least_squares(fun, theta0, jac=jac, bounds=(lo, hi), method="trf", loss=options.loss,
                             f_scale=options.f_scale, x_scale="jac", ftol=options.tol, xtol=options.tol,
                             gtol=options.tol, max_nfev=options.max_nfev)


def _estimates(model: BuiltModel, params: Parameters, prob: CornerProblem, sol, cov: Covariance,
               at_lo: np.ndarray, at_hi: np.ndarray, active: np.ndarray) -> Parameters:
    """Every model parameter as estimated (value, stderr, bound note) or as fixed."""
    lo, hi = prob.bounds()
    theta0, theta, names, std = prob.start(), sol.x, prob.names, cov.stderr
    estimates = Parameters()
    for n in model.param_names:
        pdef = params[n]
        if n not in names:
            estimates.add(pdef.with_(vary=False, stderr=None, note="fixed", init=pdef.value, at_bound=False))
            continue
        i = names.index(n)
        note = ""
        if at_lo[i] or (sol.active_mask[i] < 0):
            note = "at lower bound"
        elif at_hi[i] or (sol.active_mask[i] > 0):
            note = "at upper bound"
        note = cov.notes.get(n, note)
        se = float(std[i]) if math.isfinite(std[i]) else None
        value = float(lo[i] if note == "at lower bound" else hi[i] if note == "at upper bound" else theta[i])
        estimates.add(pdef.with_(value=value, vary=True, stderr=se, note=note, init=float(theta0[i]),
                                 at_bound=bool(active[i])))
    return estimates


def _residual_frame(model: BuiltModel, runs, sims) -> pd.DataFrame:
    """The tread rows of every run: time, lap, distance, measured, modelled, residual and carcass."""
    carcass = model.state_names.index("carcass")
    frames = []
    for i, (run, (X, Y)) in enumerate(zip(runs, sims)):
        rows = run.meas_rows
        frames.append(pd.DataFrame({
            "run": i + 1, "time": run.trace.time[rows], "lap": run.lap[rows], "distance": run.distance[rows],
            "measured": run.meas, "modelled": Y[rows], "residual": Y[rows] - run.meas,
            "carcass": X[rows, carcass],
        }))
    return pd.concat(frames, ignore_index=True)


def _fit_stats(res: pd.DataFrame, converged: bool, message: str, nfev: int) -> FitStats:
    e = res["residual"].to_numpy()
    per_lap = {int(k): float(np.sqrt(np.mean(g.to_numpy() ** 2)))
               for k, g in res.groupby("lap")["residual"] if int(k) > 0}
    return FitStats(float(np.sqrt(np.mean(e**2))), float(np.mean(e)), float(np.max(np.abs(e))), per_lap,
                    int(e.size), converged, message, nfev, finite_or_none(pooled_noise_floor(res)))


def _fit_corner(model: BuiltModel, corner: str, tels: Sequence["Telemetry"], options: FitOptions) -> CornerFit:
    params = _start_parameters(model, corner, options)
    sim = Simulator(model, options.gaps)
    runs = [prepare_run(sim, tel, corner, params, options.residual_laps) for tel in tels]
    prob = CornerProblem(sim, corner, runs, params, options)
    sol = _solve(prob, corner, options)
    r, J, sims = prob.evaluate(sol.x)
    finite = np.all(np.isfinite(r)) and np.all(np.isfinite(J))
    converged = bool(sol.status > 0 and finite)
    message = sol.message if finite else "the model produced non-finite values"
    if sol.status == 0:
        message = f"no convergence within {options.max_nfev} evaluations"
    lo, hi = prob.bounds()
    at_lo, at_hi = on_bounds(sol.x, lo, hi)
    active = (sol.active_mask != 0) | at_lo | at_hi
    cov = covariance(J, r, prob.names, active)
    estimates = _estimates(model, params, prob, sol, cov, at_lo, at_hi, active)
    _, carc0, tread0 = prob.unpack(sol.x)
    initial = [{"tread_temp_C": float(tread0[i]), "carcass_temp_C": float(carc0[i])} for i in range(len(runs))]
    res = _residual_frame(model, runs, sims)
    return CornerFit(
        corner=corner, model=model, params=estimates, initial_states=initial,
        correlation_names=list(prob.names), correlation=cov.correlation, condition_number=cov.condition_number,
        stats=_fit_stats(res, converged, str(message), int(sol.nfev)),
        cost=float(sol.cost), residuals=res, covariance=cov.matrix,
        jacobian=J[:prob.n_tread] if len(runs) == 1 else J, jacobian_names=list(prob.names),
        gaps=[run.trace.gap_summary() for run in runs],
    )


def fit(telemetry: "Telemetry | Sequence[Telemetry]", *, model: ThermalModel | BuiltModel | None = None,
        corners: Iterable[str] | None = None, laps: Iterable[int] | None = None,
        options: FitOptions | None = None, progress: Callable[[str], None] | None = None, **kwargs) -> FitResult:
    """Fit the model per corner.

    ``telemetry``: one recording, or several runs (files) that share parameters,
    each with its own initial carcass temperature.  ``laps`` selects lap numbers
    (as in the ``lap`` channel) in every run; the thermal state is carried over
    within a run.  Keyword arguments not given as ``options`` build
    :class:`FitOptions` (``fix={"p2": 0}``, ``loss="soft_l1"``, ...).
    """
    if options is None:
        options = FitOptions(**kwargs)
    elif kwargs:
        raise TypeError("give either options=FitOptions(...) or keyword options, not both")
    tels = [telemetry] if not isinstance(telemetry, (list, tuple)) else list(telemetry)
    if not tels:
        raise FitSetupError("no telemetry given")
    lap_list: list[int] = []
    if laps is not None:
        lap_list = sorted(set(int(v) for v in laps))
        tels = [t.select_laps(lap_list) for t in tels]
    else:
        lap_list = sorted({lap for t in tels for lap in t.lap_numbers})
    built = model.build() if isinstance(model, ThermalModel) else (model or ThermalModel().build())
    check_options(options, built)

    skipped: dict[str, str] = {}
    usable = set.intersection(*[set(t.corners) for t in tels])
    for t in tels:
        skipped.update(t.meta.unusable_corners)
    wanted = list(corners) if corners is not None else list(CORNERS)
    todo = []
    for c in wanted:
        if c not in CORNERS:
            raise FitSetupError(f"unknown corner {c!r}; use FL, FR, RL, RR")
        if c in usable:
            todo.append(c)
        elif c not in skipped:
            skipped[c] = "no tread-temperature channel"
    if not todo:
        raise FitSetupError("no corner can be fitted: " + "; ".join(f"{c}: {w}" for c, w in skipped.items()))
    _ = built.kernels  # compile once, before threads start
    threads = options.threads or min(len(todo), os.cpu_count() or 1)
    results: dict[str, CornerFit] = {}

    def one(c):
        out = _fit_corner(built, c, tels, options)
        if progress:
            progress(c)
        return out

    if threads > 1 and len(todo) > 1:
        with ThreadPoolExecutor(threads) as pool:
            fits = list(pool.map(one, todo))
    else:
        fits = [one(c) for c in todo]
    for c, f in zip(todo, fits):
        results[c] = f
        if not f.converged:
            warnings.warn(f"corner {c}: the fit did not converge ({f.message})", FitWarning, stacklevel=2)
    sources = [{"path": t.meta.source, "sha256": t.meta.sha256, "channel_map": t.meta.channel_map,
                **({"derived": dict(t.meta.derived)} if t.meta.derived else {})} for t in tels]
    return FitResult(results, skipped, built, options, sources, lap_list)
