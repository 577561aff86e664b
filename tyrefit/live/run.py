"""``tyrefit live``: a source, the session's filters, and the outputs, run until the stream ends or Ctrl-C.

:func:`run_live` is what the CLI calls: it reads the parameter file once (:func:`~tyrefit.live.model.live_params`),
refuses before any work a model that cannot run on the source, an output over an input, a port in use;
then it feeds the source's frames to a :class:`~tyrefit.live.session.LiveSession` with the MCAP log,
the optional Foxglove server and dashboard as sinks, and returns a frozen :class:`LiveRun`.
"""

from __future__ import annotations

import datetime as _dt
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from ..exceptions import LiveError
from ..io.games.capture import CaptureWriter
from ..io.games.f1_capture import F1, PORT as F1_PORT
from ..io.games.forza import FORMAT as FORZA, PORT as FORZA_PORT
from ..vehicle.carfile import load_car
from ..outputs import check_outputs
from .estimator import Tuning
from .f1stream import CHANNELS as F1_CHANNELS, READING_RESOLUTION_C, F1Stream
from .forza import CHANNELS as FORZA_CHANNELS, ForzaStream
from .frames import StreamLog
from .log import EstimateLog
from .model import check_inputs, live_params
from .session import LiveSession
from .sources import Pacer, RecordingReplay, UdpPort, capture_kind, replay_datagrams

__all__ = ["LiveOptions", "LiveRun", "run_live", "SOURCES"]

SOURCES = ("f1", "forza", "replay")


@dataclass(frozen=True)
class LiveOptions:
    """What ``tyrefit live`` was asked for."""

    source: str                       #: f1, forza or replay
    file: str | None = None           #: the recording to replay
    port: int | None = None           #: UDP port (default: the game's)
    host: str = "0.0.0.0"
    speed: float = 1.0                #: replay speed (0: as fast as possible)
    track_p1: bool = False
    tuning: Tuning = field(default_factory=Tuning)
    log: str | None = None            #: the MCAP log (default: a new name beside the input)
    capture: str | None = None        #: also write the raw datagrams here (f1, forza)
    foxglove_port: int | None = None  #: start the Foxglove server on this port
    duration_s: float | None = None   #: stop after this many seconds of wall time
    trust_terms: bool = False
    car: str | None = None            #: the car description (forza: derives the wheel inputs)


@dataclass(frozen=True)
class LiveRun:
    """The result of a live run."""

    log: str
    summary: dict
    warnings: list[str]

    def to_dict(self) -> dict:
        return {"log": self.log, **self.summary, "stream_warnings": list(self.warnings)}


def _default_log(opts: LiveOptions) -> str:
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    beside = opts.file or opts.capture
    if beside:
        p = Path(beside)
        return str(p.with_name(f"{p.stem}.live-{stamp}.mcap"))
    return f"{opts.source}-live-{stamp}.mcap"


def run_live(params, opts: LiveOptions, *, dashboard=None, on_warning: Callable[[str], None] | None = None,
             stop: Callable[[], bool] | None = None) -> LiveRun:
    """Run the live estimator; ``dashboard(session, title, log) -> sink with tick()`` shows it (None: no display)."""
    if opts.source not in SOURCES:
        raise LiveError(f"tyrefit live {opts.source!r}: unknown source; use one of {', '.join(SOURCES)}")
    lp = live_params(params, trust_terms=opts.trust_terms)
    log = StreamLog(on_warning)
    replay = None
    tuning = opts.tuning
    if opts.source == "replay":
        if not opts.file:
            raise LiveError("tyrefit live replay: give the recording to replay (tyrefit live replay FILE.mcap)")
        if not os.path.isfile(opts.file):
            raise LiveError(f"tyrefit live replay: {opts.file} is not a file")
    kind = opts.source if opts.source != "replay" else capture_kind(opts.file)
    if kind == "f1":
        check_inputs(lp, F1_CHANNELS, "the F1 game's stream")
        if tuning.resolution_C == 0:
            tuning = replace(tuning, resolution_C=READING_RESOLUTION_C)
    elif kind == "forza":
        if not opts.car:
            raise LiveError("Forza sends no wheel loads or forces: give the car description that derives them "
                            "(--car car.yaml; docs/car.md)")
        car = load_car(opts.car)
        check_inputs(lp, FORZA_CHANNELS, "the Forza stream with --car")
    else:
        replay = RecordingReplay(opts.file, log)
        check_inputs(lp, replay.channels, opts.file)
    log_path = opts.log or _default_log(opts)
    check_outputs([lp.path, opts.file, opts.car], {"--log": log_path, "--capture": opts.capture})
    session = LiveSession(lp, track_p1=opts.track_p1, tuning=tuning)
    port = None
    if opts.source in ("f1", "forza"):
        default = F1_PORT if opts.source == "f1" else FORZA_PORT
        port = UdpPort(default if opts.port is None else opts.port, opts.host, log=log)
    pacer = Pacer(opts.speed)
    sinks: list = []
    writer = raw = None
    closed = False
    try:
        if opts.foxglove_port is not None:
            from .foxglove import FoxgloveServer

            sinks.append(FoxgloveServer(session.corners, port=opts.foxglove_port))
        writer = EstimateLog(log_path, session.corners, {
            "params": lp.path, "source": opts.source, "file": opts.file or "", "track": "p1" if opts.track_p1 else "",
            "tuning": repr(tuning)})
        sinks.append(writer)
        if opts.capture and port is not None:
            raw = CaptureWriter(opts.capture, {"port": str(port.address[1])}, live=True,
                                fmt=F1 if kind == "f1" else FORZA)
        title = opts.file or f"{opts.source} on UDP {port.address[0]}:{port.address[1]}"
        display = dashboard(session, title, log) if dashboard is not None else None
        if display is not None:
            sinks.append(display)
        session.sinks.extend(sinks)
        deadline = time.monotonic() + opts.duration_s if opts.duration_s else None

        def halt() -> bool:
            return bool((stop and stop()) or (deadline is not None and time.monotonic() >= deadline))

        try:
            if kind in ("f1", "forza"):
                stream = F1Stream(log) if kind == "f1" else ForzaStream(car, log)
                datagrams = port.datagrams(halt) if port is not None else \
                    (d for _, d in replay_datagrams(opts.file, pacer, log, halt, kind))
                for data in datagrams:
                    if data is None:
                        writer.flush()
                        if display is not None:
                            display.tick()
                        continue
                    if raw is not None:
                        raw.add(data, time.time_ns())
                    for frame in stream.feed(data):
                        session.process(frame)
                for frame in stream.flush():
                    session.process(frame)
            else:
                for frame in replay.frames(pacer, halt):
                    session.process(frame)
        except KeyboardInterrupt:
            pass
        extra = {"stream": dict(log.counts)}
        if opts.source == "replay":
            extra["replay"] = pacer.report()
        summary = session.close(extra)
        closed = True
    finally:
        if raw is not None:
            raw.close()
        if not closed:  # an error: the log and the server are closed all the same
            for sink in sinks:
                sink.close({"error": "the run stopped on an error"})
    return LiveRun(str(log_path), summary, log.summary())
