"""The Foxglove live server: the live channels on a WebSocket, for Foxglove to plot as they come.

``tyrefit live ... --foxglove`` starts the foxglove-sdk server on ``127.0.0.1:8765`` (``--foxglove-port``)
and publishes every channel of :mod:`.channels` under its JSON schema, with the stream's time as log
time.  Open Foxglove, "Open connection", ``ws://localhost:8765``, and plot e.g.
``/live/FL/estimate.carcass``.  foxglove-sdk is the optional extra ``tyrefit[live]``.
"""

from __future__ import annotations

from ..exceptions import LiveError
from ..extras import require
from .channels import SCHEMAS, event_message, forecast_messages, frame_messages, topics

__all__ = ["FoxgloveServer", "DEFAULT_PORT"]

DEFAULT_PORT = 8765


class FoxgloveServer:
    """A :class:`~tyrefit.live.session.Sink` publishing to a Foxglove WebSocket server."""

    def __init__(self, corners, host: str = "127.0.0.1", port: int = DEFAULT_PORT) -> None:
        fg = require("live", "foxglove")
        self._context = fg.Context()
        try:
            self.server = fg.start_server(name="tyrefit live", host=host, port=int(port), context=self._context)
        except RuntimeError as exc:
            raise LiveError(f"cannot start the Foxglove server on {host}:{port} ({exc}); is the port in use? "
                            "give another --foxglove-port") from None
        self.port = self.server.port
        self._channels = {topic: fg.Channel(topic, schema=SCHEMAS[name], context=self._context)
                          for topic, name in topics(corners).items()}

    def _log(self, t: float, pairs) -> None:
        ns = max(0, int(round(t * 1e9)))
        for topic, msg in pairs:
            self._channels[topic].log(msg, log_time=ns)

    def frame(self, frame, estimates) -> None:
        self._log(frame.t, frame_messages(frame, estimates))

    def forecasts(self, t, forecasts) -> None:
        self._log(t, forecast_messages(forecasts))

    def event(self, t, corner, message) -> None:
        self._log(t, [event_message(t, corner, message)])

    def close(self, summary: dict) -> None:
        self.server.stop()
