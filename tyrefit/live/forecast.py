"""The tread temperature over the next 30 s, from the filter's state and the inputs of the last laps.

:class:`LapMemory` keeps every sample's inputs of the lap being driven and of the last complete
ones (:data:`LAPS_KEPT`), with their lap distance.  :func:`forecast` starts from the filter's current
state and runs the model (the compiled simulation loop, with forward sensitivities) on each kept lap's
inputs from the current lap distance on, wrapping to the start of that lap when it runs out, as if the
car drove the coming seconds as it drove them on that lap.  The forecast is the mean of these runs:
laps driven differently disagree on the coming seconds, and their mean is nearer the next lap than any
one of them.

**The band** (one standard deviation) has three parts.  The state's uncertainty is carried by the
sensitivities of the forecast to the initial state (and to p1, with the p1 scale's variance when
it is tracked): ``G P G'``.  The tread's process noise that the filter assumes keeps entering over
the horizon; for a tread that forgets at its time constant ``tau`` it adds
``q_tread tau / 2 (1 - exp(-2 h / tau))`` at horizon ``h``.  With two laps kept or more, the spread of
their runs (their sample variance, times ``1 + 1/n`` for the mean's own error) says how much the
coming lap may differ from the laps before; with one, the band cannot know that (docs/live.md).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..model.simulator import Simulator
from .estimator import Estimator

__all__ = ["LapMemory", "Forecast", "forecast", "HORIZON_S", "LAPS_KEPT"]

#: how far ahead the forecast looks [s]
HORIZON_S = 30.0
#: fewest samples of a lap to forecast from
MIN_LAP_SAMPLES = 20
#: how many complete laps the forecast runs on (the most recent ones)
LAPS_KEPT = 3


@dataclass(frozen=True)
class Forecast:
    """The tread (sensor output) forecast of one corner: times after ``t0`` and values with their band."""

    t0: float
    corner: str
    horizon: np.ndarray   #: (N,) seconds after t0
    tread: np.ndarray     #: (N,) [degC]
    sigma: np.ndarray     #: (N,) one standard deviation [degC]

    def at(self, h: float) -> float:
        """The forecast ``h`` seconds ahead (linear between samples)."""
        return float(np.interp(h, self.horizon, self.tread))

    @property
    def low(self) -> float:
        """The lowest forecast less two standard deviations."""
        return float(np.min(self.tread - 2 * self.sigma))

    @property
    def high(self) -> float:
        return float(np.max(self.tread + 2 * self.sigma))

    def sampled(self, step: float = 1.0) -> "Forecast":
        """The forecast at every ``step`` seconds (for logs and plots)."""
        h = np.arange(0.0, float(self.horizon[-1]) + 1e-9, step)
        return Forecast(self.t0, self.corner, h, np.interp(h, self.horizon, self.tread),
                        np.interp(h, self.horizon, self.sigma))

    def to_dict(self) -> dict:
        return {"t0": self.t0, "corner": self.corner, "horizon_s": self.horizon.tolist(),
                "tread_C": self.tread.tolist(), "sigma_C": self.sigma.tolist(), "low_C": self.low,
                "high_C": self.high}


class LapMemory:
    """The inputs of the lap being driven and of the last complete ones, with lap distance and time."""

    def __init__(self, corners: tuple[str, ...], laps: int = LAPS_KEPT) -> None:
        if laps < 1:
            raise ValueError(f"a lap memory keeps at least one lap, not {laps}")
        self.corners = corners
        self.laps_kept = int(laps)
        self.reset()

    def reset(self) -> None:
        self.lap: int | None = None
        self._rows: list[tuple[float, float, list[np.ndarray]]] = []
        self.laps: deque[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]] = deque(maxlen=self.laps_kept)

    @property
    def last(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]] | None:
        """The last complete lap (times, distances, inputs per corner), or None."""
        return self.laps[-1] if self.laps else None

    def add(self, t: float, lap: int | None, distance: float | None, inputs: dict[str, np.ndarray]) -> None:
        if lap is None or distance is None or not math.isfinite(distance):
            return
        if self.lap is not None and lap != self.lap:
            if lap == self.lap + 1 and len(self._rows) >= MIN_LAP_SAMPLES:
                t_, d_ = (np.array([r[i] for r in self._rows]) for i in (0, 1))
                U = {c: np.ascontiguousarray(np.vstack([r[2][k] for r in self._rows]))
                     for k, c in enumerate(self.corners)}
                keep = np.r_[True, np.diff(t_) > 0]
                self.laps.append((t_[keep], d_[keep], {c: u[keep] for c, u in U.items()}))
            elif lap != self.lap + 1:  # a lap skipped or driven again: the laps kept are not the coming ones
                self.laps.clear()
            self._rows = []
        self.lap = lap
        self._rows.append((t, distance, [inputs[c] for c in self.corners]))

    def ahead(self, corner: str, distance: float, horizon: float = HORIZON_S
              ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per kept lap, newest first: time steps (N-1,) and inputs (N, nu) from ``distance`` on, ``horizon``
        seconds long; empty before the first complete lap."""
        return [_from(lap, corner, distance, horizon) for lap in reversed(self.laps)]


def _from(lap, corner: str, distance: float, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """One lap's time steps and inputs from ``distance`` on, wrapped to the lap's start, ``horizon`` long."""
    t, d, U = lap
    U = U[corner]
    i0 = int(np.clip(np.searchsorted(d, distance), 0, t.size - 1))
    step = float(np.median(np.diff(t)))
    tt, uu = t[i0:] - t[i0], U[i0:]
    while tt[-1] < horizon:  # wrap: the lap again from its start
        tt = np.r_[tt, tt[-1] + step + (t - t[0])]
        uu = np.vstack([uu, U])
    n = int(np.searchsorted(tt, horizon)) + 1
    return np.ascontiguousarray(np.diff(tt[:n])), np.ascontiguousarray(uu[:n])


def forecast(est: Estimator, memory: LapMemory, distance: float | None,
             horizon: float = HORIZON_S) -> Forecast | None:
    """The tread forecast of ``est``'s corner from its current state; None without a last lap or a state."""
    if not est.started or distance is None:
        return None
    laps = memory.ahead(est.corner, distance, horizon)
    if not laps:
        return None
    m = est.model
    nx, npar = m.nx, m.np
    x0 = est.z[:nx].copy()
    S0 = np.zeros((nx, m.ntheta))
    S0[:, npar:] = np.eye(nx)
    p = est.p_effective()
    h = np.r_[0.0, np.cumsum(laps[0][0])]  # the newest lap's times; the others are read at them
    sim = Simulator(m)
    Ys, DYs = [], []
    for dt, U in laps:
        hk = np.r_[0.0, np.cumsum(dt)]
        run = sim.run_arrays(est.corner, hk, U, p, x0, S0)
        Ys.append(np.interp(h, hk, run.output))
        DYs.append(np.column_stack([np.interp(h, hk, col) for col in run.output_sens.T]))
    Y, DY = np.mean(Ys, axis=0), np.mean(DYs, axis=0)
    G = DY[:, npar:]
    if est.track_p1:
        G = np.hstack([G, DY[:, [est.i_p1]] * est.p[est.i_p1]])
    var = np.einsum("ij,jk,ik->i", G, est.P, G)
    tau = est.tread_tau
    var = var + est.tuning.q_tread * tau / 2 * (1 - np.exp(-2 * h / tau))
    if len(Ys) > 1:
        var = var + np.var(Ys, axis=0, ddof=1) * (1 + 1 / len(Ys))
    return Forecast(float(est.t), est.corner, h, Y, np.sqrt(np.maximum(var, 0.0)))
