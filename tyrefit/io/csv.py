"""CSV readers: the canonical CSV and MoTeC i2 CSV exports.

Canonical CSV
    optional leading comment lines ``# key: value`` (provenance, written by
    :func:`tyrefit.io.writers.write_csv`; any other ``#`` line is skipped), a
    header row of canonical names (``time, speed, fx_FL, ...``), an optional
    units row (a row where no field is a number, e.g. ``s,m/s,N``), then the
    data; an empty field is a missing value.  Without a units row the canonical
    units are assumed.
MoTeC i2 CSV export
    a header block of key/value lines (``"Format","MoTeC CSV File"``,
    ``"Venue","..."``, ``"Sample Rate","100","Hz"``, ...), blank lines, a
    channel-name row starting with the time column (``Time``), a units row,
    blank lines, then the data (all fields usually quoted).  The header block
    is kept as provenance.

Both are read into a :class:`~tyrefit.io.raw.RawRecording`: every column
becomes a channel on the time column's stamps; NaN marks a missing value.
"""

from __future__ import annotations

import csv as _csv
import difflib
import io
from pathlib import Path

import numpy as np
import pandas as pd

from ..exceptions import ChannelMissingError, FileFormatError, TimestampError, UnitError
from .channel_map import ChannelMap
from .raw import RawChannel, RawRecording, entry_for
from .schema import unit_of
from .units import convert, same_unit

#: pandas < 3 needs float_precision="round_trip" to parse repr floats exactly; pandas 3 does by default
_PRECISION = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
#: how many lines are searched for the channel-name row of a MoTeC export
_HEADER_SEARCH_LINES = 200


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _split(line: str) -> list[str]:
    return next(_csv.reader([line]))


def is_motec(first_line: str) -> bool:
    """True when a CSV's first line is a MoTeC i2 export header."""
    fields = [f.strip().lower() for f in _split(first_line)] if first_line.strip() else []
    return len(fields) >= 2 and fields[0] == "format" and "motec" in fields[1]


def _head_lines(path: Path) -> list[str]:
    lines = []
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        for _ in range(_HEADER_SEARCH_LINES + 4):
            line = fh.readline()
            if not line:
                break
            lines.append(line.rstrip("\r\n"))
    return lines


class _Layout:
    """Where the parts of a CSV are: line indices (0-based) and parsed header pieces."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str | None] | None = None
        self.data_start = 0  #: first line index of the data
        self.provenance: dict[str, str] = {}
        self.format = "csv"


def _canonical_layout(path: Path, lines: list[str]) -> _Layout:
    lay = _Layout()
    i = 0
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        text = lines[i].lstrip("#").strip()
        if ":" in text:
            key, _, value = text.partition(":")
            lay.provenance[key.strip()] = value.strip()
        i += 1
    if i >= len(lines):
        raise FileFormatError(f"{path}: no header row found (the file holds only comments or blank lines)")
    lay.names = [n.strip() for n in _split(lines[i])]
    lay.data_start = i + 1
    if i + 1 < len(lines):
        row = _split(lines[i + 1]) if lines[i + 1].strip() else []
        if row and not any(_is_number(f) for f in row) and any(f.strip() for f in row):
            lay.units = [f.strip() or None for f in row]
            lay.data_start = i + 2
    return lay


def _motec_layout(path: Path, lines: list[str], time_col: str) -> _Layout:
    lay = _Layout()
    lay.format = "motec-csv"
    rows = [_split(line) if line.strip() else [] for line in lines]
    name_row = None
    for i, row in enumerate(rows):
        if len(row) >= 2 and row[0].strip().lower() == time_col.lower():
            name_row = i
            break
    if name_row is None:  # a row followed by a same-length row followed by numbers
        for i in range(len(rows) - 2):
            if len(rows[i]) >= 2 and len(rows[i + 1]) == len(rows[i]):
                nxt = next((r for r in rows[i + 2:] if r), [])
                if nxt and all(_is_number(f) for f in nxt if f.strip()):
                    name_row = i
                    break
    if name_row is None:
        raise FileFormatError(
            f"{path}: MoTeC CSV export without a channel-name row starting with {time_col!r} "
            f"in the first {_HEADER_SEARCH_LINES} lines; set `time: {{column: NAME}}` in the channel map"
        )
    for row in rows[:name_row]:
        if len(row) >= 2 and row[0].strip():
            # "Key","Value"[,"unit"] possibly followed by a second pair in columns 4..6
            lay.provenance[row[0].strip()] = " ".join(f.strip() for f in row[1:3] if f.strip())
            if len(row) >= 6 and row[4].strip():
                lay.provenance[row[4].strip()] = " ".join(f.strip() for f in row[5:7] if f.strip())
    lay.names = [n.strip() for n in rows[name_row]]
    units_row = rows[name_row + 1] if name_row + 1 < len(rows) else []
    if units_row and not any(_is_number(f) for f in units_row if f.strip()):
        lay.units = [f.strip() or None for f in units_row] + [None] * (len(lay.names) - len(units_row))
        lay.data_start = name_row + 2
    else:
        lay.data_start = name_row + 1
    return lay


def _find_column(names: list[str], wanted: str) -> int | None:
    if wanted in names:
        return names.index(wanted)
    low = [n.lower() for n in names]
    if low.count(wanted.lower()) == 1:
        return low.index(wanted.lower())
    return None


def suggest(wanted: str, available: list[str], n: int = 3) -> list[str]:
    """Closest names to ``wanted`` (case-insensitive difflib)."""
    lower = {a.lower(): a for a in available}
    return [lower[m] for m in difflib.get_close_matches(wanted.lower(), list(lower), n=n, cutoff=0.5)]


def _read_table(path: Path, lay: _Layout) -> pd.DataFrame:
    names = lay.names
    try:
        df = pd.read_csv(
            path, header=None, names=list(range(len(names))), skiprows=lay.data_start,
            skip_blank_lines=True, comment=None, **_PRECISION,
            na_values=[""], keep_default_na=True, low_memory=False, index_col=False,
        )
    except pd.errors.EmptyDataError:
        return pd.DataFrame({i: pd.Series(dtype=float) for i in range(len(names))})
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise FileFormatError(f"{path}: cannot parse the CSV data: {str(exc).strip()}") from None
    return df


def _numeric(df: pd.DataFrame, i: int, name: str, path: Path, first_line: int) -> np.ndarray:
    col = df[i]
    if col.dtype.kind in "fiu":
        return col.to_numpy(dtype=float)
    num = pd.to_numeric(col, errors="coerce")
    bad = num.isna() & col.notna() & (col.astype(str).str.strip() != "")
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise FileFormatError(
            f"{path}: column {name!r} holds a non-number {str(col.iloc[row])!r} at data row {row + 1} "
            f"(about line {first_line + row + 1})"
        )
    return num.to_numpy(dtype=float)


def _check_time(t: np.ndarray, path: Path, name: str, first_line: int) -> None:
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        r = int(bad[0])
        raise TimestampError(f"{path}: time column {name!r} is empty or not a number at data row {r + 1} "
                             f"(about line {first_line + r + 1})")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        what = "duplicated" if d[r - 1] == 0 else "goes backwards"
        raise TimestampError(
            f"{path}: time {what} at data row {r + 1} (about line {first_line + r + 1}): "
            f"t = {float(t[r])!r} s after t = {float(t[r - 1])!r} s; timestamps must increase strictly"
        )


def read_csv(path: str | Path, cmap: ChannelMap) -> RawRecording:
    """Read a canonical or MoTeC CSV file into a :class:`RawRecording` (units not converted yet)."""
    path = Path(path)
    lines = _head_lines(path)
    first = next((ln for ln in lines if ln.strip()), "")
    motec = is_motec(first)
    time_col = cmap.time.column or "time"
    if motec:
        lay = _motec_layout(path, lines, "Time" if time_col == "time" else time_col)
    else:
        lay = _canonical_layout(path, lines)
    names = lay.names
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise FileFormatError(f"{path}: duplicated column name(s) {dup} in the header row; rename them")
    units = lay.units or [None] * len(names)
    df = _read_table(path, lay)
    if df.shape[1] > len(names):
        raise FileFormatError(f"{path}: data rows have {df.shape[1]} fields but the header row names "
                              f"{len(names)} columns")
    ti = _find_column(names, time_col)
    if ti is None and motec:
        ti = _find_column(names, "Time")
    if ti is None:
        close = suggest(time_col, names)
        hint = f"closest: {', '.join(close)}; " if close else ""
        raise ChannelMissingError(
            f"{path}: no time column {time_col!r}; {hint}columns: {_listing(names)}; "
            "set `time: {column: NAME}` in a channel map (--map)"
        )
    if len(df) == 0:
        raise FileFormatError(f"{path}: the CSV has a header but no data rows")
    t_raw = _numeric(df, ti, names[ti], path, lay.data_start)
    time_unit = cmap.time.unit or units[ti] or "s"
    if cmap.time.unit and units[ti] and not same_unit(cmap.time.unit, units[ti]):
        raise UnitError(f"{path}: time unit conflict: channel map says {cmap.time.unit!r}, "
                        f"the file's units row says {units[ti]!r}")
    t = convert(t_raw, names[ti], time_unit, "s", where=str(path))
    _check_time(t, path, names[ti], lay.data_start)

    rec = RawRecording(source=str(path), format=lay.format, provenance=lay.provenance,
                       channel_map=cmap.label)
    used: dict[int, str] = {ti: "time"}
    for name, src in cmap.entries.items():
        if src is None or src.column is None:
            continue
        ci = _find_column(names, src.column)
        if ci is None or ci in used:
            continue
        file_unit = units[ci] if ci < len(units) else None
        unit, origin = _pick_unit(name, src.unit, file_unit, path)
        v = _numeric(df, ci, names[ci], path, lay.data_start)
        rec.channels[name] = RawChannel(name, names[ci], unit, t, v, origin)
        used[ci] = name
    for ci, col in enumerate(names):
        if ci == ti:
            rec.entries.append(entry_for(col, "column", t, None, units[ti] or "s", "time"))
            continue
        if ci in used:
            v = rec.channels[used[ci]].v
        else:
            c = df[ci]
            v = pd.to_numeric(c, errors="coerce").to_numpy(dtype=float) if c.dtype.kind not in "fiu" \
                else c.to_numpy(dtype=float)
        declared = (units[ci] if ci < len(units) else None) or ""
        if ci in used:
            declared = rec.channels[used[ci]].unit or unit_of(used[ci])
        rec.entries.append(entry_for(col, "column", t, v, declared, used.get(ci, "")))
    return rec


def _pick_unit(name: str, map_unit: str | None, file_unit: str | None, path: Path) -> tuple[str | None, str]:
    if map_unit and file_unit and not same_unit(map_unit, file_unit):
        raise UnitError(
            f"{path}: unit conflict for {name}: the channel map says {map_unit!r}, the file's units row "
            f"says {file_unit!r}; remove `unit:` from the map entry or fix it"
        )
    if map_unit:
        return map_unit, "channel map"
    if file_unit:
        return file_unit, "units row"
    return None, ""


def _listing(names: list[str], limit: int = 30) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def sniff_text(path: Path, head: bytes) -> None:
    """Raise :class:`FileFormatError` unless ``head`` (the first bytes) looks like CSV text."""
    if b"\x00" in head:
        raise FileFormatError(f"{path}: not an MCAP or CSV file (binary content, no MCAP magic bytes)")
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a multi-byte char cut at the end of the sample
            try:
                text = head.decode("latin-1")
            except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes everything
                raise FileFormatError(f"{path}: not an MCAP or CSV file (not text)") from None
        else:
            text = head[: exc.start].decode("utf-8")
    lines = [ln for ln in io.StringIO(text) if ln.strip() and not ln.startswith("#")]
    if not lines:
        raise FileFormatError(f"{path}: no CSV header row (only comments or blank lines)")
    if "," not in lines[0]:
        raise FileFormatError(
            f"{path}: not an MCAP or CSV file: the first line has no comma-separated fields "
            f"({lines[0].strip()[:60]!r})"
        )
