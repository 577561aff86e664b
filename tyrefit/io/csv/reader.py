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

import io
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from ...exceptions import ChannelMissingError, FileFormatError, TimestampError, UnitError
from ..channel_map import ChannelMap
from .text import (MAX_COLUMNS, MAX_HEADER_LINE_BYTES, name_listing, row_length_error, scan_lines, split_line,
                       suggest, too_long)
from ..raw import RawChannel, RawRecording, entry_for
from ..schema import unit_of
from ..units import convert, same_unit

#: pandas < 3 needs float_precision="round_trip" to parse repr floats exactly; pandas 3 does by default
_PRECISION = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
#: how many lines are searched for the channel-name row of a MoTeC export
_HEADER_SEARCH_LINES = 200
#: at most this many characters are read while searching the header (the search stops there)
_HEADER_SEARCH_CHARS = 4 << 20
_PANDAS_FIELDS = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def is_motec(first_line: str) -> bool:
    """True when a CSV's first line is a MoTeC i2 export header."""
    start = first_line.lstrip().lstrip('"').lower()
    if not start.startswith("format"):
        return False
    try:
        fields = [f.strip().lower() for f in split_line(first_line)]
    except FileFormatError:
        return False
    return len(fields) >= 2 and fields[0] == "format" and "motec" in fields[1]


def first_text_line(head: bytes) -> str:
    """The first non-blank line of ``head`` (the first bytes of a CSV), decoded as UTF-8 with or without a BOM.

    Lines end at ``\\n``, ``\\r\\n`` or ``\\r``, as for :func:`read_csv`.
    """
    for line in io.StringIO(head.decode("utf-8-sig", "replace"), newline=""):
        if line.strip():
            return line.rstrip("\r\n")
    return ""


def _head_lines(path: Path) -> list[str]:
    """The lines before the data, read with bounded reads (BOM and line breaks stripped).

    A canonical CSV is read up to the line after its header row; a MoTeC export
    up to :data:`_HEADER_SEARCH_LINES` + 4 lines or :data:`_HEADER_SEARCH_CHARS`
    characters.  A line longer than :data:`MAX_HEADER_LINE_BYTES` is refused.
    """
    lines: list[str] = []
    chars = 0
    motec: bool | None = None
    header_at: int | None = None
    with open(path, encoding="utf-8-sig", errors="replace", newline="") as fh:
        while len(lines) < _HEADER_SEARCH_LINES + 4 and chars < _HEADER_SEARCH_CHARS:
            line = fh.readline(MAX_HEADER_LINE_BYTES + 2)
            if not line:
                break
            text = line.rstrip("\r\n")
            if len(text) > MAX_HEADER_LINE_BYTES or len(text.encode("utf-8", "replace")) > MAX_HEADER_LINE_BYTES:
                what = "header line" if not motec and header_at is None else "line"
                raise too_long(path, len(lines) + 1, MAX_HEADER_LINE_BYTES, what, "MAX_HEADER_LINE_BYTES")
            lines.append(text)
            chars += len(line)
            if motec is None and text.strip():
                motec = is_motec(text)
            if not motec and header_at is None and text.strip() and not text.startswith("#"):
                header_at = len(lines) - 1
            if not motec and header_at is not None and len(lines) >= header_at + 2:
                break
    return lines


class _Layout:
    """Where the parts of a CSV are: line indices (0-based) and parsed header pieces."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str | None] | None = None
        self.header_line = 0  #: line index of the channel-name row
        self.data_start = 0  #: first line index of the data
        self.provenance: dict[str, str] = {}
        self.format = "csv"
        #: line indices of the blank lines in the data (found by the line scan; at most _MAX_BLANK_LINES)
        self.blank_lines: list[np.ndarray] = []

    def line_of(self, row: int) -> int:
        """File line number (1-based) of data row ``row`` (0-based), skipping the blank lines."""
        if not self.blank_lines:
            return self.data_start + row + 1
        blank = np.sort(np.concatenate(self.blank_lines))
        # the j-th blank line (0-based) follows blank[j] - data_start - j data rows
        return self.data_start + row + 1 + int(np.count_nonzero(blank - self.data_start - np.arange(blank.size) <= row))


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
        raise FileFormatError(f"{path}: no header row found in the first {len(lines)} lines (only comments "
                              "or blank lines); a canonical CSV starts with a header row such as time,speed,...")
    lay.names = [n.strip() for n in split_line(lines[i], path, i + 1)]
    lay.header_line = i
    lay.data_start = i + 1
    if i + 1 < len(lines):
        row = split_line(lines[i + 1], path, i + 2) if lines[i + 1].strip() else []
        if row and not any(_is_number(f) for f in row) and any(f.strip() for f in row):
            if len(row) != len(lay.names):
                raise row_length_error(path, i + 2, len(row), lay)
            lay.units = [f.strip() or None for f in row]
            lay.data_start = i + 2
    return lay


def _motec_layout(path: Path, lines: list[str], time_col: str) -> _Layout:
    lay = _Layout()
    lay.format = "motec-csv"
    rows = [split_line(line, path, k + 1) if line.strip() else [] for k, line in enumerate(lines)]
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
    lay.header_line = name_row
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


def _read_table(path: Path, lay: _Layout) -> pd.DataFrame:
    names = lay.names
    try:
        df = pd.read_csv(
            path, header=None, names=list(range(len(names))), skiprows=lay.data_start,
            skip_blank_lines=True, comment=None, encoding_errors="replace", **_PRECISION,
            na_values=[""], keep_default_na=True, low_memory=False, index_col=False,
        )
    except pd.errors.EmptyDataError:
        return pd.DataFrame({i: pd.Series(dtype=float) for i in range(len(names))})
    except (pd.errors.ParserError, ValueError) as exc:
        m = _PANDAS_FIELDS.search(str(exc))
        if m:
            raise row_length_error(path, int(m.group(2)), int(m.group(3)), lay) from None
        text = str(exc).strip().removeprefix("Error tokenizing data. C error: ")
        raise FileFormatError(f"{path}: cannot parse the CSV data ({text}); check the file near the line "
                              "named, or re-export it") from None
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    return df


def _numeric(df: pd.DataFrame, i: int, name: str, path: Path, lay: _Layout) -> np.ndarray:
    col = df[i]
    if col.dtype.kind in "fiu":
        return col.to_numpy(dtype=float)
    if col.dtype.kind == "b":  # pandas reads a column of only True/False as booleans
        num, bad = col.astype(float), col.notna()
    else:
        num = pd.to_numeric(col, errors="coerce")
        bad = num.isna() & col.notna() & (col.astype(str).str.strip() != "")
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        value = str(col.iloc[row])
        shown = repr(value if len(value) <= 40 else value[:40] + "…")
        raise FileFormatError(
            f"{path}: column {name!r} holds a non-number {shown} at data row {row + 1} "
            f"(about line {lay.line_of(row)}); fix the value or leave the field empty (a missing value)"
        )
    return num.to_numpy(dtype=float)


def _check_time(t: np.ndarray, path: Path, name: str, lay: _Layout) -> None:
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        r = int(bad[0])
        raise TimestampError(f"{path}: time column {name!r} is empty or not a number at data row {r + 1} "
                             f"(about line {lay.line_of(r)})")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        what = "duplicated" if d[r - 1] == 0 else "goes backwards"
        raise TimestampError(
            f"{path}: time {what} at data row {r + 1} (about line {lay.line_of(r)}): "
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
    header_line = lay.header_line + 1
    if len(names) > MAX_COLUMNS:
        raise FileFormatError(
            f"{path}, line {header_line}: the header row names {len(names)} columns, more than the limit of "
            f"{MAX_COLUMNS} (tyrefit.io.csv.text.MAX_COLUMNS); export only the channels you need"
        )
    dup = sorted(n for n, k in Counter(names).items() if k > 1)
    if dup:
        raise FileFormatError(f"{path}, line {header_line}: duplicated column name(s) {dup[:10]} in the header "
                              "row; rename them")
    units = lay.units or [None] * len(names)
    ti = _find_column(names, time_col)
    if ti is None and motec:
        ti = _find_column(names, "Time")
    if ti is None:
        close = suggest(time_col, names)
        hint = f"closest: {', '.join(close)}; " if close else ""
        raise ChannelMissingError(
            f"{path}: no time column {time_col!r}; {hint}the header row (line {header_line}) names: "
            f"{name_listing(names, [time_col])}; set `time: {{column: NAME}}` in a channel map (--map)"
        )
    scan_lines(path, lay)
    df = _read_table(path, lay)
    if df.shape[1] > len(names):
        raise FileFormatError(f"{path}: data rows have {df.shape[1]} fields but the header row names "
                              f"{len(names)} columns")
    if len(df) == 0:
        raise FileFormatError(f"{path}: the CSV has a header but no data rows")
    t_raw = _numeric(df, ti, names[ti], path, lay)
    time_unit = cmap.time.unit or units[ti] or "s"
    if cmap.time.unit and units[ti] and not same_unit(cmap.time.unit, units[ti]):
        raise UnitError(f"{path}: time unit conflict: channel map says {cmap.time.unit!r}, "
                        f"the file's units row says {units[ti]!r}")
    t = convert(t_raw, names[ti], time_unit, "s", where=str(path))
    _check_time(t, path, names[ti], lay)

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
        v = _numeric(df, ci, names[ci], path, lay)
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
