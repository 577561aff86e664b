"""Fuzzing the CSV reader: mutated copies of the bundled lap must load or raise a TyrefitError.

The inputs start from ``telemetry/lap.csv`` (its first seconds, as a canonical
CSV and as a MoTeC export written from them, and the whole file) and are
mutated the ways files get damaged: flipped bytes, truncation, deleted or
duplicated lines, inserted separators and line breaks, junk text, NUL bytes,
byte-order marks, a re-encoding to UTF-16.  Whatever comes out,
:func:`tyrefit.io.load` must return a :class:`Telemetry` or raise a
:class:`TyrefitError` with a short message, within the deadline.
"""

from __future__ import annotations

import codecs
import io
import warnings
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tyrefit.exceptions import TyrefitError, TyrefitWarning
from tyrefit.io import Telemetry, load, write_motec_csv

LAP = Path(__file__).resolve().parents[2] / "telemetry" / "lap.csv"
#: data rows of the bundled lap kept in the small inputs (3 s at 100 Hz)
ROWS = 300
#: data rows of the whole bundled lap
WHOLE_ROWS = sum(1 for ln in LAP.read_bytes().splitlines() if ln.strip() and not ln.startswith(b"#")) - 1
SETTINGS = settings(max_examples=100, deadline=5000, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

SEPARATORS = [b",", b",,", b";", b"\t", b"\n", b"\r", b"\r\n", b"\n\n", b'"', b'",', b"#", b" "]
TOKENS = [b"", b"nan", b"NaN", b"inf", b"-inf", b"1e999", b"-", b"abc", b"1,5", b"0x1F", b"1.0.0", b"\xc3\xa9",
          b"\xff\xfe", b'"1.0"', b"time", b"Time", b"Format", b"MoTeC CSV File", b"\\N", b"  "]
BOMS = [codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE, codecs.BOM_UTF32_LE]


def build_bases(folder: Path) -> dict[str, bytes]:
    """The inputs mutated: the lap's first :data:`ROWS` rows (canonical, MoTeC export) and the whole lap."""
    whole = LAP.read_bytes()
    lines = whole.splitlines(keepends=True)
    header = next(i for i, ln in enumerate(lines) if not ln.startswith(b"#"))
    small = b"".join(lines[: header + 1 + ROWS])
    motec = write_motec_csv(pd.read_csv(io.BytesIO(small), comment="#"), folder / "motec.csv")
    return {"canonical": small, "motec": motec.read_bytes(), "whole": whole}


def _position(draw: st.DrawFn, data: bytearray) -> int:
    """A byte offset, often in the header (the first 1500 bytes), else anywhere."""
    top = len(data)
    return draw(st.one_of(st.integers(0, min(top, 1500)), st.integers(0, top)))


def _line_bounds(data: bytearray, index: int) -> tuple[int, int]:
    """Start and end (after its line break) of line ``index`` (modulo the number of lines)."""
    index %= data.count(b"\n") + 1
    start = 0
    for _ in range(index):
        start = data.index(b"\n", start) + 1
    stop = data.find(b"\n", start)
    return start, len(data) if stop < 0 else stop + 1


def _flip(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Flip some bits of one byte."""
    if data:
        pos = min(_position(draw, data), len(data) - 1)
        data[pos] ^= draw(st.integers(1, 255))
    return data


def _truncate(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Cut the file off (anywhere, even inside a line or a UTF-8 character)."""
    return data[: _position(draw, data)]


def _delete_line(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Delete one line (the header, a comment, a units row or a data row)."""
    start, stop = _line_bounds(data, draw(st.integers(0, 10_000)))
    return data[:start] + data[stop:]


def _duplicate_line(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Repeat one line one to three times."""
    start, stop = _line_bounds(data, draw(st.integers(0, 10_000)))
    return data[:stop] + data[start:stop] * draw(st.integers(1, 3)) + data[stop:]


def _insert(draw: st.DrawFn, data: bytearray, piece: bytes) -> bytearray:
    """Insert ``piece`` at a :func:`_position`."""
    pos = _position(draw, data)
    return data[:pos] + piece + data[pos:]


def _separator(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Insert a field separator, line break, quote or comment sign."""
    return _insert(draw, data, draw(st.sampled_from(SEPARATORS)))


def _junk(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Insert random bytes, random text or a tricky token."""
    piece = draw(st.one_of(st.binary(max_size=40), st.text(max_size=40).map(str.encode),
                           st.sampled_from(TOKENS)))
    return _insert(draw, data, piece)


def _replace_field(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Replace one field of one line with a tricky token."""
    start, stop = _line_bounds(data, draw(st.integers(0, 10_000)))
    fields = bytes(data[start:stop]).rstrip(b"\r\n").split(b",")
    fields[draw(st.integers(0, len(fields) - 1))] = draw(st.sampled_from(TOKENS))
    return data[:start] + b",".join(fields) + b"\n" + data[stop:]


def _header_index(data: bytearray) -> int:
    """Line index of the header row: the first line that is not a comment (canonical) or starts with "Time"."""
    lines = bytes(data).split(b"\n")
    return next((i for i, ln in enumerate(lines) if ln.startswith(b'"Time"')),
                next((i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith(b"#")), 0))


def _move_column(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Move one column (the same field of every line from the header on) to another place."""
    lines = bytes(data).split(b"\n")
    top = _header_index(data)
    width = len(lines[top].split(b","))
    src, dst = draw(st.integers(0, width - 1)), draw(st.integers(0, width - 1))
    for i in range(top, len(lines)):
        fields = lines[i].split(b",")
        if len(fields) == width:
            fields.insert(dst, fields.pop(src))
            lines[i] = b",".join(fields)
    return bytearray(b"\n".join(lines))


def _units_row(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Insert a units-like row (no numbers, any width) after the header row."""
    lines = bytes(data).split(b"\n")
    top = _header_index(data)
    units = draw(st.lists(st.sampled_from([b"s", b"m/s", b"km/h", b"N", b"kN", b"C", b"K", b"deg", b"%", b"",
                                            b"furlong", b"m**", b"(", b"\xff"]), min_size=1, max_size=40))
    lines.insert(top + 1, b",".join(units))
    return bytearray(b"\n".join(lines))


def _nul(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Insert one to four NUL bytes."""
    return _insert(draw, data, b"\x00" * draw(st.integers(1, 4)))


def _bom(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Put a byte-order mark in front of the file or anywhere in it."""
    bom = draw(st.sampled_from(BOMS))
    return bytearray(bom) + data if draw(st.booleans()) else _insert(draw, data, bom)


def _utf16(draw: st.DrawFn, data: bytearray) -> bytearray:
    """Re-encode the (possibly already damaged) text as UTF-16, with or without a BOM."""
    encoding = draw(st.sampled_from(["utf-16", "utf-16-le", "utf-16-be"]))
    return bytearray(bytes(data).decode("utf-8", "replace").encode(encoding))


MUTATIONS = [_flip, _truncate, _delete_line, _duplicate_line, _separator, _junk, _replace_field, _move_column,
             _units_row, _nul, _bom, _utf16]


@st.composite
def damaged(draw: st.DrawFn, base: bytes) -> bytes:
    """``base`` with one to four mutations applied."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        data = draw(st.sampled_from(MUTATIONS))(draw, data)
    return bytes(data)


def check_load(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` and load it: a Telemetry or a TyrefitError of at most two lines."""
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            tel = load(path)
        except TyrefitError as exc:
            message = str(exc)
            assert message and message.count("\n") <= 1, message
            return
    assert isinstance(tel, Telemetry)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def bases(folder: Path) -> dict[str, bytes]:
    return build_bases(folder)


def test_bases_load(folder: Path, bases: dict[str, bytes]) -> None:
    for name, data in bases.items():
        path = folder / f"{name}.csv"
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TyrefitWarning)
            assert len(load(path).data) == (ROWS if name != "whole" else WHOLE_ROWS)


@SETTINGS
@given(data=st.data())
def test_damaged_lap_start_loads_or_raises_tyrefit_error(folder: Path, bases: dict[str, bytes],
                                                        data: st.DataObject) -> None:
    base = bases[data.draw(st.sampled_from(["canonical", "motec"]), label="base")]
    check_load(folder / "damaged.csv", data.draw(damaged(base), label="damaged"))


@settings(SETTINGS, max_examples=25)
@given(data=st.data())
def test_damaged_whole_lap_loads_or_raises_tyrefit_error(folder: Path, bases: dict[str, bytes],
                                                        data: st.DataObject) -> None:
    check_load(folder / "damaged.csv", data.draw(damaged(bases["whole"]), label="damaged"))
