"""The MCAP log of a live run: every frame's inputs and readings, every estimate, forecast and event.

The channels are those of :mod:`.channels`: canonical topics (so ``tyrefit fit LOG.mcap`` and
``tyrefit inspect LOG.mcap`` read the log like any canonical recording) and the ``/live`` topics.
What has come in is written as one zstd chunk (:class:`~tyrefit.io.mcap.writer.BulkChunkedWriter`,
the writer of the synthetic stints) and the file is flushed to disk at least every
:data:`~tyrefit.io.games.capture.FLUSH_SECONDS`: a killed run loses at most the last second, and the file,
cut anywhere, is salvaged on reading.  The log's clock is the stream's; after a restart (the stream's
clock starting again) it goes on a second after the last message, so every topic's times increase.  A chunk a second costs a fraction of what a record per
message does through ``mcap.writer`` (which took half the time of a frame), and compresses.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import BinaryIO, Mapping

import numpy as np

from .._version import __version__
from ..exceptions import OutputError
from ..io.games.capture import FLUSH_SECONDS
from ..io.mcap.writer import BulkChunkedWriter
from .channels import SCHEMAS, event_message, forecast_messages, frame_messages, topics
from .estimator import Estimate
from .forecast import Forecast
from .frames import Frame

__all__ = ["EstimateLog"]


class EstimateLog:
    """A :class:`~tyrefit.live.session.Sink` writing a new MCAP file (never over an existing one)."""

    def __init__(self, path: str | os.PathLike, corners, metadata: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        try:
            self._fh: BinaryIO = open(self.path, "xb")
        except FileExistsError:
            raise OutputError(f"{self.path} exists; the live log is never written over a file: give a new name") \
                from None
        except OSError as exc:
            raise OutputError(f"{self.path} cannot be written ({exc.strerror or exc})") from None
        self._w = BulkChunkedWriter(self._fh, compression="zstd", library=f"tyrefit {__version__}")
        sids = {name: self._w.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
                for name, schema in SCHEMAS.items()}
        self._cids = {topic: self._w.register_channel(topic, "json", sids[name])
                      for topic, name in topics(corners).items()}
        self._w.add_metadata("live", {"tyrefit": __version__, **{str(k): str(v) for k, v in (metadata or {}).items()}})
        self._pending: tuple[list[int], list[int], list[bytes]] = ([], [], [])
        self._last_ns: dict[int, int] = {}
        self._offset = 0.0        # the log's clock less the stream's: moved on at a restart
        self._t_max = 0.0
        self._flushed = time.monotonic()
        self.messages = 0

    def _write(self, t: float, pairs: list[tuple[str, dict]]) -> None:
        t = t + self._offset
        self._t_max = max(self._t_max, t)
        ns = max(0, int(round(t * 1e9)))
        cids, times, data = self._pending
        dumps, last = json.dumps, self._last_ns
        for topic, msg in pairs:
            cid = self._cids[topic]
            # a topic's messages need their own time stamps: two events of one frame are 1 ns apart
            stamp = ns if ns > last.get(cid, -1) else last[cid] + 1
            last[cid] = stamp
            cids.append(cid)
            times.append(stamp)
            data.append(dumps(msg, separators=(",", ":")).encode())
        self.messages += len(pairs)
        if time.monotonic() - self._flushed >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write what came in as a chunk and push it to disk."""
        cids, times, data = self._pending
        if data:
            self._w.write_messages(np.array(cids), np.array(times), data)
            self._pending = ([], [], [])
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._flushed = time.monotonic()

    # ------------------------------------------------------------ sink
    def frame(self, frame: Frame, estimates: dict[str, Estimate]) -> None:
        if frame.restart:  # the stream's clock starts again: the log's goes on, a second after its last message
            self._offset = self._t_max + 1.0 - frame.t
        self._write(frame.t, frame_messages(frame, estimates))

    def forecasts(self, t: float, forecasts: dict[str, Forecast]) -> None:
        self._write(t, forecast_messages(forecasts))

    def event(self, t: float, corner: str | None, message: str) -> None:
        self._write(t, [event_message(t, corner, message)])

    def close(self, summary: dict) -> None:
        self.flush()
        self._w.add_metadata("live_summary", {"summary": json.dumps(summary, default=str)})
        self._w.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
