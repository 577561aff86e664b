"""Captures of a game's raw UDP datagrams in MCAP: the writer, the live recorder and the scanner.

A capture stores each datagram unchanged as one MCAP message on the format's topic, with the
format's message encoding and the receive time as log time; metadata ``capture`` names the format.
Nothing is decoded on the way in, so no datagram is lost to a decoding error.  The formats are
:data:`tyrefit.io.f1_capture.F1` (the F1 game) and :data:`tyrefit.io.forza.FORMAT` (Forza "Data Out").

A live capture (``live=True``, what :func:`record` writes) puts each datagram in its own record,
unchunked, and flushes the file to disk at least every :data:`FLUSH_SECONDS`, so a crash or a power
cut loses at most the last second: :class:`PacketScanner` salvages a capture cut anywhere.
Otherwise the messages go in zstd chunks of :data:`CHUNK_BYTES` (small files to keep or ship).
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Mapping

from ..exceptions import OutputError
from .mcap_scan import RecordScanner

#: chunk size of a capture written whole [bytes]
CHUNK_BYTES = 64 * 1024
#: longest time between two flushes to disk [s]
FLUSH_SECONDS = 1.0
#: the largest UDP datagram read
MAX_DATAGRAM = 2048


@dataclass(frozen=True)
class CaptureFormat:
    """What a capture of one game is written as: topic, message encoding, schema name, metadata."""

    topic: str
    encoding: str
    schema: str
    metadata: Mapping[str, str] = field(default_factory=dict)


class CaptureWriter:
    """An open capture: :meth:`add` datagrams, then :meth:`close` (or use it as a context manager)."""

    def __init__(self, path: str | Path, metadata: Mapping[str, str] | None = None, *, live: bool = False,
                 fmt: CaptureFormat) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        try:
            self._fh: BinaryIO = open(self.path, "xb")
        except FileExistsError:
            raise OutputError(f"{self.path} exists; a capture is never written over a file: give a new name") from None
        except OSError as exc:
            raise OutputError(f"{self.path} cannot be written ({exc.strerror or exc})") from None
        self._writer = Writer(self._fh, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD, use_chunking=not live)
        self._live = live
        self._writer.start(profile="", library="tyrefit")
        sid = self._writer.register_schema(fmt.schema, "", b"")
        self._cid = self._writer.register_channel(fmt.topic, fmt.encoding, sid)
        meta = {"format": fmt.encoding, **{str(k): str(v) for k, v in fmt.metadata.items()}}
        meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer.add_metadata("capture", meta)
        self._seq = 0
        self._flushed = time.monotonic()
        self.count = 0

    def add(self, datagram: bytes, log_time_ns: int) -> None:
        self._writer.add_message(self._cid, log_time=int(log_time_ns), data=bytes(datagram),
                                 publish_time=int(log_time_ns), sequence=self._seq)
        self._seq += 1
        self.count += 1
        if self._live and time.monotonic() - self._flushed >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Push what was written to disk (a live capture's every datagram so far)."""
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._flushed = time.monotonic()

    def close(self) -> None:
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()

    def __enter__(self) -> "CaptureWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_capture(path: str | Path, datagrams: Iterable[tuple[int, bytes]], fmt: CaptureFormat,
                  metadata: Mapping[str, str] | None = None) -> Path:
    """Write (log time [ns], datagram) pairs as a capture of ``fmt``; returns the path."""
    with CaptureWriter(path, metadata, fmt=fmt) as w:
        for t, d in datagrams:
            w.add(d, t)
    return Path(path)


def record(path: str | Path, fmt: CaptureFormat, port: int, host: str = "0.0.0.0", *,
           stop: Callable[[], bool] | None = None, on_packet: Callable[[int], None] | None = None,
           timeout: float = 0.5) -> int:
    """Capture UDP datagrams on ``host:port`` into ``path`` until ``stop()`` is true or Ctrl-C.

    Returns the number of datagrams written.  The file is complete after an interrupt and, after a
    crash, holds everything up to the last flush (at most :data:`FLUSH_SECONDS` ago).
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        raise OutputError(f"cannot listen on UDP {host}:{port} ({exc.strerror or exc}); is another recorder "
                          "running? choose another --port and set the game's UDP port to it") from None
    sock.settimeout(timeout)
    writer = CaptureWriter(path, {"port": str(port)}, live=True, fmt=fmt)
    try:
        while not (stop and stop()):
            try:
                data = sock.recv(MAX_DATAGRAM)
            except socket.timeout:
                if writer.count:
                    writer.flush()
                continue
            writer.add(data, time.time_ns())
            if on_packet:
                on_packet(writer.count)
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
        writer.close()
    return writer.count


class PacketScanner(RecordScanner):
    """Collects the payloads and log times [ns] of a capture's datagram channel (whole, truncated or damaged)."""

    encoding = ""  #: the message encoding of the datagram channel (set by a subclass or the constructor)

    def __init__(self, path: Path, encoding: str | None = None) -> None:
        super().__init__(path)
        if encoding is not None:
            self.encoding = encoding
        self.payloads: list[bytes] = []
        self.log_times: list[int] = []

    def _flush(self, groups) -> None:
        for cid, (times, payloads) in groups.items():
            ch = self.channels.get(cid)
            if ch is not None and getattr(ch, "message_encoding", "") == self.encoding:
                self.payloads.extend(bytes(p) for p in payloads)
                self.log_times.extend(int(t) for t in times)


__all__ = ["CaptureFormat", "CaptureWriter", "PacketScanner", "write_capture", "record", "CHUNK_BYTES",
           "FLUSH_SECONDS"]
