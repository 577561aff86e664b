"""The tread temperature over the next 30 s, from the filter's state and the last lap's inputs.

:class:`LapMemory` keeps every sample's inputs of the lap being driven and of the last complete
one, with their lap distance.  :func:`forecast` starts from the filter's current state and runs the
model (the compiled simulation loop, with forward sensitivities) on the last lap's inputs from the
current lap distance on, wrapping to the start of that lap when it runs out, as if the car drove
the coming seconds as it drove them a lap ago.

**The band** (one standard deviation) has two parts.  The state's uncertainty is carried by the
sensitivities of the forecast to the initial state (and to p1, with the p1 scale's variance when
it is tracked): ``G P G'``.  The tread's process noise that the filter assumes keeps entering over
the horizon; for a tread that forgets at its time constant ``tau`` it adds
``q_tread tau / 2 (1 - exp(-2 h / tau))`` at horizon ``h``.  The band does not know how the coming
lap will differ from the last one: that is the forecast's own error, measured in docs/live.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.simulator import Simulator
from .estimator import Estimator

__all__ = ["LapMemory", "Forecast", "forecast", "HORIZON_S"]

#: how far ahead the forecast looks [s]
HORIZON_S = 30.0
#: fewest samples of a lap to forecast from
MIN_LAP_SAMPLES = 20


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
    """The inputs of the lap being driven and of the last complete one, with lap distance and time."""

    def __init__(self, corners: tuple[str, ...]) -> None:
        self.corners = corners
        self.reset()

    def reset(self) -> None:
        self.lap: int | None = None
        self._rows: list[tuple[float, float, list[np.ndarray]]] = []
        self.last: tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]] | None = None

    def add(self, t: float, lap: int | None, distance: float | None, inputs: dict[str, np.ndarray]) -> None:
        if lap is None or distance is None or not math.isfinite(distance):
            return
        if self.lap is not None and lap != self.lap:
            if lap == self.lap + 1 and len(self._rows) >= MIN_LAP_SAMPLES:
                t_, d_ = (np.array([r[i] for r in self._rows]) for i in (0, 1))
                U = {c: np.ascontiguousarray(np.vstack([r[2][k] for r in self._rows]))
                     for k, c in enumerate(self.corners)}
                keep = np.r_[True, np.diff(t_) > 0]
                self.last = (t_[keep], d_[keep], {c: u[keep] for c, u in U.items()})
            self._rows = []
        self.lap = lap
        self._rows.append((t, distance, [inputs[c] for c in self.corners]))

    def ahead(self, corner: str, distance: float, horizon: float = HORIZON_S) -> tuple[np.ndarray, np.ndarray] | None:
        """Time steps (N-1,) and inputs (N, nu) of the last lap from ``distance`` on, ``horizon`` seconds long."""
        if self.last is None:
            return None
        t, d, U = self.last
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
    got = memory.ahead(est.corner, distance, horizon)
    if got is None:
        return None
    dt, U = got
    m = est.model
    nx, npar = m.nx, m.np
    x0 = est.z[:nx].copy()
    S0 = np.zeros((nx, m.ntheta))
    S0[:, npar:] = np.eye(nx)
    p = est.p_effective()
    h = np.r_[0.0, np.cumsum(dt)]
    run = Simulator(m).run_arrays(est.corner, h, U, p, x0, S0)
    Y, DY = run.output, run.output_sens
    G = DY[:, npar:]
    P = est.P
    if est.track_p1:
        G = np.hstack([G, DY[:, [est.i_p1]] * est.p[est.i_p1]])
    var = np.einsum("ij,jk,ik->i", G, P, G)
    tau = est.tread_tau
    var = var + est.tuning.q_tread * tau / 2 * (1 - np.exp(-2 * h / tau))
    return Forecast(float(est.t), est.corner, h, Y.copy(), np.sqrt(np.maximum(var, 0.0)))
