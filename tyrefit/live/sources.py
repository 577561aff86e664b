"""Where frames come from: a game's UDP port, or a recording replayed at a chosen speed.

* :class:`UdpPort` listens on ``host:port`` (a port in use is a :class:`~tyrefit.exceptions.LiveError`
  saying so) and yields datagrams, or None when none came for a while (the caller refreshes its
  outputs then); a datagram larger than any game's packet is counted and dropped.
* :func:`replay_datagrams` yields the datagrams of an F1 capture (``tyrefit record f1``) with the
  pacing of their receive times divided by ``speed``; they go through the same decoder as a live
  stream.
* :class:`RecordingReplay` plays any other recording that :func:`tyrefit.io.load` reads, row by row.

``speed`` 0 plays as fast as the estimator runs.  :class:`Pacer` keeps the replay on the wall clock
and records how far it fell behind.
"""

from __future__ import annotations

import math
import os
import socket
import time
import warnings
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from ..exceptions import LiveError, TyrefitWarning
from ..io.games.capture import MAX_DATAGRAM, PacketScanner
from ..io.games.f1 import ENCODING as F1_ENCODING
from ..io.games.forza import ENCODING as FORZA_ENCODING
from ..io.mcap.records import MAGIC
from ..io.schema import CHANNELS, CORNERS, column
from .frames import Frame, StreamLog

__all__ = ["UdpPort", "Pacer", "capture_kind", "replay_datagrams", "RecordingReplay", "CAPTURES"]


class UdpPort:
    """A bound UDP socket; :meth:`datagrams` yields what arrives (None after ``timeout`` seconds of quiet)."""

    def __init__(self, port: int, host: str = "127.0.0.1", *, timeout: float = 0.25,
                 log: StreamLog | None = None) -> None:
        self.log = log or StreamLog()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, int(port)))
        except OSError as exc:
            self.sock.close()
            raise LiveError(f"cannot listen on UDP {host}:{port} ({exc.strerror or exc}): another program (a "
                            "recorder, another tyrefit live) has the port; stop it or give another --port and set "
                            "the game's UDP port to it") from None
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.settimeout(timeout)
        self.address = self.sock.getsockname()

    def datagrams(self, stop: Callable[[], bool] | None = None) -> Iterator[bytes | None]:
        try:
            while not (stop and stop()):
                try:
                    data = self.sock.recv(65536)
                except socket.timeout:
                    yield None
                    continue
                if len(data) > MAX_DATAGRAM:
                    self.log.warn("oversized datagram", f"datagram(s) larger than {MAX_DATAGRAM} bytes (no game's "
                                                        "packet is) dropped")
                    continue
                yield data
        finally:
            self.sock.close()


class Pacer:
    """Waits until stream time ``t`` is due on the wall clock at ``speed`` times real time (0: never waits)."""

    def __init__(self, speed: float) -> None:
        if not (math.isfinite(speed) and speed >= 0):
            raise LiveError(f"--speed {speed!r}: give a factor >= 0 (20: twenty times real time; 0: as fast as "
                            "possible)")
        self.speed = float(speed)
        self.t0: float | None = None
        self.t_last: float | None = None
        self.wall0 = 0.0
        self.behind = 0.0   #: the most the replay fell behind the wall clock [s of wall time]

    def wait(self, t: float) -> None:
        self.t_last = t
        if self.t0 is None:
            self.t0, self.wall0 = t, time.perf_counter()
            return
        if self.speed == 0:
            return
        due = self.wall0 + (t - self.t0) / self.speed
        lag = time.perf_counter() - due
        if lag < 0:
            time.sleep(-lag)
        else:
            self.behind = max(self.behind, lag)

    def report(self) -> dict:
        """The replay's span on its own clock, the wall time it took, and how far it fell behind."""
        span = (self.t_last - self.t0) if self.t0 is not None else 0.0
        wall = time.perf_counter() - self.wall0 if self.t0 is not None else 0.0
        return {"stream_s": span, "wall_s": wall, "speed": self.speed,
                "achieved_speed": span / wall if wall > 0 else float("nan"), "behind_s": self.behind}


#: capture kind -> the message encoding of its datagram channel
CAPTURES = {"f1": F1_ENCODING, "forza": FORZA_ENCODING}


def capture_kind(path: str | os.PathLike) -> str | None:
    """``f1`` or ``forza`` for a capture of raw datagrams (``tyrefit record``), None for any other file."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    if head.startswith(MAGIC):
        for kind, encoding in CAPTURES.items():
            if encoding.encode() in head:
                return kind
    return None


def replay_datagrams(path: str | os.PathLike, pacer: Pacer, log: StreamLog,
                     stop: Callable[[], bool] | None = None, kind: str = "f1") -> Iterator[tuple[float, bytes]]:
    """The datagrams of a capture, paced by their receive times."""
    scan = PacketScanner(Path(path), CAPTURES[kind])
    scan.run()
    if scan.truncated:
        log.warn("capture truncated", f"the capture ends early ({scan.truncated}); what was read is replayed")
    for ns, data in zip(scan.log_times, scan.payloads):
        if stop and stop():
            return
        pacer.wait(ns * 1e-9)
        yield ns * 1e-9, data


class RecordingReplay:
    """Any recording :func:`tyrefit.io.load` reads, loaded once, played as frames by :meth:`frames`."""

    def __init__(self, path: str | os.PathLike, log: StreamLog) -> None:
        from ..io import load

        self.path = str(path)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TyrefitWarning)
            self.tel = load(path)
        for w in caught:
            log.warn(f"load: {str(w.message)[:40]}", f"{path}: {w.message}")
        self.log = log

    @property
    def channels(self) -> list[str]:
        """The canonical channel bases the recording carries (for :func:`tyrefit.live.model.check_inputs`)."""
        cols = set(self.tel.data.columns)
        return sorted(n for n, spec in CHANNELS.items()
                      if (any(column(n, c) in cols for c in CORNERS) if spec.per_corner else n in cols))

    def frames(self, pacer: Pacer, stop: Callable[[], bool] | None = None) -> Iterator[Frame]:
        tel = self.tel
        t = tel.time
        data = {c: tel.data[c].to_numpy(dtype=float) for c in tel.data.columns if not c.startswith("tread_temp")}
        reads = {c: (tel.channel("tread_temp", c), tel.mask("tread_temp", c)) for c in tel.corners}
        lap, dist = data.get("lap"), data.get("distance")
        starts = {a for a, _ in (tel.meta.segments or [])[1:]}
        for i in range(t.size):
            if stop and stop():
                return
            pacer.wait(float(t[i]))
            if i in starts:
                self.log.warn("gap", "gaps cut out of the recording by the loader: the filters bridge or carry "
                                     "across them")
            yield Frame(float(t[i]), {c: float(v[i]) for c, v in data.items() if np.isfinite(v[i])},
                        {c: float(v[i]) for c, (v, m) in reads.items() if m[i]},
                        int(lap[i]) if lap is not None and np.isfinite(lap[i]) else None,
                        float(dist[i]) if dist is not None and np.isfinite(dist[i]) else None)
