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
parameters that did not end on a bound, with ``s^2`` the residual variance.
A parameter on its bound gets no standard error, and the result says so.
"""

from __future__ import annotations

import math
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .exceptions import FitError, FitSetupError, FitWarning, TelemetryError
from .io.schema import CORNERS
from .model.constants import INITIAL_TEMP_RANGE_C
from .model.model import BuiltModel, ThermalModel
from .model.parameters import Parameters
from .model.simulator import GapPolicy, Simulator, Trace
from .printfuncs import corner_report, fit_report

if TYPE_CHECKING:  # pragma: no cover
    from .io.telemetry import Telemetry

#: names of the fitted initial states
CARCASS0 = "carcass0"
TREAD0 = "tread0"


LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


@dataclass(frozen=True)
class FitOptions:
    """How to fit.  All fields have sensible defaults."""

    #: parameters held fixed, name -> value
    fix: Mapping[str, float] = field(default_factory=dict)
    #: starting values, name -> value (default: the model's defaults, Table 1 for p1-p3)
    start: Mapping[str, float] = field(default_factory=dict)
    #: estimate the initial tread temperature too (default: first reading of each run)
    estimate_tread0: bool = False
    #: scipy loss: "linear" (least squares), "soft_l1", "huber", "cauchy", "arctan"
    loss: str = "linear"
    #: residual scale [degC] where the robust loss turns (for loss != linear)
    f_scale: float = 1.0
    #: noise of a carcass / TPMS measurement relative to the tread sensor, degC / degC
    carcass_sigma_ratio: float = 2.0
    max_nfev: int = 200
    #: what the model does across a gap cut out of the recording (see :class:`GapPolicy`)
    gaps: GapPolicy = field(default_factory=GapPolicy)
    #: solver tolerances (scipy ftol, xtol, gtol; 1e-8 is scipy's default)
    tol: float = 1e-8
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise FitSetupError(f"loss {self.loss!r} is unknown; use one of {', '.join(LOSSES)}")
        if isinstance(self.max_nfev, bool) or not isinstance(self.max_nfev, int) or self.max_nfev < 1:
            raise FitSetupError(f"max evaluations {self.max_nfev!r}: give a whole number of at least 1 (default 200)")
        for name in ("f_scale", "tol", "carcass_sigma_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FitSetupError(f"{name} {v!r}: give a positive number")


@dataclass(frozen=True)
class CornerFit:
    """The frozen result of one corner's fit."""

    corner: str
    model: BuiltModel
    #: the fitted parameters (value, stderr, init, note, at_bound), in the model's order
    params: Parameters
    #: per run: {"tread_temp_C": ..., "carcass_temp_C": ...}
    initial_states: list[dict[str, float]]
    correlation_names: list[str]
    correlation: np.ndarray
    condition_number: float
    rmse: float
    bias: float
    max_error: float
    per_lap_rmse: dict[int, float]
    n_samples: int
    converged: bool
    message: str
    nfev: int
    cost: float
    #: residual series: run, time, lap, distance, measured, modelled, residual, carcass
    residuals: pd.DataFrame
    #: covariance over ``correlation_names`` (NaN where not estimable)
    covariance: np.ndarray
    #: Jacobian of the weighted tread residuals at the solution, columns ``jacobian_names``
    jacobian: np.ndarray
    jacobian_names: list[str]
    #: per run: the tread time constant the gaps were judged against and what was done across them
    gaps: list[dict] = field(default_factory=list)

    def parameters(self) -> Parameters:
        """The fitted parameters (a copy, ready to simulate)."""
        return self.params.copy()

    def value(self, name: str) -> float:
        if name in self.params:
            return self.params[name].value
        if name == CARCASS0:
            return self.initial_states[0]["carcass_temp_C"]
        if name == TREAD0:
            return self.initial_states[0]["tread_temp_C"]
        raise KeyError(name)

    def _initial_stderr(self, run: int) -> float | None:
        """Standard error of run ``run``'s estimated initial carcass (None when held or not estimable)."""
        key = CARCASS0 if len(self.initial_states) == 1 else f"{CARCASS0}[{run + 1}]"
        if key not in self.correlation_names:
            return None
        j = self.correlation_names.index(key)
        var = float(self.covariance[j, j])
        return math.sqrt(var) if math.isfinite(var) and var >= 0 else None

    def to_dict(self) -> dict:
        return {
            "corner": self.corner,
            "parameters": {n: e.to_dict() for n, e in self.params.items()},
            "initial_states": [dict(st, carcass_stderr_C=self._initial_stderr(i))
                               for i, st in enumerate(self.initial_states)],
            "correlation": {"names": self.correlation_names, "matrix": self.correlation.tolist(),
                            "condition_number": self.condition_number},
            "fit": {"rmse_C": self.rmse, "bias_C": self.bias, "max_error_C": self.max_error,
                    "per_lap_rmse_C": dict(self.per_lap_rmse), "n_samples": self.n_samples,
                    "converged": self.converged, "message": self.message, "nfev": self.nfev},
            "gaps": list(self.gaps),
        }

    def fit_report(self, min_correl: float = 0.3) -> str:
        """The fit as text (:func:`tyrefit.printfuncs.corner_report`)."""
        return corner_report(self.to_dict(), min_correl)


@dataclass(frozen=True)
class FitResult:
    """Fits of all corners plus what was skipped and where the data came from."""

    corners: dict[str, CornerFit]
    skipped: dict[str, str]
    model: BuiltModel
    options: FitOptions
    sources: list[dict]
    laps: list[int]

    @property
    def converged(self) -> bool:
        return all(c.converged for c in self.corners.values())

    def __getitem__(self, corner: str) -> CornerFit:
        return self.corners[corner]

    def fit_report(self) -> str:
        """Every corner's fit as text (:func:`tyrefit.printfuncs.fit_report`)."""
        return fit_report(self.to_dict())

    def require_converged(self) -> None:
        """FitError naming the corners whose fit did not converge, and why."""
        bad = [c for c, f in self.corners.items() if not f.converged]
        if bad:
            reasons = "; ".join(f"{c}: {self.corners[c].message}" for c in bad)
            raise FitError(f"the fit did not converge for {', '.join(bad)} ({reasons}); no parameter file written "
                           "(use --force to write it marked converged: false)")

    def to_dict(self) -> dict:
        return {"corners": {c: f.to_dict() for c, f in self.corners.items()}, "skipped": dict(self.skipped),
                "laps": list(self.laps), "sources": list(self.sources)}


# ----------------------------------------------------------------- internals
@dataclass
class _Run:
    trace: Trace
    carc_rows: np.ndarray
    carc: np.ndarray
    carcass0_guess: float
    lap: np.ndarray
    distance: np.ndarray

    @property
    def meas_rows(self) -> np.ndarray:
        return self.trace.reading_rows

    @property
    def meas(self) -> np.ndarray:
        return self.trace.readings


def _prepare_run(sim: Simulator, tel: "Telemetry", corner: str, params: Parameters) -> _Run:
    trace = sim.trace(tel, corner, params)
    if tel.has("carcass_temp", corner):
        crows = np.flatnonzero(tel.mask("carcass_temp", corner))
        carc = tel.channel("carcass_temp", corner)[crows]
    else:
        crows = np.zeros(0, dtype=int)
        carc = np.zeros(0)
    t, rows, meas = trace.time, trace.reading_rows, trace.readings
    # the carcass starts near the tread's early mean: a neutral guess; the fit refines it
    window = meas[t[rows] < t[rows[0]] + 30.0]
    guess = float(carc[0]) if carc.size else float(np.mean(window))
    dist = tel.channel("distance") if tel.has("distance") else np.full(len(t), np.nan)
    return _Run(trace, crows, carc, guess, tel.lap_index(), dist)


class _CornerProblem:
    """Residuals and exact Jacobian for one corner over one or more runs."""

    def __init__(self, sim: Simulator, corner: str, runs: list[_Run], params: Parameters,
                 options: FitOptions) -> None:
        self.sim = sim
        self.m = model = sim.model
        self.corner = corner
        self.runs = runs
        self.params = params
        self.opt = options
        self.c = np.ascontiguousarray(model.constants(corner))
        self.free = [n for n in model.param_names if params[n].vary]
        self.free_idx = [model.param_names.index(n) for n in self.free]
        self.p_base = model.param_vector(params)
        # theta = free params, carcass0 per run, (tread0 per run)
        names = list(self.free)
        self.carcass_fixed = options.fix.get(CARCASS0)
        if self.carcass_fixed is None:
            for i in range(len(runs)):
                names.append(CARCASS0 if len(runs) == 1 else f"{CARCASS0}[{i + 1}]")
        if options.estimate_tread0:
            for i in range(len(runs)):
                names.append(TREAD0 if len(runs) == 1 else f"{TREAD0}[{i + 1}]")
        self.names = names
        self.sigma_c = options.carcass_sigma_ratio
        self.n_tread = sum(r.meas_rows.size for r in runs)
        self.n_carc = sum(r.carc_rows.size for r in runs)
        self._cache_key: bytes | None = None
        self._cache = None

    def unpack(self, theta: np.ndarray, with_derivatives: bool = False):
        """Parameters, initial carcass and tread per run (and d tread0 / d(p, carcass0) per run)."""
        p = self.p_base.copy()
        k = len(self.free)
        p[self.free_idx] = theta[:k]
        nr = len(self.runs)
        if self.carcass_fixed is None:
            carc0 = theta[k:k + nr]
            k += nr
        else:
            carc0 = np.full(nr, float(self.carcass_fixed))
        derivs = [None] * nr
        tread_fixed = self.opt.fix.get(TREAD0)
        if self.opt.estimate_tread0:
            tread0 = theta[k:k + nr]
        elif tread_fixed is not None:  # the model's initial tread, held
            tread0 = np.full(nr, float(tread_fixed))
            derivs = [(np.zeros(len(p)), 0.0)] * nr
        else:
            # the first reading is the sensor's: invert the sensor model at t0
            tread0 = np.empty(nr)
            for i, r in enumerate(self.runs):
                T0, dp, dc = self.m.tread0_from_reading(r.trace.tread0_reading, carc0[i], r.trace.inputs[0],
                                                        p, self.c)
                tread0[i] = float(T0)
                derivs[i] = (np.asarray(dp).ravel(), float(dc))
        if with_derivatives:
            return p, carc0, tread0, derivs
        return p, carc0, tread0

    def evaluate(self, theta: np.ndarray, with_jac: bool = True):
        key = theta.tobytes()
        if self._cache_key == key and (self._cache[1] is not None or not with_jac):
            return self._cache
        m = self.m
        p, carc0, tread0, t0_derivs = self.unpack(theta, with_derivatives=True)
        p = np.ascontiguousarray(p)
        nth = len(self.names)
        res_parts = []
        jac_parts = []
        sims = []
        k = len(self.free)
        nr = len(self.runs)
        for i, run in enumerate(self.runs):
            x = m.initial_state(tread0[i], carc0[i])
            # d x0 / d theta
            S = np.zeros((m.nx, m.ntheta))
            S[:, m.np:] = np.eye(m.nx)
            out = self.sim.run(run.trace, p, x, S if with_jac else None)
            X, Y, SX, DY = out.states, out.output, out.state_sens, out.output_sens
            sims.append((X, Y))
            r_t = Y[run.meas_rows] - run.meas
            r_c = (X[run.carc_rows, 1] - run.carc) / self.sigma_c
            res_parts += [r_t, r_c]
            if with_jac:
                # chain rule: columns of the free parameters, then this run's initial states
                M = np.zeros((m.ntheta, nth))
                for j, pi in enumerate(self.free_idx):
                    M[pi, j] = 1.0
                kk = k
                if self.carcass_fixed is None:
                    M[m.np + 1, kk + i] = 1.0  # carcass0
                    kk += nr
                tread_rows = [m.np + 0] + [m.np + s for s in range(2, m.nx)]  # sensor states start at tread0
                if self.opt.estimate_tread0:
                    M[tread_rows, kk + i] = 1.0
                else:  # tread0 follows the parameters through the sensor inversion
                    dp, dc = t0_derivs[i]
                    for j, pi in enumerate(self.free_idx):
                        M[tread_rows, j] += dp[pi]
                    if self.carcass_fixed is None:
                        M[tread_rows, k + i] += dc
                jac_parts.append(DY[run.meas_rows] @ M)
                jac_parts.append(SX[run.carc_rows, 1, :] @ M / self.sigma_c)
        r = np.concatenate(res_parts)
        J = np.vstack(jac_parts) if with_jac else None
        self._cache_key = key
        self._cache = (r, J, sims)
        return self._cache

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [self.params[n].bounds[0] for n in self.free]
        hi = [self.params[n].bounds[1] for n in self.free]
        nr = len(self.runs)
        n0 = nr * ((self.carcass_fixed is None) + bool(self.opt.estimate_tread0))
        return (np.array(lo + [INITIAL_TEMP_RANGE_C[0]] * n0, dtype=float),
                np.array(hi + [INITIAL_TEMP_RANGE_C[1]] * n0, dtype=float))

    def start(self) -> np.ndarray:
        vals = [self.params[n].value for n in self.free]
        if self.carcass_fixed is None:
            vals += [float(self.opt.start.get(CARCASS0, r.carcass0_guess)) for r in self.runs]
        if self.opt.estimate_tread0:
            vals += [r.trace.tread0_reading for r in self.runs]
        lo, hi = self.bounds()
        return np.clip(np.array(vals, dtype=float), lo, hi)


class _NoSolve:
    status, message, nfev, cost = 1, "nothing to estimate (all held)", 1, 0.0

    def __init__(self, x):
        self.x = x
        self.active_mask = np.zeros(0, dtype=int)




def _check_options(options: FitOptions, built: BuiltModel) -> None:
    """FitSetupError for an unknown loss, a bad evaluation budget, or fixed/start values that are
    unknown, non-finite or outside the parameter's bounds."""
    defaults = built.default_parameters("FL")
    for kind, values in (("fix", options.fix), ("start", options.start)):
        for name, value in values.items():
            if name not in built.param_names and name not in (CARCASS0, TREAD0):
                raise FitSetupError(f"{kind}: unknown parameter {name!r}; the model has "
                                    f"{', '.join(built.param_names)} (and {CARCASS0}, {TREAD0})")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise FitSetupError(f"{kind} {name}={value!r}: not a number") from None
            if name in (CARCASS0, TREAD0):
                lo, hi = INITIAL_TEMP_RANGE_C
                unit = "degC"
            else:
                lo, hi = defaults[name].bounds
                unit = defaults[name].unit
            if not math.isfinite(v):
                raise FitSetupError(f"{kind} {name}={v}: not a finite number")
            if not lo <= v <= hi:
                raise FitSetupError(f"{kind} {name}={v:g} is outside the bounds of {name}, [{lo:g}, {hi:g}] {unit}")


def _fit_corner(model: BuiltModel, corner: str, tels: Sequence["Telemetry"], options: FitOptions) -> CornerFit:
    params = model.default_parameters(corner)
    for name, value in options.start.items():
        if name in params:
            params.set(name, value=float(value))
    for name, value in options.fix.items():
        if name in params:
            params.set(name, value=float(value), vary=False)
    sim = Simulator(model, options.gaps)
    runs = [_prepare_run(sim, tel, corner, params) for tel in tels]
    prob = _CornerProblem(sim, corner, runs, params, options)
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
    if len(theta0):
        with np.errstate(all="ignore"):
            sol = least_squares(fun, theta0, jac=jac, bounds=(lo, hi), method="trf", loss=options.loss,
                                f_scale=options.f_scale, x_scale="jac", ftol=options.tol, xtol=options.tol,
                                gtol=options.tol, max_nfev=options.max_nfev)
    else:  # nothing to estimate: evaluate the model as it is
        sol = _NoSolve(theta0)
    theta = sol.x
    r, J, sims = prob.evaluate(theta)
    finite = np.all(np.isfinite(r)) and np.all(np.isfinite(J))
    converged = bool(sol.status > 0 and finite)
    message = sol.message if finite else "the model produced non-finite values"
    if sol.status == 0:
        message = f"no convergence within {options.max_nfev} evaluations"

    # covariance over the free unknowns not on a bound
    nt = prob.n_tread
    dof = max(1, r.size - len(theta))
    s2 = float(r @ r) / dof
    span = np.maximum(1.0, np.abs(hi - lo))
    tol_b = 1e-6 * np.where(np.isfinite(span), span, 1.0)
    at_lo = (theta - lo) <= tol_b
    at_hi = (hi - theta) <= tol_b
    active = (sol.active_mask != 0) | at_lo | at_hi
    names = prob.names
    cov = np.full((len(names), len(names)), np.nan)
    notes = {}
    inside = np.flatnonzero(~active)
    JtJ = J[:, inside].T @ J[:, inside] if inside.size else np.zeros((0, 0))
    if inside.size:
        d = np.sqrt(np.diag(JtJ))
        zero = d == 0
        for i in inside[zero]:
            notes[names[i]] = "not estimable: the data carry no information on it"
        ok = inside[~zero]
        if ok.size:
            Js = J[:, ok] / d[~zero]
            u, sv, vt = np.linalg.svd(Js, full_matrices=False)
            if sv[-1] <= sv[0] * 1e-12:
                for i in ok:
                    notes.setdefault(names[i], "not estimable: confounded with other parameters")
            else:
                inv = (vt.T / sv**2) @ vt
                c_ok = s2 * inv / np.outer(d[~zero], d[~zero])
                cov[np.ix_(ok, ok)] = c_ok
    std = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    np.fill_diagonal(corr, [1.0 if math.isfinite(s) else math.nan for s in std])
    good = np.isfinite(std)
    if good.sum() >= 1:
        cg = corr[np.ix_(good, good)]
        ev = np.linalg.eigvalsh(cg)
        cond = float(ev[-1] / ev[0]) if ev[0] > 0 else math.inf
    else:
        cond = math.nan

    estimates = Parameters()
    for n in model.param_names:
        pdef = params[n]
        if n in names:
            i = names.index(n)
            note = ""
            if at_lo[i] or (sol.active_mask[i] < 0):
                note = "at lower bound"
            elif at_hi[i] or (sol.active_mask[i] > 0):
                note = "at upper bound"
            note = notes.get(n, note)
            se = float(std[i]) if math.isfinite(std[i]) else None
            value = float(lo[i] if note == "at lower bound" else hi[i] if note == "at upper bound" else theta[i])
            estimates.add(pdef.with_(value=value, vary=True, stderr=se, note=note, init=float(theta0[i]),
                                     at_bound=bool(active[i])))
        else:
            estimates.add(pdef.with_(vary=False, stderr=None, note="fixed", init=pdef.value, at_bound=False))
    _, carc0, tread0 = prob.unpack(theta)
    initial = [{"tread_temp_C": float(tread0[i]), "carcass_temp_C": float(carc0[i])} for i in range(len(runs))]

    # residual series (tread rows), per-lap statistics
    frames = []
    for i, (run, (X, Y)) in enumerate(zip(runs, sims)):
        rows = run.meas_rows
        frames.append(pd.DataFrame({
            "run": i + 1, "time": run.trace.time[rows], "lap": run.lap[rows], "distance": run.distance[rows],
            "measured": run.meas, "modelled": Y[rows], "residual": Y[rows] - run.meas, "carcass": X[rows, 1],
        }))
    res = pd.concat(frames, ignore_index=True)
    e = res["residual"].to_numpy()
    per_lap = {int(k): float(np.sqrt(np.mean(g.to_numpy() ** 2)))
               for k, g in res.groupby("lap")["residual"] if int(k) > 0}
    return CornerFit(
        corner=corner, model=model, params=estimates, initial_states=initial,
        correlation_names=list(names), correlation=corr, condition_number=cond,
        rmse=float(np.sqrt(np.mean(e**2))), bias=float(np.mean(e)), max_error=float(np.max(np.abs(e))),
        per_lap_rmse=per_lap, n_samples=int(e.size), converged=converged, message=str(message),
        nfev=int(sol.nfev), cost=float(sol.cost), residuals=res, covariance=cov,
        jacobian=J[:nt] if len(runs) == 1 else J, jacobian_names=list(names),
        gaps=[r.trace.gap_summary() for r in runs],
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
    _check_options(options, built)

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
    _ = built._kernels  # compile once, before threads start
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
    sources = [{"path": t.meta.source, "sha256": t.meta.sha256, "channel_map": t.meta.channel_map} for t in tels]
    return FitResult(results, skipped, built, options, sources, lap_list)


class _FitModule(__import__("types").ModuleType):
    """``tyrefit.fit`` is both this module and, called, the :func:`fit` function."""

    def __call__(self, *args, **kwargs) -> FitResult:
        return fit(*args, **kwargs)


__import__("sys").modules[__name__].__class__ = _FitModule
