"""Captures of a game's raw UDP datagrams in MCAP: the writer, the live recorder and the scanner.

A capture stores each datagram unchanged as one MCAP message on the format's topic, with the
format's message encoding and the receive time as log time; metadata ``capture`` names the format.
Nothing is decoded on the way in, so no datagram is lost to a decoding error.  The formats are
:data:`tyrefit.io.games.f1_capture.F1` (the F1 game) and :data:`tyrefit.io.games.forza.FORMAT` (Forza "Data Out").

A live capture (``live=True``, what :func:`record` writes) puts each datagram in its own record,
unchunked, and flushes the file to disk at least every :data:`FLUSH_SECONDS`, so a crash or a power
cut loses at most the last second: :class:`PacketScanner` salvages a capture cut anywhere.
Otherwise the messages go in zstd chunks of :data:`CHUNK_BYTES` (small files to keep or ship).
"""

from __future__ import annotations

import errno
import ipaddress
import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Mapping

from ...exceptions import OutputError, TyrefitError
from ..mcap.scan import RecordScanner

#: chunk size of a capture written whole [bytes]
CHUNK_BYTES = 64 * 1024
#: longest time between two flushes to disk [s]
FLUSH_SECONDS = 1.0
#: the largest UDP datagram read
MAX_DATAGRAM = 2048


class RecorderError(TyrefitError):
    """A recorder setting that cannot work: a port outside 1-65535, an address that is none."""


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


@dataclass(frozen=True)
class RecordResult:
    """What a live recording kept and dropped: datagrams written, and those from other senders (by address)."""

    written: int
    dropped: int = 0
    dropped_from: tuple[str, ...] = ()


def check_port(port, option: str = "--port") -> int:
    """``port`` if it is a UDP port a game can send to (1-65535; 0 would bind a random port the game cannot know)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise RecorderError(f"{option} {port!r}: give the UDP port the game sends to, from 1 to 65535 (0 would listen "
                         "on a random port the game does not know)")
    return port


def ipv4_address(host: str, option: str) -> str:
    """The IPv4 address ``host`` names (an address or a host name); RecorderError when it names none."""
    try:
        return str(ipaddress.IPv4Address(host))
    except ValueError:
        pass
    infos = []
    # a name of digits and dots is a mistyped address ("1.2.3" would resolve to 1.2.0.3), not a host name
    if host.strip() and not set(host) <= set("0123456789."):
        try:
            infos = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError):
            pass
    if not infos:
        raise RecorderError(f"{option} {host!r} is not a valid IPv4 address (four numbers from 0 to 255, e.g. "
                         "192.168.1.20) nor a known host name")
    return infos[0][4][0]


def interfaces(host: str) -> str:
    """The interfaces a socket bound to ``host`` receives on, e.g. ``every interface (lo 127.0.0.1, eth0 10.0.0.5)``."""
    import psutil

    found = [(name, a.address) for name, addrs in psutil.net_if_addrs().items() for a in addrs
             if a.family == socket.AF_INET]
    if host == "0.0.0.0":
        listed = ", ".join(f"{n} {a}" for n, a in found)
        return f"every interface ({listed})" if listed else "every interface"
    names = [n for n, a in found if a == host]
    return f"{host} ({', '.join(names)})" if names else host


def record(path: str | Path, fmt: CaptureFormat, port: int, host: str = "0.0.0.0", *, allow_from: str | None = None,
           stop: Callable[[], bool] | None = None, on_packet: Callable[[int], None] | None = None,
           on_listening: Callable[[str], None] | None = None, timeout: float = 0.5) -> RecordResult:
    """Capture UDP datagrams on ``host:port`` into ``path`` until ``stop()`` is true or Ctrl-C.

    ``allow_from``: the address (or host name) of the game's machine; datagrams from any other
    sender are dropped and counted.  ``on_listening`` is called once the socket is bound, with the
    interfaces it receives on (:func:`interfaces`).  The file is complete after an interrupt and, after a crash,
    holds everything up to the last flush (at most :data:`FLUSH_SECONDS` ago).
    """
    check_port(port)
    host = ipv4_address(host, "--host")
    source = None if allow_from is None else ipv4_address(allow_from, "--from")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRNOTAVAIL:
            raise OutputError(f"cannot listen on UDP {host}:{port}: {host} is not an address of this machine; give "
                              "one of its interfaces' addresses, or 0.0.0.0 for every interface") from None
        raise OutputError(f"cannot listen on UDP {host}:{port} ({exc.strerror or exc}); is another recorder "
                          "running? choose another --port and set the game's UDP port to it") from None
    sock.settimeout(timeout)
    if on_listening:
        on_listening(interfaces(host))
    writer = CaptureWriter(path, {"port": str(port), **({"from": source} if source else {})}, live=True, fmt=fmt)
    dropped: dict[str, int] = {}
    try:
        while not (stop and stop()):
            try:
                data, (sender, _) = sock.recvfrom(MAX_DATAGRAM)
            except socket.timeout:
                if writer.count:
                    writer.flush()
                continue
            if source is not None and sender != source:
                dropped[sender] = dropped.get(sender, 0) + 1
                continue
            writer.add(data, time.time_ns())
            if on_packet:
                on_packet(writer.count)
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
        writer.close()
    return RecordResult(writer.count, sum(dropped.values()), tuple(sorted(dropped)))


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


__all__ = ["CaptureFormat", "CaptureWriter", "PacketScanner", "RecordResult", "RecorderError", "write_capture", "record", "check_port",
           "ipv4_address", "interfaces", "CHUNK_BYTES",
           "FLUSH_SECONDS"]
