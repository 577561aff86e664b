"""The least-squares problem of one corner: residuals of every run and their exact Jacobian."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import FitSetupError
from ..model.constants import INITIAL_TEMP_RANGE_C
from ..model.parameters import Parameters
from ..model.simulator import Simulator, Trace
from .options import CARCASS0, TREAD0, FitOptions

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


@dataclass
class Run:
    trace: Trace
    carc_rows: np.ndarray
    carc: np.ndarray
    carcass0_guess: float
    lap: np.ndarray
    distance: np.ndarray
    #: which of the trace's tread readings enter the residual (all, unless FitOptions.residual_laps)
    used: np.ndarray

    @property
    def meas_rows(self) -> np.ndarray:
        return self.trace.reading_rows[self.used]

    @property
    def meas(self) -> np.ndarray:
        return self.trace.readings[self.used]


def prepare_run(sim: Simulator, tel: "Telemetry", corner: str, params: Parameters,
                residual_laps: tuple[int, ...] | None = None) -> Run:
    trace = sim.trace(tel, corner, params)
    lap = tel.lap_index()
    if tel.has("carcass_temp", corner):
        crows = np.flatnonzero(tel.mask("carcass_temp", corner))
        carc = tel.channel("carcass_temp", corner)[crows]
    else:
        crows = np.zeros(0, dtype=int)
        carc = np.zeros(0)
    used = np.ones(trace.reading_rows.size, dtype=bool)
    if residual_laps is not None:
        used = np.isin(lap[trace.reading_rows], list(residual_laps))
        keep = np.isin(lap[crows], list(residual_laps))
        crows, carc = crows[keep], carc[keep]
    t, rows, meas = trace.time, trace.reading_rows[used], trace.readings[used]
    if not rows.size:
        raise FitSetupError(f"corner {corner}: no tread reading on laps {list(residual_laps or [])} "
                            f"of {tel.meta.source}")
    # the carcass starts near the tread's early mean: a neutral guess; the fit refines it
    window = meas[t[rows] < t[rows[0]] + 30.0]
    guess = float(carc[0]) if carc.size else float(np.mean(window))
    dist = tel.channel("distance") if tel.has("distance") else np.full(len(t), np.nan)
    return Run(trace, crows, carc, guess, lap, dist, used)


class CornerProblem:
    """Residuals and exact Jacobian for one corner over one or more runs."""

    def __init__(self, sim: Simulator, corner: str, runs: list[Run], params: Parameters,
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


class NoSolve:
    status, message, nfev, cost = 1, "nothing to estimate (all held)", 1, 0.0

    def __init__(self, x):
        self.x = x
        self.active_mask = np.zeros(0, dtype=int)
