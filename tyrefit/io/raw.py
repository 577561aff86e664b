"""What a reader hands to the aligner: channels on their own time stamps.

Readers (:mod:`tyrefit.io.csv.reader`, :mod:`tyrefit.io.mcap.reader`) only find and decode
channels; they do not resample.  They return a :class:`RawRecording` holding
one :class:`RawChannel` per canonical channel found (values still in the unit
the file declares) and a :class:`SourceEntry` per column/topic/field seen in
the file (for ``tyrefit inspect``).  :mod:`tyrefit.io.align` then converts
units, validates and puts everything on one grid.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import TelemetryWarning


@dataclass
class RawChannel:
    """One canonical channel as read: times [s] strictly increasing, values (NaN = no value)."""

    name: str  #: canonical column name
    source: str  #: CSV column or ``topic.field``
    unit: str | None  #: unit the values are in (None: canonical assumed)
    t: np.ndarray
    v: np.ndarray
    unit_origin: str = ""  #: "channel map", "units row", ... (for error messages)


@dataclass
class SourceEntry:
    """A column, topic or topic field found in a file (mapped to a canonical channel or not)."""

    name: str
    kind: str  #: "column", "topic" or "field"
    n_samples: int  #: rows/messages (fields: messages holding a value)
    rate_hz: float  #: median rate of the time stamps
    unit: str
    t_start: float
    t_end: float
    missing_share: float  #: share of rows/messages without a value
    canonical: str = ""  #: canonical channel it is loaded as ("" when unused)
    detail: str = ""  #: e.g. schema name and encoding of a topic

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start if self.n_samples else 0.0


@dataclass
class RawRecording:
    source: str
    format: str
    sha256: str = ""
    channels: dict[str, RawChannel] = field(default_factory=dict)
    entries: list[SourceEntry] = field(default_factory=list)
    provenance: dict[str, str] = field(default_factory=dict)
    channel_map: str = "default"


class Diagnostics:
    """Collects warnings and notes while loading.

    Every warning is issued at once with ``warnings.warn(msg, TelemetryWarning)``
    and kept in :attr:`warnings` (then copied to ``meta.warnings``); notes are
    plain information (``meta.info``), never warnings.
    """

    def __init__(self) -> None:
        self.warnings: list[str] = []
        self.info: list[str] = []

    def warn(self, msg: str) -> None:
        self.warnings.append(msg)
        warnings.warn(msg, TelemetryWarning, stacklevel=3)

    def note(self, msg: str) -> None:
        self.info.append(msg)


def median_rate(t: np.ndarray) -> float:
    """Median sample rate [Hz] of time stamps ``t`` (NaN with fewer than two)."""
    if t.size < 2:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return float("nan")
    rate = 1.0 / dt
    nearest = round(rate)
    if nearest > 0 and abs(rate - nearest) < 1e-6 * rate:
        return float(nearest)
    return rate


def entry_for(name: str, kind: str, t: np.ndarray, v: np.ndarray | None, unit: str,
              canonical: str = "", detail: str = "") -> SourceEntry:
    """Summarise one column/field (``v`` None for a topic: messages only)."""
    n = int(t.size)
    if v is None:
        n_val, missing = n, 0.0
    else:
        ok = np.isfinite(v)
        n_val = int(ok.sum())
        missing = 1.0 - n_val / n if n else 1.0
    tv = t if v is None else t[np.isfinite(v)]
    return SourceEntry(
        name=name, kind=kind, n_samples=n_val, rate_hz=median_rate(tv), unit=unit,
        t_start=float(tv[0]) if tv.size else float("nan"),
        t_end=float(tv[-1]) if tv.size else float("nan"),
        missing_share=missing, canonical=canonical, detail=detail,
    )
