"""MCAP reader: JSON, ROS 2 (CDR) and protobuf messages, indexed or not, whole or truncated.

The file is read **linearly**, record by record (magic, header, then the data
section up to DataEnd); the summary section and the indexes are not needed.
This one path covers indexed, unindexed and chunkless files, and a truncated
file simply ends early: everything up to the last complete record (and chunk)
is salvaged and the caller is told how many seconds were recovered.

Speed.  The plain ``mcap`` reader decodes message by message (about 15 µs a
JSON message).  Here each chunk is decompressed once (zstd/lz4), its Message
records are scanned with ``struct.unpack_from`` and grouped per channel, and
the payloads of one JSON channel in one chunk are decoded with a single
``json.loads(b"[" + b",".join(payloads) + b"]")``; fields are then pulled
into numpy arrays.  Memory stays low because only one chunk is held
uncompressed at a time.  ROS 2 (``cdr`` / ``ros2msg``) and protobuf messages go
through the decoders of ``mcap-ros2-support`` and ``mcap-protobuf-support``,
one message at a time.

Time stamps: the sample time of a message is its ``log_time`` [ns], converted
to seconds.  Messages may be stored out of order (across chunks); each topic is
sorted by log_time, and two messages of one topic with the same log_time are an
error (:class:`~tyrefit.exceptions.TimestampError`).
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..exceptions import FileFormatError, TimestampError
from .channel_map import ChannelMap
from .raw import Diagnostics, RawChannel, RawRecording, entry_for
from .schema import unit_of

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END = 0x07, 0x0C, 0x0F

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc


# ----------------------------------------------------------------------------- records
def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n


def _bytes(buf: bytes | memoryview, pos: int, wide: bool = False) -> tuple[bytes, int]:
    if wide:
        (n,) = _U64.unpack_from(buf, pos)
        pos += 8
    else:
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
    return bytes(buf[pos:pos + n]), pos + n


def _string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out: dict[str, str] = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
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


def _parse_schema(body: bytes | memoryview) -> SchemaRec:
    (sid,) = _U16.unpack_from(body, 0)
    name, pos = _string(body, 2)
    enc, pos = _string(body, pos)
    data, _ = _bytes(body, pos)
    return SchemaRec(sid, name, enc, data)


def _parse_channel(body: bytes | memoryview) -> ChannelRec:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    enc, pos = _string(body, pos)
    return ChannelRec(cid, sid, topic, enc)


# ----------------------------------------------------------------------------- decoding
def _getter(path: str) -> Callable[[Any], Any]:
    """Field accessor for dicts (JSON) and objects (ROS 2, protobuf); ``a.b`` walks nested fields."""
    parts = path.split(".")

    def get(obj: Any) -> Any:
        for p in parts:
            if obj is None:
                return None
            obj = obj.get(p) if isinstance(obj, dict) else getattr(obj, p, None)
        return obj

    return get


def _to_float(values: list[Any], topic: str, fld: str) -> np.ndarray:
    try:
        return np.array(values, dtype=float)
    except (TypeError, ValueError):
        bad = next(v for v in values if v is not None and not isinstance(v, (int, float)))
        raise FileFormatError(
            f"field {fld!r} of topic {topic} is not a number (got {str(bad)[:40]!r}); "
            "map a numeric field in the channel map"
        ) from None


def _numeric_fields(obj: Any) -> list[str]:
    """Top-level numeric fields of a decoded message (for listing what a topic holds)."""
    if isinstance(obj, dict):
        return [k for k, v in obj.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
                or v is None]
    slots = getattr(obj, "__slots__", None)
    if slots:  # ROS 2 dynamic message
        return [s for s in slots if isinstance(getattr(obj, s, None), (int, float))]
    desc = getattr(obj, "DESCRIPTOR", None)
    if desc is not None:  # protobuf
        num = {1, 2, 3, 4, 5, 6}  # CPPTYPE int32 int64 uint32 uint64 double float
        return [f.name for f in desc.fields if f.cpp_type in num]
    return []


def _present(objs: list[Any], path: str) -> bool:
    """True when field ``path`` exists in at least one decoded message (JSON: key present)."""
    head, _, rest = path.partition(".")
    if isinstance(objs[0], dict):
        subs = [o[head] for o in objs if isinstance(o, dict) and head in o]
    else:
        subs = [getattr(o, head) for o in objs[:1] if hasattr(o, head)]
    if not subs:
        return False
    return _present(subs, rest) if rest else True


@dataclass
class _Topic:
    """Everything gathered for one channel (topic)."""

    chan: ChannelRec
    schema: SchemaRec | None
    wanted: list[str]  #: field paths to extract
    decoder: Callable[[bytes], Any] | None = None
    times: list[np.ndarray] = field(default_factory=list)
    values: dict[str, list[np.ndarray]] = field(default_factory=dict)
    n: int = 0
    listed: list[str] = field(default_factory=list)  #: fields shown by inspect
    seen: set[str] = field(default_factory=set)  #: fields present in at least one message

    @property
    def encoding_label(self) -> str:
        enc = self.chan.message_encoding
        if enc == "cdr":
            return "ros2msg"
        return enc


def _decoder_for(topic: _Topic, path: Path) -> Callable[[bytes], Any] | None:
    """None for JSON (batched fast path); a per-message decoder otherwise."""
    enc = topic.chan.message_encoding
    sch = topic.schema
    if enc == "json":
        return None
    from mcap.records import Schema

    schema = None if sch is None else Schema(id=sch.id, name=sch.name, encoding=sch.encoding, data=sch.data)
    try:
        if enc == "cdr":
            from mcap_ros2.decoder import DecoderFactory as Ros2Factory

            dec = Ros2Factory().decoder_for(enc, schema)
        elif enc == "protobuf":
            from mcap_protobuf.decoder import DecoderFactory as ProtoFactory

            dec = ProtoFactory().decoder_for(enc, schema)
        else:
            dec = None
    except Exception as exc:  # noqa: BLE001 - third-party schema parsers raise anything
        name = sch.name if sch else "?"
        raise FileFormatError(
            f"{path}: schema {name!r} of topic {topic.chan.topic} ({enc}) cannot be parsed: {exc}"
        ) from None
    if dec is None:
        sch_enc = sch.encoding if sch else "none"
        raise FileFormatError(
            f"{path}: topic {topic.chan.topic} uses message encoding {enc!r} with schema encoding "
            f"{sch_enc!r}, which tyrefit cannot decode; supported: json (jsonschema), "
            "cdr (ros2msg), protobuf"
        )
    return dec


def _decode_json(payloads: list[Any], topic: _Topic, times: list[int], path: Path) -> list[Any]:
    try:
        objs = json.loads(b"[" + b",".join(payloads) + b"]")
    except (ValueError, UnicodeDecodeError):
        objs = None
    if objs is not None and len(objs) == len(payloads) and set(map(type, objs)) == {dict}:
        return objs
    for i, p in enumerate(payloads):  # find the culprit for the message
        try:
            obj = json.loads(bytes(p))
        except (ValueError, UnicodeDecodeError) as exc:
            raise FileFormatError(
                f"{path}: message at log_time {times[i] / 1e9:.6f} s on topic {topic.chan.topic} cannot "
                f"be decoded as JSON (schema {topic.schema.name if topic.schema else '?'}): {exc}"
            ) from None
        if not isinstance(obj, dict):
            raise FileFormatError(
                f"{path}: message at log_time {times[i] / 1e9:.6f} s on topic {topic.chan.topic} is "
                f"JSON {type(obj).__name__}, not an object with fields"
            )
    raise FileFormatError(f"{path}: messages on topic {topic.chan.topic} cannot be decoded as JSON")


def _decode_each(payloads: list[Any], topic: _Topic, times: list[int], path: Path) -> list[Any]:
    dec = topic.decoder
    out = []
    for i, p in enumerate(payloads):
        try:
            out.append(dec(bytes(p)))  # type: ignore[misc]
        except Exception as exc:  # noqa: BLE001 - decoders raise struct.error, DecodeError, ...
            raise FileFormatError(
                f"{path}: message at log_time {times[i] / 1e9:.6f} s on topic {topic.chan.topic} cannot "
                f"be decoded with its schema {topic.schema.name if topic.schema else '?'} "
                f"({topic.chan.message_encoding}): {type(exc).__name__}: {exc}"
            ) from None
    return out


def _extract(objs: list[Any], topic: _Topic) -> dict[str, np.ndarray]:
    if not topic.listed and objs:
        topic.listed = sorted(set(_numeric_fields(objs[0])) | set(topic.wanted))
    names = topic.listed
    for f in names:
        if f not in topic.seen and objs and _present(objs, f):
            topic.seen.add(f)
    out: dict[str, np.ndarray] = {}
    simple = [f for f in names if "." not in f]
    if objs and isinstance(objs[0], dict) and len(simple) > 1:
        try:
            rows = list(map(itemgetter(*simple), objs))
            arr = np.array(rows, dtype=float)
            for j, f in enumerate(simple):
                out[f] = arr[:, j]
        except (KeyError, TypeError, ValueError):
            out = {}
    for f in names:
        if f in out:
            continue
        if objs and isinstance(objs[0], dict) and "." not in f:
            vals = [o.get(f) for o in objs]
        else:
            g = _getter(f)
            vals = [g(o) for o in objs]
        out[f] = _to_float(vals, topic.chan.topic, f)
    return out


# ----------------------------------------------------------------------------- the scan
@dataclass
class McapContent:
    """Messages of an MCAP file, per topic, sorted by log_time."""

    topics: dict[str, _Topic]
    metadata: dict[str, dict[str, str]]
    profile: str
    truncated: str  #: "" or why the read stopped early
    lost_chunks: int


class _Scanner:
    def __init__(self, path: Path, wanted: dict[str, list[str]]):
        self.path = path
        self.wanted = wanted
        self.schemas: dict[int, SchemaRec] = {}
        self.channels: dict[int, _Topic] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = ""
        self.lost_chunks = 0
        self._zstd: Any = None

    # records ---------------------------------------------------------------
    def _channel(self, body: bytes | memoryview) -> None:
        ch = _parse_channel(body)
        if ch.id in self.channels:
            return
        sch = self.schemas.get(ch.schema_id)
        t = _Topic(ch, sch, list(self.wanted.get(ch.topic, [])))
        if t.wanted:
            t.decoder = _decoder_for(t, self.path)
        self.channels[ch.id] = t

    def _decompress(self, compression: str, data: bytes, size: int) -> bytes:
        if compression == "":
            return data
        if compression == "zstd":
            if self._zstd is None:
                import zstandard

                self._zstd = zstandard.ZstdDecompressor()
            return self._zstd.decompress(data, max_output_size=size)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.decompress(data)
        raise FileFormatError(f"{self.path}: chunk compression {compression!r} is not supported "
                              "(supported: zstd, lz4, none)")

    def _records(self, buf: bytes | memoryview, groups: dict[int, tuple[list[int], list[Any]]]) -> None:
        """Walk the records of a chunk (or of an unchunked data section) and group messages."""
        unpack_rec = _REC.unpack_from
        unpack_msg = _MSG.unpack_from
        mv = memoryview(buf)
        pos = 0
        end = len(buf)
        while pos + 9 <= end:
            op, ln = unpack_rec(buf, pos)
            body_start = pos + 9
            nxt = body_start + ln
            if nxt > end:
                raise FileFormatError(f"{self.path}: a record inside a chunk runs past the chunk's end")
            if op == OP_MESSAGE:
                cid, _seq, log_time, _pub = unpack_msg(buf, body_start)
                g = groups.get(cid)
                if g is None:
                    if cid not in self.channels:
                        raise FileFormatError(f"{self.path}: message on unknown channel id {cid} "
                                              "(no Channel record before it)")
                    g = groups[cid] = ([], [])
                g[0].append(log_time)
                g[1].append(mv[body_start + 22:nxt])
            elif op == OP_SCHEMA:
                s = _parse_schema(mv[body_start:nxt])
                self.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                self._channel(mv[body_start:nxt])
            pos = nxt

    def _flush(self, groups: dict[int, tuple[list[int], list[Any]]]) -> None:
        for cid, (times, payloads) in groups.items():
            topic = self.channels[cid]
            topic.n += len(times)
            topic.times.append(np.array(times, dtype=np.int64))
            if not topic.wanted:
                continue
            if topic.decoder is None:
                objs = _decode_json(payloads, topic, times, self.path)
            else:
                objs = _decode_each(payloads, topic, times, self.path)
            vals = _extract(objs, topic)
            for f in topic.listed:
                topic.values.setdefault(f, []).append(vals[f])
        groups.clear()

    def run(self) -> McapContent:
        truncated = ""
        with open(self.path, "rb") as fh:
            file_size = os.fstat(fh.fileno()).st_size
            head = fh.read(8)
            if head != MAGIC:
                raise FileFormatError(f"{self.path}: not an MCAP file (bad magic bytes)")
            loose: dict[int, tuple[list[int], list[Any]]] = {}
            chunk: bytes | None = None  # a chunk waits for the MessageIndex records that follow it
            index: dict[int, bytes] = {}
            done = False
            while not done:
                rec_head = fh.read(9)
                if len(rec_head) < 9:
                    truncated = "the file ends without a DataEnd record" if not rec_head \
                        else "the file ends inside a record header"
                    break
                op, ln = _REC.unpack(rec_head)
                if op == OP_MESSAGE_INDEX and chunk is not None:
                    body = fh.read(ln)
                    if len(body) < ln:
                        truncated = "the file ends inside a message index"
                        break
                    (cid,) = _U16.unpack_from(body, 0)
                    (nbytes,) = _U32.unpack_from(body, 2)
                    index[cid] = body[6:6 + nbytes]
                    continue
                if chunk is not None:
                    self._chunk(chunk, index)
                    chunk, index = None, {}
                if op == OP_MESSAGE and ln >= 22:
                    body = fh.read(ln)
                    if len(body) < ln:
                        truncated = "the file ends inside a message record"
                        break
                    self._records(rec_head + body, loose)
                    if sum(len(g[0]) for g in loose.values()) >= 20000:
                        self._flush(loose)
                    continue
                if loose:
                    self._flush(loose)
                if op == OP_CHUNK:
                    chunk = fh.read(ln)
                    if len(chunk) < ln:
                        chunk = None
                        truncated = "the file ends inside a chunk"
                        break
                elif op in (OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_HEADER):
                    body = fh.read(ln)
                    if len(body) < ln:
                        truncated = "the file ends inside a record"
                        break
                    if op == OP_SCHEMA:
                        s = _parse_schema(body)
                        self.schemas.setdefault(s.id, s)
                    elif op == OP_CHANNEL:
                        self._channel(body)
                    elif op == OP_METADATA:
                        name, pos = _string(body, 0)
                        self.metadata[name], _ = _string_map(body, pos)
                    else:
                        self.profile, _ = _string(body, 0)
                elif op in (OP_DATA_END, OP_FOOTER):
                    done = True
                else:  # indexes, attachments, unknown records: skip
                    here = fh.tell()
                    if file_size < here + ln:
                        truncated = "the file ends inside a record"
                        break
                    fh.seek(here + ln)
            if chunk is not None:
                self._chunk(chunk, index)
            if loose:
                self._flush(loose)
        return McapContent({}, self.metadata, self.profile, truncated, self.lost_chunks)

    def _chunk(self, body: bytes, index: dict[int, bytes]) -> None:
        start, end, size, _crc = _CHUNK_HEAD.unpack_from(body, 0)
        compression, pos = _string(body, _CHUNK_HEAD.size)
        (n,) = _U64.unpack_from(body, pos)
        pos += 8
        data = body[pos:pos + n]
        try:
            raw = self._decompress(compression, data, size)
        except FileFormatError:
            raise
        except Exception:  # noqa: BLE001 - zstd/lz4 raise their own error types
            self.lost_chunks += 1
            return
        groups = self._indexed_groups(raw, index) if index else None
        if groups is None:
            groups = {}
            self._records(raw, groups)
        self._flush(groups)

    def _indexed_groups(self, raw: bytes, index: dict[int, bytes]) -> dict[int, tuple[Any, list[Any]]] | None:
        """Group a chunk's messages using its MessageIndex records (no Python loop over records).

        Returns None (caller scans the records) when the index does not match
        the chunk: unknown channel, an offset that is not a Message record of
        that channel, or a record running past the chunk's end.
        """
        buf = np.frombuffer(raw, dtype=np.uint8)
        size = buf.size
        mv = memoryview(raw)
        out: dict[int, tuple[Any, list[Any]]] = {}
        for cid, entries in index.items():
            if cid not in self.channels:
                return None
            pairs = np.frombuffer(entries, dtype="<u8").reshape(-1, 2)
            offsets = np.sort(pairs[:, 1].astype(np.int64))
            if offsets.size == 0:
                continue
            if offsets[-1] + 31 > size or offsets[0] < 0:
                return None
            if (buf[offsets] != OP_MESSAGE).any():
                return None
            length = _gather(buf, offsets + 1, 8, "<u8").astype(np.int64)
            chan = _gather(buf, offsets + 9, 2, "<u2")
            log_time = _gather(buf, offsets + 15, 8, "<u8").astype(np.int64)
            stops = offsets + 9 + length
            if (chan != cid).any() or (length < 22).any() or stops[-1] > size or (stops > size).any():
                return None
            starts = (offsets + 31).tolist()
            out[cid] = (log_time, [mv[a:b] for a, b in zip(starts, stops.tolist())])
        return out


def _gather(buf: np.ndarray, at: np.ndarray, width: int, dtype: str) -> np.ndarray:
    """Little-endian integers of ``width`` bytes read at byte positions ``at`` of ``buf``."""
    idx = at[:, None] + np.arange(width)
    return np.ascontiguousarray(buf[idx]).view(dtype).reshape(-1)


def scan(path: str | Path, wanted: dict[str, list[str]]) -> McapContent:
    """Read every message of an MCAP file; decode the ``wanted`` fields per topic.

    Returns per topic the sorted log_times [ns] and the field arrays.
    """
    path = Path(path)
    sc = _Scanner(path, wanted)
    content = sc.run()
    topics: dict[str, _Topic] = {}
    for topic in sc.channels.values():
        if topic.chan.topic in topics:  # two channels on one topic: merge
            other = topics[topic.chan.topic]
            other.times += topic.times
            for f, arrs in topic.values.items():
                other.values.setdefault(f, []).extend(arrs)
            other.n += topic.n
            continue
        topics[topic.chan.topic] = topic
    for topic in topics.values():
        _sort_topic(topic, path)
    content.topics = topics
    return content


def _sort_topic(topic: _Topic, path: Path) -> None:
    t = np.concatenate(topic.times) if topic.times else np.zeros(0, dtype=np.int64)
    vals = {f: np.concatenate(a) for f, a in topic.values.items()}
    if t.size > 1:
        d = np.diff(t)
        if (d < 0).any():
            order = np.argsort(t, kind="stable")
            t = t[order]
            vals = {f: v[order] for f, v in vals.items()}
            d = np.diff(t)
        dup = np.flatnonzero(d == 0)
        if dup.size:
            i = int(dup[0])
            raise TimestampError(
                f"{path}: topic {topic.chan.topic} has two messages with the same log_time "
                f"{t[i]} ns ({t[i] / 1e9:.6f} s, message #{i + 2} in time order); "
                "each message of a topic needs its own time stamp"
            )
    topic.times = [t]
    topic.values = {f: [v] for f, v in vals.items()}


def read_mcap(path: str | Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    """Read an MCAP file into a :class:`RawRecording` using the channel map's topic/field entries."""
    path = Path(path)
    wanted: dict[str, list[str]] = {}
    for name, src in cmap.entries.items():
        if src is not None and src.topic and src.field:
            wanted.setdefault(src.topic, [])
            if src.field not in wanted[src.topic]:
                wanted[src.topic].append(src.field)
    content = scan(path, wanted)
    n_total = sum(t.n for t in content.topics.values())
    if n_total == 0:
        if content.truncated:
            raise FileFormatError(f"{path}: MCAP file is truncated ({content.truncated}) and no complete "
                                  "message could be recovered")
        raise FileFormatError(f"{path}: MCAP file holds no messages")
    encodings = sorted({t.encoding_label for t in content.topics.values() if t.wanted}) or \
        sorted({t.encoding_label for t in content.topics.values()})
    rec = RawRecording(source=str(path), format="mcap/" + "+".join(encodings),
                       provenance=dict(content.metadata.get("provenance", {})), channel_map=cmap.label)
    by_key: dict[tuple[str, str], str] = {}
    for name, src in cmap.entries.items():
        if src is not None and src.topic and src.field:
            by_key.setdefault((src.topic, src.field), name)
    t_min, t_max = np.inf, -np.inf
    for tname in sorted(content.topics):
        topic = content.topics[tname]
        t = topic.times[0].astype(float) / 1e9
        if t.size:
            t_min, t_max = min(t_min, t[0]), max(t_max, t[-1])
        sch = topic.schema.name if topic.schema else "no schema"
        rec.entries.append(entry_for(tname, "topic", t, None, "", "",
                                     detail=f"{sch} ({topic.encoding_label})"))
        for f in topic.listed:
            v = topic.values[f][0]
            name = by_key.get((tname, f), "")
            src = cmap.entries.get(name) if name else None
            unit = (src.unit if src else None) or (unit_of(name) if name else "")
            rec.entries.append(entry_for(f"{tname}.{f}", "field", t, v, unit, name if f in topic.seen else ""))
            if name and f in topic.seen:
                rec.channels[name] = RawChannel(name, f"{tname}.{f}", src.unit if src else None, t, v,
                                                "channel map" if src and src.unit else "")
    if content.truncated:
        diag.warn(
            f"{path} is truncated ({content.truncated}): salvaged {n_total} messages, "
            f"{t_max - t_min:.2f} s of data recovered (t = {t_min:.3f} to {t_max:.3f} s)"
        )
    if content.lost_chunks:
        diag.warn(f"{path}: {content.lost_chunks} chunk(s) could not be decompressed and were skipped")
    return rec
