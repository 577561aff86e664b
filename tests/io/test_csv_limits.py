"""Bounded resources and messages of the CSV reader (issue 13): limits, encodings, row lengths, odd files.

Every case starts from the bundled ``telemetry/lap.csv`` (its first rows when a
small file will do) and asserts the exception, the message fragments and, for
the refusals that used to run for minutes or block, that the answer comes back
within seconds.
"""

from __future__ import annotations

import codecs
import errno
import os
import sys
import threading
import time
import warnings
from pathlib import Path

import pytest

from tyrefit.exceptions import ChannelMapError, ChannelMissingError, FileFormatError, TyrefitError, TyrefitWarning
from tyrefit.io import Telemetry, detect_format, load, write_motec_csv
from tyrefit.io.csv import text as csv_text
from tyrefit.io import loader as loader_module
from tyrefit.io.csv.text import MAX_COLUMNS, MAX_HEADER_LINE_BYTES, MAX_LINE_BYTES, name_listing

LAP = Path(__file__).resolve().parents[2] / "telemetry" / "lap.csv"
HEADER_LINE = 5  #: the header row of lap.csv (after four provenance comments)
N_COLUMNS = 34
#: a refusal must come back within this many seconds (measured: well under 0.1 s)
QUICK = 5.0


def lap_lines(rows: int | None = None) -> list[str]:
    """The lines of lap.csv with their line breaks; ``rows`` data rows only when given."""
    lines = LAP.read_text(encoding="utf-8").splitlines(keepends=True)
    return lines if rows is None else lines[: HEADER_LINE + rows]


def write(path: Path, lines: list[str]) -> Path:
    path.write_text("".join(lines), encoding="utf-8")
    return path


def quiet_load(path: Path, *args: object) -> Telemetry:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TyrefitWarning)
        return load(path, *args)


def refused(path: Path, exc: type[TyrefitError] = FileFormatError, *args: object) -> tuple[str, float]:
    """Load ``path``, expecting ``exc``: its message and the seconds it took."""
    t0 = time.perf_counter()
    with pytest.raises(exc) as info:
        quiet_load(path, *args)
    elapsed = time.perf_counter() - t0
    message = str(info.value)
    assert message.count("\n") <= 1
    return message, elapsed


# ----------------------------------------------------------------------------- encodings
def test_utf8_bom_loads_like_the_plain_file(tmp_path: Path) -> None:
    bom = tmp_path / "bom.csv"
    bom.write_bytes(codecs.BOM_UTF8 + LAP.read_bytes())
    plain = quiet_load(LAP)
    with_bom = quiet_load(bom)
    assert with_bom.data.equals(plain.data)
    assert with_bom.corners == plain.corners


def test_utf8_bom_before_the_header_row(tmp_path: Path) -> None:
    lines = lap_lines(200)[HEADER_LINE - 1:]  # no comments: the BOM sits on the header row
    plain = write(tmp_path / "plain.csv", lines)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(codecs.BOM_UTF8 + plain.read_bytes())
    assert quiet_load(bom).data.equals(quiet_load(plain).data)


def test_utf8_bom_motec_export_is_detected(tmp_path: Path) -> None:
    import pandas as pd

    frame = pd.read_csv(write(tmp_path / "small.csv", lap_lines(200)), comment="#")
    motec = write_motec_csv(frame, tmp_path / "motec.csv")
    bom = tmp_path / "bom.csv"
    bom.write_bytes(codecs.BOM_UTF8 + motec.read_bytes())
    assert detect_format(bom) == "motec-csv"
    assert quiet_load(bom).data.equals(quiet_load(motec).data)


@pytest.mark.parametrize(("encoding", "what", "iconv"), [
    ("utf-16", "UTF-16 text (little-endian, with a byte-order mark)", "iconv -f UTF-16 -t UTF-8"),
    ("utf-16-le", "UTF-16 text (little-endian, no byte-order mark)", "iconv -f UTF-16LE -t UTF-8"),
    ("utf-16-be", "UTF-16 text (big-endian, no byte-order mark)", "iconv -f UTF-16BE -t UTF-8"),
    ("utf-32", "UTF-32 text (little-endian, with a byte-order mark)", "iconv -f UTF-32 -t UTF-8"),
])
def test_utf16_and_utf32_are_named_with_the_conversion(tmp_path: Path, encoding: str, what: str,
                                                       iconv: str) -> None:
    path = tmp_path / "wide.csv"
    path.write_bytes("".join(lap_lines(50)).encode(encoding))
    message, _ = refused(path)
    assert f"wide.csv: the file is {what}; tyrefit reads CSV as UTF-8: convert it with `{iconv} " in message
    assert "wide-utf8.csv` or re-export it as UTF-8" in message
    assert "binary" not in message


def test_utf16_big_endian_with_bom(tmp_path: Path) -> None:
    path = tmp_path / "wide.csv"
    path.write_bytes(codecs.BOM_UTF16_BE + "".join(lap_lines(50)).encode("utf-16-be"))
    message, _ = refused(path)
    assert "UTF-16 text (big-endian, with a byte-order mark)" in message and "iconv -f UTF-16 -t UTF-8" in message


def test_crlf_and_cr_line_breaks_load_like_lf(tmp_path: Path) -> None:
    plain = quiet_load(LAP)
    for name, eol in (("crlf.csv", b"\r\n"), ("cr.csv", b"\r")):
        path = tmp_path / name
        path.write_bytes(LAP.read_bytes().replace(b"\n", eol))
        assert quiet_load(path).data.equals(plain.data), name


# ----------------------------------------------------------------------------- row lengths
def _drop_last_field(line: str) -> str:
    return line.rstrip("\n").rsplit(",", 1)[0] + "\n"


def test_short_row_names_its_line_and_the_field_counts(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[199] = _drop_last_field(lines[199])  # file line 200
    message, _ = refused(write(tmp_path / "short.csv", lines))
    assert message.endswith(
        "short.csv, line 200: 33 fields, but the header row (line 5) names 34 columns; add the missing fields "
        "(an empty field, as in 1.0,,2.0, is a missing value) or delete the row"
    )


def test_row_with_one_field_names_its_line(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[99] = "12.5\n"
    message, _ = refused(write(tmp_path / "one.csv", lines))
    assert "one.csv, line 100: 1 field, but the header row (line 5) names 34 columns" in message


def test_long_row_names_its_line_and_the_field_counts(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[299] = lines[299].rstrip("\n") + ",1.0,2.0\n"
    message, _ = refused(write(tmp_path / "long.csv", lines))
    assert message.endswith("long.csv, line 300: 36 fields, but the header row (line 5) names 34 columns; "
                            "delete the extra fields or name them in the header row")


def test_short_row_after_blank_lines_has_its_file_line_number(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[49] = _drop_last_field(lines[49])
    lines[20:20] = ["\n", "   \n"]  # the short row moves to line 52
    message, _ = refused(write(tmp_path / "blank.csv", lines))
    assert "blank.csv, line 52: 33 fields" in message


def test_short_motec_row_names_its_line(tmp_path: Path) -> None:
    import pandas as pd

    frame = pd.read_csv(write(tmp_path / "small.csv", lap_lines(200)), comment="#")
    text = write_motec_csv(frame, tmp_path / "motec.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    k = next(i for i, ln in enumerate(text) if ln.startswith('"0.05"'))
    text[k] = _drop_last_field(text[k])
    message, _ = refused(write(tmp_path / "m.csv", text))
    assert f"m.csv, line {k + 1}: 33 fields, but the header row (line 15) names 34 columns" in message


def test_quoted_commas_are_not_field_separators(tmp_path: Path) -> None:
    lines = lap_lines(300)
    header = lines[HEADER_LINE - 1].rstrip("\n").split(",")
    lines[HEADER_LINE - 1] = ",".join(header + ['"note, free text"']) + "\n"
    for i in range(HEADER_LINE, len(lines)):
        lines[i] = lines[i].rstrip("\n") + ',"a, b, ""c"""\n'
    tel = quiet_load(write(tmp_path / "quoted.csv", lines))
    assert len(tel.data) == 300


def test_empty_fields_are_gaps_and_blank_lines_are_skipped(tmp_path: Path) -> None:
    lines = lap_lines(300)
    fields = lines[100].rstrip("\n").split(",")
    fields[3] = ""  # speed
    lines[100] = ",".join(fields) + "\n"
    lines[150:150] = ["\n"]
    lines += ["\n", "\r\n", "  \n"]
    tel = quiet_load(write(tmp_path / "gaps.csv", lines))
    assert len(tel.data) == 300


def test_units_row_of_the_wrong_length(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines.insert(HEADER_LINE, "s,,m,m/s\n")
    message, _ = refused(write(tmp_path / "units.csv", lines))
    assert "units.csv, line 6: 4 fields, but the header row (line 5) names 34 columns" in message


def test_true_false_column_is_not_a_number(tmp_path: Path) -> None:
    lines = lap_lines(300)
    for i in range(HEADER_LINE, len(lines)):
        fields = lines[i].split(",")
        fields[3] = "True" if i % 2 else "False"
        lines[i] = ",".join(fields)
    message, _ = refused(write(tmp_path / "bool.csv", lines))
    assert "column 'speed' holds a non-number 'True' at data row 1 (about line 6)" in message


def test_long_non_number_is_shortened_in_the_message(tmp_path: Path) -> None:
    lines = lap_lines(300)
    fields = lines[10].split(",")
    fields[3] = "x" * 5000
    lines[10] = ",".join(fields)
    message, _ = refused(write(tmp_path / "junk.csv", lines))
    assert f"holds a non-number '{'x' * 40}…' at data row 6 (about line 11)" in message
    assert len(message) < 400


# ----------------------------------------------------------------------------- damaged text
def test_nul_byte_past_the_sniffed_head(tmp_path: Path) -> None:
    data = bytearray(LAP.read_bytes())
    pos = data.index(b"\n", 200_000) + 5
    data[pos:pos] = b"\x00"
    line = data[:pos].count(b"\n") + 1
    path = tmp_path / "nul.csv"
    path.write_bytes(bytes(data))
    message, _ = refused(path)
    assert f"nul.csv, line {line}: NUL byte (binary data) in the text; the file is damaged: re-export it" in message


def test_stray_carriage_return_is_named(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[60] = lines[60].replace(",", ",\r", 1)
    message, _ = refused(write(tmp_path / "cr.csv", lines))
    assert "cr.csv, line 61: a stray carriage return (\\r) inside the line: the file mixes line-break styles" in message


# ----------------------------------------------------------------------------- limits
def _with_extra_column(tmp_path: Path, header_bytes: int) -> Path:
    """lap.csv (300 rows) plus empty columns whose long names pad the header line to ``header_bytes``.

    Each name stays under the 128 KiB field limit of Python's csv module.
    """
    lines = lap_lines(300)
    header = lines[HEADER_LINE - 1].rstrip("\n")
    pad = header_bytes - len(header)
    n = -(-pad // 100_001)
    sizes = [100_000] * (n - 1) + [pad - 100_001 * (n - 1) - 1]
    lines[HEADER_LINE - 1] = header + "".join(f",{i}".ljust(size + 1, "x") for i, size in enumerate(sizes)) + "\n"
    assert len(lines[HEADER_LINE - 1]) == header_bytes + 1
    for i in range(HEADER_LINE, len(lines)):
        lines[i] = lines[i].rstrip("\n") + "," * n + "\n"
    return write(tmp_path / "wide_header.csv", lines)


def test_field_longer_than_the_csv_module_takes(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[HEADER_LINE - 1] = lines[HEADER_LINE - 1].rstrip("\n") + "," + "x" * 200_000 + "\n"
    message, _ = refused(write(tmp_path / "field.csv", lines))
    assert message.endswith("field.csv, line 5: a field longer than 131072 characters; no logger export has such "
                            "fields: the file is damaged or not telemetry")


def test_header_line_at_the_limit_loads(tmp_path: Path) -> None:
    assert len(quiet_load(_with_extra_column(tmp_path, MAX_HEADER_LINE_BYTES)).data) == 300


def test_header_line_past_the_limit_is_refused(tmp_path: Path) -> None:
    message, _ = refused(_with_extra_column(tmp_path, MAX_HEADER_LINE_BYTES + 1))
    assert message.endswith(
        "wide_header.csv, line 5: header line longer than 1 MiB (limit tyrefit.io.csv.text.MAX_HEADER_LINE_BYTES); "
        "no logger export has such lines: the file is damaged (line breaks lost?) or not telemetry"
    )


def test_two_million_column_header_is_refused_quickly(tmp_path: Path) -> None:
    path = tmp_path / "huge.csv"
    path.write_text("time," + ",".join(f"c{i}" for i in range(2_000_000)) + "\n0," + "1," * 1_999_999 + "1\n")
    assert path.stat().st_size > 16_000_000
    message, elapsed = refused(path)
    assert "huge.csv, line 1: header line longer than 1 MiB" in message
    assert elapsed < QUICK


def _columns(tmp_path: Path, n: int) -> Path:
    """lap.csv (300 rows) widened with empty columns to ``n`` in all."""
    lines = lap_lines(300)
    extra = n - N_COLUMNS
    lines[HEADER_LINE - 1] = lines[HEADER_LINE - 1].rstrip("\n") + "".join(f",extra_{i}" for i in range(extra)) + "\n"
    for i in range(HEADER_LINE, len(lines)):
        lines[i] = lines[i].rstrip("\n") + "," * extra + "\n"
    return write(tmp_path / "columns.csv", lines)


def test_as_many_columns_as_the_limit_load(tmp_path: Path) -> None:
    assert len(quiet_load(_columns(tmp_path, MAX_COLUMNS)).data) == 300


def test_more_columns_than_the_limit_are_refused_quickly(tmp_path: Path) -> None:
    message, elapsed = refused(_columns(tmp_path, MAX_COLUMNS + 1))
    assert message.endswith("columns.csv, line 5: the header row names 4097 columns, more than the limit of 4096 "
                            "(tyrefit.io.csv.text.MAX_COLUMNS); export only the channels you need")
    assert elapsed < QUICK


def test_hundred_thousand_columns_are_refused_quickly(tmp_path: Path) -> None:
    path = tmp_path / "wide.csv"
    path.write_text("time," + ",".join(f"c{i}" for i in range(99_999)) + "\n0," + "1," * 99_998 + "1\n")
    message, elapsed = refused(path)
    assert "wide.csv, line 1: the header row names 100000 columns, more than the limit of 4096" in message
    assert elapsed < QUICK


def _pad_speed(line: str, length: int) -> str:
    """``line`` with trailing zeros on its speed value (the value does not change) to ``length`` bytes."""
    fields = line.rstrip("\n").split(",")
    fields[3] += "0" * (length - len(line.rstrip("\n")))
    return ",".join(fields) + "\n"


def test_data_line_at_the_limit_loads(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[40] = _pad_speed(lines[40], MAX_LINE_BYTES)
    assert len(lines[40]) == MAX_LINE_BYTES + 1
    assert quiet_load(write(tmp_path / "edge.csv", lines)).data.equals(
        quiet_load(write(tmp_path / "plain.csv", lap_lines(300))).data)


def test_data_line_past_the_limit_is_refused(tmp_path: Path) -> None:
    lines = lap_lines(300)
    lines[40] = _pad_speed(lines[40], MAX_LINE_BYTES + 1)
    message, _ = refused(write(tmp_path / "edge.csv", lines))
    assert message.endswith("edge.csv, line 41: data line longer than 1 MiB (limit tyrefit.io.csv.text.MAX_LINE_BYTES); "
                            "no logger export has such lines: the file is damaged (line breaks lost?) or not telemetry")


@pytest.mark.parametrize("where", ["start", "end"])
def test_fifty_megabyte_line_is_refused_quickly(tmp_path: Path, where: str) -> None:
    lines = lap_lines()
    at = 20 if where == "start" else len(lines)
    path = tmp_path / "line.csv"
    with open(path, "w", encoding="utf-8") as fh:
        fh.writelines(lines[:at])
        fh.write("1.0," * (50 << 18) + "\n")
        fh.writelines(lines[at:])
    assert path.stat().st_size > 50_000_000
    message, elapsed = refused(path)
    assert f"line.csv, line {at + 1}: data line longer than 1 MiB" in message
    assert elapsed < QUICK


# ----------------------------------------------------------------------------- files that are not regular files
def _load_in_thread(path: Path, *args: object) -> TyrefitError | None:
    """Load ``path`` in a daemon thread; the exception it raised (None if it loaded).

    Fails the test if the load is still running after :data:`QUICK` seconds; a
    reader blocked on a FIFO is then released by opening its other end.
    """
    outcome: list[TyrefitError | None] = []

    def run() -> None:
        try:
            quiet_load(path, *args)
            outcome.append(None)
        except TyrefitError as exc:
            outcome.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(QUICK)
    if thread.is_alive():
        for fifo in [path, *[Path(a) for a in args if isinstance(a, (str, Path))]]:
            try:
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
        thread.join(QUICK)
        pytest.fail(f"loading {path} blocked for more than {QUICK} s")
    assert outcome, "the load raised an exception that is not a TyrefitError"
    return outcome[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_named_pipe_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    exc = _load_in_thread(fifo)
    assert isinstance(exc, FileFormatError)
    assert str(exc).endswith("pipe.csv: is a named pipe (FIFO), not a regular file; tyrefit reads only regular "
                             "files: save the data to a file first")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_named_pipe_as_channel_map_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "map.yaml"
    os.mkfifo(fifo)
    exc = _load_in_thread(LAP, fifo)
    assert isinstance(exc, ChannelMapError)
    assert "map.yaml' is not a regular file (a named pipe, device or socket); pass a YAML file" in str(exc)


@pytest.mark.skipif(not Path("/dev/null").exists() or sys.platform == "win32", reason="needs /dev/null")
def test_character_device_is_refused() -> None:
    message, elapsed = refused(Path("/dev/null"))
    assert message.startswith("/dev/null: is a character device, not a regular file")
    assert elapsed < QUICK


def test_folder_is_named_as_a_folder(tmp_path: Path) -> None:
    message, _ = refused(tmp_path)
    assert message == f"{tmp_path}: is a directory (a folder), not a telemetry file; pass one .mcap or .csv file from it"


def test_symbolic_link_loop_is_named(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.symlink_to(b)
    b.symlink_to(a)
    message, _ = refused(a)
    assert message == (f"{a}: symbolic link loop (the link leads back to itself); fix the link or pass the file "
                       "it should point to")


def test_dangling_symbolic_link_is_named(tmp_path: Path) -> None:
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "gone.csv")
    message, _ = refused(link)
    assert message == (f"{link}: dangling symbolic link: it points to {str(tmp_path / 'gone.csv')!r}, which does "
                       "not exist; fix the link or pass the file itself")


def test_symbolic_link_to_a_file_loads(tmp_path: Path) -> None:
    link = tmp_path / "link.csv"
    link.symlink_to(write(tmp_path / "lap.csv", lap_lines(300)))
    assert len(quiet_load(link).data) == 300


def test_missing_file_inside_a_file_path(tmp_path: Path) -> None:
    file = write(tmp_path / "lap.csv", lap_lines(10))
    message, _ = refused(file / "x.csv")
    assert message.endswith("x.csv: no such file (a part of the path is a file, not a folder)")


def test_permission_denied_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path / "locked.csv", lap_lines(10))

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(loader_module, "open", refuse, raising=False)
    message, _ = refused(path)
    assert message == f"{path}: cannot be read (Permission denied); fix the file's permissions, e.g. `chmod u+r {path}`"


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file_says_permission_denied(tmp_path: Path) -> None:
    path = write(tmp_path / "locked.csv", lap_lines(10))
    path.chmod(0)
    try:
        message, _ = refused(path)
    finally:
        path.chmod(0o644)
    assert "cannot be read (Permission denied)" in message


# ----------------------------------------------------------------------------- listing what the file has
def test_missing_time_column_lists_the_columns_closest_first(tmp_path: Path) -> None:
    lines = lap_lines(50)
    lines[HEADER_LINE - 1] = lines[HEADER_LINE - 1].replace("time,", "Time_s,", 1)
    message, _ = refused(write(tmp_path / "t.csv", lines), ChannelMissingError)
    assert message.endswith(
        "t.csv: no time column 'time'; closest: Time_s; the header row (line 5) names: Time_s, lap, distance, "
        "speed, ambient_temp, track_temp, wheel_vx_FL, wheel_vx_FR, wheel_vx_RL, wheel_vx_RR … and 24 more; "
        "set `time: {column: NAME}` in a channel map (--map)"
    )


def test_required_channel_message_lists_the_columns_that_exist(tmp_path: Path) -> None:
    lines = lap_lines(50)
    lines[HEADER_LINE - 1] = lines[HEADER_LINE - 1].replace(",fx_FL,", ",Fx front left,", 1)
    message, _ = refused(write(tmp_path / "c.csv", lines), ChannelMissingError)
    assert "fx_FL (looked for column 'fx_FL', closest: " in message
    has = message.split("The file has: ", 1)[1].split(". Add a channel-map entry", 1)[0]
    assert "Fx front left" in has and "time" in has and "speed" in has


def test_name_listing_puts_the_closest_names_first_and_counts_the_rest() -> None:
    names = ["time", "speed"] + [f"Channel {i}" for i in range(30)] + ["Tyre Force Long FL"]
    assert name_listing(names, ["tyre force long fl"]) == (
        "Tyre Force Long FL, time, speed, Channel 0, Channel 1, Channel 2, Channel 3, Channel 4, Channel 5, "
        "Channel 6 … and 23 more"
    )
    assert name_listing(["a", "b"], []) == "a, b"
    assert name_listing([], ["x"]) == "none"
    assert name_listing(["speed", "Ground Speed", "lap", "distance"], ["ground_speed"], limit=2) == (
        "Ground Speed, speed … and 2 more")


def test_limits_are_documented() -> None:
    source = Path(csv_text.__file__).read_text(encoding="utf-8")
    for name in ("MAX_HEADER_LINE_BYTES", "MAX_COLUMNS", "MAX_LINE_BYTES"):
        after = source.split(f"\n{name} = ", 1)[1].split("\n", 2)[1]
        assert after.startswith('"""'), name
