"""MCAP records: opcodes, bounds-checked parsers of the record bodies, chunk decompression.

Every parser raises :class:`Corrupt` (never ``struct.error``,
``UnicodeDecodeError`` or ``IndexError``) when a body does not hold what its
record type requires; :mod:`tyrefit.io.mcap.scan` turns that into a warning.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END = 0x07, 0x0C, 0x0F
RECORD_NAMES = {
    0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message", 0x06: "Chunk",
    0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment", 0x0A: "AttachmentIndex",
    0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "MetadataIndex", 0x0E: "SummaryOffset", 0x0F: "DataEnd",
}

REC = struct.Struct("<BQ")
MSG = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
INDEX_HEAD = struct.Struct("<HI")  # channel_id, byte length of the (log_time, offset) array

MSG_HEAD = 22  #: bytes of a Message body before its payload
MAX_RECORD = 1 << 32  #: longest plausible non-chunk record (the official reader's default limit)
MAX_PARSED = 1 << 20  #: longest Schema/Channel/... body parsed while resynchronising
_MIN_ALLOC = 1 << 20  #: decompression buffers may always be this large


class Corrupt(Exception):
    """A record or chunk that cannot be what it claims; the message says why (internal)."""


class Unsupported(Corrupt):
    """A chunk compressed with an algorithm tyrefit cannot decompress (internal)."""


# ----------------------------------------------------------------------------- records
def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    raw, pos = _bytes(buf, pos)
    try:
        return raw.decode("utf-8"), pos
    except UnicodeDecodeError:
        raise Corrupt(f"a string at byte {pos - len(raw)} of the record is not UTF-8 text") from None


def _bytes(buf: bytes | memoryview, pos: int) -> tuple[bytes, int]:
    if pos + 4 > len(buf):
        raise Corrupt("the record ends inside a length prefix")
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if n > len(buf) - pos:
        raise Corrupt(f"a field of {n} B runs past the record's end")
    return bytes(buf[pos:pos + n]), pos + n


def _string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    if pos + 4 > len(buf):
        raise Corrupt("the record ends inside a length prefix")
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    if end > len(buf):
        raise Corrupt(f"a map of {n} B runs past the record's end")
    inner = buf[:end]
    out: dict[str, str] = {}
    while pos < end:
        k, pos = _string(inner, pos)
        v, pos = _string(inner, pos)
        out[k] = v
    return out, end


@dataclass
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str


def parse_schema(body: bytes | memoryview) -> SchemaRec:
    if len(body) < 2:
        raise Corrupt("the record is too short")
    (sid,) = U16.unpack_from(body, 0)
    name, pos = _string(body, 2)
    enc, pos = _string(body, pos)
    data, _ = _bytes(body, pos)
    return SchemaRec(sid, name, enc, data)


def parse_channel(body: bytes | memoryview) -> ChannelRec:
    if len(body) < 4:
        raise Corrupt("the record is too short")
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    enc, pos = _string(body, pos)
    return ChannelRec(cid, sid, topic, enc)


def parse_metadata(body: bytes | memoryview) -> tuple[str, dict[str, str]]:
    name, pos = _string(body, 0)
    values, _ = _string_map(body, pos)
    return name, values


def parse_header(body: bytes | memoryview) -> str:
    profile, pos = _string(body, 0)
    _string(body, pos)  # library
    return profile


def index_matches(prefix: bytes, ln: int) -> bool:
    """True when a MessageIndex body of ``ln`` bytes starting with ``prefix`` is self-consistent."""
    if len(prefix) < INDEX_HEAD.size:
        return False
    _cid, n = INDEX_HEAD.unpack_from(prefix, 0)
    return n % 16 == 0 and INDEX_HEAD.size + n == ln


PARSERS = {OP_SCHEMA: parse_schema, OP_CHANNEL: parse_channel, OP_METADATA: parse_metadata,
            OP_HEADER: parse_header}


@dataclass
class ChunkHead:
    """The fixed fields of a Chunk record; the records start ``data_at`` bytes into its body."""

    start: int  #: message_start_time [ns]
    end: int  #: message_end_time [ns]
    size: int  #: uncompressed size [B]
    crc: int  #: CRC-32 of the uncompressed records (0: not computed)
    compression: str
    data_at: int
    data_len: int

    @property
    def length(self) -> int:
        """Body length the header implies."""
        return self.data_at + self.data_len

    def time_range(self) -> str:
        return f"t = {self.start / 1e9:.3f} to {self.end / 1e9:.3f} s"


def parse_chunk_head(buf: bytes | memoryview) -> ChunkHead | None:
    """The chunk header at the start of ``buf`` (a chunk body or its first bytes); None when cut short.

    Raises :class:`Corrupt` when the bytes cannot be a chunk header.
    """
    fixed = _CHUNK_HEAD.size
    if len(buf) < fixed + 4:
        return None
    start, end, size, crc = _CHUNK_HEAD.unpack_from(buf, 0)
    (n,) = _U32.unpack_from(buf, fixed)
    if n > 64:
        raise Corrupt(f"a compression name of {n} B")
    at = fixed + 4 + n
    if len(buf) < at + 8:
        return None
    try:
        compression = bytes(buf[fixed + 4:at]).decode("ascii")
    except UnicodeDecodeError:
        raise Corrupt("a compression name that is not text") from None
    (data_len,) = _U64.unpack_from(buf, at)
    return ChunkHead(start, end, size, crc, compression, at + 8, data_len)


def gather(buf: np.ndarray, at: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Little-endian integers of ``width`` bytes read at byte positions ``at`` of ``buf``."""
    idx = at[:, None] + np.arange(width)
    return np.ascontiguousarray(buf[idx]).view(dtype).reshape(-1)


Groups = dict[int, tuple[Any, list[Any]]]  #: channel id -> (log_times [ns], unsigned, and payloads)


class Inflater:
    """Decompresses the records of a chunk (zstd, lz4 or none) into exactly the size its header gives.

    A chunk declaring more uncompressed bytes than the file holds (or 1 MiB) is
    decompressed piecewise, so that memory follows the data actually produced
    rather than a length field that may be corrupt.
    """

    def __init__(self, file_size: int):
        self.file_size = file_size
        self._zstd: Any = None

    def __call__(self, head: ChunkHead, data: memoryview) -> bytes:
        """The uncompressed records of a chunk (exactly ``head.size`` bytes) or :class:`Corrupt`."""
        size, comp = head.size, head.compression
        cap = max(self.file_size, _MIN_ALLOC)
        if comp == "":
            raw = bytes(data)
        elif comp == "zstd":
            import zstandard

            if self._zstd is None:
                self._zstd = zstandard.ZstdDecompressor()
            try:
                declared = zstandard.frame_content_size(data)
                if declared not in (-1, size):
                    raise Corrupt(f"its zstd frame declares {declared} B, its header {size} B")
                if size <= cap:
                    raw = self._zstd.decompress(data, max_output_size=size)
                else:
                    with self._zstd.stream_reader(data) as reader:
                        raw = _read_capped(reader.read, size, cap)
            except Corrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - zstandard raises ZstdError, MemoryError, ...
                raise Corrupt(f"zstd data cannot be decompressed: {exc}") from None
        elif comp == "lz4":
            import lz4.frame

            dec = lz4.frame.LZ4FrameDecompressor()
            try:
                dec.decompress(data, max_length=0)
                raw = _read_capped(lambda n: dec.decompress(b"", max_length=n), size, cap)
            except Exception as exc:  # noqa: BLE001 - lz4 raises RuntimeError, ...
                raise Corrupt(f"lz4 data cannot be decompressed: {exc}") from None
        elif comp.replace("-", "").replace("_", "").isalnum():
            raise Unsupported(f"chunk compression {comp!r} is not supported (supported: zstd, lz4, none)")
        else:
            raise Corrupt(f"compression name {comp!r}")
        if len(raw) != size:
            raise Corrupt(f"it holds {len(raw)} B of records, its header says {size} B")
        return raw


def _read_capped(read: Callable[[int], bytes], size: int, cap: int) -> bytes:
    """Up to ``size + 1`` bytes from ``read(n)`` in pieces of at most ``cap`` bytes (stops at EOF)."""
    pieces: list[bytes] = []
    got = 0
    while got <= size:
        piece = read(min(cap, size + 1 - got))
        if not piece:
            break
        pieces.append(piece)
        got += len(piece)
    return pieces[0] if len(pieces) == 1 else b"".join(pieces)
