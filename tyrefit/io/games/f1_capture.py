"""Writing F1 UDP captures: raw datagrams as MCAP messages, from a list or live from a socket.

A capture is what :mod:`tyrefit.io.games.f1` reads; the writer, the live recorder and their crash
guarantees are the generic ones of :mod:`tyrefit.io.games.capture` (a crash loses at most the last
:data:`~tyrefit.io.games.capture.FLUSH_SECONDS`), with the F1 format :data:`F1`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterable, Mapping

from . import capture
from .capture import CHUNK_BYTES, FLUSH_SECONDS
from .f1 import F1, PORT


class CaptureWriter(capture.CaptureWriter):
    """An open F1 capture: :meth:`add` datagrams, then :meth:`close` (or use it as a context manager)."""

    def __init__(self, path: str | Path, metadata: Mapping[str, str] | None = None, *, live: bool = False) -> None:
        super().__init__(path, metadata, live=live, fmt=F1)


def write_capture(path: str | Path, datagrams: Iterable[tuple[int, bytes]],
                  metadata: Mapping[str, str] | None = None) -> Path:
    """Write (log time [ns], datagram) pairs as an F1 capture; returns the path."""
    return capture.write_capture(path, datagrams, F1, metadata)


def record(path: str | Path, port: int = PORT, host: str = "0.0.0.0", *, allow_from: str | None = None,
           stop: Callable[[], bool] | None = None, on_packet: Callable[[int], None] | None = None,
           timeout: float = 0.5) -> capture.RecordResult:
    """Capture the F1 game's UDP packets into ``path`` until ``stop()`` or Ctrl-C (:func:`.capture.record`)."""
    return capture.record(path, F1, port, host, allow_from=allow_from, stop=stop, on_packet=on_packet,
                          timeout=timeout)


__all__ = ["F1", "PORT", "CaptureWriter", "write_capture", "record", "CHUNK_BYTES", "FLUSH_SECONDS"]
