"""Damaged MCAP files (issue 13): cuts inside the indexes, corrupt chunks, corrupt record lengths.

Expected counts, offsets and time ranges come from the official ``mcap`` package
reading the intact file (or from a plain walk over its records), never from the
tyrefit reader under test.
"""

from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk

from tyrefit.exceptions import FileFormatError, TelemetryWarning, TyrefitError
from tyrefit.io import load, write_mcap
from tests.support.demo import demo_frame
from tyrefit.io.mcap.reader import scan

LAP = Path(__file__).resolve().parents[2] / "telemetry" / "lap.mcap"
BIG = 2**63


@dataclass
class ChunkInfo:
    start: int  #: byte offset of the Chunk record
    end: int  #: byte offset just past it
    t0: float  #: message_start_time [s]
    t1: float  #: message_end_time [s]
    n: int  #: messages in the chunk
    crc: int
    indexes: list[tuple[int, int]]  #: (offset, end) of each MessageIndex record after the chunk
    log_times: list[int]


def _chunks(path: Path) -> list[ChunkInfo]:
    """The chunks of an intact file, read with the official mcap reader."""
    out = []
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            fh.seek(ci.chunk_start_offset)
            chunk = next(iter(StreamReader(fh, skip_magic=True, emit_chunks=True).records))
            times = [r.log_time for r in breakup_chunk(chunk) if isinstance(r, Message)]
            starts = sorted(ci.message_index_offsets.values())
            ends = starts[1:] + [starts[0] + ci.message_index_length] if starts else []
            out.append(ChunkInfo(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length,
                                 ci.message_start_time / 1e9, ci.message_end_time / 1e9, len(times),
                                 chunk.uncompressed_crc, list(zip(starts, ends)), times))
    return out


def _total(path: Path) -> int:
    with open(path, "rb") as fh:
        return sum(1 for _ in make_reader(fh).iter_messages())


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the records of an intact file up to DataEnd."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, ln = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, ln))
        if op == 0x0F:
            break
        pos += 9 + ln
    return out


def _recovered(path: Path) -> int:
    """Messages the tyrefit reader recovers from ``path``."""
    return sum(t.n for t in scan(path, {}).topics.values())


def _load(path: Path) -> tuple[object, list[str]]:
    """(Telemetry or the TyrefitError raised, the reader's warnings about ``path``)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result: object = load(path)
        except TyrefitError as exc:
            result = exc
    msgs = [str(w.message) for w in caught if issubclass(w.category, TelemetryWarning)]
    return result, [m for m in msgs if m.startswith(str(path))]


def _write(tmp_path: Path, data: bytes | bytearray, name: str = "damaged.mcap") -> Path:
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


@pytest.fixture(scope="module")
def lap() -> tuple[bytes, list[ChunkInfo], int]:
    return LAP.read_bytes(), _chunks(LAP), _total(LAP)


# ----------------------------------------------------------------------------- cuts
def test_cut_inside_the_message_indexes_keeps_the_whole_chunk(tmp_path: Path, lap) -> None:  # noqa: ANN001
    """The cut of the issue: inside the second MessageIndex after the first chunk."""
    data, chunks, _total_n = lap
    first = chunks[0]
    cut = 159091
    index_at = next(a for a, b in first.indexes if a <= cut < b)
    assert first.end <= cut < chunks[1].start and index_at == 138007
    path = _write(tmp_path, data[:cut], "cut.mcap")
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert first.n == 10440
    t0, t1 = min(first.log_times) / 1e9, max(first.log_times) / 1e9
    assert msgs == [f"{path} is truncated (the file ends inside the message index at byte {index_at}): salvaged "
                    f"{first.n} messages, {t1 - t0:.2f} s of data recovered (t = {t0:.3f} to {t1:.3f} s)"]
    assert tel.time[-1] == pytest.approx(t1, abs=0.02)


def test_every_cut_after_the_first_chunk_recovers_its_messages(tmp_path: Path, lap) -> None:  # noqa: ANN001
    """Cuts every 997 bytes from the end of the first chunk to the start of the second."""
    data, chunks, _total_n = lap
    first, second = chunks[0], chunks[1]
    path = tmp_path / "cut.mcap"
    worse = []
    for cut in range(first.end, second.start + 1, 997):
        path.write_bytes(data[:cut])
        got = _recovered(path)
        if got < first.n:
            worse.append((cut, got))
    assert not worse, f"cuts losing messages of the complete first chunk ({first.n}): {worse[:5]}"


def test_cuts_inside_every_chunks_indexes_and_the_summary(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    data_end = next(pos for pos, op, _ in _records(data) if op == 0x0F)
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    cuts = []
    for c in chunks:
        for a, b in c.indexes[:2] + c.indexes[-1:]:
            cuts += [a, a + 1, a + 9, a + 15, (a + b) // 2, b - 1]
    cuts += [data_end + 5, summary_start, summary_start + 100, (summary_start + len(data)) // 2, len(data) - 30,
             len(data) - 1]
    path = tmp_path / "cut.mcap"
    for cut in sorted(set(cuts)):
        expected = sum(c.n for c in chunks if c.end <= cut)
        path.write_bytes(data[:cut])
        got = _recovered(path)
        assert expected <= got <= total, (cut, got, expected)
    assert sum(c.n for c in chunks) == total == 57423


# ----------------------------------------------------------------------------- corrupt chunks
def test_chunk_with_a_wrong_crc_is_skipped(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    bad = chunks[2]
    raw = bytearray(data)
    struct.pack_into("<I", raw, bad.start + 9 + 24, bad.crc ^ 1)
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert msgs == [f"{path}: chunk at byte {bad.start} is corrupt (CRC mismatch: computed 0x{bad.crc:08x}, stored "
                    f"0x{bad.crc ^ 1:08x}) and was skipped: its messages from t = {bad.t0:.3f} to {bad.t1:.3f} s "
                    "are missing; re-copy the file from the logger to recover them"]
    assert bad.start == 568120 and (bad.t0, bad.t1) == (29.62, 44.44)
    assert _recovered(path) == total - bad.n
    assert ((tel.time > bad.t0 + 0.1) & (tel.time < bad.t1 - 0.1)).sum() == 0
    assert tel.time[-1] == pytest.approx(chunks[-1].t1, abs=0.02)


def test_nothing_left_after_skipping_every_chunk(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, _total_n = lap
    raw = bytearray(data)
    for c in chunks:
        struct.pack_into("<I", raw, c.start + 9 + 24, c.crc ^ 1)
    path = _write(tmp_path, raw)
    with pytest.raises(FileFormatError) as err:
        load(path)
    first = chunks[0]
    assert str(err.value) == (
        f"{path}: MCAP file is damaged and no complete message could be recovered: chunk at byte {first.start} is "
        f"corrupt (CRC mismatch: computed 0x{first.crc:08x}, stored 0x{first.crc ^ 1:08x}) and was skipped: its "
        f"messages from t = {first.t0:.3f} to {first.t1:.3f} s are missing; re-copy the file from the logger to "
        "recover them")


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9])
def test_chunk_with_damaged_compressed_data_is_skipped(tmp_path: Path, lap, where: float) -> None:  # noqa: ANN001
    data, chunks, total = lap
    bad = chunks[3]
    raw = bytearray(data)
    at = bad.start + int((bad.end - bad.start) * where)
    raw[at:at + 16] = bytes(b ^ 0xA5 for b in raw[at:at + 16])
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert len(msgs) == 1
    assert msgs[0].startswith(f"{path}: chunk at byte {bad.start} is corrupt (")
    assert msgs[0].endswith(f") and was skipped: its messages from t = {bad.t0:.3f} to {bad.t1:.3f} s are missing; "
                            "re-copy the file from the logger to recover them")
    assert "zstd data cannot be decompressed" in msgs[0] or "CRC mismatch" in msgs[0]
    assert _recovered(path) == total - bad.n


def test_garbage_inside_an_uncompressed_chunk_is_skipped(tmp_path: Path) -> None:
    intact = write_mcap(demo_frame(3.0, 100.0, 50.0, lap_time=1.5, seed=3), tmp_path / "none.mcap",
                        compression="none", chunk_size=8192)
    chunks = _chunks(intact)
    bad = chunks[len(chunks) // 2]
    raw = bytearray(intact.read_bytes())
    body = bad.start + 9
    struct.pack_into("<I", raw, body + 24, 0)  # no CRC: the reader must notice the garbage itself
    records = body + 28 + 4 + 8  # fixed fields, compression "" and records length
    struct.pack_into("<Q", raw, records + 1, 2**40)  # the first record claims 1 TiB
    path = _write(tmp_path, raw)
    _tel, msgs = _load(path)
    assert msgs == [f"{path}: chunk at byte {bad.start} is corrupt (the record at byte 0 of the uncompressed chunk "
                    f"runs past its end) and was skipped: its messages from t = {bad.t0:.3f} to {bad.t1:.3f} s are "
                    "missing; re-copy the file from the logger to recover them"]
    assert _recovered(path) == _total(intact) - bad.n


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_absurd_uncompressed_size_is_not_allocated(tmp_path: Path, compression: str) -> None:
    intact = write_mcap(demo_frame(3.0, 100.0, 50.0, lap_time=1.5, seed=3), tmp_path / "c.mcap",
                        compression=compression, chunk_size=8192)
    chunks = _chunks(intact)
    bad = chunks[1]
    raw = bytearray(intact.read_bytes())
    real = struct.unpack_from("<Q", raw, bad.start + 9 + 16)[0]
    struct.pack_into("<Q", raw, bad.start + 9 + 16, 2**40)
    path = _write(tmp_path, raw)
    _tel, msgs = _load(path)
    why = (f"its zstd frame declares {real} B, its header 1099511627776 B" if compression == "zstd"
           else f"it holds {real} B of records, its header says 1099511627776 B")
    assert msgs == [f"{path}: chunk at byte {bad.start} is corrupt ({why}) and was skipped: its messages from "
                    f"t = {bad.t0:.3f} to {bad.t1:.3f} s are missing; re-copy the file from the logger to recover them"]
    assert _recovered(path) == _total(intact) - bad.n


def test_unsupported_compression(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    raw = bytearray(data)
    for c in chunks:
        assert raw[c.start + 9 + 32:c.start + 9 + 36] == b"zstd"
        raw[c.start + 9 + 32:c.start + 9 + 36] = b"zstx"
    path = _write(tmp_path, raw)
    with pytest.raises(FileFormatError) as err:
        load(path)
    assert str(err.value) == f"{path}: chunk compression 'zstx' is not supported (supported: zstd, lz4, none)"
    one = bytearray(data)
    c = chunks[4]
    one[c.start + 9 + 32:c.start + 9 + 36] = b"zstx"
    path = _write(tmp_path, one, "one.mcap")
    _tel, msgs = _load(path)
    assert msgs == [f"{path}: chunk at byte {c.start} skipped: chunk compression 'zstx' is not supported "
                    f"(supported: zstd, lz4, none); its messages from t = {c.t0:.3f} to {c.t1:.3f} s are missing"]
    assert _recovered(path) == total - c.n


# ----------------------------------------------------------------------------- corrupt lengths
def test_absurd_chunk_length_is_read_with_the_header_length(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    bad = chunks[2]
    raw = bytearray(data)
    struct.pack_into("<Q", raw, bad.start + 1, BIG)
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert msgs == [f"{path}: corrupt length field in the chunk record at byte {bad.start} ({BIG} B; the chunk "
                    f"header gives {bad.end - bad.start - 9} B): the chunk was read with the header's length"]
    assert _recovered(path) == total


def test_absurd_chunk_length_and_header_resynchronise(tmp_path: Path, lap) -> None:  # noqa: ANN001
    """Length field and header both wrong: the chunk is lost, everything after it is recovered."""
    data, chunks, total = lap
    bad = chunks[2]
    raw = bytearray(data)
    struct.pack_into("<Q", raw, bad.start + 1, BIG)
    struct.pack_into("<Q", raw, bad.start + 9 + 36, BIG)  # records length after compression "zstd"
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    nxt = bad.indexes[0][0]
    assert msgs == [f"{path}: corrupt Chunk record (opcode 0x06) at byte {bad.start} (length {BIG} B runs past the "
                    f"end of the file at {len(data)} B): skipped {nxt - bad.start} bytes to the next valid record "
                    f"at byte {nxt}; re-copy the file from the logger to recover them"]
    assert "truncated" not in " ".join(msgs)
    assert _recovered(path) == total - bad.n
    assert sum(c.n for c in chunks[3:]) == 26314  # the messages after the damage
    assert tel.time[-1] == pytest.approx(chunks[-1].t1, abs=0.02)


def test_absurd_message_index_length_resynchronises(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    at, end = chunks[2].indexes[1]
    raw = bytearray(data)
    struct.pack_into("<Q", raw, at + 1, BIG)
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert msgs == [f"{path}: corrupt MessageIndex record (opcode 0x07) at byte {at} (length {BIG} B runs past the "
                    f"end of the file at {len(data)} B): skipped {end - at} bytes to the next valid record at byte "
                    f"{end}; re-copy the file from the logger to recover them"]
    assert _recovered(path) == total  # an index is only an accelerator: its chunk is read record by record


@pytest.mark.parametrize("length", [BIG, 2**64 - 1, 1 << 40, 5])
def test_corrupt_message_length_in_an_unchunked_file(tmp_path: Path, length: int) -> None:
    intact = write_mcap(demo_frame(3.0, 100.0, 50.0, lap_time=1.5, seed=3), tmp_path / "u.mcap", chunked=False)
    data = intact.read_bytes()
    messages = [(pos, ln) for pos, op, ln in _records(data) if op == 0x05]
    at, ln = messages[len(messages) // 2]
    raw = bytearray(data)
    struct.pack_into("<Q", raw, at + 1, length)
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    why = (f"length {length} B runs past the end of the file at {len(data)} B" if length > 1000
           else f"{length} B is shorter than a message header")
    assert msgs == [f"{path}: corrupt Message record (opcode 0x05) at byte {at} ({why}): skipped {9 + ln} bytes "
                    f"to the next valid record at byte {at + 9 + ln}; re-copy the file from the logger to recover them"]
    assert _recovered(path) == _total(intact) - 1


@pytest.mark.parametrize("delta", [-3, -1, 1, 40])
def test_slightly_wrong_message_length_in_an_unchunked_file(tmp_path: Path, delta: int) -> None:
    """A length that still fits in the file is caught because no record starts where it ends."""
    intact = write_mcap(demo_frame(3.0, 100.0, 50.0, lap_time=1.5, seed=3), tmp_path / "u.mcap", chunked=False)
    data = intact.read_bytes()
    messages = [(pos, ln) for pos, op, ln in _records(data) if op == 0x05]
    at, ln = messages[len(messages) // 3]
    raw = bytearray(data)
    struct.pack_into("<Q", raw, at + 1, ln + delta)
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert msgs == [f"{path}: corrupt Message record (opcode 0x05) at byte {at} (no record starts where it ends, at "
                    f"byte {at + 9 + ln + delta}): skipped {9 + ln} bytes to the next valid record at byte "
                    f"{at + 9 + ln}; re-copy the file from the logger to recover them"]
    assert _recovered(path) == _total(intact) - 1


# ----------------------------------------------------------------------------- other records
def test_corrupt_channel_record_is_taken_from_the_summary(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, _chunks_, total = lap
    at = next(pos for pos, op, _ in _records(data) if op == 0x04)
    raw = bytearray(data)
    topic_len = struct.unpack_from("<I", raw, at + 9 + 4)[0]
    struct.pack_into("<I", raw, at + 9 + 4, topic_len + (1 << 23))
    path = _write(tmp_path, raw)
    tel, msgs = _load(path)
    assert not isinstance(tel, Exception), tel
    assert msgs == [f"{path}: corrupt Channel record (opcode 0x04) at byte {at} skipped: a field of "
                    f"{topic_len + (1 << 23)} B runs past the record's end"]
    assert _recovered(path) == total


def test_corrupt_chunk_opcode_is_read_as_a_chunk(tmp_path: Path, lap) -> None:  # noqa: ANN001
    data, chunks, total = lap
    bad = chunks[1]
    raw = bytearray(data)
    raw[bad.start] = 0x00
    path = _write(tmp_path, raw)
    _tel, msgs = _load(path)
    assert msgs == [f"{path}: corrupt opcode 0x00 at byte {bad.start}: the record holds a chunk whose header "
                    "matches its length, and was read as one"]
    assert _recovered(path) == total


def test_intact_file_has_no_salvage_warning(lap) -> None:  # noqa: ANN001
    tel, msgs = _load(LAP)
    assert not isinstance(tel, Exception) and msgs == []
    assert _recovered(LAP) == lap[2]


def test_salvaged_data_matches_the_intact_file(tmp_path: Path, lap) -> None:  # noqa: ANN001
    """What is recovered around a skipped chunk is the data of the intact file, row for row."""
    data, chunks, _total_n = lap
    bad = chunks[2]
    raw = bytearray(data)
    struct.pack_into("<I", raw, bad.start + 9 + 24, bad.crc ^ 1)
    damaged, _msgs = _load(_write(tmp_path, raw))
    intact, _ = _load(LAP)
    got = damaged.data[damaged.time > bad.t1 + 1.0]
    assert len(got) > 3000
    pd.testing.assert_frame_equal(got, intact.data.loc[got.index])
