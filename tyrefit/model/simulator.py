"""One simulator: the compiled kernels, a recording's inputs, and one policy for its gaps.

Everything that integrates the model along a recording goes through
:class:`Simulator`: the fit (residuals and their exact Jacobian), the
diagnosis's score tests, discovery's replays, :func:`tyrefit.simulate` and the
report.  So after a gap every one of them sees the same trajectory.

Gaps
----
The loader interpolates a hole in the inputs of up to 0.2 s and cuts a longer
one out of the grid (``Telemetry.meta.segments``).  What the model does across
a cut is decided here, by :class:`GapPolicy`, once per recording and corner.
A cut's real duration ``d`` is judged against the tread's time constant
``tau`` (the faster mode of the tread/carcass pair, linearised at the
recording's median operating point; about 3 s on the bundled car):

Time and carcass: ``d <= integrate_up_to_tau * tau`` (default 10, about 30 s)
    The model integrates through the gap's real duration, with every input
    linear between the last sample before the gap and the first after it, in
    steps no longer than the recording's median step.  The carcass (minutes)
    and any slow state see the time that passed.  A longer gap hides inputs
    that a straight line cannot stand for (a pit stop, a red flag): the
    states are carried across unchanged.
Tread: ``tread_after_gap="reanchor"`` (default)
    The tread and the sensor states restart from the first tread readings
    after the gap (a line through the readings of its first 0.2 s, through
    the sensor model), on top of the integrated carcass.  A gap hides the
    inputs, and the tread answers them within a fraction of a second: a
    0.6 s gap over the onset of braking moves it by 13 degC, which no bridge
    can know.  ``"bridge"`` keeps the integrated tread instead, for data whose
    inputs vary slowly against the gaps.  When the stretch after the gap holds
    no tread reading, the integrated (or carried) tread is kept.

``benchmarks/bench_gaps.py`` measures the policies on recordings with gaps of
0.2-0.9 s; docs/telemetry.md gives the figures.  The decision depends only on the
recording and the parameters the trace is prepared with (the fit uses its
starting values), never on the iterate, so the residual is a smooth function
of the parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..exceptions import FitSetupError, TelemetryError
from .inputs import model_inputs
from .model import BuiltModel, ThermalModel
from .parameters import Parameters
from .stepper import Step, step_kernel

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry

TREAD_AFTER_GAP = ("reanchor", "bridge")
#: readings within this time [s] of a (re)start are fitted with a line to denoise the first one
FIRST_READING_WINDOW_S = 0.2


@dataclass(frozen=True)
class GapPolicy:
    """What the model does across a gap cut out of the recording; see the module's documentation."""

    #: gaps up to this many tread time constants are integrated through their real duration, inputs bridged
    integrate_up_to_tau: float = 10.0
    #: the tread after a gap: "reanchor" to the first readings after it, or "bridge" (keep the integrated one)
    tread_after_gap: str = "reanchor"

    def __post_init__(self) -> None:
        v = self.integrate_up_to_tau
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise FitSetupError(f"gap policy: integrate_up_to_tau {v!r}: give a number >= 0 (how many tread "
                                "time constants a gap may last and still be integrated through; default 10)")
        if self.tread_after_gap not in TREAD_AFTER_GAP:
            raise FitSetupError(f"gap policy: tread_after_gap {self.tread_after_gap!r} is unknown; "
                                f"use one of {', '.join(TREAD_AFTER_GAP)}")

    def to_dict(self) -> dict:
        return {"integrate_up_to_tau": self.integrate_up_to_tau, "tread_after_gap": self.tread_after_gap}


@dataclass(frozen=True)
class Gap:
    """One cut in a recording and what the simulator does across it."""

    row: int           #: first row after the gap (in the recording's rows)
    t_start: float     #: time of the last row before the gap [s]
    t_end: float       #: time of the first row after it [s]
    #: True: integrated through its real duration with the inputs bridged; False: states carried
    integrated: bool
    #: True: the tread (and sensor states) restart from the first readings after the gap
    reanchored: bool

    @property
    def action(self) -> str:
        return ("integrated" if self.integrated else "carried") + (", tread re-anchored" if self.reanchored else "")

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass(frozen=True)
class Piece:
    """A stretch integrated without a restart: ``[start, stop)`` of the trace's simulation grid.

    ``stop`` is one past the next piece's start when that piece re-anchors after an integrated
    gap: the state is integrated up to the first row after the gap, then the tread re-anchored.
    """

    start: int
    stop: int
    #: the denoised first tread reading the piece restarts the tread from, or None (state carried)
    restart_reading: float | None


@dataclass(frozen=True)
class Trace:
    """One corner of one recording, prepared for simulation: inputs, readings and gap plan."""

    corner: str
    time: np.ndarray            #: (N,) the recording's row times [s]
    inputs: np.ndarray          #: (N, nu) the model's inputs at those rows
    sim_time: np.ndarray        #: (M,) the simulation grid: the rows plus the steps inside bridged gaps
    sim_inputs: np.ndarray      #: (M, nu)
    rows: np.ndarray            #: (N,) position of each recording row on the simulation grid
    pieces: list[Piece]
    gaps: list[Gap]
    tread_tau_s: float          #: the tread time constant the gaps were judged against [s]
    reading_rows: np.ndarray    #: rows holding a tread reading
    readings: np.ndarray        #: those readings [degC]
    tread0_reading: float       #: the denoised first reading [degC]

    def gap_summary(self) -> dict:
        """Counts and total duration per action, for reports."""
        out: dict[str, dict] = {}
        for g in self.gaps:
            d = out.setdefault(g.action, {"count": 0, "seconds": 0.0, "longest_s": 0.0})
            d["count"] += 1
            d["seconds"] += g.duration
            d["longest_s"] = max(d["longest_s"], g.duration)
        return {"tread_time_constant_s": self.tread_tau_s, "gaps": out}


@dataclass(frozen=True)
class Run:
    """States and sensor output at the recording's rows, with forward sensitivities if asked for."""

    states: np.ndarray               #: (N, nx)
    output: np.ndarray               #: (N,)
    state_sens: np.ndarray | None    #: (N, nx, ntheta), d state / d (p, x0)
    output_sens: np.ndarray | None   #: (N, ntheta)


def denoised_reading(t: np.ndarray, values: np.ndarray, at: float) -> float:
    """The reading at time ``at``: a line through the readings of the first 0.2 s (the first alone if fewer than 3)."""
    early = t <= t[0] + FIRST_READING_WINDOW_S
    if early.sum() >= 3:
        coef = np.polyfit(t[early] - at, values[early], 1)
        return float(np.polyval(coef, 0.0))
    return float(values[0])


class Simulator:
    """The model's compiled kernels and the gap policy; prepares traces and runs them.

    >>> sim = Simulator(ThermalModel().build())
    >>> trace = sim.trace(tel, "FL")
    >>> run = sim.run(trace, sim.model.param_vector(params), sim.model.initial_state(80, 80))
    """

    def __init__(self, model: BuiltModel | ThermalModel | None = None, gaps: GapPolicy | None = None) -> None:
        if model is None:
            model = ThermalModel()
        self.model: BuiltModel = model.build() if isinstance(model, ThermalModel) else model
        self.gaps = gaps or GapPolicy()

    def tread_time_constant(self, corner: str, inputs: np.ndarray, params: np.ndarray, temp: float) -> float:
        """The tread's time constant [s]: the faster mode of the tread/carcass pair at one operating point."""
        x = self.model.initial_state(temp, temp)
        J = np.asarray(self.model.state_jacobian(x, inputs, params, self.model.constants(corner)))[:2, :2]
        rates = -np.linalg.eigvals(J).real
        rates = rates[rates > 0]
        return float(1.0 / rates.max()) if rates.size else math.inf

    # ------------------------------------------------------------ prepare
    def trace(self, tel: "Telemetry", corner: str,
              params: Parameters | Mapping[str, float] | Sequence[float] | None = None) -> Trace:
        """Prepare one corner of a recording; ``params`` (default: the model's) judge the gaps."""
        m = self.model
        U = model_inputs(m, tel, corner)
        t = tel.time
        if t.size == 0:
            raise TelemetryError(f"{tel.meta.source or 'the telemetry'} has no rows")
        mask = tel.mask("tread_temp", corner)
        rrows = np.flatnonzero(mask)
        if rrows.size == 0:
            raise TelemetryError(f"corner {corner} has no tread reading in {tel.meta.source or 'the data'}")
        readings = tel.channel("tread_temp", corner)[rrows]
        p = m.param_vector(params if params is not None else m.default_parameters(corner))
        tau = self.tread_time_constant(corner, np.median(U, axis=0), p, float(np.median(readings)))
        segs = tel.meta.segments or [(0, len(t))]
        step = float(np.median(np.diff(t))) if t.size > 1 else 0.0

        times, inputs, rows = [t[segs[0][0]:segs[0][1]]], [U[segs[0][0]:segs[0][1]]], []
        gaps: list[Gap] = []
        starts: list[tuple[int, float | None, bool]] = [(0, None, False)]  # (position, reading, overlaps)
        pos = segs[0][1] - segs[0][0]
        rows.append(np.arange(pos))
        limit = self.gaps.integrate_up_to_tau * tau
        for a, b in segs[1:]:
            d = float(t[a] - t[a - 1])
            inside = (rrows >= a) & (rrows < b)
            integrated = d <= limit
            reanchored = self.gaps.tread_after_gap == "reanchor" and bool(inside.any())
            if integrated:
                n_in = max(0, int(math.ceil(d / step - 1e-6)) - 1) if step > 0 else 0
                if n_in:
                    w = np.arange(1, n_in + 1) / (n_in + 1)
                    times.append(t[a - 1] + w * d)
                    inputs.append(U[a - 1] + w[:, None] * (U[a] - U[a - 1]))
                    pos += n_in
            if reanchored or not integrated:
                reading = denoised_reading(t[rrows[inside]], readings[inside], t[a]) if reanchored else None
                starts.append((pos, reading, integrated))
            gaps.append(Gap(a, float(t[a - 1]), float(t[a]), integrated, reanchored))
            times.append(t[a:b])
            inputs.append(U[a:b])
            rows.append(pos + np.arange(b - a))
            pos += b - a
        stops = [s + 1 if overlap else s for s, _, overlap in starts[1:]] + [pos]
        pieces = [Piece(s, e, r) for (s, r, _), e in zip(starts, stops)]
        return Trace(corner, t, U, np.concatenate(times), np.ascontiguousarray(np.vstack(inputs)),
                     np.concatenate(rows), pieces, gaps, tau, rrows, readings,
                     denoised_reading(t[rrows], readings, t[0]))

    # ---------------------------------------------------------------- run
    def run(self, trace: Trace, p: np.ndarray, x0: np.ndarray, S0: np.ndarray | None = None) -> Run:
        """Integrate a trace from full state ``x0``; with ``S0 = dx0/dtheta`` (nx, ntheta), sensitivities too.

        ``theta`` is (parameters, initial states) in the model's order; a restart's
        tread follows the parameters and the carried carcass through the sensor model.
        """
        m = self.model
        kern = m.kernels
        p = np.ascontiguousarray(p, dtype=float)
        c = np.ascontiguousarray(m.constants(trace.corner))
        M = trace.sim_time.size
        X = np.empty((M, m.nx))
        Y = np.empty(M)
        sens = S0 is not None
        SX = np.empty((M, m.nx, m.ntheta)) if sens else None
        DY = np.empty((M, m.ntheta)) if sens else None
        x = np.asarray(x0, dtype=float).copy()
        S = np.asarray(S0, dtype=float).copy() if sens else None
        for piece in trace.pieces:
            a, b = piece.start, piece.stop
            U = trace.sim_inputs[a:b]
            if piece.restart_reading is not None:
                T0, dp, dc = m.tread0_from_reading(piece.restart_reading, x[1], U[0], p, c)
                x = m.initial_state(float(T0), x[1])
                if sens:
                    row = np.zeros(m.ntheta)
                    row[:m.np] = np.asarray(dp).ravel()
                    row += float(dc) * S[1]
                    S = S.copy()
                    S[0] = row
                    S[2:] = row
            dt = np.ascontiguousarray(np.diff(trace.sim_time[a:b]))
            if sens:
                Xs, Ss, Ys, DYs = kern.simulate_sens(U, dt, p, c, x, S)
                SX[a:b] = Ss
                DY[a:b] = DYs
                S = Ss[-1]
            else:
                Xs, Ys = kern.simulate(U, dt, p, c, x)
            X[a:b] = Xs
            Y[a:b] = Ys
            x = Xs[-1]
        if M == trace.time.size:  # no step inside a gap: the grid is the recording's rows
            return Run(X, Y, SX, DY)
        r = trace.rows
        return Run(X[r], Y[r], SX[r] if sens else None, DY[r] if sens else None)

    def run_arrays(self, corner: str, time: np.ndarray, inputs: np.ndarray, p: np.ndarray, x0: np.ndarray,
                   S0: np.ndarray | None = None) -> Run:
        """Integrate inputs given as arrays on their own grid: ``inputs`` (N, nu) in the model's
        ``input_names`` order, ``x0`` the full state, ``S0`` as :meth:`run`; no gaps and no readings (the
        generator's case, and the live forecast's)."""
        t = np.asarray(time, dtype=float)
        U = np.ascontiguousarray(inputs, dtype=float)
        n = t.size
        trace = Trace(corner, t, U, t, U, np.arange(n), [Piece(0, n, None)], [], math.nan,
                      np.zeros(0, dtype=int), np.zeros(0), math.nan)
        return self.run(trace, p, x0, S0)

    def start_state(self, trace: Trace, p: np.ndarray, carcass0: float, tread0: float | None = None) -> np.ndarray:
        """The full initial state: ``tread0`` given, or from the first reading through the sensor model."""
        m = self.model
        if tread0 is None:
            tread0 = float(m.tread0_from_reading(trace.tread0_reading, carcass0, trace.inputs[0], p,
                                                 m.constants(trace.corner))[0])
        return m.initial_state(float(tread0), float(carcass0))

    # ------------------------------------------------------------ one step
    def step(self, corner: str, x: np.ndarray, u0: np.ndarray, u1: np.ndarray, p: np.ndarray,
             dt: float) -> Step:
        """One step of ``dt`` seconds from state ``x``, inputs linear from ``u0`` to ``u1``, as :meth:`run` takes
        it, with the Jacobians of the discrete step and of the output at the new state (:mod:`.stepper`)."""
        c = np.ascontiguousarray(self.model.constants(corner))
        args = [np.ascontiguousarray(a, dtype=float) for a in (x, u0, u1, p)]
        x1, A, B, y, H, Hp = step_kernel(self.model)(*args[:3], args[3], c, float(dt))
        return Step(x1.copy(), A.copy(), B.copy(), y, H.copy(), Hp.copy())


__all__ = ["GapPolicy", "Gap", "Piece", "Trace", "Run", "Simulator", "denoised_reading", "TREAD_AFTER_GAP"]
