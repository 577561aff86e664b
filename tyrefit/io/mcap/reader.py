"""MCAP reader: JSON, ROS 2 (CDR) and protobuf messages, indexed or not, whole, truncated or damaged.

The file is read **linearly**, record by record (magic, header, then the data
section up to DataEnd); the summary section is not needed and the message
indexes only speed up the grouping.  This one path covers indexed, unindexed
and chunkless files.  A truncated file simply ends early: every complete chunk
and record is salvaged and the caller is told how many seconds were recovered.
Corrupt chunks are skipped and corrupt record lengths are stepped over (see
:mod:`tyrefit.io.mcap.scan`, records and decompression in
:mod:`tyrefit.io.mcap.records`); each is reported as a
:class:`~tyrefit.exceptions.TelemetryWarning` naming its byte offset.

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
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ...exceptions import FileFormatError, TimestampError
from ..channel_map import ChannelMap
from ..raw import Diagnostics, RawChannel, RawRecording, entry_for
from ..schema import unit_of
from .records import MAGIC, ChannelRec, Groups, SchemaRec
from .scan import RecordScanner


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
    except (TypeError, ValueError, OverflowError):
        bad = next((v for v in values if v is not None and not isinstance(v, float)
                    and not (isinstance(v, int) and abs(v) < 1e308)), values[0] if values else None)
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
    except (ValueError, UnicodeDecodeError, RecursionError):
        objs = None
    if objs is not None and len(objs) == len(payloads) and set(map(type, objs)) == {dict}:
        return objs
    for i, p in enumerate(payloads):  # find the culprit for the message
        try:
            obj = json.loads(bytes(p))
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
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
        except (KeyError, TypeError, ValueError, OverflowError):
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
    truncated: str  #: "" or where the file ends early
    issues: list[str]  #: damage that was skipped (see :mod:`tyrefit.io.mcap.scan`)
    unsupported: str = ""  #: why chunks could not be decompressed at all ("" if none)


_MAX_LOG_TIME = 2**63 - 1  #: latest log_time [ns] kept (year 2262); later ones are corrupt


class _Scanner(RecordScanner):
    """The record scan plus decoding of the wanted fields, chunk by chunk."""

    def __init__(self, path: Path, wanted: dict[str, list[str]], preload: Sequence[SchemaRec | ChannelRec] = ()):
        super().__init__(path, preload)
        self.wanted = wanted
        self.bad_times = 0  #: messages dropped for a log_time no int64 holds
        self.channels: dict[int, _Topic] = {}

    def _channel(self, ch: ChannelRec) -> None:
        if ch.id in self.channels:
            return
        sch = self.schemas.get(ch.schema_id)
        t = _Topic(ch, sch, list(self.wanted.get(ch.topic, [])))
        if t.wanted:
            t.decoder = _decoder_for(t, self.path)
        self.channels[ch.id] = t

    def _flush(self, groups: Groups) -> None:
        for cid, (stamps, payloads) in groups.items():
            topic = self.channels[cid]
            times = np.asarray(stamps, dtype=np.uint64)
            if times.size and int(times.max()) > _MAX_LOG_TIME:
                keep = times <= _MAX_LOG_TIME
                self.bad_times += int(times.size - keep.sum())
                times = times[keep]
                payloads = [p for p, k in zip(payloads, keep.tolist()) if k]
            times = times.astype(np.int64)
            topic.n += times.size
            topic.times.append(times)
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


def scan(path: str | Path, wanted: dict[str, list[str]]) -> McapContent:
    """Read every message of an MCAP file; decode the ``wanted`` fields per topic.

    Returns per topic the sorted log_times [ns] and the field arrays.
    """
    path = Path(path)
    sc = _Scanner(path, wanted)
    sc.run()
    if sc.rescued:  # Channel records lost in the data section but kept in the summary: read again with them
        sc = _Scanner(path, wanted, sc.rescued)
        sc.run()
    if sc.bad_times:
        sc.issues.append(f"{sc.bad_times} message(s) skipped: their log_time lies beyond 2^63 ns (the year 2262), "
                         "so their time stamps are corrupt")
    content = McapContent({}, sc.metadata, sc.profile, sc.truncated, sc.issues, sc.unsupported)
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


_MAX_ISSUES = 10  #: damaged chunks/records warned about one by one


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
        if content.unsupported:
            raise FileFormatError(f"{path}: {content.unsupported}")
        damage = f"; it is also damaged: {content.issues[0]}" if content.issues else ""
        if content.truncated:
            raise FileFormatError(f"{path}: MCAP file is truncated ({content.truncated}) and no complete "
                                  f"message could be recovered{damage}")
        if content.issues:
            raise FileFormatError(f"{path}: MCAP file is damaged and no complete message could be recovered: "
                                  f"{content.issues[0]}")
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
                # a message without the field (or with null) holds no value of it: the channel's own
                # time stamps are those of the messages that carry it, so a slow channel sharing a
                # topic with fast ones keeps its own rate, and its gaps are judged against that rate
                has = ~np.isnan(v)
                tc, vc = (t, v) if has.all() else (t[has], v[has])  # the topic's time stamps shared when whole
                rec.channels[name] = RawChannel(name, f"{tname}.{f}", src.unit if src else None, tc, vc,
                                                "channel map" if src and src.unit else "")
    if content.truncated:
        diag.warn(
            f"{path} is truncated ({content.truncated}): salvaged {n_total} messages, "
            f"{t_max - t_min:.2f} s of data recovered (t = {t_min:.3f} to {t_max:.3f} s)"
        )
    for msg in content.issues[:_MAX_ISSUES]:
        diag.warn(f"{path}: {msg}")
    if len(content.issues) > _MAX_ISSUES:
        diag.warn(f"{path}: {len(content.issues) - _MAX_ISSUES} more damaged chunk(s) or record(s) skipped "
                  "(the first are listed above); re-copy the file from the logger if you can")
    return rec


__all__ = ["MAGIC", "McapContent", "read_mcap", "scan"]
