"""Writers for canonical telemetry: canonical CSV, MoTeC i2 CSV, MCAP (JSON, ROS 2, protobuf).

Used by the synthetic generator and the tests.  Input is a DataFrame with a
``time`` column [s] (or a time index) and canonical columns in canonical
units.  NaN in a sampled channel (``tread_temp_*``, ``carcass_temp_*``) means
"no reading at this row"; in an MCAP file a topic message is written at a row
only when at least one of its fields is non-NaN, so topics can run at
different rates (forces at 100 Hz, temperatures at 50 Hz).

Every writer writes to a temporary file in the target directory and renames it
into place (``os.replace``), so a reader never sees a half-written file.
``metadata`` (``dict[str, str]``) is written as an MCAP metadata record named
``provenance``, as ``# key: value`` comment lines at the top of a canonical CSV,
and as extra key/value lines in a MoTeC header block; the loader returns it in
``meta.provenance``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from ..outputs import atomic_open
from .channel_map import ChannelMap, preset, resolve_channel_map
from .mcap.writer import BulkChunkedWriter
from .schema import CORNERS, canonical_columns, split_column, unit_of
from .units import convert_from_canonical

ENCODINGS = ("json", "ros2", "protobuf")
COMPRESSIONS = ("zstd", "lz4", "none")


# ----------------------------------------------------------------------------- helpers
def canonical_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with a ``time`` column first and canonical columns in canonical order.

    Raises ValueError for unknown columns (a programming error of the caller).
    """
    df = frame
    if "time" not in df.columns:
        df = df.reset_index()
        first = df.columns[0]
        if first != "time":
            df = df.rename(columns={first: "time"})
    known = canonical_columns()
    unknown = [c for c in df.columns if c not in known]
    if unknown:
        raise ValueError(f"not canonical column(s): {unknown}; see tyrefit.io.schema")
    cols = [c for c in known if c in df.columns]
    return df[cols]


def _units_for(columns: list[str], units: Mapping[str, str] | None, default: Mapping[str, str]) -> dict[str, str]:
    """Unit per column: ``units`` keyed by column (``fx_FL``) or base name (``fx``)."""
    units = dict(units or {})
    out = {}
    for c in columns:
        base = c if c == "time" else split_column(c)[0]
        out[c] = units.get(c, units.get(base, default.get(base, unit_of(c) if c != "time" else "s")))
    return out


def _float_text(v: float) -> str:
    return "" if not math.isfinite(v) else repr(float(v))


# ----------------------------------------------------------------------------- CSV
def write_csv(frame: pd.DataFrame, path: str | Path, *, metadata: Mapping[str, str] | None = None) -> Path:
    """Write the canonical CSV: ``# key: value`` provenance lines, header row, data.

    Floats are written with ``repr`` (shortest text that round-trips exactly);
    NaN is an empty field; ``lap`` is written as an integer when it is one.
    """
    df = canonical_frame(frame).copy()
    if "lap" in df.columns:
        lap = df["lap"].to_numpy(dtype=float)
        if np.all(~np.isfinite(lap) | (lap == np.round(lap))):
            df["lap"] = pd.array([None if not np.isfinite(x) else int(x) for x in lap], dtype="Int64")
    path = Path(path)
    with atomic_open(path) as fh:
        for k, v in (metadata or {}).items():
            fh.write(f"# {k}: {_one_line(v)}\n")
        fh.write(",".join(df.columns) + "\n")
        cols = []
        for c in df.columns:
            s = df[c]
            if s.dtype.kind == "f":
                cols.append([_float_text(x) for x in s.to_numpy()])
            else:
                cols.append(["" if pd.isna(x) else str(x) for x in s])
        fh.writelines(",".join(row) + "\n" for row in zip(*cols))
    return path


def _one_line(v: Any) -> str:
    return str(v).replace("\r", " ").replace("\n", " ")


#: units a MoTeC export would show for the canonical units
_MOTEC_DEFAULT_UNITS = {"time": "s", "lap": "", "distance": "m", "speed": "m/s", "ambient_temp": "C",
                        "track_temp": "C", "wheel_vx": "m/s", "fx": "N", "fy": "N", "fz": "N",
                        "slip_angle": "rad", "slip_ratio": "", "tread_temp": "C", "carcass_temp": "C",
                        "brake_temp": "C", "pressure": "kPa"}


def write_motec_csv(frame: pd.DataFrame, path: str | Path, *,
                    channel_map: ChannelMap | str | Path | None = "motec_example",
                    units: Mapping[str, str] | None = None,
                    metadata: Mapping[str, str] | None = None) -> Path:
    """Write a MoTeC i2-style CSV export: header block, channel-name row, units row, data.

    Column names come from ``channel_map`` (default: the ``motec_example``
    preset); ``units`` (keyed by column or base name, e.g. ``{"speed": "km/h",
    "fx": "kN", "slip_angle": "deg", "tread_temp_FL": "F"}``) selects the unit
    each column is written in; values are converted from canonical units.
    """
    df = canonical_frame(frame)
    cmap = preset(channel_map) if isinstance(channel_map, str) and not str(channel_map).endswith(
        (".yaml", ".yml")) else resolve_channel_map(channel_map)
    cols = list(df.columns)
    names = []
    for c in cols:
        if c == "time":
            names.append(cmap.time.column or "Time")
            continue
        src = cmap.entries.get(c)
        if src is None or not src.column:
            raise ValueError(f"channel map {cmap.label} has no column name for {c}")
        names.append(src.column)
    unit_of_col = _units_for(cols, units, _MOTEC_DEFAULT_UNITS)
    t = df["time"].to_numpy(dtype=float)
    rate = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 0.0
    header = [
        ["Format", "MoTeC CSV File", "", "", "Workbook", "tyrefit"],
        ["Venue", str((metadata or {}).get("venue", "")), "", "", "Worksheet", "export"],
        ["Vehicle", str((metadata or {}).get("vehicle", ""))],
        ["Driver", str((metadata or {}).get("driver", ""))],
        ["Device", "tyrefit"],
        ["Comment", str((metadata or {}).get("comment", ""))],
        ["Log Date", "", "", "", "Origin Time", f"{t[0]:.3f}" if t.size else "0", "s"],
        ["Log Time", ""],
        ["Sample Rate", f"{rate:.3f}", "Hz"],
        ["Duration", f"{t[-1] - t[0]:.3f}" if t.size else "0", "s"],
        ["Range", "entire outing"],
        ["Beacon Markers", ""],
    ]
    for k, v in (metadata or {}).items():
        if k not in ("venue", "vehicle", "driver", "comment"):
            header.append([str(k), _one_line(v)])
    data_cols = []
    for c in cols:
        v = df[c].to_numpy(dtype=float)
        if c != "time":
            v = convert_from_canonical(v, c, unit_of(c), unit_of_col[c])
        data_cols.append([_float_text(x) for x in v])

    def q(row: list[str]) -> str:
        return ",".join('"' + f.replace('"', '""') + '"' for f in row)

    with atomic_open(path) as fh:
        for row in header:
            fh.write(q(row) + "\n")
        fh.write("\n\n")
        fh.write(q(names) + "\n")
        fh.write(q([unit_of_col[c] for c in cols]) + "\n")
        fh.write("\n\n")
        fh.writelines(q(list(row)) + "\n" for row in zip(*data_cols))
    return Path(path)


# ----------------------------------------------------------------------------- MCAP
def _topic_layout(cols: list[str], cmap: ChannelMap) -> dict[str, list[tuple[str, str]]]:
    """topic -> [(field, column)] for the columns present (time excluded)."""
    topics: dict[str, list[tuple[str, str]]] = {}
    for c in cols:
        if c == "time":
            continue
        src = cmap.entries.get(c)
        if src is None or not src.topic or not src.field:
            raise ValueError(
                f"column {c} has no MCAP topic/field in channel map {cmap.label}; drop the column or pass "
                "a channel_map with `{c}: {{topic: ..., field: ...}}`"
            )
        topics.setdefault(src.topic, []).append((src.field, c))
    return topics


def _type_name(topic: str) -> str:
    parts = [p for p in topic.strip("/").split("/") if p]
    kind = {"vehicle": "Vehicle", "temperature": "TyreTemperature", "carcass": "TyreCarcass"}
    if parts and parts[-1] in kind:
        return kind[parts[-1]]
    if parts and parts[0] == "tyre" and len(parts) == 2 and parts[1] in CORNERS:
        return "Tyre"
    return "".join(p[:1].upper() + p[1:] for p in "_".join(parts).replace("-", "_").split("_")) or "Message"


class _Encoder:
    """Schema registration and payload encoding for one message encoding."""

    def __init__(self, encoding: str, writer: Any):
        self.encoding = encoding
        self.writer = writer
        self._schemas: dict[tuple[str, tuple[str, ...]], tuple[int, Any]] = {}
        self._proto_pool: Any = None

    def schema(self, type_name: str, fields: list[str]) -> tuple[int, Any]:
        key = (type_name, tuple(fields))
        if key in self._schemas:
            return self._schemas[key]
        n_same = sum(1 for k in self._schemas if k[0] == type_name)
        name = type_name if n_same == 0 else f"{type_name}{n_same + 1}"
        if self.encoding == "json":
            schema = {"type": "object", "title": f"tyrefit.{name}",
                      "properties": {f: {"type": "number"} for f in fields}}
            sid = self.writer.register_schema(f"tyrefit.{name}", "jsonschema", json.dumps(schema).encode())
            enc = None
        elif self.encoding == "ros2":
            from mcap_ros2._dynamic import serialize_dynamic

            full = f"tyrefit_msgs/msg/{name}"
            text = "".join(f"float64 {f}\n" for f in fields)
            sid = self.writer.register_schema(full, "ros2msg", text.encode())
            enc = serialize_dynamic(full, text)[full]
        else:
            enc, data, full = self._proto_class(name, fields)
            sid = self.writer.register_schema(full, "protobuf", data)
        self._schemas[key] = (sid, enc)
        return sid, enc

    @staticmethod
    def _proto_class(name: str, fields: list[str]) -> tuple[Any, bytes, str]:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        fdp = descriptor_pb2.FileDescriptorProto(name=f"tyrefit/{name}.proto", package="tyrefit",
                                                 syntax="proto3")
        msg = fdp.message_type.add(name=name)
        for i, f in enumerate(fields):
            msg.field.add(name=f, number=i + 1, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                          label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
        pool = descriptor_pool.DescriptorPool()
        pool.Add(fdp)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(f"tyrefit.{name}"))
        fds = descriptor_pb2.FileDescriptorSet()
        fds.file.append(fdp)
        return cls, fds.SerializeToString(), f"tyrefit.{name}"

    def channel_encoding(self) -> str:
        return {"json": "json", "ros2": "cdr", "protobuf": "protobuf"}[self.encoding]


def _json_payloads(fields: list[str], arrays: list[np.ndarray], rows: np.ndarray, integer: set[str]) -> list[bytes]:
    """Compact JSON objects, one per row; NaN fields are left out; ``integer`` fields as ints.

    Rows where every field is finite use a ``%r`` template (float repr is valid
    JSON and round-trips); the others go through ``json.dumps``.
    """
    cols = [a[rows] for a in arrays]
    finite = np.all(np.isfinite(np.vstack(cols)), axis=0).tolist()
    lists = []
    for f, c in zip(fields, cols):
        ok = np.isfinite(c)
        if f in integer and np.all(c[ok] == np.round(c[ok])):
            lists.append([int(x) if k else x for x, k in zip(c.tolist(), ok.tolist())])
        else:
            lists.append(c.tolist())
    template = "{" + ",".join(f"{json.dumps(f)}:%r" for f in fields) + "}"
    out = []
    dumps = json.dumps
    for vals, all_ok in zip(zip(*lists), finite):
        if all_ok:
            out.append((template % vals).encode())
            continue
        d = {f: v for f, v in zip(fields, vals) if v == v and v not in (math.inf, -math.inf)}
        out.append(dumps(d, separators=(",", ":")).encode())
    return out


def write_mcap(frame: pd.DataFrame, path: str | Path, *, encoding: str = "json", compression: str = "zstd",
               indexed: bool = True, chunked: bool = True, chunk_size: int = 1024 * 1024,
               metadata: Mapping[str, str] | None = None,
               channel_map: ChannelMap | str | Path | None = None,
               order: str = "time", zstd_level: int = 3) -> Path:
    """Write canonical telemetry as MCAP in the default layout (or the topics of ``channel_map``).

    Parameters
    ----------
    encoding
        ``json`` (schema encoding ``jsonschema``), ``ros2`` (``ros2msg`` schema,
        CDR, float64 fields) or ``protobuf`` (dynamically built message types,
        double fields).
    compression
        chunk compression ``zstd``, ``lz4`` or ``none``; ``zstd_level`` 1-22 (19 for small
        files to ship, 3 is fast).
    indexed
        False writes no index and no summary section (an "unindexed" file).
    chunked
        False writes bare Message records (no chunks).
    order
        ``time`` interleaves all topics in log_time order (what a logger does);
        ``topic`` writes one topic after the other (out of order across chunks,
        still a valid MCAP file).
    """
    from mcap.writer import CompressionType, IndexType, Writer

    if encoding not in ENCODINGS:
        raise ValueError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
    if order not in ("time", "topic"):
        raise ValueError(f"order must be 'time' or 'topic', got {order!r}")
    df = canonical_frame(frame)
    cmap = resolve_channel_map(channel_map)
    layout = _topic_layout(list(df.columns), cmap)
    t = df["time"].to_numpy(dtype=float)
    t_ns = np.rint(t * 1e9).astype(np.int64)
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]

    profile = "ros2" if encoding == "ros2" else ""
    with atomic_open(path, "wb") as fh:
        writer: Any
        if chunked:
            writer = BulkChunkedWriter(fh, compression=compression, chunk_size=chunk_size, indexed=indexed,
                                       profile=profile, level=zstd_level)
        else:
            writer = Writer(
                fh, chunk_size=chunk_size, compression=comp,
                index_types=IndexType.ALL if indexed else IndexType.NONE,
                repeat_channels=indexed, repeat_schemas=indexed, use_chunking=False,
                use_statistics=indexed, use_summary_offsets=indexed,
            )
            writer.start(profile=profile, library="tyrefit")
        enc = _Encoder(encoding, writer)
        all_t, all_order, all_cid, all_payload = [], [], [], []
        for k, (topic, fc) in enumerate(layout.items()):
            fields = [f for f, _ in fc]
            arrays = [df[c].to_numpy(dtype=float) for _, c in fc]
            sid, encoder = enc.schema(_type_name(topic), fields)
            cid = writer.register_channel(topic=topic, message_encoding=enc.channel_encoding(), schema_id=sid)
            rows = np.flatnonzero(np.any(np.isfinite(np.vstack(arrays)), axis=0))
            if encoding == "json":
                payloads = _json_payloads(fields, arrays, rows, {"lap"})
            else:
                lists = [a[rows].tolist() for a in arrays]
                payloads = []
                for vals in zip(*lists):
                    if encoding == "ros2":
                        payloads.append(encoder(dict(zip(fields, vals))))
                    else:
                        payloads.append(encoder(**dict(zip(fields, vals))).SerializeToString())
            all_t.append(t_ns[rows])
            all_order.append(np.full(rows.size, k))
            all_cid.append(np.full(rows.size, cid))
            all_payload.extend(payloads)
        times = np.concatenate(all_t) if all_t else np.zeros(0, np.int64)
        topic_order = np.concatenate(all_order) if all_order else np.zeros(0, int)
        cids = np.concatenate(all_cid) if all_cid else np.zeros(0, int)
        idx = np.lexsort((topic_order, times)) if order == "time" else np.arange(times.size)
        if chunked:
            writer.write_messages(cids[idx], times[idx], [all_payload[i] for i in idx.tolist()])
        else:
            seq: dict[int, int] = {}
            for i in idx.tolist():
                cid = int(cids[i])
                s = seq.get(cid, 0)
                seq[cid] = s + 1
                lt = int(times[i])
                writer.add_message(channel_id=cid, log_time=lt, data=all_payload[i], publish_time=lt, sequence=s)
        if metadata:
            writer.add_metadata("provenance", {str(k): str(v) for k, v in metadata.items()})
        writer.finish()
    return Path(path)
