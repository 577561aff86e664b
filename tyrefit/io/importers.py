"""Importers: a game's or a logger's own capture turned into the canonical MCAP layout.

``import_file(kind, path, out)`` reads the capture with the readers of the registered game ``kind``
(:class:`~tyrefit.io.games.Game`), converts units, and
writes every channel on its own time stamps (nothing resampled, nothing cut: the loader of the
written file decides that, as for any recording).  The file's provenance names the source, the
reader and, per channel, where it came from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..exceptions import FileFormatError
from .align import convert_units
from .games import game, games
from .loader import _open_check, sha256_of
from .raw import Diagnostics, RawRecording


def raw_frame(rec: RawRecording) -> pd.DataFrame:
    """The channels of a recording on the union of their time stamps (NaN where a channel has no value)."""
    times = np.unique(np.concatenate([ch.t for ch in rec.channels.values()]))
    out = {"time": times}
    for name, ch in rec.channels.items():
        col = np.full(times.size, np.nan)
        col[np.searchsorted(times, ch.t)] = ch.v
        out[name] = col
    return pd.DataFrame(out)


def import_file(kind: str, path: str | Path, out: str | Path) -> tuple[Path, list[str]]:
    """Convert a capture of the game ``kind`` to canonical MCAP at ``out``; the path and the warnings."""
    from .writers import write_mcap

    found = game(kind)
    if found is None:
        raise FileFormatError(f"unknown capture kind {kind!r}; tyrefit imports: {', '.join(g.name for g in games())}")
    path = Path(path)
    candidates = sorted(found.readers, key=lambda r: -r.priority)
    head = _open_check(path)
    reader = next((r for r in candidates if r.recognise(path, head)), None)
    if reader is None:
        raise FileFormatError(f"{path}: not a {kind} capture ({' or '.join(r.description for r in candidates)}); "
                              f"{found.made_by}")
    diag = Diagnostics()
    rec = reader.read(path, None, diag)
    convert_units(rec)
    meta = dict(rec.provenance)
    meta.update({"imported_from": str(path), "imported_sha256": sha256_of(path), "importer": kind})
    meta.update({f"source.{name}": ch.source for name, ch in rec.channels.items()})
    write_mcap(raw_frame(rec), out, metadata=meta)
    return Path(out), diag.warnings


__all__ = ["import_file", "raw_frame"]
