"""A bulk MCAP writer for chunked files (about ten times faster than ``mcap.writer.Writer``).

``mcap.writer.Writer.add_message`` costs about 8 µs a message in Python
(record objects, per-field writes).  The synthetic generator writes millions of
messages, so :func:`tyrefit.io.writers.write_mcap` hands all messages at once
to :class:`BulkChunkedWriter`, which packs each chunk's Message records with one
``struct.pack`` per message, builds the MessageIndex records with numpy, and
uses the ``mcap`` package's record classes for everything else (header,
schemas, channels, chunk, statistics, summary, footer), so the layout is the
one the ``mcap`` package writes: Schema and Channel records before the first
chunk, each chunk followed by its MessageIndex records, then metadata,
DataEnd, and (indexed) a summary section with repeated schemas and channels,
statistics, chunk and metadata indexes and summary offsets.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO, Any

import numpy as np

_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log_time, publish_time
_OP_MESSAGE_INDEX = 0x07


class BulkChunkedWriter:
    """Write a chunked MCAP file: register schemas/channels, then :meth:`write_messages` once."""

    def __init__(self, stream: IO[bytes], *, compression: str = "zstd", chunk_size: int = 1024 * 1024,
                 indexed: bool = True, profile: str = "", library: str = "tyrefit", level: int = 3):
        from mcap.data_stream import RecordBuilder
        from mcap.records import Header

        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression must be zstd, lz4 or none, got {compression!r}")
        self._fh = stream
        self._level = int(level)
        self._compression = "" if compression == "none" else compression
        self._chunk_size = int(chunk_size)
        self._indexed = indexed
        self._schemas: list[Any] = []
        self._channels: list[Any] = []
        self._metadata: list[Any] = []
        self._chunk_indexes: list[Any] = []
        self._counts: dict[int, int] = {}
        self._t_range: list[int] = []
        self._n_chunks = 0
        self._rb = RecordBuilder()
        self._fh.write(b"\x89MCAP0\r\n")
        Header(profile=profile, library=library).write(self._rb)
        self._flush()
        self._compressor: Any = None
        if self._compression == "zstd":
            import zstandard

            self._compressor = zstandard.ZstdCompressor(level=self._level)

    # ------------------------------------------------------------------ records
    def _flush(self) -> None:
        data = self._rb.end()
        if data:
            self._fh.write(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        from mcap.records import Schema

        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        schema.write(self._rb)
        self._flush()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        from mcap.records import Channel

        ch = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                     schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels.append(ch)
        ch.write(self._rb)
        self._flush()
        return ch.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        from mcap.records import Metadata, MetadataIndex

        offset = self._fh.tell()
        Metadata(name=name, metadata=dict(data)).write(self._rb)
        length = self._rb.count
        self._flush()
        self._metadata.append(MetadataIndex(offset=offset, length=length, name=name))

    # ------------------------------------------------------------------ messages
    def write_messages(self, channel_ids: np.ndarray, log_times: np.ndarray, payloads: list[bytes]) -> None:
        """Write all messages, in the order given (publish_time = log_time, sequence per channel)."""
        n = len(payloads)
        if n == 0:
            return
        cids = np.asarray(channel_ids, dtype=np.int64)
        times = np.asarray(log_times, dtype=np.int64)
        seq = np.zeros(n, dtype=np.int64)
        for cid in np.unique(cids):
            sel = np.flatnonzero(cids == cid)
            seq[sel] = np.arange(sel.size)
            self._counts[int(cid)] = self._counts.get(int(cid), 0) + int(sel.size)
        lens = np.fromiter(map(len, payloads), dtype=np.int64, count=n) + _MSG_HEAD.size
        ends = np.cumsum(lens)
        self._t_range += [int(times.min()), int(times.max())]
        start = 0
        while start < n:
            base = ends[start - 1] if start else 0
            stop = int(np.searchsorted(ends, base + self._chunk_size, side="left")) + 1
            stop = min(max(stop, start + 1), n)
            self._chunk(cids[start:stop], times[start:stop], seq[start:stop], payloads[start:stop],
                        (ends[start:stop] - lens[start:stop] - base))
            start = stop

    def _chunk(self, cids: np.ndarray, times: np.ndarray, seq: np.ndarray, payloads: list[bytes],
               offsets: np.ndarray) -> None:
        from mcap.records import Chunk, ChunkIndex

        pack = _MSG_HEAD.pack
        parts = []
        for cid, t, s, data in zip(cids.tolist(), times.tolist(), seq.tolist(), payloads):
            parts.append(pack(5, 22 + len(data), cid, s, t, t))
            parts.append(data)
        records = b"".join(parts)
        if self._compression == "zstd":
            data = self._compressor.compress(records)
        elif self._compression == "lz4":
            import lz4.frame

            data = lz4.frame.compress(records)
        else:
            data = records
        chunk = Chunk(compression=self._compression, data=data, message_start_time=int(times.min()),
                      message_end_time=int(times.max()), uncompressed_crc=zlib.crc32(records),
                      uncompressed_size=len(records))
        chunk_start = self._fh.tell()
        chunk.write(self._rb)
        chunk_length = self._rb.count
        self._flush()
        self._n_chunks += 1
        if not self._indexed:
            return
        index_start = self._fh.tell()
        index_offsets: dict[int, int] = {}
        out = []
        pos = 0
        for cid in np.unique(cids).tolist():
            sel = cids == cid
            pairs = np.empty((int(sel.sum()), 2), dtype="<u8")
            pairs[:, 0] = times[sel]
            pairs[:, 1] = offsets[sel]
            body = pairs.tobytes()
            rec = struct.pack("<BQHI", _OP_MESSAGE_INDEX, 2 + 4 + len(body), cid, len(body)) + body
            index_offsets[cid] = index_start + pos
            pos += len(rec)
            out.append(rec)
        self._fh.write(b"".join(out))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=chunk_start, chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=pos, compression=chunk.compression, compressed_size=len(data),
            uncompressed_size=chunk.uncompressed_size,
        ))

    # ------------------------------------------------------------------ end
    def finish(self) -> None:
        from mcap.data_stream import RecordBuilder
        from mcap.opcode import Opcode
        from mcap.records import DataEnd, Footer, Statistics, SummaryOffset

        DataEnd(data_section_crc=0).write(self._rb)
        self._flush()
        if not self._indexed:
            Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(self._rb)
            self._flush()
            self._fh.write(b"\x89MCAP0\r\n")
            return
        summary_start = self._fh.tell()
        sb = RecordBuilder()
        offsets = []

        def group(opcode: int, records: list[Any]) -> None:
            if not records:
                return
            start = sb.count
            for r in records:
                r.write(sb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=sb.count - start))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        stats = Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=len(self._metadata),
            chunk_count=self._n_chunks,
            message_start_time=min(self._t_range) if self._t_range else 0,
            message_end_time=max(self._t_range) if self._t_range else 0,
            channel_message_counts=dict(sorted(self._counts.items())),
        )
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, self._metadata)
        summary_offset_start = summary_start + sb.count
        for off in offsets:
            off.write(sb)
        self._fh.write(sb.end())
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=0).write(self._rb)
        self._flush()
        self._fh.write(b"\x89MCAP0\r\n")
