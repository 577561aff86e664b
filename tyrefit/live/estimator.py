"""The live estimator of one corner: an extended Kalman filter on the model's own discrete step.

**Prediction.**  Between two updates the state is integrated with the fit's RK4 step, inputs
linear between the two samples (:meth:`tyrefit.model.simulator.Simulator.step`), and the
covariance with the *discrete* step's Jacobian ``A = dx1/dx``: ``P <- A P A' + Q dt``.  With
``track_p1`` the state gains a p1 scale ``s`` (the parameter used is ``s p1``), a random walk
whose column of the Jacobian is ``dx1/dp1 * p1``.

**Correction.**  A tread reading ``r`` is compared with the sensor output ``y`` of the predicted
state: innovation ``nu = r - y``, its variance ``S = H P H' + R``, the normalised innovation
squared ``NIS = nu^2 / S`` (chi-squared with one degree of freedom when the filter is right),
the gain ``K = P H' / S`` and the Joseph-form update of ``P``.  ``R`` is the square of the reading's
noise: the fit's ``noise_floor_C`` (:func:`tyrefit.fitting.noise.reading_noise`, rounding included)
or :attr:`Tuning.noise_C`, and no less than ``resolution^2 / 12`` for readings rounded to a
resolution (the F1 game sends whole degrees).

**Time.**  An update at the time of the last one with a reading is a correction only; one at an
earlier time (a late or reordered packet) is dropped and counted.  A step longer than
:attr:`Tuning.max_step_s` is integrated in sub-steps; a gap longer than the gap policy's limit
(``integrate_up_to_tau`` tread time constants) carries the states and widens the covariance
(a pause, a garage visit).  Every such event is named in the estimate's ``events``.

**Health.**  Over a window of :attr:`Tuning.nis_window` readings the mean NIS of a consistent
filter lies in the chi-squared band ``chi2(n) / n``; when it stays above the band's upper
(99.9 %) bound for :attr:`Tuning.divergence_s` the filter says so and re-initialises: the tread
from the reading, the other states kept with their initial uncertainty.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
from scipy.stats import chi2

from ..exceptions import LiveError
from ..model.stepper import step_kernel
from .model import LiveParams, live_params

__all__ = ["Tuning", "Estimate", "Estimator", "P1_SCALE"]

P1_SCALE = "p1_scale"
#: where the model keeps tread and carcass (BuiltModel.state_names), and the p1 scale (last, when tracked)
TREAD, CARCASS, SCALE = 0, 1, -1


@dataclass(frozen=True)
class Tuning:
    """The filter's settings; every one has a CLI option (``tyrefit live --help``) and is in docs/live.md."""

    q_tread: float = 0.2          #: process noise of the tread (and sensor states) [degC^2/s]
    q_carcass: float = 0.0006     #: process noise of the carcass [degC^2/s]
    q_p1: float = 1e-6            #: random-walk intensity of the p1 scale [1/s]
    tread0_sigma: float = 1.0     #: initial tread uncertainty [degC] (it starts from the first reading)
    carcass0_sigma: float = 8.0   #: initial carcass uncertainty [degC]
    carcass0_offset: float = 0.0  #: the carcass starts at the first tread reading plus this [degC]
    p1_sigma0: float = 0.02       #: initial uncertainty of the p1 scale [-]
    noise_C: float | None = None  #: the reading's noise [degC]; None: the fit's noise floor
    resolution_C: float = 0.0     #: the reading's resolution [degC] (1 for whole degrees)
    max_step_s: float = 0.1       #: longest integration step [s]
    nis_window: int = 40          #: readings in the health window
    divergence_s: float = 5.0     #: the window's mean NIS above its band for this long: diverged [s]

    def __post_init__(self) -> None:
        for name in ("q_tread", "q_carcass", "q_p1", "tread0_sigma", "carcass0_sigma", "p1_sigma0", "resolution_C"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise LiveError(f"filter tuning: {name} = {v!r}; give a number >= 0 (see docs/live.md)")
        for name in ("max_step_s", "divergence_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise LiveError(f"filter tuning: {name} = {v!r}; give a number > 0 (see docs/live.md)")
        if self.noise_C is not None and not (math.isfinite(self.noise_C) and self.noise_C > 0):
            raise LiveError(f"filter tuning: noise_C = {self.noise_C!r}; give the reading's noise in degC (> 0)")
        if int(self.nis_window) < 5:
            raise LiveError(f"filter tuning: nis_window = {self.nis_window!r}; give at least 5 readings")


@dataclass(frozen=True)
class Estimate:
    """One update's result for one corner."""

    t: float
    corner: str
    names: tuple[str, ...]          #: state names: the model's, then ``p1_scale`` when tracked
    state: np.ndarray               #: (nz,) the state after the update
    covariance: np.ndarray          #: (nz, nz)
    output: float                   #: the sensor output of the predicted state [degC]
    reading: float | None = None    #: the tread reading used [degC]
    innovation: float | None = None
    innovation_var: float | None = None
    nis: float | None = None
    events: tuple[str, ...] = ()

    def value(self, name: str) -> float:
        return float(self.state[self.names.index(name)])

    def sigma(self, name: str) -> float:
        i = self.names.index(name)
        return float(math.sqrt(max(self.covariance[i, i], 0.0)))

    @property
    def tread(self) -> float:
        return float(self.state[TREAD])

    @property
    def carcass(self) -> float:
        return float(self.state[CARCASS])

    def to_dict(self) -> dict:
        d = {"t": self.t, "corner": self.corner, "output_C": self.output}
        for i, n in enumerate(self.names):
            d[n] = float(self.state[i])
            d[f"{n}_sigma"] = self.sigma(n)
        d.update(reading_C=self.reading, innovation_C=self.innovation, innovation_var=self.innovation_var,
                 nis=self.nis, events=list(self.events))
        return d


@dataclass
class _Health:
    window: deque = field(default_factory=deque)
    window_sum: float = 0.0
    above_since: float | None = None
    n: int = 0
    inside: int = 0
    total: float = 0.0


class Estimator:
    """The filter of one corner: ``Estimator(params, "FL")``, then :meth:`update` at every sample.

    ``params``: a parameter file (path or loaded) or a :class:`~tyrefit.live.model.LiveParams`;
    ``track_p1``: also estimate a p1 scale; ``tuning``: :class:`Tuning`.
    """

    def __init__(self, params, corner: str, *, track_p1: bool = False, tuning: Tuning | None = None,
                 trust_terms: bool = False) -> None:
        self.lp: LiveParams = live_params(params, trust_terms=trust_terms)
        if corner not in self.lp.params:
            raise LiveError(f"{self.lp.path}: no parameters for corner {corner}; it has {', '.join(self.lp.corners)}")
        self.corner = corner
        self.tuning = tuning or Tuning()
        m = self.model = self.lp.model
        self.p = self.lp.params[corner].copy()
        self.c = np.ascontiguousarray(m.constants(corner))
        self.track_p1 = bool(track_p1)
        if self.track_p1 and "p1" not in m.param_names:
            raise LiveError(f"{self.lp.path}: --track p1 needs a model with p1; it has {', '.join(m.param_names)}")
        #: the position of p1 in the parameter vector (-1 without one)
        self.i_p1 = m.param_names.index("p1") if "p1" in m.param_names else -1
        if tuple(m.state_names[:2]) != ("tread", "carcass"):
            raise LiveError(f"the model's states {m.state_names} do not start with tread, carcass")
        self.names = tuple(m.state_names) + ((P1_SCALE,) if self.track_p1 else ())
        self.nz = len(self.names)
        self._kernel = step_kernel(m)
        floor = self.tuning.noise_C if self.tuning.noise_C is not None else self.lp.noise_floor.get(corner)
        if floor is None:
            raise LiveError(f"{self.lp.path}: corner {corner} has no noise floor (fit.noise_floor_C, written by "
                            "`tyrefit fit` since this version); refit, or give the reading's noise with --noise")
        self.R = max(float(floor) ** 2, self.tuning.resolution_C ** 2 / 12.0)
        q = [self.tuning.q_tread, self.tuning.q_carcass] + [self.tuning.q_tread] * (m.nx - 2)
        self._q = np.array(q + ([self.tuning.q_p1] if self.track_p1 else []))
        self._bound = float(chi2.ppf(0.999, self.tuning.nis_window) / self.tuning.nis_window)
        #: the tread's time constant at a typical operating point [s]: gaps and the forecast band use it
        self.tread_tau = self._tread_tau()
        self._gap_limit = self.tread_tau * self.lp.gaps.integrate_up_to_tau
        self.counts: Counter = Counter()
        self._F = np.eye(self.nz)
        self._Qdiag = np.diag(self._q)
        self._Hz = np.zeros(self.nz)
        self._p_eff = self.p.copy()
        self.reset()

    # ------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the state: the next update with a reading starts the filter again."""
        self.z: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.t: float | None = None
        self.u: np.ndarray | None = None
        self.last: Estimate | None = None
        self._health = _Health()

    @property
    def started(self) -> bool:
        return self.z is not None

    def p_effective(self, z: np.ndarray | None = None) -> np.ndarray:
        """The parameters of the current state (p1 scaled when tracked)."""
        z = self.z if z is None else z
        if not self.track_p1 or z is None:
            return self.p
        p = self._p_eff
        p[self.i_p1] = self.p[self.i_p1] * z[SCALE]
        return p

    def _tread_tau(self) -> float:
        from ..model.simulator import Simulator

        u = np.zeros(self.model.nu)
        for j, n in enumerate(self.model.input_names):
            u[j] = {"ambient_temp": 25.0, "track_temp": 35.0, "speed": 50.0, "wheel_vx": 50.0, "fz": 3000.0}.get(n, 0.0)
        tau = Simulator(self.model).tread_time_constant(self.corner, u, self.p, 80.0)
        return tau if math.isfinite(tau) else 3.0

    def _start(self, t: float, u: np.ndarray, reading: float, events: list[str]) -> Estimate:
        m, tu = self.model, self.tuning
        carcass = float(reading) + tu.carcass0_offset if self.z is None else float(self.z[CARCASS])
        T0 = float(m.tread0_from_reading(float(reading), carcass, u, self.p_effective(), self.c)[0])
        x = m.initial_state(T0, carcass)
        scale = float(self.z[SCALE]) if (self.z is not None and self.track_p1) else 1.0
        self.z = np.r_[x, [scale]] if self.track_p1 else x
        var = [tu.tread0_sigma ** 2, tu.carcass0_sigma ** 2] + [tu.tread0_sigma ** 2] * (m.nx - 2)
        self.P = np.diag(var + ([tu.p1_sigma0 ** 2] if self.track_p1 else []))
        if m.nx > 2:  # sensor states start at the tread: fully correlated with it
            for i in range(2, m.nx):
                self.P[TREAD, i] = self.P[i, TREAD] = var[TREAD]
            self.P[2:m.nx, 2:m.nx] = var[TREAD]
        self.t, self.u = t, u.copy()
        y = self._kernel(self.z[:m.nx], u, u, self.p_effective(), self.c, 0.0)[3]
        self.last = Estimate(t, self.corner, self.names, self.z.copy(), self.P.copy(), y, float(reading),
                             events=tuple(events))
        return self.last

    # ------------------------------------------------------------ update
    def update(self, t: float, inputs: "Mapping[str, float] | Sequence[float] | np.ndarray",
               reading: float | None = None) -> Estimate | None:
        """Advance to time ``t`` [s] with the inputs at ``t`` (by name, or a vector in ``model.input_names``
        order) and correct with a tread ``reading`` [degC] if given.

        Returns the estimate, or None before the first reading.  Never raises for a late packet or a
        gap: they are handled, counted in :attr:`counts` and named in the estimate's ``events``.
        """
        u = self._vector(inputs)
        t = float(t)
        has_reading = reading is not None and math.isfinite(reading)
        if self.z is None:
            if not has_reading:
                self.counts["before first reading"] += 1
                return None
            return self._start(t, u, float(reading), ["started"])
        dt = t - self.t
        events: list[str] = []
        if dt < 0 or (dt == 0 and not has_reading):
            self.counts["late or repeated"] += 1
            return None
        if dt > self._gap_limit:
            self.counts["long gap"] += 1
            events.append(f"gap of {dt:.1f} s (over {self._gap_limit:.0f} s): states carried, uncertainty widened")
            before = self.P[CARCASS, CARCASS]
            self.P = self.P + np.diag(self._q * min(dt, 600.0))
            self.P[CARCASS, CARCASS] = max(before, min(self.P[CARCASS, CARCASS], self.tuning.carcass0_sigma ** 2))
            self.P[TREAD, TREAD] = max(self.P[TREAD, TREAD], 25 * self.tuning.tread0_sigma ** 2)
            y, H, Hp = self._observe(u)
        elif dt > 0:
            if dt > 4 * self.tuning.max_step_s:
                self.counts["bridged gap"] += 1
                events.append(f"gap of {dt:.2f} s: integrated, inputs linear across it")
            y, H, Hp = self._predict(u, dt)
        else:
            y, H, Hp = self._observe(u)
        self.t, self.u = t, u
        est = self._correct(t, y, H, Hp, float(reading), events) if has_reading else \
            Estimate(t, self.corner, self.names, self.z.copy(), self.P.copy(), y, events=tuple(events))
        self.last = est
        return est

    def _vector(self, inputs) -> np.ndarray:
        if isinstance(inputs, np.ndarray) and inputs.shape == (self.model.nu,):
            return inputs.astype(float, copy=True)
        if isinstance(inputs, Mapping):
            try:
                return np.array([float(inputs[n]) for n in self.model.input_names])
            except KeyError as exc:
                raise LiveError(f"update: input {exc.args[0]!r} is missing; the model takes "
                                f"{', '.join(self.model.input_names)}") from None
        u = np.asarray(inputs, dtype=float).ravel()
        if u.size != self.model.nu:
            raise LiveError(f"update: {u.size} inputs given; the model takes {self.model.nu} "
                            f"({', '.join(self.model.input_names)})")
        return u.copy()

    def _predict(self, u: np.ndarray, dt: float):
        nx = self.model.nx
        n = 1 if dt <= self.tuning.max_step_s else int(math.ceil(dt / self.tuning.max_step_s - 1e-9))
        h = dt / n
        p = self.p_effective()
        F, P, z = self._F, self.P, self.z
        for k in range(n):
            ua = self.u if k == 0 else self.u + (u - self.u) * (k / n)
            ub = u if k == n - 1 else self.u + (u - self.u) * ((k + 1) / n)
            x1, A, B, y, H, Hp = self._kernel(z[:nx], ua, ub, p, self.c, h)
            F[:nx, :nx] = A
            if self.track_p1:
                F[:nx, SCALE] = B[:, self.i_p1] * self.p[self.i_p1]
            P = F @ P @ F.T + self._Qdiag * h
            z[:nx] = x1
        self.P = 0.5 * (P + P.T)
        return y, H, Hp

    def _observe(self, u: np.ndarray):
        _, _, _, y, H, Hp = self._kernel(self.z[:self.model.nx], u, u, self.p_effective(), self.c, 0.0)
        return y, H, Hp

    def _correct(self, t, y, H, Hp, reading, events) -> Estimate:
        Hz = self._Hz
        Hz[:self.model.nx] = H
        if self.track_p1:
            Hz[SCALE] = Hp[self.i_p1] * self.p[self.i_p1]
        PH = self.P @ Hz
        S = float(Hz @ PH) + self.R
        nu = reading - y
        nis = nu * nu / S
        K = PH / S
        self.z += K * nu
        P = self.P - K[:, None] * PH[None, :]  # P - K S K'
        self.P = 0.5 * (P + P.T)
        if self._health_check(t, nis):
            events.append(f"diverged: mean NIS over the last {self.tuning.nis_window} readings above "
                          f"{self._bound:.2f} for {self.tuning.divergence_s:g} s; re-initialised")
            self.counts["diverged"] += 1
            self._start(t, self.u, reading, [])
        return Estimate(t, self.corner, self.names, self.z.copy(), self.P.copy(), y, reading, nu, S, nis,
                        tuple(events))

    def _health_check(self, t: float, nis: float) -> bool:
        h = self._health
        h.n += 1
        h.inside += nis <= _CHI2_95
        h.total += nis
        h.window.append(nis)
        h.window_sum += nis
        if len(h.window) > self.tuning.nis_window:
            h.window_sum -= h.window.popleft()
        if len(h.window) < self.tuning.nis_window:
            return False
        if h.window_sum / len(h.window) <= self._bound:
            h.above_since = None
            return False
        if h.above_since is None:
            h.above_since = t
        if t - h.above_since >= self.tuning.divergence_s:
            h.window.clear()
            h.window_sum = 0.0
            h.above_since = None
            return True
        return False

    @property
    def nis_bound(self) -> float:
        """The upper (99.9 %) bound of the window's mean NIS."""
        return self._bound

    def window_nis(self) -> float | None:
        """The mean NIS of the recent window of readings (None before the first reading)."""
        h = self._health
        return h.window_sum / len(h.window) if h.window else None

    def health(self) -> dict:
        """NIS health: readings, mean NIS (1 when consistent), share inside the 95 % chi-squared(1) bound."""
        h = self._health
        return {"readings": h.n, "mean_nis": h.total / h.n if h.n else float("nan"),
                "inside_95": h.inside / h.n if h.n else float("nan"), "events": dict(self.counts)}

    def with_tuning(self, **changes) -> "Estimator":
        """A new estimator of the same corner with some settings changed."""
        return Estimator(self.lp, self.corner, track_p1=self.track_p1, tuning=replace(self.tuning, **changes))


#: the 95 % point of chi-squared with one degree of freedom
_CHI2_95 = float(chi2.ppf(0.95, 1))
