"""The live channels: topics, their JSON schemas, and the messages of one frame, forecast or event.

The MCAP log (:mod:`.log`) and the Foxglove server (:mod:`.foxglove`) publish the same channels
under the same typed schemas (JSON Schema, every field a number):

==========================  =======================================================================
topic                       fields
==========================  =======================================================================
``/vehicle``                speed, lap, distance, ambient_temp, track_temp (the canonical layout)
``/tyre/C``                 wheel_vx, fx, fy, fz, slip_angle, slip_ratio (canonical)
``/tyre/C/temperature``     tread: the reading (canonical)
``/live/C/estimate``        tread, carcass and their sigmas, output (the predicted reading),
                            reading, innovation, innovation_sigma, nis, p1_scale, p1_scale_sigma
``/live/C/forecast``        t0, horizon_s[], tread[], sigma[], low, high (2 sigma)
``/live/events``            t, corner, message
==========================  =======================================================================

The canonical topics make the log a recording ``tyrefit fit`` and ``inspect`` read as they read
any canonical MCAP file; the ``/live`` topics hold what was estimated.
"""

from __future__ import annotations

import math

from ..io.schema import CORNERS
from .estimator import P1_SCALE, Estimate
from .forecast import Forecast
from .frames import Frame

__all__ = ["SCHEMAS", "topics", "frame_messages", "forecast_messages", "event_message"]

_VEHICLE = ("speed", "lap", "distance", "ambient_temp", "track_temp")
_TYRE = ("wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio")
_ESTIMATE = ("tread", "tread_sigma", "carcass", "carcass_sigma", "output", "reading", "innovation",
             "innovation_sigma", "nis", "p1_scale", "p1_scale_sigma")


def _schema(title: str, fields: tuple[str, ...], arrays: tuple[str, ...] = (), strings: tuple[str, ...] = ()) -> dict:
    props = {f: {"type": "number"} for f in fields}
    props.update({f: {"type": "array", "items": {"type": "number"}} for f in arrays})
    props.update({f: {"type": "string"} for f in strings})
    return {"type": "object", "title": f"tyrefit.live.{title}", "properties": props}


#: schema name -> JSON schema
SCHEMAS = {
    "Vehicle": _schema("Vehicle", _VEHICLE),
    "Tyre": _schema("Tyre", _TYRE),
    "TyreTemperature": _schema("TyreTemperature", ("tread",)),
    "Estimate": _schema("Estimate", _ESTIMATE),
    "Forecast": _schema("Forecast", ("t0", "low", "high"), ("horizon_s", "tread", "sigma")),
    "Event": _schema("Event", ("t",), strings=("corner", "message")),
}


def topics(corners=CORNERS) -> dict[str, str]:
    """topic -> schema name, for ``corners``."""
    out = {"/vehicle": "Vehicle", "/live/events": "Event"}
    for c in corners:
        out.update({f"/tyre/{c}": "Tyre", f"/tyre/{c}/temperature": "TyreTemperature",
                    f"/live/{c}/estimate": "Estimate", f"/live/{c}/forecast": "Forecast"})
    return out


def _finite(d: dict) -> dict:
    return {k: v for k, v in d.items() if v is not None and not (isinstance(v, float) and not math.isfinite(v))}


def frame_messages(frame: Frame, estimates: dict[str, Estimate]) -> list[tuple[str, dict]]:
    """(topic, message) pairs of one frame: its inputs and readings, and each corner's estimate."""
    ch = frame.channels
    vehicle = {k: ch.get(k) for k in ("speed", "ambient_temp", "track_temp")}
    vehicle.update(lap=frame.lap, distance=frame.distance)
    out = [("/vehicle", _finite(vehicle))]
    for c in estimates or frame.readings:
        out.append((f"/tyre/{c}", _finite({k: ch.get(f"{k}_{c}") for k in _TYRE})))
    for c, r in frame.readings.items():
        out.append((f"/tyre/{c}/temperature", {"tread": r}))
    for c, e in estimates.items():
        msg = {"tread": e.tread, "tread_sigma": e.sigma("tread"), "carcass": e.carcass,
               "carcass_sigma": e.sigma("carcass"), "output": e.output, "reading": e.reading,
               "innovation": e.innovation, "nis": e.nis,
               "innovation_sigma": math.sqrt(e.innovation_var) if e.innovation_var is not None else None}
        if P1_SCALE in e.names:
            msg.update(p1_scale=e.value(P1_SCALE), p1_scale_sigma=e.sigma(P1_SCALE))
        out.append((f"/live/{c}/estimate", _finite(msg)))
    return out


def forecast_messages(forecasts: dict[str, Forecast], step: float = 1.0) -> list[tuple[str, dict]]:
    """(topic, message) pairs of the corners' forecasts, sampled every ``step`` seconds."""
    out = []
    for c, f in forecasts.items():
        s = f.sampled(step)
        out.append((f"/live/{c}/forecast", {"t0": f.t0, "horizon_s": s.horizon.tolist(), "tread": s.tread.tolist(),
                                             "sigma": s.sigma.tolist(), "low": f.low, "high": f.high}))
    return out


def event_message(t: float, corner: str | None, message: str) -> tuple[str, dict]:
    return "/live/events", {"t": t, "corner": corner or "all", "message": message}
