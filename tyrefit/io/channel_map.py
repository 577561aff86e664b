"""Channel maps: where each canonical channel is found in a file, and in which unit.

A channel map is a YAML file::

    name: my_logger                 # optional, shown by `tyrefit inspect`
    description: what this map is for
    time: {column: Time, unit: s}   # CSV only; MCAP time is always the message log_time
    channels:
      speed: {column: Ground Speed, unit: km/h}
      fx_{corner}: {column: "Tyre Force Long {corner}", unit: kN}
      tread_temp_{corner}: {topic: "/tyre/{corner}/temperature", field: tread, unit: K}
      brake_temp_FL: {column: Brake Temp FL}
      pressure_RR: null            # ignore this channel even if present

* A key is a canonical column name (``fx_FL``) or a per-corner template with
  ``{corner}`` (expanded to FL, FR, RL, RR; ``{corner}`` is also replaced in
  the values).
* ``column`` names a CSV column (matched exactly, then case-insensitively);
  ``topic`` + ``field`` name an MCAP topic and a field path in its messages
  (``a.b`` for nested fields).  One entry may carry both so the same map works
  for a CSV and an MCAP export of the same logger.
* ``unit`` is the unit the file holds (any pint unit, plus logger spellings
  such as ``C``, ``F``, ``%``, ``kph``: see :mod:`tyrefit.io.units`).  When
  absent, the unit comes from the file (a MoTeC units row) or the canonical
  unit is assumed.
* Canonical channels the map does not mention are looked up under their
  canonical names (CSV column ``fx_FL``; MCAP default layout ``/tyre/FL``
  field ``fx``), so a map only needs the entries that differ.

Presets ship in ``tyrefit/io/presets/``: ``canonical`` (the default layout,
spelled out) and ``motec_example`` (MoTeC-style names such as
``Tyre Temp FL Centre``).  Pass a preset by name or a YAML path.
"""

from __future__ import annotations

import difflib
import errno
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from ..exceptions import ChannelMapError
from ..yamlfile import parse_yaml
from .schema import CHANNELS, CORNERS, canonical_columns

PRESET_DIR = Path(__file__).with_name("presets")

MAX_MAP_BYTES = 1 << 20
"""Largest channel-map file read (bytes); a map of every canonical channel takes a few KiB."""


@dataclass(frozen=True)
class Source:
    """Where one canonical channel lives in a file."""

    column: str | None = None
    topic: str | None = None
    field: str | None = None
    unit: str | None = None  #: None: take it from the file, else assume canonical

    @property
    def mcap_key(self) -> str:
        return f"{self.topic}.{self.field}" if self.topic else ""


@dataclass
class ChannelMap:
    """Canonical column name -> :class:`Source` (``None`` = ignore the channel)."""

    name: str = "default"
    description: str = ""
    entries: dict[str, Source | None] = field(default_factory=dict)
    #: CSV time column; unit None = from the file's units row, else seconds
    time: Source = field(default_factory=lambda: Source(column="time"))
    path: str = ""

    def source(self, name: str) -> Source | None:
        return self.entries.get(name)

    def with_defaults(self) -> "ChannelMap":
        """This map, completed with the default entries for channels it does not mention."""
        merged: dict[str, Source | None] = dict(default_map().entries)
        merged.update(self.entries)
        return ChannelMap(self.name, self.description, merged, self.time, self.path)

    @property
    def label(self) -> str:
        return self.path or self.name


def default_source(name: str) -> Source:
    """The canonical entry of one column: CSV column = name, MCAP default topic/field."""
    base, _, corner = name.rpartition("_")
    if corner in CORNERS and base in CHANNELS and CHANNELS[base].per_corner:
        ch = CHANNELS[base]
    else:
        ch, corner = CHANNELS[name], ""
    topic = ch.topic.replace("{corner}", corner) if ch.topic else None
    return Source(column=name, topic=topic, field=ch.field or None, unit=None)


def default_map() -> ChannelMap:
    """The built-in map of the canonical layout (what ``channel_map=None`` uses)."""
    entries = {name: default_source(name) for name in canonical_columns() if name != "time"}
    return ChannelMap("default", "canonical names and default MCAP layout", entries)


def _expand(key: str, value: Any) -> list[tuple[str, Any]]:
    if "{corner}" not in key:
        return [(key, value)]
    out = []
    for corner in CORNERS:
        if isinstance(value, Mapping):
            v: Any = {k: (s.replace("{corner}", corner) if isinstance(s, str) else s)
                      for k, s in value.items()}
        elif isinstance(value, str):
            v = value.replace("{corner}", corner)
        else:
            v = value
        out.append((key.replace("{corner}", corner), v))
    return out


def _entry(key: str, value: Any, where: str) -> Source | None:
    if value is None:
        return None
    if isinstance(value, str):  # shorthand: `speed: Ground Speed`
        return Source(column=value)
    if not isinstance(value, Mapping):
        raise ChannelMapError(
            f"{where}: entry {key!r} must be a mapping like {{column: NAME, unit: UNIT}} "
            f"or {{topic: /TOPIC, field: FIELD}}, got {type(value).__name__}"
        )
    unknown = set(value) - {"column", "topic", "field", "unit"}
    if unknown:
        raise ChannelMapError(
            f"{where}: entry {key!r} has unknown key(s) {sorted(unknown)}; allowed: column, topic, field, unit"
        )
    for k, v in value.items():
        if v is not None and not isinstance(v, (str, int, float)):
            raise ChannelMapError(f"{where}: {key}.{k} must be a string, got {type(v).__name__}")
    col = value.get("column")
    topic = value.get("topic")
    fld = value.get("field")
    unit = value.get("unit")
    if col is None and topic is None:
        raise ChannelMapError(f"{where}: entry {key!r} needs a 'column' (CSV) or a 'topic' and 'field' (MCAP)")
    if (topic is None) != (fld is None):
        raise ChannelMapError(f"{where}: entry {key!r} needs both 'topic' and 'field' for MCAP, got only one")
    return Source(
        column=None if col is None else str(col),
        topic=None if topic is None else str(topic),
        field=None if fld is None else str(fld),
        unit=None if unit is None else str(unit),
    )


def from_dict(data: Mapping[str, Any], *, where: str = "channel map", path: str = "") -> ChannelMap:
    """Build a :class:`ChannelMap` from the parsed YAML structure (see module doc)."""
    if not isinstance(data, Mapping):
        raise ChannelMapError(f"{where}: expected a mapping with a 'channels' key at the top level")
    unknown_top = set(data) - {"name", "description", "time", "channels"}
    if unknown_top:
        raise ChannelMapError(
            f"{where}: unknown top-level key(s) {sorted(unknown_top)}; allowed: name, description, time, channels"
        )
    channels = data.get("channels") or {}
    if not isinstance(channels, Mapping):
        raise ChannelMapError(f"{where}: 'channels' must be a mapping of canonical channel -> source")
    known = canonical_columns()
    entries: dict[str, Source | None] = {}
    for key, value in channels.items():
        for name, val in _expand(str(key), value):
            if name not in known or name == "time":
                close = difflib.get_close_matches(name, known, n=3)
                hint = f"; did you mean {', '.join(close)}?" if close else ""
                raise ChannelMapError(f"{where}: {name!r} is not a canonical channel{hint}")
            entries[name] = _entry(name, val, where)
    time_src = Source(column="time")
    if data.get("time") is not None:
        t = _entry("time", data["time"], where)
        if t is None or t.column is None:
            raise ChannelMapError(f"{where}: 'time' needs a 'column' (MCAP always uses the message log_time)")
        time_src = Source(column=t.column, unit=t.unit)
    return ChannelMap(
        name=str(data.get("name") or (Path(path).stem if path else "custom")),
        description=str(data.get("description") or ""),
        entries=entries,
        time=time_src,
        path=path,
    )


def _check_map_file(p: Path) -> None:
    """ChannelMapError unless ``p`` is a regular file of at most :data:`MAX_MAP_BYTES` (checked before opening)."""
    try:
        st = os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ChannelMapError(f"channel map {str(p)!r}: symbolic link loop; fix the link") from None
        if exc.errno == errno.ENOENT and os.path.islink(p):
            raise ChannelMapError(f"channel map {str(p)!r}: dangling symbolic link (it points to "
                                  f"{os.readlink(p)!r}, which does not exist)") from None
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            presets = ", ".join(list_presets())
            raise ChannelMapError(f"channel map {str(p)!r} not found (presets: {presets})") from None
        raise ChannelMapError(f"cannot read channel map {str(p)!r}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ChannelMapError(f"channel map {str(p)!r} is a directory (a folder); pass a YAML file or a preset name")
    if not stat.S_ISREG(st.st_mode):
        raise ChannelMapError(f"channel map {str(p)!r} is not a regular file (a named pipe, device or socket); "
                              "pass a YAML file")
    if st.st_size > MAX_MAP_BYTES:
        raise ChannelMapError(f"channel map {str(p)!r} holds {st.st_size} bytes, more than the "
                              f"{MAX_MAP_BYTES} of tyrefit.io.channel_map.MAX_MAP_BYTES; is it a channel map?")


def load_channel_map(path: str | Path) -> ChannelMap:
    """Read a channel map YAML file (UTF-8, with or without a byte-order mark)."""
    p = Path(path)
    _check_map_file(p)
    try:
        with open(p, encoding="utf-8-sig") as fh:
            text = fh.read(MAX_MAP_BYTES + 1)
    except FileNotFoundError:
        presets = ", ".join(list_presets())
        raise ChannelMapError(f"channel map {str(p)!r} not found (presets: {presets})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ChannelMapError(f"cannot read channel map {str(p)!r}: {exc}") from None
    try:
        data = parse_yaml(text, f"channel map {str(p)!r}", ChannelMapError)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ChannelMapError(f"channel map {str(p)!r} is not valid YAML{loc}: "
                              f"{getattr(exc, 'problem', exc)}") from None
    return from_dict(data or {}, where=f"channel map {p.name}", path=str(p))


def list_presets() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def preset(name: str) -> ChannelMap:
    """One of the shipped presets (``canonical``, ``motec_example``)."""
    p = PRESET_DIR / f"{name}.yaml"
    if not p.is_file():
        raise ChannelMapError(f"no channel-map preset named {name!r}; presets: {', '.join(list_presets())}")
    cmap = load_channel_map(p)
    cmap.path = ""
    cmap.name = name
    return cmap


def resolve_channel_map(spec: "ChannelMap | str | Path | Mapping[str, Any] | None") -> ChannelMap:
    """Accept a :class:`ChannelMap`, a preset name, a YAML path, a dict, or None (default map).

    The result is completed with default entries (see :meth:`ChannelMap.with_defaults`).
    """
    if spec is None:
        return default_map()
    if isinstance(spec, ChannelMap):
        return spec.with_defaults()
    if isinstance(spec, Mapping):
        return from_dict(spec).with_defaults()
    text = str(spec)
    if not Path(text).exists() and text in list_presets():
        return preset(text).with_defaults()
    return load_channel_map(spec).with_defaults()
