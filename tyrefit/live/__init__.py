"""Live estimation: the tyre's hidden state while the car runs, from the game's stream or a replay.

``tyrefit.live.Estimator(params, corner)`` is the filter of one corner (:mod:`.estimator`), usable
from your own loop with ``update(t, inputs, reading=None)``; :class:`LiveSession` runs the four
corners with their forecast (:mod:`.forecast`) and outputs; :func:`run_live` is ``tyrefit live``.
See docs/live.md.
"""

from __future__ import annotations

from .estimator import Estimate, Estimator, Tuning
from .forecast import Forecast, LapMemory, forecast
from .frames import Frame, StreamLog
from .model import LiveParams, live_params
from .run import LiveOptions, LiveRun, run_live
from .session import LiveSession

__all__ = ["Estimator", "Estimate", "Tuning", "Forecast", "LapMemory", "forecast", "Frame", "StreamLog",
           "LiveParams", "live_params", "LiveOptions", "LiveRun", "run_live", "LiveSession"]
