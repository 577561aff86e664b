"""Physical plausibility checks on unit-converted telemetry (called from :mod:`tyrefit.io.align`).

Values are in the canonical SI units here (s, m/s, N, °C).  Problems the user
must fix (time stamps not in seconds, a car that never moves, most tread
readings out of range, no corner with plausible wheel loads) raise a
:class:`~tyrefit.exceptions.TelemetryError` subclass; problems that were
handled (infinite values dropped, a few tread readings out of range dropped,
a corner with implausible wheel loads left out, a very long lap) are warnings
issued through :class:`~tyrefit.io.raw.Diagnostics`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Iterable

import numpy as np

from ..exceptions import TelemetryError, TimestampError, UnitError
from .channel_map import ChannelMap
from .raw import Diagnostics, RawChannel, RawRecording
from .schema import split_column
from .telemetry import LapInfo

#: shortest plausible median sample interval [s] of the fastest input channel (10 kHz)
MIN_SAMPLE_INTERVAL = 1e-4
#: longest plausible median sample interval [s] of the fastest input channel (1 Hz)
MAX_SAMPLE_INTERVAL = 1.0
#: most rows the uniform time grid may have; more means broken time stamps or a wrong ``grid_rate``
MAX_GRID_ROWS = 20_000_000
#: a lap longer than this [s] is reported (wrong time unit or lap channel)
MAX_LAP_DURATION = 30 * 60.0
#: a corner with Fz <= 0 on more than this share of its readings is left out
FZ_NONPOSITIVE_MAX_SHARE = 0.5
#: the speed [m/s] must exceed this somewhere in the recording
MIN_TOP_SPEED = 1.0
#: plausible range [°C] of a tread temperature reading; readings outside are treated as missing
TREAD_TEMP_MIN = -40.0
TREAD_TEMP_MAX = 250.0
#: when more than this share of a tread channel is outside the plausible range, the channel is refused
TREAD_OUT_OF_RANGE_MAX_SHARE = 0.5
#: time units tried, in order, to suggest one that brings the sample interval into range
_TIME_UNITS = (("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9), ("min", 60.0), ("h", 3600.0))


def map_entry(name: str, source: str, unit: str, mcap: bool) -> str:
    """A channel-map entry declaring ``unit`` for ``name`` read from ``source`` (for messages)."""
    cut = source.find(".", source.rfind("/") + 1)
    if mcap and cut > 0:
        topic, field = source[:cut], source[cut + 1:]
        return f"{name}: {{topic: {topic}, field: {field}, unit: {unit}}}"
    return f"{name}: {{column: \"{source}\", unit: {unit}}}"


def drop_infinite(chans: dict[str, RawChannel], diag: Diagnostics) -> None:
    """Replace the channels in ``chans`` that hold ±Inf by copies with NaN there; one warning per channel."""
    for n, ch in list(chans.items()):
        inf = np.isinf(ch.v)
        k = int(inf.sum())
        if not k:
            continue
        chans[n] = replace(ch, v=np.where(inf, np.nan, ch.v))
        diag.warn(f"{n} ({ch.source}): {k} infinite reading(s) dropped (treated as missing)")


def check_tread_range(chans: dict[str, RawChannel], rec: RawRecording, diag: Diagnostics) -> None:
    """Tread readings outside :data:`TREAD_TEMP_MIN` … :data:`TREAD_TEMP_MAX` become missing (warning).

    When more than :data:`TREAD_OUT_OF_RANGE_MAX_SHARE` of a channel's readings
    are outside, the channel's unit is wrong: :class:`UnitError`.
    """
    for n, ch in list(chans.items()):
        if split_column(n)[0] != "tread_temp":
            continue
        ok = np.isfinite(ch.v)
        total = int(ok.sum())
        out = ok & ((ch.v < TREAD_TEMP_MIN) | (ch.v > TREAD_TEMP_MAX))
        k = int(out.sum())
        if not k:
            continue
        rng = f"{TREAD_TEMP_MIN:g} to {TREAD_TEMP_MAX:g} °C"
        if k > TREAD_OUT_OF_RANGE_MAX_SHARE * total:
            entry = map_entry(n, ch.source, "K", rec.format.startswith("mcap"))
            if ch.unit is not None:
                hint = f"check the declared unit {ch.unit!r} and the channel in the channel map"
            else:
                hint = f"check the channel and declare its unit in the channel map, e.g. `{entry}` for Kelvin"
            raise UnitError(f"{rec.source}: {n} ({ch.source}): {k} of {total} readings ({100 * k / total:.0f} %) "
                            f"are outside the plausible {rng}; {hint}")
        worst = float(ch.v[out][np.argmax(np.abs(ch.v[out]))])
        chans[n] = replace(ch, v=np.where(out, np.nan, ch.v))
        diag.warn(f"{n} ({ch.source}): {k} reading(s) outside the plausible {rng} treated as missing "
                  f"(most extreme: {worst:.4g} °C)")


def check_speed(chans: dict[str, RawChannel], rec: RawRecording) -> None:
    """Refuse a recording whose speed never exceeds :data:`MIN_TOP_SPEED` (a :class:`TelemetryError`)."""
    ch = chans.get("speed")
    if ch is None:
        return
    ok = ch.v[np.isfinite(ch.v)]
    if not ok.size or float(ok.max()) > MIN_TOP_SPEED:
        return
    entry = ("speed: {topic: /TOPIC, field: FIELD, unit: km/h}" if rec.format.startswith("mcap")
             else "speed: {column: NAME, unit: km/h}")
    raise TelemetryError(
        f"{rec.source}: the car never moves: speed ({ch.source}) never exceeds {MIN_TOP_SPEED:g} m/s over the "
        f"whole recording (maximum {float(ok.max()):.3g} m/s); check which channel is mapped to speed and its "
        f"unit in the channel map, e.g. `{entry}`"
    )


def fz_unusable(chans: dict[str, RawChannel], corners: Iterable[str]) -> dict[str, float]:
    """Corners (of ``corners``) whose Fz is <= 0 on more than :data:`FZ_NONPOSITIVE_MAX_SHARE` of readings.

    Returns corner -> share of readings with Fz <= 0.
    """
    out: dict[str, float] = {}
    for c in corners:
        ch = chans.get(f"fz_{c}")
        if ch is None:
            continue
        ok = ch.v[np.isfinite(ch.v)]
        if ok.size and float(np.mean(ok <= 0)) > FZ_NONPOSITIVE_MAX_SHARE:
            out[c] = float(np.mean(ok <= 0))
    return out


def fz_reason(chans: dict[str, RawChannel], corner: str, share: float) -> str:
    """Why a corner is left out for its wheel load (``meta.unusable_corners`` and the warning)."""
    ch = chans[f"fz_{corner}"]
    n = int(np.isfinite(ch.v).sum())
    return (f"Fz <= 0 on {100 * share:.1f} % of its {n} readings ({ch.source}); check the sign and unit "
            "of the Fz channel (the load on a tyre is positive)")


def no_corner_usable(rec: RawRecording, unusable: dict[str, str], fz_shares: dict[str, float]) -> TelemetryError:
    """The error raised when every corner is left out, at least one of them for its wheel load."""
    reasons = "; ".join(f"{c}: Fz <= 0 on {100 * fz_shares[c]:.1f} % of the readings" if c in fz_shares
                        else f"{c}: {why}" for c, why in unusable.items())
    return TelemetryError(f"{rec.source}: no corner is usable ({reasons}); check the sign and unit of the Fz "
                          "channels (the load on a tyre is positive) in the channel map or the logger")


def check_sample_interval(chans: dict[str, RawChannel], names: Iterable[str], rec: RawRecording,
                          cmap: ChannelMap) -> None:
    """Refuse time stamps whose fastest input channel's median interval is implausible.

    The median interval of the fastest of ``names`` must lie within
    :data:`MIN_SAMPLE_INTERVAL` … :data:`MAX_SAMPLE_INTERVAL`; otherwise the
    time is almost certainly not in seconds (:class:`TimestampError`, raised
    before any grid is built).
    """
    best: tuple[float, str] | None = None
    span = 0.0
    for n in names:
        ch = chans.get(n)
        if ch is None:
            continue
        t = ch.t[np.isfinite(ch.v)]
        if t.size < 2:
            continue
        dt = float(np.median(np.diff(t)))
        span = max(span, float(t[-1] - t[0]))
        if best is None or dt < best[0]:
            best = (dt, n)
    if best is None or MIN_SAMPLE_INTERVAL <= best[0] <= MAX_SAMPLE_INTERVAL:
        return
    dt, n = best
    found = (f"{rec.source}: the fastest input channel {n} ({chans[n].source}) has a median sample interval of "
             f"{dt:.3g} s (the recording spans {span:.6g} s), outside the plausible "
             f"{MIN_SAMPLE_INTERVAL * 1e3:g} ms to {MAX_SAMPLE_INTERVAL:g} s")
    if rec.format.startswith("mcap"):
        raise TimestampError(f"{found}; MCAP message log_time must be in nanoseconds: fix the writer "
                             "of the file (the channel map cannot change the MCAP time unit)")
    unit = next((u for u, f in _TIME_UNITS if MIN_SAMPLE_INTERVAL <= dt * f <= MAX_SAMPLE_INTERVAL), "ms")
    col = next((e.name for e in rec.entries if e.canonical == "time"), cmap.time.column or "time")
    col = col if col.replace("_", "").isalnum() else f"\"{col}\""
    raise TimestampError(f"{found}; if the time column is not in seconds, declare (or correct) its unit in the "
                         f"channel map, e.g. `time: {{column: {col}, unit: {unit}}}`")


def check_grid_size(t0: float, t1: float, rate: float, rec: RawRecording) -> None:
    """Refuse a grid of more than :data:`MAX_GRID_ROWS` rows before it is allocated."""
    rows = (t1 - t0) * rate
    if np.isfinite(rows) and rows <= MAX_GRID_ROWS:
        return
    raise TimestampError(
        f"{rec.source}: the time grid would have {rows:.3g} rows ({t1 - t0:.6g} s at {rate:g} Hz), more than "
        f"{MAX_GRID_ROWS:,}; check the time stamps for a jump, or pass a lower grid_rate"
    )


def check_lap_durations(laps: list[LapInfo], diag: Diagnostics) -> None:
    """One warning for the laps longer than :data:`MAX_LAP_DURATION`."""
    long_ = [lap for lap in laps if lap.duration > MAX_LAP_DURATION]
    if not long_:
        return
    shown = ", ".join(f"lap {lap.lap}: {lap.duration:.6g} s = {lap.duration / 60:.1f} min" for lap in long_[:3])
    more = f" and {len(long_) - 3} more" if len(long_) > 3 else ""
    diag.warn(f"{len(long_)} lap(s) longer than {MAX_LAP_DURATION / 60:g} min ({shown}{more}): check the time "
              "unit (`time: {column: NAME, unit: UNIT}` in the channel map) and the lap/distance channel")


__all__ = ["MIN_SAMPLE_INTERVAL", "MAX_SAMPLE_INTERVAL", "MAX_GRID_ROWS", "MAX_LAP_DURATION",
           "FZ_NONPOSITIVE_MAX_SHARE", "MIN_TOP_SPEED", "TREAD_TEMP_MIN", "TREAD_TEMP_MAX",
           "TREAD_OUT_OF_RANGE_MAX_SHARE", "drop_infinite", "check_tread_range", "check_speed", "fz_unusable",
           "fz_reason", "no_corner_usable", "check_sample_interval", "check_grid_size", "check_lap_durations", "map_entry"]
