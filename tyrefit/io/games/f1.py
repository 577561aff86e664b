"""The F1 game's UDP telemetry: a capture file of raw packets, and its reading into canonical channels.

**The capture.** ``tyrefit record f1`` (and ``scripts/convert_f1_capture.py``) store each UDP
datagram unchanged as one MCAP message on topic :data:`TOPIC`, message encoding
:data:`ENCODING`, with the receive time as log time; metadata ``capture`` names the packet
format.  Nothing is decoded on the way in, so no packet is lost to a decoding error.

**The reading** decodes the packets with the pinned ``f1-packets`` release
(:data:`PACKET_FORMAT`; every release reads one game year's format, :data:`RELEASES`), for
the player's car, on the packets' own ``session_time``:

================================  ===================  ==========================================
canonical                         packet               field (unit)
================================  ===================  ==========================================
``speed``, ``wheel_vx_C``         motion ex (13)       ``local_velocity_z`` (m/s): the car's forward
                                                       speed; the wheel centres move with the car
``tread_temp_C``                  car telemetry (6)    ``tyres_surface_temperature`` (degC, whole)
``carcass_temp_C``                car telemetry        ``tyres_inner_temperature`` (degC, whole)
``brake_temp_C``                  car telemetry        ``brakes_temperature`` (degC)
``pressure_C``                    car telemetry        ``tyres_pressure`` (psi)
``fx_C``, ``fy_C``, ``fz_C``      motion ex            ``wheel_long_force``, ``wheel_lat_force``,
                                                       ``wheel_vert_force`` (N)
``slip_ratio_C``                  motion ex            ``wheel_slip_ratio`` (-)
``slip_angle_C``                  motion ex            ``wheel_slip_angle`` (rad)
``lap``, ``distance``             lap data (2)         ``current_lap_num``, ``lap_distance`` (m)
``ambient_temp``, ``track_temp``  session (1)          ``air_temperature``, ``track_temperature`` (degC)
================================  ===================  ==========================================

The game orders wheels RL, RR, FL, FR.  The game reports one tread temperature per tyre (the
surface), so there are no tread zones to reduce.  The game's ``wheel_speed`` is the tread's
circumferential speed (omega R: 27 m/s on a wheel spinning at a race start with the car at 4 m/s),
not the wheel centre's, so it is not used as ``wheel_vx``.  Traps of real captures are handled and
said once each: a speed a hair below zero at rest is set to zero; a packet whose session time runs
backwards (a flashback) is dropped.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ...exceptions import FileFormatError
from ...extras import require
from ..channel_map import ChannelMap
from ..mcap.records import MAGIC
from ..raw import Diagnostics, RawChannel, RawRecording
from ..readers import Reader
from . import Game, register_game
from .capture import CaptureFormat, PacketScanner
from .common import increasing

TOPIC = "f1/udp"
ENCODING = "f1-udp"
SCHEMA = "f1-udp-packet"
#: the packet format the pinned f1-packets release reads
PACKET_FORMAT = 2026
#: the F1 game's capture format (:mod:`tyrefit.io.games.capture`)
F1 = CaptureFormat(TOPIC, ENCODING, SCHEMA, {"packet_format": str(PACKET_FORMAT)})
#: the F1 game's default UDP port
PORT = 20777
#: packet format -> the f1-packets release that reads it
RELEASES = {2026: "2026.1.x", 2025: "2025.1.x", 2024: "2024.1.0", 2023: "2023.1.0", 2022: "2022.1.x"}
#: the game's wheel order
WHEELS = ("RL", "RR", "FL", "FR")
#: (packet id, name) of the packets read
MOTION_EX, CAR_TELEMETRY, LAP_DATA, SESSION = 13, 6, 2, 1
_HEADER = struct.Struct("<HBBBBBQfIIBB")
#: speeds this far below zero [m/s] are taken as zero (the game's rest jitter)
REST_JITTER = 0.05


def is_capture(path: Path, head: bytes) -> bool:
    """An MCAP file whose channels carry raw F1 UDP packets."""
    return head.startswith(MAGIC) and ENCODING.encode() in head


class _Packets(PacketScanner):
    """Collects the payloads and log times of the capture's packet channel (whole, truncated or damaged)."""

    encoding = ENCODING


#: the packet formats of the F1 games (one per year; 2023 on, the header also names the game year, which is the
#: format's last two digits or a year or two before: F1 25 sends format 2026)
FORMATS = range(2018, 2100)
_YEAR_LAG = 2
#: the packet ids of every year's format are below this
MAX_PACKET_ID = 16


def _header(buf: bytes):
    """(format, game year, packet id, session time, player index) of an F1 packet header; None for any other datagram."""
    if len(buf) < _HEADER.size:
        return None
    fmt, year, _maj, _min, _ver, pid, _uid, t, _frame, _overall, player, _second = _HEADER.unpack_from(buf)
    if fmt not in FORMATS or pid >= MAX_PACKET_ID or (fmt >= 2023 and not 0 <= fmt % 100 - year <= _YEAR_LAG):
        return None
    return fmt, year, pid, t, player


def _decoded(payloads: list[bytes], path: Path, diag: Diagnostics) -> dict[int, list]:
    """Packets by id (those read), decoded with f1-packets; FileFormatError for another year's format."""
    resolve = require("games", "f1.packets", what="reading F1 UDP packets").resolve

    heads = [h for h in map(_header, payloads) if h is not None]
    if not heads:
        raise FileFormatError(f"{path}: not an F1 capture: none of its {len(payloads)} datagram(s) has an F1 packet "
                              f"header (packet format {FORMATS[0]}-{FORMATS[-1]}); record the F1 game's UDP "
                              "telemetry with `tyrefit record f1`")
    if len(heads) < len(payloads):
        diag.warn(f"{len(payloads) - len(heads)} of {len(payloads)} datagram(s) are not F1 packets (no F1 packet "
                  "header) and were skipped")
    formats = sorted({h[0] for h in heads})
    if formats != [PACKET_FORMAT]:
        other = [f for f in formats if f != PACKET_FORMAT]
        release = ", ".join(f"packet format {f}: f1-packets {RELEASES.get(f, '(no release known)')}" for f in other)
        year = f" (game year {next(h[1] for h in heads if h[0] == other[0])})" if other[0] >= 2023 else ""
        raise FileFormatError(f"{path}: the capture is in the F1 game's packet format {other[0]}{year}; this tyrefit "
                              "reads format "
                              f"{PACKET_FORMAT} with f1-packets {RELEASES[PACKET_FORMAT]}. The release that reads "
                              f"it: {release}")
    out: dict[int, list] = {MOTION_EX: [], CAR_TELEMETRY: [], LAP_DATA: [], SESSION: []}
    bad = 0
    for buf, h in zip(payloads, map(_header, payloads)):
        if h is None or h[2] not in out:
            continue
        try:
            out[h[2]].append(resolve(buf))
        except (KeyError, ValueError):
            bad += 1
    if bad:
        diag.warn(f"{bad} packet(s) could not be decoded (wrong length for their id) and were skipped")
    if not out[CAR_TELEMETRY] or not out[MOTION_EX]:
        missing = [n for n, k in (("car telemetry", CAR_TELEMETRY), ("motion ex", MOTION_EX)) if not out[k]]
        raise FileFormatError(f"{path}: the capture has no {' and no '.join(missing)} packets; record with the "
                              "game's telemetry set to send them (UDP format 2026, rate 20 Hz or more)")
    return out


def _monotonic(packets: list, what: str, diag: Diagnostics) -> tuple[np.ndarray, list]:
    """Session times and packets, keeping only packets later than every one before (flashbacks dropped)."""
    t = np.array([p.header.session_time for p in packets], dtype=float)
    keep = increasing(t)
    if not keep.all():
        diag.warn(f"{what}: {int((~keep).sum())} packet(s) with a session time not after the one before "
                  "(a flashback or a repeat) dropped")
    return t[keep], [p for p, k in zip(packets, keep) if k]


def read_capture(path: Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    """Read an F1 UDP capture into raw canonical channels (the player's car)."""
    from ..telemetry import derived_to_provenance  # pandas, loaded when a capture is read, not at registration

    scan = _Packets(Path(path))
    scan.run()
    if scan.truncated:
        times = [h[3] for h in map(_header, scan.payloads) if h is not None]
        kept = f"{len(scan.payloads)} packets up to session time {max(times):.3f} s" if times else "no packet"
        diag.warn(f"the capture ends early ({scan.truncated}): {kept} read, the rest of the recording is lost")
    for issue in scan.issues:
        diag.warn(issue)
    packets = _decoded(scan.payloads, path, diag)
    rec = RawRecording(source=str(path), format="f1-udp")
    player = packets[CAR_TELEMETRY][0].header.player_car_index

    def add(name: str, t: np.ndarray, v, unit: str | None, source: str) -> None:
        rec.channels[name] = RawChannel(name, source, unit, t, np.asarray(v, dtype=float))

    t, ct = _monotonic(packets[CAR_TELEMETRY], "car telemetry", diag)
    cars = [p.car_telemetry_data[player] for p in ct]
    for i, w in enumerate(WHEELS):
        add(f"tread_temp_{w}", t, [c.tyres_surface_temperature[i] for c in cars], "degC",
            f"car telemetry.tyres_surface_temperature[{i}]")
        add(f"carcass_temp_{w}", t, [c.tyres_inner_temperature[i] for c in cars], "degC",
            f"car telemetry.tyres_inner_temperature[{i}]")
        add(f"brake_temp_{w}", t, [c.brakes_temperature[i] for c in cars], "degC",
            f"car telemetry.brakes_temperature[{i}]")
        add(f"pressure_{w}", t, [c.tyres_pressure[i] for c in cars], "psi", f"car telemetry.tyres_pressure[{i}]")
    t, mx = _monotonic(packets[MOTION_EX], "motion ex", diag)
    fields = (("fx", "wheel_long_force", "N"), ("fy", "wheel_lat_force", "N"), ("fz", "wheel_vert_force", "N"),
              ("slip_ratio", "wheel_slip_ratio", ""), ("slip_angle", "wheel_slip_angle", "rad"))
    for i, w in enumerate(WHEELS):
        for name, field, unit in fields:
            add(f"{name}_{w}", t, [getattr(p, field)[i] for p in mx], unit, f"motion ex.{field}[{i}]")
    # the car's own forward speed, in float m/s (car telemetry's speed is whole km/h); the game's
    # wheel speed is the tread's circumferential speed, not the wheel centre's: the centres move with
    # the car (the yaw rate's share, a few per cent in a corner, needs the track width of a car file)
    v = np.array([p.local_velocity_z for p in mx], dtype=float)
    rest = (v < 0) & (v > -REST_JITTER)
    if rest.any():
        diag.note(f"{int(rest.sum())} speed(s) a hair below zero at rest (above -{REST_JITTER} m/s) set to zero")
        v[rest] = 0.0
    add("speed", t, v, "m/s", "motion ex.local_velocity_z")
    for w in WHEELS:
        add(f"wheel_vx_{w}", t, v, "m/s", "motion ex.local_velocity_z (the car's forward speed)")
    if packets[LAP_DATA]:
        t, ld = _monotonic(packets[LAP_DATA], "lap data", diag)
        add("lap", t, [p.lap_data[player].current_lap_num for p in ld], None, "lap data.current_lap_num")
        add("distance", t, [p.lap_data[player].lap_distance for p in ld], "m", "lap data.lap_distance")
    if packets[SESSION]:
        t, ss = _monotonic(packets[SESSION], "session", diag)
        add("ambient_temp", t, [p.air_temperature for p in ss], "degC", "session.air_temperature")
        add("track_temp", t, [p.track_temperature for p in ss], "degC", "session.track_temperature")
    h = packets[CAR_TELEMETRY][0].header
    rec.provenance.update(derived_to_provenance(
        {f"wheel_vx_{w}": "the car's forward speed (motion ex local_velocity_z): the game sends no wheel-centre speed"
         for w in WHEELS}))
    rec.provenance.update({"source": "F1 game UDP telemetry", "packet_format": str(h.packet_format),
                           "game_year": str(h.game_year), "player_car_index": str(player),
                           "reader": f"f1-packets {RELEASES[PACKET_FORMAT]}"})
    return rec


register_game(Game("f1", "the F1 game's UDP telemetry, tyrefit record f1",
                   (Reader("f1-udp", "F1 game UDP capture (raw packets in MCAP, tyrefit record f1)", is_capture,
                           read_capture, priority=110),),
                   "record one with `tyrefit record f1`", capture=F1, port=PORT,
                   record_summary="the F1 game's UDP telemetry"))

__all__ = ["TOPIC", "ENCODING", "PACKET_FORMAT", "F1", "PORT", "RELEASES", "WHEELS", "is_capture", "read_capture"]
