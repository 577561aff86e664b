"""Text checks of a CSV file before pandas parses it: size limits, encodings, line and field counts.

Every check reads with bounded reads, so a file of any size or shape is refused in about the
time it takes to read it once: :func:`sniff_text` (encoding, binary content), the limits
:data:`MAX_HEADER_LINE_BYTES`, :data:`MAX_COLUMNS` and :data:`MAX_LINE_BYTES`, and
:func:`scan_lines` (NUL bytes, mixed line breaks, long lines, rows of the wrong width).
"""

from __future__ import annotations

import codecs
import csv as _csv
import difflib
import io
import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ...exceptions import FileFormatError

if TYPE_CHECKING:  # pragma: no cover
    from .reader import _Layout

MAX_HEADER_LINE_BYTES = 1 << 20
"""Longest line accepted before the data (bytes, line break not counted): comment
lines, MoTeC key/value lines, the channel-name row and the units row.  A header
of :data:`MAX_COLUMNS` names of 60 characters takes 250 KiB; a longer line is
refused before anything else is parsed."""

MAX_COLUMNS = 4096
"""Most columns a header row may name.  Logger exports hold tens to a few
hundred channels (a MoTeC i2 export of every logged channel: 300-600); past
this the file is refused before its data is parsed."""

MAX_LINE_BYTES = 1 << 20
"""Longest data line accepted (bytes, line break not counted).  A row of
:data:`MAX_COLUMNS` numbers of 24 characters takes 100 KiB; a longer line
(usually a file whose line breaks were lost) is refused, with its line number,
by a bounded scan before pandas parses the data."""

#: bytes read per step by the line scan (small enough for its temporaries to be reused, not mapped anew)
_SCAN_BLOCK = 256 << 10
_WHITESPACE = np.array([9, 10, 11, 12, 13, 32], dtype=np.uint8)
_MIB = 1 << 20


def split_line(line: str, path: Path | None = None, line_no: int = 0) -> list[str]:
    """The fields of one CSV line; FileFormatError (naming the line) when the csv module refuses it."""
    try:
        return next(_csv.reader([line]), [])
    except _csv.Error as exc:
        where = f"{path}, line {line_no}" if path is not None else "CSV line"
        if "field larger than field limit" in str(exc):
            raise FileFormatError(f"{where}: a field longer than {_csv.field_size_limit()} characters; no logger "
                                  "export has such fields: the file is damaged or not telemetry") from None
        raise FileFormatError(f"{where}: cannot be split into fields ({exc}); the file is damaged or is not "
                              "a CSV export: re-export it") from None

def too_long(path: Path, line_no: int, limit: int, what: str, name: str) -> FileFormatError:
    return FileFormatError(
        f"{path}, line {line_no}: {what} longer than {limit // _MIB} MiB (limit tyrefit.io.csv.text.{name}); "
        "no logger export has such lines: the file is damaged (line breaks lost?) or not telemetry"
    )

def suggest(wanted: str, available: list[str], n: int = 3) -> list[str]:
    """Closest names to ``wanted`` (case-insensitive difflib)."""
    lower = {a.lower(): a for a in available}
    return [lower[m] for m in difflib.get_close_matches(wanted.lower(), list(lower), n=n, cutoff=0.5)]


def name_listing(available: Sequence[str], wanted: Sequence[str] = (), limit: int = 10) -> str:
    """``available`` names for a message: the closest to any of ``wanted`` first, then the others in order.

    At most ``limit`` names are shown, then ``… and N more``; ``"none"`` when
    there is nothing.
    """
    available = list(available)
    close: list[str] = []
    for w in wanted:
        if len(close) >= limit:
            break
        close += [c for c in suggest(w, available) if c not in close]
    shown = close[:limit]
    if len(shown) < limit:
        taken = set(shown)
        shown += [a for a in available[: limit + len(taken)] if a not in taken][: limit - len(shown)]
    more = len(available) - len(shown)
    return (", ".join(shown) or "none") + (f" … and {more} more" if more > 0 else "")


def row_length_error(path: Path, line_no: int, found: int, lay: "_Layout") -> FileFormatError:
    expected = len(lay.names)
    fix = ("add the missing fields (an empty field, as in 1.0,,2.0, is a missing value) or delete the row"
           if found < expected else "delete the extra fields or name them in the header row")
    return FileFormatError(
        f"{path}, line {line_no}: {found} field{'' if found == 1 else 's'}, but the header row "
        f"(line {lay.header_line + 1}) names {expected} columns; {fix}"
    )


#: lines holding a double quote inside an unquoted field that are re-split before the file is refused

_MAX_RESPLIT = 10_000
#: blank data lines remembered for exact line numbers in messages (past this, numbers are approximate)
_MAX_BLANK_LINES = 100_000


class _LineScan:
    """Checks the lines of a CSV block by block, with numpy (see :func:`scan_lines`)."""

    def __init__(self, path: Path, lay: "_Layout", eol: int) -> None:
        self.path = path
        self.lay = lay
        self.eol = eol
        self.resplit = 0
        self.n_blank = 0

    def _line_of(self, ends: np.ndarray, line0: int, pos: int) -> int:
        return line0 + int(np.searchsorted(ends, pos)) + 1

    def check(self, buf: bytes, line0: int, final: bool) -> tuple[int, int]:
        """Check the complete lines of ``buf`` (file line index ``line0`` first).

        Returns (lines checked, bytes they take); with ``final`` a last line
        without a line break counts as complete.
        """
        arr = np.frombuffer(buf, dtype=np.uint8)
        ends = np.flatnonzero(arr == self.eol)
        used = int(ends[-1]) + 1 if ends.size else 0
        if final and used < len(buf):
            ends = np.append(ends, len(buf))
            used = len(buf)
        if not ends.size:
            return 0, 0
        a = arr[:used]
        starts = np.empty_like(ends)
        starts[0] = 0
        starts[1:] = ends[:-1] + 1
        path = self.path
        nul = np.flatnonzero(a == 0) if b"\0" in buf else ()
        if len(nul):
            raise FileFormatError(f"{path}, line {self._line_of(ends, line0, int(nul[0]))}: NUL byte (binary "
                                  "data) in the text; the file is damaged: re-export it")
        if self.eol == 10:
            cr = np.flatnonzero(a == 13) if b"\r" in buf else np.empty(0, dtype=np.intp)
            stray = cr[(cr + 1 < len(a)) & (a[np.minimum(cr + 1, len(a) - 1)] != 10)]
        else:
            stray = np.flatnonzero(a == 10)
        if stray.size:
            char = "carriage return (\\r)" if self.eol == 10 else "line feed (\\n)"
            raise FileFormatError(
                f"{path}, line {self._line_of(ends, line0, int(stray[0]))}: a stray {char} inside the line: "
                "the file mixes line-break styles; re-export it or remove the stray character"
            )
        first = max(self.lay.data_start - line0, 0)
        if first >= ends.size:
            return int(ends.size), used
        lengths = ends[first:] - starts[first:]
        if b"\r" in buf:
            lengths -= ((lengths > 0) & (a[np.maximum(ends[first:] - 1, 0)] == 13)).astype(lengths.dtype)
        long = np.flatnonzero(lengths > MAX_LINE_BYTES)
        if long.size:
            raise too_long(path, line0 + first + int(long[0]) + 1, MAX_LINE_BYTES, "data line", "MAX_LINE_BYTES")
        full = lengths > 0
        self._remember_blank(np.flatnonzero(~full) + first + line0)
        lines = np.flatnonzero(full) + first  # the non-empty data lines
        if not lines.size:
            return int(ends.size), used
        l_starts, l_ends = starts[lines], ends[lines]
        quotes = np.flatnonzero(a == 34) if b'"' in buf else ()
        if len(quotes):
            # a comma inside a quoted field has an odd number of quotes before it on its line
            commas = np.flatnonzero(a[l_starts[0]:] == 44) + l_starts[0]
            q_start = np.searchsorted(quotes, l_starts)[np.searchsorted(l_ends, commas)]
            commas = commas[(np.searchsorted(quotes, commas) - q_start) % 2 == 0]
            fields = np.searchsorted(commas, l_ends) - np.searchsorted(commas, l_starts) + 1
        else:
            # each segment runs to the next non-empty line: the empty lines between hold no comma;
            # 16-bit sums are exact while every line is shorter than 65535 bytes
            wide = np.uint16 if int(lengths.max()) < 0xFFFF else np.uint32
            fields = np.add.reduceat((a == 44).view(np.uint8), l_starts, dtype=wide).astype(np.int64) + 1
        expected = len(self.lay.names)
        wrong = np.flatnonzero(fields != expected)
        if not wrong.size:
            return int(ends.size), used
        text = np.flatnonzero(~np.isin(a, _WHITESPACE))
        blank = np.searchsorted(text, l_starts[wrong]) == np.searchsorted(text, l_ends[wrong])
        self._remember_blank(lines[wrong[blank]] + line0)
        for w in wrong[~blank]:
            line_no = line0 + int(lines[w]) + 1
            line = buf[int(l_starts[w]):int(l_ends[w])].rstrip(b"\r")
            found = int(fields[w])
            if b'"' in line:
                found = len(split_line(line.decode("utf-8", "replace"), path, line_no))
                if found == expected:
                    self.resplit += 1
                    if self.resplit > _MAX_RESPLIT:
                        raise FileFormatError(
                            f"{path}, line {line_no}: more than {_MAX_RESPLIT} lines hold a double quote inside "
                            "an unquoted field; a CSV export quotes whole fields only: re-export the file"
                        )
                    continue
            raise row_length_error(path, line_no, found, self.lay)
        return int(ends.size), used

    def _remember_blank(self, lines: np.ndarray) -> None:
        room = _MAX_BLANK_LINES - self.n_blank
        if lines.size and room > 0:
            self.lay.blank_lines.append(lines[:room])
            self.n_blank += min(int(lines.size), room)


def scan_lines(path: Path, lay: "_Layout") -> None:
    """Check every line of the file before pandas parses it, reading :data:`_SCAN_BLOCK` bytes at a time.

    Refused, naming the first such line: a NUL byte, a stray carriage return
    (mixed line breaks), a data line longer than :data:`MAX_LINE_BYTES`, and a
    non-blank data line with more or fewer fields than the header row.  Fields
    are counted as the commas outside double quotes plus one; a line whose
    count differs is split with the csv module before it is refused.  Lines end
    at ``\\n`` (or ``\\r\\n``), or at ``\\r`` in a file without any ``\\n`` in
    its first block.
    """
    try:
        with open(path, "rb") as fh:
            block = fh.read(_SCAN_BLOCK)
            scan = _LineScan(path, lay, 10 if (b"\n" in block or b"\r" not in block) else 13)
            carry = b""
            line0 = 0
            while block:
                buf = carry + block if carry else block
                block = fh.read(_SCAN_BLOCK)
                n_lines, used = scan.check(buf, line0, final=not block)
                line0 += n_lines
                carry = buf[used:]
                if line0 >= lay.data_start and len(carry.rstrip(b"\r")) > MAX_LINE_BYTES:
                    raise too_long(path, line0 + 1, MAX_LINE_BYTES, "data line", "MAX_LINE_BYTES")
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None

_WIDE_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32", "little-endian"), (codecs.BOM_UTF32_BE, "UTF-32", "big-endian"),
    (codecs.BOM_UTF16_LE, "UTF-16", "little-endian"), (codecs.BOM_UTF16_BE, "UTF-16", "big-endian"),
)


def wide_encoding(head: bytes) -> tuple[str, str] | None:
    """(``iconv`` encoding name, description) when ``head`` is UTF-16 or UTF-32 text, else None.

    Recognised by a byte-order mark or, without one, by the NUL bytes of ASCII
    characters: every other byte (UTF-16) or three bytes in four (UTF-32).
    """
    for bom, name, order in _WIDE_BOMS:
        if head.startswith(bom):
            return name, f"{name} text ({order}, with a byte-order mark)"
    sample = head[:4096]
    sample = sample[: len(sample) - len(sample) % 4]
    if len(sample) < 8:
        return None
    nul = (np.frombuffer(sample, dtype=np.uint8).reshape(-1, 4) == 0).mean(axis=0)
    even, odd = (nul[0] + nul[2]) / 2, (nul[1] + nul[3]) / 2
    if min(nul[1:]) > 0.9 and nul[0] < 0.1:
        found = "UTF-32LE", "UTF-32 text (little-endian, no byte-order mark)"
    elif min(nul[:3]) > 0.9 and nul[3] < 0.1:
        found = "UTF-32BE", "UTF-32 text (big-endian, no byte-order mark)"
    elif odd > 0.5 and even < 0.1:
        found = "UTF-16LE", "UTF-16 text (little-endian, no byte-order mark)"
    elif even > 0.5 and odd < 0.1:
        found = "UTF-16BE", "UTF-16 text (big-endian, no byte-order mark)"
    else:
        return None
    text = sample.decode(found[0], "replace")
    printable = sum(ch.isprintable() or ch in "\t\r\n" for ch in text)
    return found if printable >= 0.9 * len(text) else None


def sniff_text(path: Path, head: bytes) -> None:
    """Raise :class:`FileFormatError` unless ``head`` (the first bytes) looks like CSV text.

    UTF-8 with or without a byte-order mark is accepted; UTF-16 and UTF-32 are
    refused with the command that converts them.
    """
    wide = wide_encoding(head)
    if wide is not None:
        enc, what = wide
        out = path.with_name(f"{path.stem}-utf8.csv")
        raise FileFormatError(
            f"{path}: the file is {what}; tyrefit reads CSV as UTF-8: convert it with "
            f"`iconv -f {enc} -t UTF-8 {shlex.quote(str(path))} > {shlex.quote(str(out))}` or re-export it as UTF-8"
        )
    head = head.removeprefix(codecs.BOM_UTF8)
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
    lines = [ln for ln in io.StringIO(text, newline="") if ln.strip() and not ln.startswith("#")]
    if not lines:
        raise FileFormatError(f"{path}: no CSV header row (only comments or blank lines)")
    if "," not in lines[0]:
        raise FileFormatError(
            f"{path}: not an MCAP or CSV file: the first line has no comma-separated fields "
            f"({lines[0].strip()[:60]!r})"
        )
