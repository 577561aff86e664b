"""From raw channels to a :class:`~tyrefit.io.telemetry.Telemetry`: units, checks, one time grid.

Steps (each documented where it happens):

1. **Units**: every channel is converted from its declared unit to the
   canonical one (:mod:`tyrefit.io.units`); a unit of the wrong dimension is a
   :class:`UnitError`.  Temperatures whose median is above 200 °C look like
   Kelvin and are refused (declare ``unit: K``); a median below -60 °C after a
   declared conversion means the declaration is wrong.
   **Plausibility** (:mod:`tyrefit.io.plausibility`, on SI values): infinite
   values are dropped (warning per channel, then treated like NaN); tread
   readings outside -40 … 250 °C are dropped with a warning, or refused when
   most of a channel is outside; a speed never above 1 m/s is refused.
2. **Required channels**: all of ``speed`` and, per corner, ``wheel_vx fx fy
   fz slip_angle slip_ratio tread_temp`` must be present
   (:class:`ChannelMissingError` names the missing ones, the closest names in
   the file and a channel-map entry to add).  A corner whose tread channel
   holds no reading at all is left out (``meta.unusable_corners`` + warning);
   so is a corner with Fz <= 0 on more than half of its readings.  If no
   corner is left a :class:`TelemetryError` is raised.
3. **Grid** (steps 3 to 5 are :mod:`tyrefit.io.grid`'s): uniform, at the rate
   of the fastest required linear channel of the usable corners (or
   ``grid_rate``), from the latest start to the earliest end of those channels.  A median sample interval of that fastest channel
   outside 0.1 ms … 1 s (time not in seconds) or a grid of more than
   :data:`~tyrefit.io.plausibility.MAX_GRID_ROWS` rows is a :class:`TimestampError`.
4. **Gaps** in linear input channels (NaN values or missing messages, i.e.
   consecutive values more than 1.5 sample periods apart): a gap of up to
   :data:`~tyrefit.io.grid.MAX_INTERP_GAP` = 0.2 s
   (:data:`~tyrefit.io.grid.SLOW_INTERP_GAP` = 120 s for air and track
   temperature) is interpolated linearly (one warning per kind of gap,
   naming the channels that share it, the times and lengths); a longer gap in a model input (speed, ambient and
   track temperature, the per-corner inputs of usable corners) is **cut out**
   of the grid: the rows inside it are removed and the data splits into
   segments (``meta.segments``, row ranges ``[start, stop)``; ``meta.gaps``
   holds every gap with its length).  What happens to the thermal state across
   a cut is the fitter's decision: it carries the state across a cut and
   restarts it only after a long one (see the fitter's documentation).  Long
   gaps in other optional channels (distance, brake temperature, pressure)
   are left NaN with a warning.
5. **Interpolation** per :mod:`tyrefit.io.schema`: ``linear`` channels are
   interpolated onto the grid; ``step`` channels (lap) carry the previous
   value forward; ``sampled`` channels (tread/carcass temperature) are never
   interpolated: each real reading is put at the grid row nearest its time
   stamp and ``measured`` marks those rows.  A channel slower than the grid is
   not a gap.  If two readings fall on one row (channel faster than the grid)
   the nearest is kept (said in ``meta.info``).
6. **Flags**: ``flags['fz_nonpositive_FL']`` marks rows with Fz <= 0 (kerb,
   airborne) with one summary warning per corner (none for a corner left out
   for its Fz); ``flags['gap_interpolated']``
   marks rows filled across a short gap.
7. **Laps** from the ``lap`` channel, or from ``distance`` wrapping back to 0;
   laps longer than 30 min are reported with a warning.
8. **Constants**: ambient/track temperature the file lacks come from the
   arguments (``meta.constants``, noted in ``meta.info``); without them the
   model applies its own defaults (:mod:`tyrefit.model.constants`), io fills
   in nothing.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from ..exceptions import ChannelMissingError, TelemetryError, UnitError
from .channel_map import ChannelMap
from .csv.text import name_listing, suggest
from .grid import MAX_INTERP_GAP, SLOW_INTERP_GAP, cut_gaps, find_gaps, grid_span, resample
from .plausibility import (check_lap_durations, check_speed, check_tread_range, drop_infinite, fz_reason,
                           fz_unusable, no_corner_usable)
from .raw import Diagnostics, RawChannel, RawRecording
from .schema import CHANNELS, CORNERS, MODEL_INPUTS, canonical_columns, split_column, unit_of
from .telemetry import LapInfo, Telemetry, TelemetryMeta
from .units import convert, road_speeds_apart

#: medians above this [°C] look like Kelvin
KELVIN_MEDIAN = 200.0
_TEMPERATURE_CHECKED = ("tread_temp", "carcass_temp", "ambient_temp", "track_temp")


# ----------------------------------------------------------------------------- units
def convert_units(rec: RawRecording, diag=None) -> None:
    """Convert every raw channel to its canonical unit, in place (a wheel speed in a speed unit becomes
    ``wheel_road_speed_C``: :func:`~tyrefit.io.units.road_speeds_apart`); check temperatures."""
    road_speeds_apart(rec.channels, diag)
    for ch in rec.channels.values():
        where = f"{rec.source} ({ch.source}" + (f", unit from the {ch.unit_origin}" if ch.unit_origin else "") + ")"
        ch.v = convert(ch.v, ch.name, ch.unit, unit_of(ch.name), where=where)
        base = split_column(ch.name)[0]
        if base in _TEMPERATURE_CHECKED:
            _check_temperature(ch, rec.source)


def _check_temperature(ch: RawChannel, source: str) -> None:
    ok = ch.v[np.isfinite(ch.v)]
    if not ok.size:
        return
    med = float(np.median(ok))
    entry = f"{ch.name}: {{column: \"{ch.source}\", unit: K}}" if "." not in ch.source else \
        f"{ch.name}: {{topic: {ch.source.rsplit('.', 1)[0]}, field: {ch.source.rsplit('.', 1)[1]}, unit: K}}"
    if med > KELVIN_MEDIAN:
        if ch.unit is None:
            raise UnitError(
                f"{source}: {ch.name} ({ch.source}) has median {med:.1f}, which looks like Kelvin, not °C; "
                f"declare unit K in the channel map, e.g. `{entry}`"
            )
        raise UnitError(
            f"{source}: {ch.name} ({ch.source}) has median {med:.1f} °C after converting from the declared "
            f"unit {ch.unit!r}, which is implausible; check the unit in the channel map or units row"
        )
    if med < -60.0 and ch.unit is not None:
        raise UnitError(
            f"{source}: {ch.name} ({ch.source}) has median {med:.1f} °C after converting from the declared "
            f"unit {ch.unit!r}; the data looks like it is not in {ch.unit!r}: fix the declared unit"
        )


# ----------------------------------------------------------------------------- required channels
def required_columns(inputs: Sequence[str] = MODEL_INPUTS) -> list[str]:
    """Required columns when the model inputs are ``inputs`` (base names): the schema's required
    channels, less the per-corner model inputs that ``inputs`` does not name (e.g. a file whose wheel
    forces are to be derived, :data:`~tyrefit.io.schema.DERIVE_INPUTS`)."""
    return [c for c in canonical_columns(include_optional=False) if c != "time"
            and not (split_column(c)[0] in MODEL_INPUTS and split_column(c)[0] not in inputs)]


def check_required(rec: RawRecording, cmap: ChannelMap, inputs: Sequence[str] = MODEL_INPUTS) -> None:
    """Raise :class:`ChannelMissingError` naming every required channel the file lacks."""
    missing = [c for c in required_columns(inputs) if c not in rec.channels]
    # a dead tread sensor may log nothing at all: as long as one corner has a tread channel,
    # the others are left out later (with a warning), not refused
    tread_missing = [c for c in missing if c.startswith("tread_temp_")]
    if len(tread_missing) < len(CORNERS):
        missing = [c for c in missing if c not in tread_missing]
    if not missing:
        return
    mcap = rec.format.startswith("mcap")
    available = [e.name for e in rec.entries if (e.kind == "field") == mcap or e.kind == "column"]
    parts = []
    wanted = []
    for name in missing[:4]:
        src = cmap.entries.get(name)
        if src is None:
            looked = "ignored by the channel map"
        elif mcap:
            looked = f"looked for {src.mcap_key}" if src.topic else "no topic/field in the channel map"
        else:
            looked = f"looked for column {src.column!r}" if src.column else "no column in the channel map"
        key = src.mcap_key if (mcap and src and src.topic) else (src.column if src and src.column else name)
        wanted += [key or name, name]
        close = suggest(key or name, available) or suggest(name, available)
        hint = f", closest: {', '.join(repr(c) for c in close)}" if close else ""
        parts.append(f"{name} ({looked}{hint})")
    more = f" and {len(missing) - 4} more" if len(missing) > 4 else ""
    first = missing[0]
    src = cmap.entries.get(first)
    close = suggest((src.column or src.mcap_key) if src else first, available) if src else []
    example = (f"`{first}: {{topic: /TOPIC, field: FIELD}}`" if mcap
               else f"`{first}: {{column: \"{close[0] if close else 'NAME'}\"}}`")
    listing = name_listing(available, wanted, limit=30)
    raise ChannelMissingError(
        f"{rec.source}: required channel(s) missing: {'; '.join(parts)}{more}. "
        f"The file has: {listing}. "
        f"Add a channel-map entry such as {example} and pass it with --map (presets: canonical, motec_example)"
    )


# ----------------------------------------------------------------------------- laps
def laps_from_lap_channel(t: np.ndarray, lap: np.ndarray, distance: np.ndarray | None,
                          period: float) -> list[LapInfo]:
    """Laps as runs of equal ``lap`` values on the grid.

    A lap is complete when its start and its end are both seen: a lap change
    before/after it, or, for the first and last lap, ``distance`` starting
    within 1 % of the lap length from 0 / ending within 1 % of the lap length.
    The lap length is the longest distance reached in a lap that ends with a lap
    change; with a single lap in the recording it is unknown and the lap is
    reported incomplete.
    """
    ok = np.isfinite(lap)
    if not ok.any():
        return []
    idx = np.flatnonzero(ok)
    vals = lap[idx]
    change = np.flatnonzero(np.diff(vals) != 0) + 1
    starts = np.r_[0, change]
    stops = np.r_[change, idx.size]
    n_laps = len(starts)
    length = float("nan")
    if distance is not None and n_laps > 1:
        d_ok = [np.nanmax(distance[idx[a:b]]) for a, b in zip(starts[:-1], stops[:-1])
                if np.isfinite(distance[idx[a:b]]).any()]
        length = float(max(d_ok)) if d_ok else float("nan")
    out = []
    for k, (a, b) in enumerate(zip(starts, stops)):
        i0, i1 = idx[a], idx[b - 1]
        t_end = float(t[idx[b]]) if b < idx.size else float(t[i1] + period)
        start_seen = k > 0
        end_seen = k < n_laps - 1
        if np.isfinite(length) and length > 0:
            start_seen = start_seen or bool(np.isfinite(distance[i0]) and distance[i0] <= 0.01 * length)
            end_seen = end_seen or bool(np.isfinite(distance[i1]) and distance[i1] >= 0.99 * length)
        out.append(LapInfo(int(vals[a]), float(t[i0]), t_end, bool(start_seen and end_seen)))
    return out


def laps_from_distance(t: np.ndarray, distance: np.ndarray, period: float) -> list[LapInfo]:
    """Laps from ``distance`` wrapping: a drop by more than half the longest distance starts a lap."""
    ok = np.isfinite(distance)
    if ok.sum() < 2:
        return []
    d = distance.copy()
    dmax = float(np.nanmax(d))
    lapno = np.full(d.shape, np.nan)
    idx = np.flatnonzero(ok)
    wraps = np.flatnonzero(np.diff(d[idx]) < -0.5 * dmax) + 1
    counter = np.zeros(idx.size)
    counter[wraps] = 1
    lapno[idx] = np.cumsum(counter) + 1
    return laps_from_lap_channel(t, lapno, distance, period)


# ----------------------------------------------------------------------------- build
def build_telemetry(rec: RawRecording, cmap: ChannelMap, diag: Diagnostics, *,
                    grid_rate: float | None = None, ambient_temp: float | None = None,
                    track_temp: float | None = None, inputs: Sequence[str] = MODEL_INPUTS) -> Telemetry:
    """Validate a (unit-converted) :class:`RawRecording` and align it onto one grid.

    ``inputs``: base names of the channels the model is driven by (default the wheel inputs
    :data:`~tyrefit.io.schema.MODEL_INPUTS`, all required); they set the grid and their long gaps
    are cut.  Inputs that are not model inputs (:data:`~tyrefit.io.schema.DERIVE_INPUTS`) take part
    where the file has them.
    """
    if grid_rate is not None and not (np.isfinite(grid_rate) and grid_rate > 0):
        raise ValueError(f"grid_rate must be a positive number of Hz, got {grid_rate!r}")
    chans = _checked_channels(rec, cmap, inputs, diag)
    usable, unusable, fz_dead = _usable_corners(chans, rec, cmap, diag)
    cut_set = _cut_set(chans, inputs, usable)
    grid = grid_span(chans, cut_set, rec, cmap, grid_rate, diag)
    cut = cut_gaps(chans, cut_set, grid, diag)
    data, measured, infos = resample(chans, grid, cut, diag)
    grid_kept = grid.kept
    index = pd.Index(grid_kept, name="time")
    df = pd.DataFrame(data, index=index)
    meas = pd.DataFrame(measured, index=index)
    flags_df = pd.DataFrame(_flags(df, grid_kept, fz_dead, cut.interp_rows[grid.rows], diag), index=index)
    laps = _laps(df, grid_kept, 1.0 / grid.rate, diag)
    constants = _constants(df, ambient_temp, track_temp, diag)
    meta = TelemetryMeta(
        source=rec.source, sha256=rec.sha256, format=rec.format, channel_map=rec.channel_map,
        grid_rate_hz=grid.rate, channels=infos,
        source_channels={e.name: _describe(e) for e in rec.entries},
        laps=laps, segments=grid.segments(), unusable_corners=unusable, warnings=diag.warnings,
        constants=constants, gaps=cut.gaps, info=diag.info, provenance=dict(rec.provenance),
    )
    return Telemetry(df, meas, flags_df, meta)


def _checked_channels(rec: RawRecording, cmap: ChannelMap, inputs: Sequence[str],
                      diag: Diagnostics) -> dict[str, RawChannel]:
    """The recording's channels after the required-channel and plausibility checks (empty optional ones dropped)."""
    check_required(rec, cmap, inputs)
    chans = dict(rec.channels)
    drop_infinite(chans, diag)
    check_tread_range(chans, rec, diag)
    check_speed(chans, rec)
    required = set(required_columns(inputs))
    for n in list(chans):
        if n not in required and not np.isfinite(chans[n].v).any():
            diag.note(f"optional channel {n} ({chans[n].source}) holds no value: ignored")
            del chans[n]
    return chans


def _usable_corners(chans: dict[str, RawChannel], rec: RawRecording, cmap: ChannelMap,
                    diag: Diagnostics) -> tuple[list[str], dict[str, str], dict[str, float]]:
    """The corners with a usable tread channel and Fz, why the others are left out, and those left out for Fz."""
    unusable: dict[str, str] = {}
    for c in CORNERS:
        tread = chans.get(f"tread_temp_{c}")
        if tread is None:
            src = cmap.source(f"tread_temp_{c}")
            where = getattr(src, "mcap_key", None) or getattr(src, "column", None) or f"tread_temp_{c}"
            unusable[c] = f"no tread-temperature reading at all (nothing logged on {where})"
        elif not np.isfinite(tread.v).any():
            unusable[c] = f"tread temperature channel {tread.source} holds no reading"
    if len(unusable) == len(CORNERS):
        raise TelemetryError(
            f"{rec.source}: no corner is usable: no tread-temperature channel holds a reading "
            f"({'; '.join(unusable.values())}); check the channel map or the logger"
        )
    fz_dead = fz_unusable(chans, [c for c in CORNERS if c not in unusable])
    unusable.update({c: fz_reason(chans, c, share) for c, share in fz_dead.items()})
    if len(unusable) == len(CORNERS):
        raise no_corner_usable(rec, {c: unusable[c] for c in CORNERS}, fz_dead)
    for c, why in unusable.items():
        diag.warn(f"corner {c} left out: {why}")
    return [c for c in CORNERS if c not in unusable], unusable, fz_dead


def _cut_set(chans: dict[str, RawChannel], inputs: Sequence[str], usable: list[str]) -> list[str]:
    """The channels that define the grid and whose long gaps are cut."""
    cut_set = ["speed"] + [n for b in inputs for n in ([f"{b}_{c}" for c in usable] if CHANNELS[b].per_corner
                                                      else [b]) if n in chans or b in MODEL_INPUTS]
    return cut_set + [n for n in ("ambient_temp", "track_temp") if n in chans]


def _flags(df: pd.DataFrame, grid_kept: np.ndarray, fz_dead: dict[str, float], interpolated: np.ndarray,
           diag: Diagnostics) -> dict[str, np.ndarray]:
    """``fz_nonpositive_C`` per corner (said once each, except for a corner left out for its Fz) and ``gap_interpolated``."""
    flags = {}
    for c in CORNERS:
        n = f"fz_{c}"
        if n not in df.columns:
            continue
        fz = df[n].to_numpy()
        bad = fz <= 0
        flags[f"fz_nonpositive_{c}"] = bad
        if bad.any() and c not in fz_dead:
            first = float(grid_kept[np.flatnonzero(bad)[0]])
            diag.warn(f"{n}: Fz <= 0 on {int(bad.sum())} row(s) ({100 * bad.mean():.2g} % of the data, first at "
                      f"t = {first:.3f} s): kerb or airborne; flagged in flags['fz_nonpositive_{c}']")
    flags["gap_interpolated"] = interpolated
    return flags


def _laps(df: pd.DataFrame, grid_kept: np.ndarray, period: float, diag: Diagnostics) -> list[LapInfo]:
    """The laps, from the lap channel or else from the distance wrapping back to 0."""
    dist = df["distance"].to_numpy() if "distance" in df.columns else None
    if "lap" in df.columns:
        laps = laps_from_lap_channel(grid_kept, df["lap"].to_numpy(), dist, period)
    elif dist is not None:
        laps = laps_from_distance(grid_kept, dist, period)
        if laps:
            diag.note(f"laps found from the distance channel wrapping back to 0 ({len(laps)} laps)")
    else:
        laps = []
    check_lap_durations(laps, diag)
    return laps


def _constants(df: pd.DataFrame, ambient_temp: float | None, track_temp: float | None,
               diag: Diagnostics) -> dict[str, float]:
    """The air and track temperatures given for a file without their channels."""
    constants: dict[str, float] = {}
    for name, given in (("ambient_temp", ambient_temp), ("track_temp", track_temp)):
        if name in df.columns:
            if given is not None:
                diag.note(f"{name} = {given} °C given, but the file has a {name} channel; the channel is used")
            continue
        if given is None:
            diag.note(f"no {name} channel in the file and none given: the model uses its default")
            continue
        constants[name] = float(given)
        diag.note(f"no {name} channel in the file: constant {float(given):g} °C used (given)")
    return constants


def _describe(e) -> str:  # noqa: ANN001 - SourceEntry
    rate = f"{e.rate_hz:.4g} Hz" if np.isfinite(e.rate_hz) else "? Hz"
    unit = f" [{e.unit}]" if e.unit else ""
    extra = f" {e.detail}" if e.detail else ""
    mapped = f" -> {e.canonical}" if e.canonical else ""
    return f"{e.kind}{extra}{unit}, {e.n_samples} samples, {rate}{mapped}"


__all__ = ["build_telemetry", "convert_units", "check_required", "find_gaps", "MAX_INTERP_GAP", "SLOW_INTERP_GAP",
           "CHANNELS"]
