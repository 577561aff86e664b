"""Forza "Data Out" telemetry: captures of the raw UDP packets, and the CSV files recorders write from them.

**Why a reader of its own.** No maintained Python package reads the Forza packets, and the layout
is small and published, so this module decodes it itself (with one numpy structured type per
packet length).  The layout is Turn 10's "Data Out" documentation: *Forza Motorsport 7 'Data Out'
feature details* (forums.forza.net/t/forza-motorsport-7-data-out-feature-details/74013, the "Sled"
fields) and *Forza Motorsport Data Out Documentation* (support.forzamotorsport.net, article
21742934024211: "Sled" and "Dash"; Forza Motorsport (2023) appends four tyre wear values and the
track ordinal).  By length:

=======  ==================================================================================
bytes    layout
=======  ==================================================================================
232      Sled (FM7, FM 2023): no tyre temperatures, refused with the setting that sends Dash
311      Sled + Dash (FM7 "Car Dash")
324      Sled + 12 bytes (not documented) + Dash + 1 byte (Forza Horizon 4 and 5)
331      Sled + Dash + ``TireWear`` x 4 + ``TrackOrdinal`` (Forza Motorsport 2023)
=======  ==================================================================================

**The capture.** ``tyrefit record forza --port 5300`` stores each datagram unchanged as one MCAP
message on topic :data:`TOPIC`, message encoding :data:`ENCODING` (:mod:`tyrefit.io.games.capture`).
**CSV files** that recorders write from the packets are recognised by a header that names the
packet fields (``TimestampMS`` and ``TireTempFrontLeft`` ... in any case, with or without
underscores, ``FrontLeft`` or ``FL``), separated by commas, semicolons or tabs.

**The mapping** (both sources; the player's car, sample time ``TimestampMS`` in ms, unwrapped
where the u32 overflows; packets with ``IsRaceOn = 0``, menus and pauses, are skipped):

==================  ==================================  ===========================================
canonical           field                               unit, sign
==================  ==================================  ===========================================
``speed``           ``VelocityZ``                       m/s, the car's forward velocity
``accel_x``         ``AccelerationZ``                   m/s^2; the car's local axes are X right,
``accel_y``         ``-AccelerationX``                  Y up, Z forward (documented), so left
                                                        positive is minus X
``yaw_rate``        ``-AngularVelocityY``               rad/s; X right, Y up, Z forward is a left-
                                                        handed frame, in which a positive rotation
                                                        about Y (up) turns Z towards X: to the right
``wheel_speed_C``   ``WheelRotationSpeed<Wheel>``       rad/s (documented)
``damper_C``        ``SuspensionTravelMeters<Wheel>``   m ("actual suspension travel in meters"),
                                                        zeroed at rest (:func:`~tyrefit.io.games.common.zero_at_rest`)
``tread_temp_C``    ``TireTemp<Wheel>``                 degF (the documentation gives no unit; the
                                                        values, about 165 on the grid, are degF)
``lap``             ``LapNumber`` + 1                   the documentation gives no origin: taken as
                                                        counting from 0 (not checked on a real capture)
==================  ==================================  ===========================================

**Not mapped**, and why: ``TireSlipRatio``, ``TireSlipAngle`` and ``TireCombinedSlip`` are
*normalised* by the tyre's peak slip ("= 0 means 100% grip and |ratio| > 1.0 means loss of grip"):
not a slip ratio nor an angle in radians, so they are kept as source entries (``tyrefit inspect``)
and the slips are derived (slip ratio from ``wheel_speed_C``).  ``Steer`` is the input in -127..127,
not an angle.  Forza sends no tyre loads or forces: the reader says so, and ``--car`` derives them
(:func:`tyrefit.vehicle.derive.derive_file`).  The signs of ``accel_y`` and ``yaw_rate`` are checked
against each other on the recording (:func:`~tyrefit.io.games.common.check_signs`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...exceptions import FileFormatError
from ..channel_map import ChannelMap
from ..mcap.records import MAGIC
from ..raw import Diagnostics, RawRecording, entry_for
from ..readers import Reader
from . import Game, register_game
from .capture import CaptureFormat, PacketScanner
from .common import add_channel, check_signs, increasing, warn_no_forces, zero_at_rest

TOPIC = "forza/udp"
ENCODING = "forza-dash"
SCHEMA = "forza-data-out-packet"
#: the default "Data Out IP Port" recorders use
PORT = 5300
#: the capture format (:mod:`tyrefit.io.games.capture`)
FORMAT = CaptureFormat(TOPIC, ENCODING, SCHEMA, {"layout": "Forza Data Out (Sled/Dash)"})

WHEELS = {"FrontLeft": "FL", "FrontRight": "FR", "RearLeft": "RL", "RearRight": "RR"}
_NP = {"i": "<i4", "I": "<u4", "f": "<f4", "H": "<u2", "B": "u1", "b": "i1"}


def _wheels(prefix: str, code: str = "f") -> list[tuple[str, str]]:
    return [(prefix + w, code) for w in WHEELS]


SLED: list[tuple[str, str]] = [
    ("IsRaceOn", "i"), ("TimestampMS", "I"), ("EngineMaxRpm", "f"), ("EngineIdleRpm", "f"),
    ("CurrentEngineRpm", "f"),
    *[(f"{q}{a}", "f") for q in ("Acceleration", "Velocity", "AngularVelocity") for a in "XYZ"],
    ("Yaw", "f"), ("Pitch", "f"), ("Roll", "f"),
    *_wheels("NormalizedSuspensionTravel"), *_wheels("TireSlipRatio"), *_wheels("WheelRotationSpeed"),
    *_wheels("WheelOnRumbleStrip", "i"), *_wheels("WheelInPuddleDepth"), *_wheels("SurfaceRumble"),
    *_wheels("TireSlipAngle"), *_wheels("TireCombinedSlip"), *_wheels("SuspensionTravelMeters"),
    ("CarOrdinal", "i"), ("CarClass", "i"), ("CarPerformanceIndex", "i"), ("DrivetrainType", "i"),
    ("NumCylinders", "i"),
]
DASH: list[tuple[str, str]] = [
    ("PositionX", "f"), ("PositionY", "f"), ("PositionZ", "f"), ("Speed", "f"), ("Power", "f"), ("Torque", "f"),
    *_wheels("TireTemp"), ("Boost", "f"), ("Fuel", "f"), ("DistanceTraveled", "f"), ("BestLap", "f"),
    ("LastLap", "f"), ("CurrentLap", "f"), ("CurrentRaceTime", "f"), ("LapNumber", "H"), ("RacePosition", "B"),
    ("Accel", "B"), ("Brake", "B"), ("Clutch", "B"), ("HandBrake", "B"), ("Gear", "B"), ("Steer", "b"),
    ("NormalizedDrivingLine", "b"), ("NormalizedAIBrakeDifference", "b"),
]
FM2023: list[tuple[str, str]] = [*_wheels("TireWear"), ("TrackOrdinal", "i")]


def _dtype(parts: list[list[tuple[str, str]] | int]) -> np.dtype:
    """A packed little-endian structured type from field lists and byte gaps (int: bytes skipped)."""
    names, formats, offsets, pos = [], [], [], 0
    for part in parts:
        if isinstance(part, int):
            pos += part
            continue
        for name, code in part:
            names.append(name)
            formats.append(_NP[code])
            offsets.append(pos)
            pos += np.dtype(_NP[code]).itemsize
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": pos})


#: packet length -> (layout name, structured type)
LAYOUTS: dict[int, tuple[str, np.dtype]] = {
    232: ("Sled", _dtype([SLED])),
    311: ("Dash (Forza Motorsport 7)", _dtype([SLED, DASH])),
    324: ("Dash (Forza Horizon 4/5)", _dtype([SLED, 12, DASH, 1])),
    331: ("Dash (Forza Motorsport 2023)", _dtype([SLED, DASH, FM2023])),
}
def _norm(name: str) -> str:
    """``TireTempFrontLeft``, ``tire_temp_front_left``, ``TireTemp_FL`` -> ``tiretempfl``."""
    s = re.sub(r"[^a-z0-9]", "", name.strip().strip('"').lower())
    for long, short in (("frontleft", "fl"), ("frontright", "fr"), ("rearleft", "rl"), ("rearright", "rr")):
        s = s.replace(long, short)
    return s


#: every field a layout knows, by its normalised name
FIELDS: dict[str, str] = {_norm(name): name for name, _ in SLED + DASH + FM2023}


# ----------------------------------------------------------------------------- recognising
def is_capture(path: Path, head: bytes) -> bool:
    """An MCAP file whose channels carry raw Forza Data Out packets."""
    return head.startswith(MAGIC) and ENCODING.encode() in head


def _header_line(head: bytes) -> str:
    text = head.decode("utf-8-sig", errors="replace")
    return next((ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")


def _split(line: str) -> list[str]:
    sep = max(",;\t", key=line.count)
    return [c.strip().strip('"') for c in line.split(sep)]


def is_csv(path: Path, head: bytes) -> bool:
    """CSV text whose header names the Data Out fields (``TimestampMS`` and the four ``TireTemp``)."""
    if head.startswith(MAGIC) or b"\0" in head:
        return False
    cols = {_norm(c) for c in _split(_header_line(head))}
    return {"timestampms", "tiretempfl", "tiretempfr", "tiretemprl", "tiretemprr"} <= cols


# ----------------------------------------------------------------------------- reading
#: the plausible range of the fields a packet is checked on (a datagram outside them is no Data Out packet)
PLAUSIBLE = {"VelocityZ": (-200.0, 200.0), **{f"TireTemp{w}": (-100.0, 1000.0) for w in WHEELS}}
NOT_PLAUSIBLE = ("IsRaceOn 0 or 1, finite numbers, a forward speed within 200 m/s and tyre temperatures "
                 "from -100 to 1000 degF expected")


def _plausible(f: dict[str, np.ndarray]) -> np.ndarray:
    """Samples whose :data:`PLAUSIBLE` fields (those present) are missing or in range."""
    n = len(next(iter(f.values())))
    ok = np.ones(n, dtype=bool)
    for name, (lo, hi) in PLAUSIBLE.items():
        v = f.get(name)
        if v is not None:
            with np.errstate(invalid="ignore"):
                ok &= np.isnan(v) | ((v >= lo) & (v <= hi))
    return ok


class _Packets(PacketScanner):
    encoding = ENCODING


def decode(payloads: list[bytes], path: Path, diag: Diagnostics) -> dict[str, np.ndarray]:
    """The fields of the packets with tyre temperatures (the most common Dash length), by field name."""
    sizes: dict[int, int] = {}
    for p in payloads:
        sizes[len(p)] = sizes.get(len(p), 0) + 1
    dash = {n: k for n, k in sizes.items() if n in LAYOUTS and n != 232}
    if not dash:
        if sizes.get(232):
            raise FileFormatError(f"{path}: the capture holds only 'Sled' packets (232 bytes), which carry no tyre "
                                  "temperatures; set the game's Data Out Packet Format to 'Dash' (Car Dash)")
        seen = ", ".join(f"{n} bytes" for n in sorted(sizes)) or "none"
        raise FileFormatError(f"{path}: not a Forza capture: no Forza Data Out packet in it (lengths seen: {seen}; "
                              f"a Dash packet has {', '.join(str(n) for n in LAYOUTS if n != 232)} bytes)")
    size = max(dash, key=dash.get)
    other = sum(sizes.values()) - sizes[size]
    if other:
        diag.warn(f"{other} datagram(s) of another length than the {size}-byte {LAYOUTS[size][0]} packets "
                  f"(lengths {', '.join(str(n) for n in sorted(sizes) if n != size)}) skipped")
    arr = np.frombuffer(b"".join(p for p in payloads if len(p) == size), dtype=LAYOUTS[size][1])
    with np.errstate(invalid="ignore"):
        ok = np.isin(arr["IsRaceOn"], (0, 1)) & np.logical_and.reduce(
            [np.isfinite(arr[n]) for n in arr.dtype.names if arr.dtype[n].kind == "f"])
        ok &= _plausible({n: arr[n].astype(float) for n in PLAUSIBLE})
    if not ok.any():
        raise FileFormatError(f"{path}: not a Forza capture: none of its {ok.size} {size}-byte datagram(s) parses as "
                              f"a Forza Data Out packet ({NOT_PLAUSIBLE}); record with `tyrefit record forza`")
    if not ok.all():
        diag.warn(f"{int((~ok).sum())} of {ok.size} {size}-byte datagram(s) do not parse as Forza Data Out packets "
                  f"({NOT_PLAUSIBLE}) and were skipped")
        arr = arr[ok]
    out = {name: arr[name].astype(float) for name in arr.dtype.names}
    out["_layout"] = np.array([LAYOUTS[size][0]])
    return out


def read_capture(path: Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    """Read a Forza Data Out capture into raw canonical channels."""
    scan = _Packets(Path(path))
    scan.run()
    if scan.truncated:
        stamps = [int.from_bytes(p[4:8], "little") for p in scan.payloads if len(p) >= 8]
        upto = f", up to TimestampMS {max(stamps)}" if stamps else ""
        diag.warn(f"the capture ends early ({scan.truncated}): {len(scan.payloads)} packet(s) read{upto}; the rest "
                  "of the recording is lost")
    for issue in scan.issues:
        diag.warn(issue)
    fields = decode(scan.payloads, path, diag)
    return _recording(fields, path, "forza-udp", f"Forza Data Out capture, {fields.pop('_layout')[0]} packets", diag)


def read_csv(path: Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    """Read a CSV file of Data Out fields (one row per packet) into raw canonical channels."""
    raw = Path(path).read_bytes()
    numbered = [(i + 1, ln) for i, ln in enumerate(raw.decode("utf-8-sig", errors="replace").splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    (_, head_line), rows = numbered[0], numbered[1:]
    header, sep = _split(head_line), max(",;\t", key=head_line.count)
    if rows and not raw.endswith((b"\n", b"\r")):
        diag.warn(f"the file ends inside a row (cut off at line {rows[-1][0]}): that partial row was dropped; "
                  f"{len(rows) - 1} complete row(s) read, anything recorded after them is lost")
        rows = rows[:-1]
    cols: dict[str, int] = {}
    for i, name in enumerate(header):
        key = FIELDS.get(_norm(name))
        if key is not None and key not in cols:
            cols[key] = i
    values = {k: np.full(len(rows), np.nan) for k in cols}
    for r, (lineno, line) in enumerate(rows):
        cells = line.split(sep)
        if len(cells) != len(header):
            raise FileFormatError(f"{path}: line {lineno}: {len(cells)} field(s), the header has {len(header)}")
        for k, i in cols.items():
            cell = cells[i].strip().strip('"')
            if not cell:
                continue
            try:
                values[k][r] = float(cell == "True") if cell in ("True", "False") else float(cell)
            except ValueError:
                raise FileFormatError(f"{path}: line {lineno}, column {header[i]!r}: {cell!r} is not a "
                                      "number") from None
    if "IsRaceOn" not in values:
        values["IsRaceOn"] = np.ones(len(rows))
    ok = _plausible(values) & np.isin(values["IsRaceOn"], (0, 1)) if rows else np.ones(0, dtype=bool)
    if not ok.all():
        diag.warn(f"{int((~ok).sum())} of {ok.size} row(s) hold values no Forza Data Out packet has ({NOT_PLAUSIBLE}) "
                  "and were dropped")
        values = {k: v[ok] for k, v in values.items()}
    return _recording(values, path, "forza-csv", "Forza Data Out CSV (one row per packet)", diag)


def _recording(f: dict[str, np.ndarray], path: Path, fmt: str, source: str, diag: Diagnostics) -> RawRecording:
    """Canonical raw channels from the packet fields (see the module docstring for the mapping)."""
    if "TimestampMS" not in f or not f["TimestampMS"].size:
        raise FileFormatError(f"{path}: no Forza Data Out sample with a TimestampMS")
    on = f["IsRaceOn"] != 0
    if not on.all():
        diag.note(f"{int((~on).sum())} packet(s) with IsRaceOn = 0 (menus, pauses) skipped")
    ms = f["TimestampMS"]
    wraps = np.r_[0, np.cumsum(np.diff(ms) < -2.0 ** 31)]
    t = (ms + wraps * 2.0 ** 32) / 1000.0
    keep = on & np.isfinite(t)
    order = np.flatnonzero(keep)
    good = increasing(t[order])
    if not good.all():
        diag.warn(f"{int((~good).sum())} packet(s) with a TimestampMS not after the one before (a repeat or a "
                  "rewind) dropped")
    idx = order[good]
    if not idx.size:
        raise FileFormatError(f"{path}: no packet with IsRaceOn = 1 (the game sends those while driving)")
    t = t[idx]
    f = {k: v[idx] for k, v in f.items()}
    rec = RawRecording(source=str(path), format=fmt)

    def field(name: str) -> np.ndarray | None:
        return f.get(name)

    def add(canon: str, name: str, unit: str | None, sign: float = 1.0, value=None) -> None:
        v = field(name) if value is None else value
        if v is not None:
            add_channel(rec, canon, t, sign * v, unit, ("-" if sign < 0 else "") + name)

    add("speed", "VelocityZ", "m/s")
    add("accel_x", "AccelerationZ", "m/s^2")
    add("accel_y", "AccelerationX", "m/s^2", -1.0)
    add("yaw_rate", "AngularVelocityY", "rad/s", -1.0)
    speed = field("VelocityZ")
    for w, c in WHEELS.items():
        add(f"tread_temp_{c}", f"TireTemp{w}", "degF")
        add(f"wheel_speed_{c}", f"WheelRotationSpeed{w}", "rad/s")
        travel = field(f"SuspensionTravelMeters{w}")
        if travel is not None and speed is not None:
            add(f"damper_{c}", f"SuspensionTravelMeters{w}", "m",
                value=zero_at_rest(travel, speed, f"damper_{c} (SuspensionTravelMeters{w})", diag))
    if field("LapNumber") is not None:
        add("lap", "LapNumber", None, value=field("LapNumber") + 1)
    used = {e.name.lstrip("-") for e in rec.entries}
    for name, v in f.items():
        if name not in used and not name.startswith("_"):
            rec.entries.append(entry_for(name, "column", t, v, ""))
    if speed is not None and field("AccelerationX") is not None and field("AngularVelocityY") is not None:
        check_signs(speed, -field("AccelerationX"), -field("AngularVelocityY"), None,
                    "AccelerationX, AngularVelocityY", diag)
    warn_no_forces("Forza Data Out", rec, diag)
    if not any(k.startswith("TireTemp") for k in f):
        raise FileFormatError(f"{path}: no TireTemp field: the file holds no tyre temperature")
    rec.provenance.update({"source": source, "reader": "tyrefit.io.games.forza (the published Data Out layout)",
                           "normalised_slips": "TireSlipRatio/TireSlipAngle/TireCombinedSlip are normalised by "
                                               "the peak slip (|x| > 1: beyond grip) and are not mapped"})
    if field("CarOrdinal") is not None:
        rec.provenance["car_ordinal"] = str(int(f["CarOrdinal"][0]))
    return rec


register_game(Game(
    "forza", "Forza Data Out: tyrefit record forza, or a recorder's CSV",
    (Reader("forza-udp", "Forza Data Out capture (raw Sled/Dash packets in MCAP, tyrefit record forza)", is_capture,
            read_capture, priority=110),
     Reader("forza-csv", "Forza Data Out CSV (a recorder's rows of packet fields: TimestampMS, TireTemp...)", is_csv,
            read_csv, priority=20)),
    "record one with `tyrefit record forza` or a recorder's CSV of the Data Out fields", capture=FORMAT, port=PORT,
    record_summary="Forza Data Out, 'Dash' format"))

__all__ = ["TOPIC", "ENCODING", "FORMAT", "PORT", "LAYOUTS", "WHEELS", "is_capture", "is_csv", "decode",
           "read_capture", "read_csv"]
