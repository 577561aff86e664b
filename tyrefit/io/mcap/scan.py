"""MCAP record framing: walks the records of an MCAP file, whole, truncated or damaged.

An MCAP file is the magic ``\\x89MCAP0\\r\\n`` followed by records (opcode u8,
length u64 little-endian, body).  :class:`RecordScanner` reads the data section
linearly, record by record, up to DataEnd; the summary section is not needed.
Subclasses receive Schema and Channel records and, per chunk, the messages
grouped by channel id (:meth:`RecordScanner._flush`).

A chunk's own records are the truth; its MessageIndex records only speed up
the grouping.  An index that is missing, cut off or inconsistent is completed
(or replaced) by reading the chunk's records.

Damage is salvaged and described in :attr:`RecordScanner.issues` (one sentence
each, without the file name) or :attr:`RecordScanner.truncated`:

* a file that ends early keeps everything up to its last complete chunk or
  record; a cut inside the message indexes that follow a chunk keeps the whole
  chunk;
* a chunk whose CRC does not match, whose data cannot be decompressed or whose
  records do not parse is skipped (its byte offset and time range are named);
* a record whose length field cannot be right (it runs past the end of the
  file, or it disagrees with the record's content) is reported as corrupt and
  the scan resynchronises on the next plausible record start: a known opcode
  with a length that fits in the file, confirmed by a chunk header that
  matches its length, a consistent MessageIndex, or the records that follow it.
  A chunk whose length field alone is wrong is read with the length its header
  implies.

No allocation is sized by an unvalidated length: record bodies are read only
when they fit in the file, and chunks are decompressed by
:class:`~tyrefit.io.mcap.records.Inflater`.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import Any, BinaryIO, Sequence

import numpy as np

from ...exceptions import FileFormatError
from .records import (INDEX_HEAD, MAGIC, MAX_PARSED, MAX_RECORD, MSG, MSG_HEAD, OP_CHANNEL, OP_CHUNK,
                           OP_DATA_END, OP_FOOTER, OP_MESSAGE, OP_MESSAGE_INDEX, OP_METADATA, OP_SCHEMA, PARSERS,
                           REC, RECORD_NAMES, U16, ChannelRec, ChunkHead, Corrupt, Groups, Inflater, SchemaRec,
                           Unsupported, gather, index_matches, parse_channel, parse_chunk_head, parse_header,
                           parse_metadata, parse_schema)


# ----------------------------------------------------------------------------- the scanner
class RecordScanner:
    """Walks the data section of an MCAP file; subclasses decode what :meth:`_flush` receives."""

    def __init__(self, path: Path, preload: Sequence[SchemaRec | ChannelRec] = ()):
        self.path = path
        self.schemas: dict[int, SchemaRec] = {}
        self.channels: dict[int, Any] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = ""
        self.truncated = ""  #: "" or where the file ends early
        self.issues: list[str] = []  #: damage that was skipped, one sentence each
        self.skipped: dict[int, list[int]] = {}  #: channel id -> [messages, first byte offset]
        self.unsupported = ""  #: why a chunk could not be decompressed at all ("" if none)
        self.size = 0
        self._where = 0  #: byte offset of the chunk being read
        self.rescued: list[SchemaRec | ChannelRec] = []  #: summary records for the skipped channel ids
        self._preload = list(preload)
        self._fh: BinaryIO | None = None
        self._inflate = Inflater(0)

    # hooks -----------------------------------------------------------------
    def _channel(self, rec: ChannelRec) -> None:
        self.channels.setdefault(rec.id, rec)

    def _flush(self, groups: Groups) -> None:
        raise NotImplementedError

    # file ------------------------------------------------------------------
    def _read(self, pos: int, n: int) -> bytes:
        assert self._fh is not None
        try:
            self._fh.seek(pos)
            return self._fh.read(n)
        except OSError as exc:
            raise FileFormatError(f"{self.path}: cannot be read at byte {pos} ({exc.strerror or exc}); copy the "
                                  "file to a sound disk and try again") from None

    def run(self) -> None:
        try:
            fh = open(self.path, "rb")
        except OSError as exc:
            raise FileFormatError(f"{self.path}: cannot be read ({exc.strerror or exc})") from None
        with fh:
            self.size = os.fstat(fh.fileno()).st_size
            self._inflate = Inflater(self.size)
            if fh.read(8) != MAGIC:
                raise FileFormatError(f"{self.path}: not an MCAP file (bad magic bytes)")
            self._fh = fh
            for rec in self._preload:
                if isinstance(rec, SchemaRec):
                    self.schemas.setdefault(rec.id, rec)
                else:
                    self._channel(rec)
            try:
                self._walk()
            finally:
                self._fh = None
        if self.skipped:
            ids = sorted(self.skipped)
            n = sum(c for c, _ in self.skipped.values())
            first = min(w for _, w in self.skipped.values())
            self.issues.append(
                f"{n} message(s) on channel id(s) {', '.join(map(str, ids))} skipped (the first at byte {first}): "
                "no valid Channel record defines those ids; re-copy the file from the logger to recover them")

    def _walk(self) -> None:
        self._pending: tuple[int, ChunkHead, bytes] | None = None  # a chunk waits for its MessageIndex records
        self._index: dict[int, bytes] = {}
        self._loose: Groups = {}
        self._n_loose = 0
        pos: int | None = 8
        while pos is not None:
            pos = self._step(pos)
        self._close_chunk()
        if self._loose:
            self._flush(self._loose)

    def _step(self, pos: int) -> int | None:
        """Handle the record at ``pos``; the position of the next one (None: the scan ends)."""
        size = self.size
        if size - pos < 9:
            self.truncated = (f"the file ends at byte {pos} without a DataEnd record" if pos >= size
                              else f"the file ends inside the record header at byte {pos}")
            return None
        op, ln = REC.unpack(self._read(pos, 9))
        room = size - pos - 9
        if op == OP_MESSAGE_INDEX and index_matches(self._read(pos + 9, INDEX_HEAD.size), ln):
            if ln > room:
                self.truncated = f"the file ends inside the message index at byte {pos}"
                return None
            if self._pending is not None:
                body = self._read(pos + 9, ln)
                self._index[U16.unpack_from(body, 0)[0]] = body[INDEX_HEAD.size:]
            return pos + 9 + ln
        self._close_chunk()
        if op not in RECORD_NAMES and ln <= room and self._holds_chunk(pos, ln):
            self.issues.append(f"corrupt opcode 0x{op:02x} at byte {pos}: the record holds a chunk whose header "
                               "matches its length, and was read as one")
            op = OP_CHUNK
        if op == OP_CHUNK:
            try:
                chunk = self._chunk_record(pos, ln)
            except Corrupt as exc:
                return self._bad(pos, op, ln, str(exc))
            if isinstance(chunk, str):
                self.truncated = chunk
                return None
            head, ln = chunk
            if self._loose:
                self._flush(self._loose)
                self._n_loose = 0
            self._pending = (pos, head, self._read(pos + 9, ln))
        elif ln > room:
            return self._past_end(pos, op, ln)
        elif op == OP_MESSAGE:
            if ln < MSG_HEAD:
                return self._bad(pos, op, ln, f"{ln} B is shorter than a message header")
            end = pos + 9 + ln
            if end < size and not self._plausible_head(end):  # no CRC protects a loose message: check its end
                return self._bad(pos, op, ln, f"no record starts where it ends, at byte {end}")
            self._loose_message(pos, self._read(pos + 9, ln))
        elif op in PARSERS:
            try:
                self._record(op, self._read(pos + 9, ln))
            except Corrupt as exc:
                return self._bad(pos, op, ln, str(exc))
        elif op == OP_DATA_END:
            if self.skipped:
                self._summary_channels(pos + 9 + ln)
            return None
        elif op == OP_FOOTER:
            return None
        elif op == OP_MESSAGE_INDEX:
            return self._bad(pos, op, ln, "its entries do not match its length")
        elif op == 0:
            return self._bad(pos, op, ln, "opcode 0x00 is not a record")
        return pos + 9 + ln  # chunk indexes, attachments, records of later MCAP versions: skipped

    def _close_chunk(self) -> None:
        if self._pending is not None:
            self._chunk(*self._pending, self._index)
            self._pending, self._index = None, {}

    def _loose_message(self, pos: int, body: bytes) -> None:
        cid, _seq, log_time, _pub = MSG.unpack_from(body, 0)
        if cid not in self.channels:
            self._skip_message(cid, pos)
            return
        g = self._loose.get(cid)
        if g is None:
            g = self._loose[cid] = ([], [])
        g[0].append(log_time)
        g[1].append(memoryview(body)[MSG_HEAD:])
        self._n_loose += 1
        if self._n_loose >= 20000:
            self._flush(self._loose)
            self._n_loose = 0

    def _summary_channels(self, pos: int) -> None:
        """Collect the summary's Schema and Channel records for channel ids whose messages were skipped."""
        found: dict[int, ChannelRec] = {}
        schemas: dict[int, SchemaRec] = {}
        while pos + 9 <= self.size:
            op, ln = REC.unpack(self._read(pos, 9))
            if op == OP_FOOTER or ln > self.size - pos - 9:
                break
            try:
                if op == OP_CHANNEL:
                    ch = parse_channel(self._read(pos + 9, ln))
                    if ch.id in self.skipped:
                        found[ch.id] = ch
                elif op == OP_SCHEMA:
                    sch = parse_schema(self._read(pos + 9, ln))
                    schemas[sch.id] = sch
            except Corrupt:
                pass
            pos += 9 + ln
        self.rescued = [schemas[c.schema_id] for c in found.values() if c.schema_id in schemas]
        self.rescued += list(found.values())

    def _record(self, op: int, body: bytes) -> None:
        if op == OP_SCHEMA:
            s = parse_schema(body)
            self.schemas.setdefault(s.id, s)
        elif op == OP_CHANNEL:
            self._channel(parse_channel(body))
        elif op == OP_METADATA:
            name, values = parse_metadata(body)
            self.metadata[name] = values
        else:
            self.profile = parse_header(body)

    def _skip_message(self, cid: int, where: int, n: int = 1) -> None:
        self.skipped.setdefault(cid, [0, where])[0] += n

    # damage ----------------------------------------------------------------
    def _chunk_record(self, pos: int, ln: int) -> tuple[ChunkHead, int] | str:
        """(header, body length) of the Chunk record at ``pos``, or why the file ends inside it.

        A length field that disagrees with the chunk header is replaced by the
        header's length when a valid record (or the end of the file) follows
        there; otherwise :class:`Corrupt` is raised.
        """
        room = self.size - pos - 9
        head = parse_chunk_head(self._read(pos + 9, min(room, 128)))
        if head is None:
            if ln > room:
                return f"the file ends inside the chunk at byte {pos}"
            raise Corrupt(f"{ln} B is too short for a chunk header")
        if head.length != ln:
            if head.length > room or not self._valid_at(pos + 9 + head.length):
                if ln > room:
                    raise Corrupt(f"length {ln} B runs past the end of the file at {self.size} B")
                raise Corrupt(f"its header gives a length of {head.length} B, its length field {ln} B")
            self.issues.append(
                f"corrupt length field in the chunk record at byte {pos} ({ln} B; the chunk header gives "
                f"{head.length} B): the chunk was read with the header's length")
            ln = head.length
        if ln > room:
            return f"the file ends inside the chunk at byte {pos}"
        return head, ln

    def _past_end(self, pos: int, op: int, ln: int) -> int | None:
        """A record at ``pos`` whose length runs past the end of the file: truncated or corrupt."""
        nxt = self._resync(pos + 1)
        name = RECORD_NAMES.get(op)
        if nxt is None and name and op != OP_CHUNK and ln <= MAX_RECORD:
            kind = "message record" if op == OP_MESSAGE else f"{name} record"
            self.truncated = f"the file ends inside the {kind} at byte {pos}"
            return None
        return self._report(pos, op, f"length {ln} B runs past the end of the file at {self.size} B", nxt)

    def _bad(self, pos: int, op: int, ln: int, why: str) -> int | None:
        """Where to go on after a record whose content is corrupt (None: nowhere)."""
        end = pos + 9 + ln
        if end <= self.size and self._valid_at(end):
            if op != OP_MESSAGE_INDEX:  # an index only speeds up reading its chunk
                self.issues.append(f"corrupt {_what(op)} at byte {pos} skipped: {why}")
            return end
        return self._report(pos, op, why, self._resync(pos + 1))

    def _report(self, pos: int, op: int, why: str, nxt: int | None) -> int | None:
        if nxt is None:
            self.issues.append(f"corrupt {_what(op)} at byte {pos} ({why}) and no valid record after it: the "
                               f"last {self.size - pos} bytes of the file were not read")
        else:
            self.issues.append(f"corrupt {_what(op)} at byte {pos} ({why}): skipped {nxt - pos} bytes to the "
                               f"next valid record at byte {nxt}; re-copy the file from the logger to recover them")
        return nxt

    def _plausible_head(self, p: int) -> bool:
        """True when the 9 bytes at ``p`` can be a record header: an opcode the spec defines (0x01-0x0f;
        its length is judged when it is read), or one it leaves to private records (0x80-0xff) with a
        length that fits in the file."""
        head = self._read(p, 9)
        if len(head) < 9:
            return False
        op, ln = REC.unpack(head)
        return op in RECORD_NAMES or (op >= 0x80 and ln <= self.size - p - 9)

    def _holds_chunk(self, pos: int, ln: int) -> bool:
        """True when the body at ``pos`` starts with a chunk header matching length ``ln``."""
        try:
            head = parse_chunk_head(self._read(pos + 9, min(ln, 128)))
        except Corrupt:
            return False
        return head is not None and head.length == ln and head.compression in ("", "zstd", "lz4")

    def _resync(self, start: int) -> int | None:
        """The first plausible record start at or after ``start`` (None: there is none)."""
        size = self.size
        known = np.array(sorted(RECORD_NAMES), dtype=np.uint8)
        p, block = start, 1 << 16
        while p + 9 <= size:
            buf = self._read(p, block + 8)
            arr = np.frombuffer(buf, dtype=np.uint8)
            n = arr.size - 8
            if n <= 0:
                break
            cand = np.flatnonzero(np.isin(arr[:n], known))
            if cand.size:
                length = gather(arr, cand + 1, 8, "<u8")
                room = (size - 9 - p - cand).astype(np.uint64)
                for c in cand[length <= room].tolist():
                    if self._valid_at(p + c):
                        return p + c
            p += n
            block = min(block * 2, 1 << 22)
        return None

    def _valid_at(self, p: int, depth: int = 0) -> bool:
        """True when a plausible record starts at ``p`` (or the file ends there)."""
        size = self.size
        if p == size or (p == size - 8 and self._read(p, 8) == MAGIC):
            return True
        if p + 9 > size:
            return False
        op, ln = REC.unpack(self._read(p, 9))
        if op not in RECORD_NAMES or ln > size - p - 9:
            return False
        if op == OP_CHUNK:
            return self._holds_chunk(p, ln)
        if op == OP_FOOTER:
            return ln == 20 and p + 29 == size - 8
        if op == OP_MESSAGE_INDEX:
            if not index_matches(self._read(p + 9, INDEX_HEAD.size), ln):
                return False
            if ln > INDEX_HEAD.size:
                return True
        elif op == OP_MESSAGE:
            if ln < MSG_HEAD or U16.unpack(self._read(p + 9, 2))[0] not in self.channels:
                return False
        elif op in PARSERS:
            if ln > MAX_PARSED:
                return False
            try:
                PARSERS[op](self._read(p + 9, ln))
            except Corrupt:
                return False
        elif op == OP_DATA_END and ln != 4:
            return False
        return depth >= 2 or self._valid_at(p + 9 + ln, depth + 1)

    # chunks ----------------------------------------------------------------
    def _chunk(self, pos: int, head: ChunkHead, body: bytes, index: dict[int, bytes]) -> None:
        self._where = pos
        try:
            raw = self._inflate(head, memoryview(body)[head.data_at:head.length])
            if head.crc and zlib.crc32(raw) != head.crc:
                raise Corrupt(f"CRC mismatch: computed 0x{zlib.crc32(raw):08x}, stored 0x{head.crc:08x}")
            groups = self._indexed_groups(raw, index) if index else None
            if groups is None:
                groups = {}
                self._records(memoryview(raw), groups, pos)
        except Unsupported as exc:
            self.unsupported = self.unsupported or str(exc)
            self.issues.append(f"chunk at byte {pos} skipped: {exc}; its messages from {head.time_range()} "
                               "are missing")
            return
        except Corrupt as exc:
            self.issues.append(f"chunk at byte {pos} is corrupt ({exc}) and was skipped: its messages from "
                               f"{head.time_range()} are missing; re-copy the file from the logger to recover them")
            return
        self._flush(groups)

    def _records(self, buf: memoryview, groups: Groups, where: int, base: int = 0) -> None:
        """Walk the records of (part of) a chunk and group its messages; :class:`Corrupt` if they do not parse."""
        unpack_rec = REC.unpack_from
        unpack_msg = MSG.unpack_from
        channels = self.channels
        pos = 0
        end = len(buf)
        while pos + 9 <= end:
            op, ln = unpack_rec(buf, pos)
            body_start = pos + 9
            nxt = body_start + ln
            if nxt > end:
                raise Corrupt(f"the record at byte {base + pos} of the uncompressed chunk runs past its end")
            if op == OP_MESSAGE:
                if ln < MSG_HEAD:
                    raise Corrupt(f"the message record at byte {base + pos} of the uncompressed chunk is "
                                  f"{ln} B, shorter than a message header")
                cid, _seq, log_time, _pub = unpack_msg(buf, body_start)
                g = groups.get(cid)
                if g is None:
                    if cid not in channels:
                        self._skip_message(cid, where)
                        pos = nxt
                        continue
                    g = groups[cid] = ([], [])
                g[0].append(log_time)
                g[1].append(buf[body_start + MSG_HEAD:nxt])
            elif op in (OP_SCHEMA, OP_CHANNEL):
                try:
                    self._record(op, buf[body_start:nxt])
                except Corrupt as exc:
                    raise Corrupt(f"the {RECORD_NAMES[op]} record at byte {base + pos} of the uncompressed "
                                  f"chunk: {exc}") from None
            elif op == 0:
                raise Corrupt(f"opcode 0x00 at byte {base + pos} of the uncompressed chunk")
            pos = nxt
        if pos != end:
            raise Corrupt(f"the uncompressed chunk ends inside a record header at byte {base + pos}")

    def _indexed_groups(self, raw: bytes, index: dict[int, bytes]) -> Groups | None:
        """Group a chunk's messages using its MessageIndex records (no Python loop over indexed records).

        The bytes no index entry covers are read as records, so an incomplete
        index (a cut, a channel without index) still yields every message.
        Returns None (caller scans the records) when the index does not match
        the chunk: an offset that is not a Message record of that channel,
        records that overlap or run past the chunk's end.
        """
        buf = np.frombuffer(raw, dtype=np.uint8)
        size = buf.size
        parts = [np.frombuffer(e, dtype="<u8").reshape(-1, 2)[:, 1] for e in index.values()]
        owner = np.repeat(np.array(list(index), dtype=np.int64), [p.size for p in parts])
        if owner.size == 0 or size < 9 + MSG_HEAD:
            return None
        offsets = np.concatenate(parts)
        if int(offsets.max()) > size - 9 - MSG_HEAD:
            return None
        offsets = offsets.astype(np.int64)
        order = np.argsort(offsets, kind="stable")
        offsets, owner = offsets[order], owner[order]
        if (buf[offsets] != OP_MESSAGE).any():
            return None
        length = gather(buf, offsets + 1, 8, "<u8")
        if (length < MSG_HEAD).any() or (length > (size - 9 - offsets).astype(np.uint64)).any():
            return None
        stops = offsets + 9 + length.astype(np.int64)
        if (stops[:-1] > offsets[1:]).any() or (gather(buf, offsets + 9, 2, "<u2") != owner).any():
            return None
        log_time = gather(buf, offsets + 15, 8, "<u8")
        out: Groups = {}
        gap_from = np.concatenate(([0], stops))
        gap_to = np.concatenate((offsets, [size]))
        gaps = np.flatnonzero(gap_to > gap_from)
        if gaps.size:
            mv = memoryview(raw)
            try:
                for a, b in zip(gap_from[gaps].tolist(), gap_to[gaps].tolist()):
                    self._records(mv[a:b], out, self._where, a)
            except Corrupt:
                return None
        starts = (offsets + 9 + MSG_HEAD).tolist()
        ends = stops.tolist()
        for cid in index:
            sel = np.flatnonzero(owner == cid)
            if sel.size == 0:
                continue
            if cid not in self.channels:
                self._skip_message(cid, self._where, sel.size)
                continue
            payloads = [raw[starts[i]:ends[i]] for i in sel.tolist()]
            if cid in out:
                times, more = out[cid]
                out[cid] = (np.concatenate([log_time[sel], np.array(times, dtype=np.uint64)]), payloads + more)
            else:
                out[cid] = (log_time[sel], payloads)
        return out


def _what(op: int) -> str:
    """``"Chunk record (opcode 0x06)"``."""
    name = RECORD_NAMES.get(op)
    return f"{name} record (opcode 0x{op:02x})" if name else f"record (unknown opcode 0x{op:02x})"
