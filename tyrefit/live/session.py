"""One live run: the four corners' filters fed frame by frame, their forecasts, and the outputs.

:class:`LiveSession` turns each :class:`~tyrefit.live.frames.Frame` into every corner's input
vector, updates the corner's :class:`~tyrefit.live.estimator.Estimator`, remembers the lap's
inputs for the forecast (:mod:`.forecast`, every :attr:`forecast_every_s` of stream time) and hands
everything to its sinks (the MCAP log, the Foxglove server, the dashboard).  A frame marked
``restart`` starts every filter again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from ..io.schema import CHANNELS, column
from ..model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from .estimator import Estimate, Estimator, Tuning
from .forecast import HORIZON_S, Forecast, LapMemory, forecast
from .frames import Frame
from .model import LiveParams, live_params

__all__ = ["Sink", "LiveSession", "CornerView"]


class Sink(Protocol):
    """Where a session's results go; every method is called from the session's thread."""

    def frame(self, frame: Frame, estimates: dict[str, Estimate]) -> None: ...

    def forecasts(self, t: float, forecasts: dict[str, Forecast]) -> None: ...

    def event(self, t: float, corner: str | None, message: str) -> None: ...

    def close(self, summary: dict) -> None: ...


@dataclass
class CornerView:
    """The latest of one corner, for the dashboard."""

    estimate: Estimate | None = None
    reading: float | None = None
    forecast: Forecast | None = None


@dataclass
class _Timing:
    n: int = 0
    seconds: float = 0.0
    worst: float = 0.0


class LiveSession:
    """The filters of the corners of a parameter file, fed with :meth:`process`."""

    def __init__(self, params, *, track_p1: bool = False, tuning: Tuning | None = None,
                 sinks: Sequence[Sink] = (), forecast_every_s: float = 1.0, horizon_s: float = HORIZON_S,
                 corners: Sequence[str] | None = None, trust_terms: bool = False) -> None:
        self.lp: LiveParams = live_params(params, trust_terms=trust_terms)
        self.corners = tuple(corners or self.lp.corners)
        self.estimators = {c: Estimator(self.lp, c, track_p1=track_p1, tuning=tuning) for c in self.corners}
        self.model = self.lp.model
        self.sinks = list(sinks)
        self.forecast_every_s = float(forecast_every_s)
        self.horizon_s = float(horizon_s)
        self.memory = LapMemory(self.corners)
        self.view = {c: CornerView() for c in self.corners}
        self.frames = 0
        self.restarts = 0
        self.t: float | None = None
        self.lap: int | None = None
        self._next_forecast: float | None = None
        self._timing = _Timing()
        self._keys = {c: [self._key(n, c) for n in self.model.input_names] for c in self.corners}

    @staticmethod
    def _key(name: str, corner: str) -> str:
        if name == "time":
            return "time"
        return column(name, corner) if name in CHANNELS and CHANNELS[name].per_corner else name

    def _inputs(self, frame: Frame, corner: str) -> np.ndarray | None:
        ch = frame.channels
        out = np.empty(len(self._keys[corner]))
        for j, key in enumerate(self._keys[corner]):
            if key == "time":
                out[j] = frame.t
            elif key in ch:
                out[j] = ch[key]
            elif key == "ambient_temp":
                out[j] = DEFAULT_AMBIENT_C
            elif key == "track_temp":
                out[j] = DEFAULT_TRACK_C
            else:
                return None
        return out

    # ------------------------------------------------------------ frames
    def process(self, frame: Frame) -> dict[str, Estimate]:
        """Update every corner with one frame; returns the corners' new estimates."""
        if frame.restart:
            self.restart(frame.t)
        t0 = time.perf_counter()
        inputs, out = {}, {}
        for c, est in self.estimators.items():
            u = self._inputs(frame, c)
            if u is None:
                return {}
            inputs[c] = u
            reading = frame.readings.get(c)
            e = est.update(frame.t, u, reading)
            if e is not None:
                out[c] = e
                v = self.view[c]
                v.estimate = e
                if reading is not None:
                    v.reading = reading
        self._time(time.perf_counter() - t0)
        self.frames += 1
        self.t, self.lap = frame.t, frame.lap
        self.memory.add(frame.t, frame.lap, frame.distance, inputs)
        for sink in self.sinks:
            sink.frame(frame, out)
        for c, e in out.items():
            for msg in e.events:
                if msg != "started":
                    self._event(frame.t, c, msg)
        if self._next_forecast is None or frame.t >= self._next_forecast:
            self._next_forecast = frame.t + self.forecast_every_s
            fcs = {c: f for c, est in self.estimators.items()
                   if (f := forecast(est, self.memory, frame.distance, self.horizon_s)) is not None}
            for c, f in fcs.items():
                self.view[c].forecast = f
            if fcs:
                for sink in self.sinks:
                    sink.forecasts(frame.t, fcs)
        return out

    def restart(self, t: float) -> None:
        """Start every filter and the lap memory again (a new session)."""
        for est in self.estimators.values():
            est.reset()
        self.memory.reset()
        self.view = {c: CornerView() for c in self.corners}
        self._next_forecast = None
        self.restarts += 1
        self._event(t, None, "session restarted: the filters start again")

    def _event(self, t: float, corner: str | None, message: str) -> None:
        for sink in self.sinks:
            sink.event(t, corner, message)

    def _time(self, seconds: float) -> None:
        tm = self._timing
        tm.n += 1
        tm.seconds += seconds
        tm.worst = max(tm.worst, seconds)

    # ------------------------------------------------------------ results
    def summary(self) -> dict:
        """Frames, restarts, the update time and each corner's NIS health."""
        tm = self._timing
        return {"frames": self.frames, "restarts": self.restarts,
                "update_ms_mean": 1e3 * tm.seconds / tm.n if tm.n else float("nan"),
                "update_ms_worst": 1e3 * tm.worst,
                "corners": {c: est.health() for c, est in self.estimators.items()}}

    def close(self, extra: dict | None = None) -> dict:
        summary = {**self.summary(), **(extra or {})}
        for sink in self.sinks:
            sink.close(summary)
        return summary
