"""The work of one batch task: load one recording, fit it (and diagnose it), return plain rows.

:func:`fit_recording` runs on a Dask worker.  It reads the recording from the path it is given
(the workers see the same storage as the client) and returns only small plain data: one row per
corner, the parameter YAML as text (the client writes it), and the worker's peak memory.  Any
failure a user can meet becomes a row with the error message; anything else (a bug, a worker that
died) reaches the client as the task's error, and the engine makes that the row.
"""

from __future__ import annotations

import os
import resource
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import TyrefitError, TyrefitWarning
from ..io.schema import CORNERS

#: the provenance keys read as the recording's metadata (first one present wins), by column
META_KEYS = {
    "track": ("track", "circuit", "venue", "track_name"),
    "date": ("date", "datetime", "start_time", "session_date", "recorded"),
    "car": ("car", "vehicle", "chassis", "car_name"),
    "session": ("session", "session_type", "run", "session_name"),
    "compound": ("compound", "tyre_compound", "tire_compound", "tyre", "tire"),
}
#: the model parameters the table carries, each with its standard error
PARAMETERS = ("p1", "p2", "p3")
#: longest provenance value copied into the table (longer ones are summaries, not metadata)
MAX_META_CHARS = 120


@dataclass(frozen=True)
class TaskOptions:
    """What every task of a batch is given (plain and picklable; part of the resume key)."""

    channel_map: str | None = None
    diagnose: bool = False
    #: car description YAML (docs/car.md): derive the wheel inputs a recording lacks before fitting
    car: str | None = None
    #: sha256 of the car file (set by the engine, so an edited car file refits every recording)
    car_sha256: str | None = None

    def to_dict(self) -> dict:
        return {"channel_map": self.channel_map, "diagnose": self.diagnose, "car": self.car,
                "car_sha256": self.car_sha256}


def recording_metadata(tel) -> dict:
    """The metadata columns of a loaded recording: track, date, car, session, compound, the ambient and
    track temperature (the channel's mean, else the constant the loader used) and the other provenance."""
    prov = {str(k).lower(): str(v) for k, v in tel.meta.provenance.items()}
    out: dict = {}
    used: set[str] = set()
    for column, keys in META_KEYS.items():
        key = next((k for k in keys if prov.get(k)), None)
        out[column] = prov[key] if key else None
        used.update(keys)
    for name in ("ambient_temp", "track_temp"):
        if name in tel.data.columns:
            out[f"{name}_C"] = float(tel.data[name].mean())
            out[f"{name}_from"] = "channel mean"
        else:
            value = tel.meta.constants.get(name)
            out[f"{name}_C"] = None if value is None else float(value)
            out[f"{name}_from"] = "constant" if value is not None else None
    for k, v in prov.items():
        if k not in used and len(v) <= MAX_META_CHARS:
            out[f"meta_{k}"] = v
    return out


def _peak_rss_mb() -> float:
    """This process's peak resident memory so far [MB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _laps_text(laps: list[int]) -> str:
    if not laps:
        return ""
    if laps == list(range(laps[0], laps[-1] + 1)):
        return f"{laps[0]}-{laps[-1]}" if len(laps) > 1 else str(laps[0])
    return ",".join(str(v) for v in laps)


def _params_text(result) -> str:
    """The parameter YAML of ``result``, the text :func:`tyrefit.params.write` writes (the client writes
    it into the batch folder)."""
    return result.fitted.with_command("tyrefit batch").dumps()


def _corner_rows(result, diagnosis) -> list[dict]:
    rows = []
    for corner in CORNERS:
        if corner in result.corners:
            cf = result.corners[corner]
            row = {"corner": corner, "status": "ok", "error": None, "rmse_C": float(cf.rmse),
                   "converged": bool(cf.converged), "fit_message": cf.message}
            for name in PARAMETERS:
                e = cf.params[name] if name in cf.params else None
                row[name] = None if e is None else float(e.value)
                row[f"{name}_stderr"] = None if e is None or e.stderr is None else float(e.stderr)
            row["carcass0_C"] = float(cf.initial_states[0]["carcass_temp_C"])
            if diagnosis is not None and corner in diagnosis.corners:
                d = diagnosis.corners[corner].to_dict()
                top = d["candidates"][0] if d["candidates"] else None
                row.update(verdict=d["verdict"], top_candidate=None if top is None else top["name"],
                           top_candidate_p=None if top is None else top["p_value_corrected"])
            rows.append(row)
        elif corner in result.skipped:
            rows.append({"corner": corner, "status": "skipped", "error": result.skipped[corner]})
    return rows


def fit_recording(path: str, sha256: str, options: TaskOptions) -> dict:
    """Fit one recording (a Dask task).  Returns ``{"rows", "params_yaml", "peak_rss_mb", "seconds",
    "worker_pid"}``; a recording that cannot be loaded or fitted returns one row with its error."""
    from ..derived_fit import fit_recordings, load_recordings

    t0 = time.perf_counter()
    base = {"path": path, "recording": Path(path).name, "sha256": sha256}
    params_yaml = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TyrefitWarning)  # kept in meta.warnings and counted below
            recorded = load_recordings([path], options.channel_map, derived=options.car is not None)
            run = fit_recordings(recorded, car=options.car)
            tel, result = run.telemetry[0], run.result
            diagnosis = None
            if options.diagnose:
                from ..diagnostics import diagnose

                diagnosis = diagnose(tel, result)
        meta = recording_metadata(tel)
        laps = list(result.laps)
        common = {**base, **meta, "laps_used": _laps_text(laps), "n_laps": len(laps),
                  "n_warnings": len(tel.meta.warnings), "sha256": tel.meta.sha256 or sha256}
        rows = [{**common, **r} for r in _corner_rows(result, diagnosis)]
        params_yaml = _params_text(result)
    except TyrefitError as exc:
        rows = [{**base, "corner": None, "status": "failed", "error": f"{type(exc).__name__}: {exc}"}]
    except MemoryError:
        rows = [{**base, "corner": None, "status": "failed", "error": "out of memory on the worker"}]
    seconds = time.perf_counter() - t0
    for r in rows:
        r["seconds"] = seconds
    return {"rows": rows, "params_yaml": params_yaml, "peak_rss_mb": _peak_rss_mb(), "seconds": seconds,
            "worker_pid": os.getpid()}
