"""What ``tyrefit inspect`` reports about a telemetry file, as a plain dict.

The report holds every column/topic/field found (rate, unit, duration, share
missing), which canonical channels are present per corner, the laps, and the
quality warnings of a full load.  When the full load fails for a reason the
report can still describe (a required channel missing, a wrong unit, no usable
corner) the report is returned with ``error`` set; errors that prevent reading
the file at all (missing file, not MCAP/CSV, bad time stamps) are raised.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import TelemetryError, TelemetryWarning, UnitError
from .align import build_telemetry, convert_units
from .loader import ChannelMapSpec, read_raw
from .raw import Diagnostics
from .schema import CHANNELS, CORNERS


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def inspect_file(path: str | Path, channel_map: ChannelMapSpec = None, **load_kwargs: Any) -> dict[str, Any]:
    """Describe a telemetry file (see module doc); JSON-serialisable."""
    diag = Diagnostics()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        rec, cmap = read_raw(path, channel_map, diag)
        error = None
        tel = None
        try:
            convert_units(rec, diag)
            tel = build_telemetry(rec, cmap, diag, **load_kwargs)
        except (TelemetryError, UnitError) as exc:
            error = str(exc)
    report: dict[str, Any] = {
        "file": str(path),
        "format": rec.format,
        "sha256": rec.sha256,
        "channel_map": cmap.label,
        "provenance": dict(rec.provenance),
        "source_channels": [
            {"name": e.name, "kind": e.kind, "detail": e.detail, "n_samples": e.n_samples,
             "rate_hz": _num(e.rate_hz), "unit": e.unit, "duration_s": _num(e.duration),
             "missing_share": _num(e.missing_share), "canonical": e.canonical}
            for e in rec.entries
        ],
    }
    per_corner: dict[str, dict[str, str]] = {}
    single: dict[str, str] = {}
    for ch in CHANNELS.values():
        if ch.name == "time":
            continue
        names = [f"{ch.name}_{c}" for c in CORNERS] if ch.per_corner else [ch.name]
        status = {}
        for n in names:
            raw = rec.channels.get(n)
            if raw is None:
                s = "missing"
            elif not np.isfinite(raw.v).any():
                s = "empty"
            else:
                s = "present"
            status[n] = s
        if ch.per_corner:
            per_corner[ch.name] = {c: status[f"{ch.name}_{c}"] for c in CORNERS}
            per_corner[ch.name]["required"] = "yes" if ch.required else "no"
        else:
            single[ch.name] = status[ch.name]
    if tel is not None:
        for k, v in tel.meta.constants.items():
            single[k] = f"constant {v:g}"
    report["canonical"] = {"channels": single, "per_corner": per_corner}
    if tel is not None:
        t = tel.time
        report.update({
            "grid_rate_hz": _num(tel.meta.grid_rate_hz),
            "rows": len(tel.data),
            "duration_s": _num(t[-1] - t[0]) if t.size else 0.0,
            "segments": [list(s) for s in tel.meta.segments],
            "corners_usable": tel.corners,
            "unusable_corners": dict(tel.meta.unusable_corners),
            "laps": [{"lap": lap.lap, "t_start": lap.t_start, "duration_s": lap.duration,
                      "complete": lap.complete} for lap in tel.meta.laps],
            "constants": dict(tel.meta.constants),
        })
    else:
        report.update({"grid_rate_hz": None, "rows": 0, "duration_s": None, "segments": [],
                       "corners_usable": [], "unusable_corners": {}, "laps": [], "constants": {}})
    report["warnings"] = list(diag.warnings)
    report["info"] = list(diag.info)
    report["error"] = error
    return report
