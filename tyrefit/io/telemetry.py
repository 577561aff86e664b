"""The telemetry object every loader returns and every later stage consumes.

A :class:`Telemetry` holds

``data``
    a pandas DataFrame indexed by ``time`` [s] on a uniform grid (rows may be
    missing where a long gap was cut out: see ``meta.segments``), with canonical
    column names and units (see :mod:`tyrefit.io.schema`).
``measured``
    a boolean DataFrame, same index, one column per *sampled* channel present
    (``tread_temp_FL``, ``carcass_temp_RR``, ...): True where the row holds a real
    reading.  Values of sampled channels on rows where ``measured`` is False are NaN.
``flags``
    a boolean DataFrame, same index, with quality flags per row (``fz_nonpositive_FL``:
    the wheel is unloaded: kerb or airborne).
``meta``
    a :class:`TelemetryMeta` with provenance, original rates, units, laps,
    segments and the warnings raised while loading.

It is a plain container (no DataFrame subclassing); helpers below select laps,
corners and segments.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from typing import Iterable

import numpy as np
import pandas as pd

from .schema import CORNERS, column

#: the provenance key (MCAP metadata, CSV ``# key: value``) that lists the derived channels, as JSON
DERIVED_KEY = "derived_channels"


def derived_to_provenance(derived: dict[str, str]) -> dict[str, str]:
    """The provenance entry that records ``derived`` (channel -> method) in a file."""
    return {DERIVED_KEY: json.dumps(dict(derived), sort_keys=True)} if derived else {}


def derived_from_provenance(provenance: dict[str, str], source: str = "") -> dict[str, str]:
    """The derived channels a file's provenance records ({} when it records none)."""
    text = provenance.get(DERIVED_KEY)
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError:
        value = None
    if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()):
        from ..exceptions import FileFormatError

        raise FileFormatError(f"{source or 'telemetry'}: provenance entry {DERIVED_KEY!r} must be a JSON object "
                              f"channel -> method, got {text[:60]!r}; rewrite the file with tyrefit derive")
    return value


@dataclass
class ChannelInfo:
    """What the loader found for one canonical channel."""

    name: str
    source: str  #: column name or ``topic.field`` in the file
    source_unit: str  #: unit as declared by the file or channel map
    rate_hz: float  #: median sample rate in the file
    n_samples: int
    missing_share: float  #: share of grid rows without a value (sampled channels: without a reading)


@dataclass
class LapInfo:
    lap: int
    t_start: float
    t_end: float
    complete: bool  #: the lap starts and ends inside the recording

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass
class GapInfo:
    """A stretch where an input channel had no value (NaN rows or missing messages)."""

    channel: str
    t_start: float  #: time of the last value before the gap [s]
    t_end: float  #: time of the first value after the gap [s]
    duration: float  #: time without a value [s] (``t_end - t_start`` minus one sample period)
    action: str  #: "interpolated", "cut" (rows removed, new segment) or "left NaN" (optional channel)


@dataclass
class TelemetryMeta:
    source: str = ""
    sha256: str = ""
    format: str = ""  #: e.g. "csv", "motec-csv", "mcap/json", "mcap/ros2msg", "mcap/protobuf"
    channel_map: str = "default"
    grid_rate_hz: float = float("nan")
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    #: all topics/columns seen in the file (also those not mapped), name -> description
    source_channels: dict[str, str] = field(default_factory=dict)
    laps: list[LapInfo] = field(default_factory=list)
    #: contiguous row ranges [start, stop) of ``data``; a new segment starts after a gap
    segments: list[tuple[int, int]] = field(default_factory=list)
    #: corners left out and why (e.g. tread sensor dead)
    unusable_corners: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: constants used for channels the file lacks (ambient_temp, track_temp)
    constants: dict[str, float] = field(default_factory=dict)
    #: gaps found in the input channels (short ones interpolated, long ones cut)
    gaps: list[GapInfo] = field(default_factory=list)
    #: plain information about the load (constants used, readings dropped, ...): not warnings
    info: list[str] = field(default_factory=list)
    #: key/value provenance found in the file (MCAP metadata "provenance", CSV ``# key: value`` lines)
    provenance: dict[str, str] = field(default_factory=dict)
    #: channels that were estimated, not measured: canonical name -> how (:mod:`tyrefit.vehicle.derive`);
    #: written to a file as the provenance entry :data:`DERIVED_KEY` and read back from it
    derived: dict[str, str] = field(default_factory=dict)


@dataclass
class Telemetry:
    data: pd.DataFrame
    measured: pd.DataFrame
    flags: pd.DataFrame
    meta: TelemetryMeta

    # ------------------------------------------------------------------ access
    @property
    def time(self) -> np.ndarray:
        return self.data.index.to_numpy(dtype=float)

    @property
    def corners(self) -> list[str]:
        """Corners with a usable tread-temperature channel, in FL, FR, RL, RR order."""
        return [c for c in CORNERS if column("tread_temp", c) in self.data.columns
                and c not in self.meta.unusable_corners]

    def has(self, base: str, corner: str | None = None) -> bool:
        return column(base, corner) in self.data.columns

    def channel(self, base: str, corner: str | None = None) -> np.ndarray:
        """Values of one canonical channel as a float array (NaN where not measured)."""
        return self.data[column(base, corner)].to_numpy(dtype=float)

    def values(self, base: str, corner: str | None = None) -> np.ndarray:
        """Like :meth:`channel`, but a channel the file lacks that was replaced by a constant
        (``meta.constants``, e.g. ``ambient_temp``) comes back as a constant array."""
        name = column(base, corner)
        if name not in self.data.columns and name in self.meta.constants:
            return np.full(len(self.data), float(self.meta.constants[name]))
        return self.channel(base, corner)

    def mask(self, base: str, corner: str | None = None) -> np.ndarray:
        """Rows that hold a real reading of a sampled channel."""
        name = column(base, corner)
        if name in self.measured.columns:
            return self.measured[name].to_numpy(dtype=bool)
        return np.isfinite(self.data[name].to_numpy(dtype=float))

    @property
    def lap_numbers(self) -> list[int]:
        return [lap.lap for lap in self.meta.laps]

    def lap_index(self) -> np.ndarray:
        """Lap number per row (from the ``lap`` channel, or from meta.laps), 0 where unknown."""
        if "lap" in self.data.columns:
            lap = self.data["lap"].to_numpy(dtype=float)
            return np.where(np.isfinite(lap), lap, 0).astype(int)
        out = np.zeros(len(self.data), dtype=int)
        t = self.time
        for lap in self.meta.laps:
            out[(t >= lap.t_start) & (t < lap.t_end)] = lap.lap
        return out

    # --------------------------------------------------------------- selection
    def select_rows(self, rows: np.ndarray) -> "Telemetry":
        """A new Telemetry with only the rows where ``rows`` (boolean) is True.

        Segments are recomputed: a run of kept rows is one segment, so removing
        rows from the middle splits a segment.
        """
        rows = np.asarray(rows, dtype=bool)
        old_seg = np.zeros(len(self.data), dtype=int)
        for i, (a, b) in enumerate(self.meta.segments or [(0, len(self.data))]):
            old_seg[a:b] = i
        idx = np.flatnonzero(rows)
        segments: list[tuple[int, int]] = []
        if idx.size:
            breaks = np.flatnonzero((np.diff(idx) != 1) | (np.diff(old_seg[idx]) != 0)) + 1
            starts = np.r_[0, breaks]
            stops = np.r_[breaks, idx.size]
            segments = [(int(a), int(b)) for a, b in zip(starts, stops)]
        t = self.time[idx] if idx.size else np.array([])
        laps = [lap for lap in self.meta.laps
                if idx.size and lap.t_end > t[0] and lap.t_start <= t[-1]]
        meta = replace(self.meta, segments=segments, laps=laps)
        return Telemetry(self.data.iloc[idx], self.measured.iloc[idx], self.flags.iloc[idx], meta)

    def select_laps(self, laps: Iterable[int]) -> "Telemetry":
        """Keep only the given lap numbers (as in the ``lap`` channel, counted from 1)."""
        wanted = set(int(v) for v in laps)
        known = set(self.lap_numbers)
        missing = sorted(wanted - known)
        if missing:
            from ..exceptions import TelemetryError

            raise TelemetryError(
                f"lap(s) {missing} not in {self.meta.source or 'the telemetry'}; "
                f"laps present: {sorted(known) or 'none (no lap or distance channel)'}"
            )
        return self.select_rows(np.isin(self.lap_index(), sorted(wanted)))

    def lap_length(self) -> float:
        """Lap length [m]: the largest distance reached in complete laps (all laps if none is
        complete); NaN without a distance channel."""
        if not self.has("distance"):
            return float("nan")
        d = self.channel("distance")
        complete = [lp.lap for lp in self.meta.laps if lp.complete]
        sel = np.isin(self.lap_index(), complete) if complete else np.ones(d.size, bool)
        if not sel.any() or not np.isfinite(d[sel]).any():
            sel = np.isfinite(d)
        return float(np.max(d[sel])) if sel.any() else float("nan")

    def segment_slices(self) -> list[slice]:
        segs = self.meta.segments or [(0, len(self.data))]
        return [slice(a, b) for a, b in segs]

    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        t = self.time
        span = f"{t[0]:.2f}-{t[-1]:.2f} s" if t.size else "empty"
        return (f"<Telemetry {self.meta.source or '?'}: {len(self.data)} rows, {span}, "
                f"{self.meta.grid_rate_hz:g} Hz, corners {','.join(self.corners)}, "
                f"{len(self.meta.laps)} laps, {len(self.meta.warnings)} warnings>")
