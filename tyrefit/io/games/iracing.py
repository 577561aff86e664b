"""iRacing disk telemetry (``.ibt`` files), read through pyirsdk (``irsdk.IBT``, offline).

An ``.ibt`` file is iRacing's SDK header (version, tick rate, variable count and offsets, row
length, the row buffer's offset), a disk sub-header (start date and time, lap count, record
count), one 144-byte header per variable (type, offset in a row, count, name, description, unit),
the session YAML and then one row of every variable per tick (60 Hz).  pyirsdk reads all of it;
tyrefit only recognises the header (:func:`is_ibt`) and decides how many rows are whole.

The variables and their units are iRacing's (the SDK's variable descriptions, e.g. "LF tire left
surface temperature", C; the surface temperatures are disk-only):

=======================  ==========================================  ===================================
canonical                variable                                    unit, note
=======================  ==========================================  ===================================
``time``                 ``SessionTime``                             s
``speed``                ``Speed``                                   m/s ("GPS vehicle speed", the
                                                                     magnitude: within 1.5 % of the
                                                                     forward speed below 10 deg of slip)
``accel_x``, ``accel_y``  ``LongAccel``, ``LatAccel``                m/s^2 ("including gravity")
``yaw_rate``             ``YawRate``                                 rad/s
``steering``             ``SteeringWheelAngle``                      rad
``lap``, ``distance``    ``Lap``, ``LapDist``                        -, m
``ambient_temp``         ``AirTemp``                                 C
``track_temp``           ``TrackTempCrew`` (else ``TrackTemp``)      C
``tread_temp_C``         mean of ``<W>tempL``, ``<W>tempM``,         C; the surface temperatures
                         ``<W>tempR``
``tread_temp_inner_C``   ``<W>tempR`` on a left wheel (LF, LR),      C; L and R are the car's left and
``..._middle_C``,        ``<W>tempL`` on a right wheel;              right ("LF tire left surface
``..._outer_C``          ``<W>tempM``; the other                     temperature"), so a left wheel's
                                                                     left zone is its outer shoulder
``carcass_temp_C``       mean of ``<W>tempCL``, ``CM``, ``CR``       C, the carcass temperatures
``damper_C``             ``<W>shockDefl``                            m, zeroed at rest
``pressure_C``           ``<W>pressure``                             kPa
=======================  ==========================================  ===================================

Wheels: ``LF``, ``RF``, ``LR``, ``RR`` are ``FL``, ``FR``, ``RL``, ``RR``.  The units are the
file's own (each variable header names one) and are converted like any file's.

**The tread reading** is the mean of the three surface zones: the model has one tread
temperature per tyre, a lumped state of the whole tread width, and the width-mean is its
reading (a single centre zone would follow the camber and the pressure, not the tread's heat
balance).  The zones stay as ``tread_temp_inner/middle/outer_C``.

**Signs.** The SDK's descriptions give no sign; ``LatAccel``, ``YawRate`` and
``SteeringWheelAngle`` are taken as positive to the left (the car frame x forward, y left, z up)
and checked against each other on the recording (:func:`~tyrefit.io.games.common.check_signs`).
**Not mapped:** ``<W>speed`` is the wheel's speed in m/s, not an angular speed (its rad/s needs
the rolling radius of a car description).  iRacing logs no tyre loads or forces: the reader says
so, and ``--car`` derives them (:func:`tyrefit.vehicle.derive.derive_file`).

**A truncated file** (iRacing stopped before it closed the file: the record count is 0 or larger
than the rows present) is read up to its last whole row, with a warning.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ...exceptions import FileFormatError
from ...extras import require
from ..channel_map import ChannelMap
from ..raw import Diagnostics, RawRecording, entry_for
from ..readers import Reader
from . import Game, register_game
from .common import add_channel, check_signs, increasing, warn_no_forces, zero_at_rest

#: iRacing wheel prefix -> corner
WHEELS = {"LF": "FL", "RF": "FR", "LR": "RL", "RR": "RR"}
#: the SDK header: version, status, tick rate, session info update/length/offset, variable count and
#: header offset, buffer count, row length (then two pad ints and the buffers' tick count and offset)
HEADER = struct.Struct("<10i")
VAR_HEADER_BYTES = 144
#: irsdk_VarType (char, bool, int, bitfield, float, double) -> bytes per value
TYPE_BYTES = {0: 1, 1: 1, 2: 4, 3: 4, 4: 4, 5: 8}
DISK_HEADER_OFFSET, DISK_HEADER = 112, struct.Struct("<Qddii")
SCALARS = {
    "speed": ("Speed", "m/s"), "accel_x": ("LongAccel", "m/s^2"), "accel_y": ("LatAccel", "m/s^2"),
    "yaw_rate": ("YawRate", "rad/s"), "steering": ("SteeringWheelAngle", "rad"), "lap": ("Lap", ""),
    "distance": ("LapDist", "m"), "ambient_temp": ("AirTemp", "C"),
}
#: the variables read (the others are listed as source entries only: reading every one is slow)
_WANTED = {"SessionTime", "TrackTempCrew", "TrackTemp", *(k for k, _ in SCALARS.values())}
_PER_WHEEL = {"tempL", "tempM", "tempR", "tempCL", "tempCM", "tempCR", "shockDefl", "pressure"}


def is_ibt(path: Path, head: bytes) -> bool:
    """An iRacing telemetry file: a plausible SDK header whose first variable header holds a name."""
    if len(head) < DISK_HEADER_OFFSET + DISK_HEADER.size:
        return False
    ver, _status, tick, _upd, _slen, _soff, nvars, var_off, nbuf, buf_len = HEADER.unpack_from(head)
    if not (ver in (1, 2) and 1 <= tick <= 1000 and 1 <= nvars <= 10_000 and 1 <= nbuf <= 4
            and 0 < buf_len <= 1 << 20 and var_off >= DISK_HEADER_OFFSET + DISK_HEADER.size):
        return False
    if var_off + VAR_HEADER_BYTES > len(head):
        return False
    name = head[var_off + 16: var_off + 48].split(b"\0", 1)[0]
    return bool(name) and name.isascii() and name.replace(b"_", b"").isalnum()


def _open(path: Path):
    """The file opened by pyirsdk, its variable headers, its record count, its whole rows and its tick rate."""
    irsdk = require("games", "irsdk", what="reading iRacing .ibt files")

    ibt = irsdk.IBT()
    try:
        ibt.open(str(path))
        names = ibt.var_headers_names  # reads every variable header: a cut inside them fails here
        # IBT has no public accessor for the record count, the row layout and the variable headers
        n_rec = ibt._disk_header.session_record_count
        start, row, tick = ibt._header.var_buf[0].buf_offset, ibt._header.buf_len, ibt._header.tick_rate
        headers = {h.name: (h.type, h.unit or "") for h in ibt._var_headers}  # read now: the map closes
        layout = [(h.name, h.type, h.offset, h.count) for h in ibt._var_headers]
    except (struct.error, KeyError, ValueError, OSError, IndexError) as exc:
        # pyirsdk raises struct.error past the end of the data and ValueError for an empty map
        ibt.close()
        raise FileFormatError(f"{path}: not a readable iRacing .ibt file ({type(exc).__name__}: {exc}); it ends "
                              "inside its headers or they are damaged") from None
    if not names:
        ibt.close()
        raise FileFormatError(f"{path}: the iRacing file declares no telemetry variable")
    for name, typ, offset, count in layout:
        width = TYPE_BYTES.get(typ)
        if width is None or count < 1 or offset < 0 or offset + count * width > row:
            ibt.close()
            raise FileFormatError(f"{path}: the iRacing file is damaged: variable {name!r} declares {count} value(s) of "
                                  f"type {typ} at byte {offset} of a {row}-byte row, which do not fit in it")
    size = path.stat().st_size
    whole = max(0, (size - start) // row) if row > 0 and start > 0 else 0
    return ibt, headers, n_rec, whole, float(tick or 60)


def _values(ibt, key: str, n: int, n_rec: int) -> np.ndarray:
    """Variable ``key`` on the first ``n`` rows (the first element of an array variable)."""
    vals = ibt.get_all(key) if n == n_rec else [ibt.get(i, key) for i in range(n)]
    return np.array([v[0] if isinstance(v, list) else v for v in vals], dtype=float)


def read_ibt(path: Path, cmap: ChannelMap, diag: Diagnostics) -> RawRecording:
    """Read an iRacing ``.ibt`` file into raw canonical channels (the player's car)."""
    path = Path(path)
    ibt, headers, n_rec, whole, rate = _open(path)
    n = n_rec if 0 < n_rec <= whole else whole
    wanted = [k for k in headers if k in _WANTED or k[:2] in WHEELS and k[2:] in _PER_WHEEL]
    try:
        if n <= 0:
            raise FileFormatError(f"{path}: the iRacing file holds no whole row of telemetry")
        col = {k: _values(ibt, k, n, n_rec) for k in wanted if headers[k][0] in (1, 2, 3, 4, 5)}
    except (struct.error, KeyError, IndexError) as exc:
        raise FileFormatError(f"{path}: the iRacing file's rows cannot be read ({type(exc).__name__}: {exc})") from None
    finally:
        ibt.close()
    if n != n_rec and "SessionTime" in col:
        lost = "a partial last row and anything after it are lost" if n_rec == 0 else \
            f"the other {n_rec - n} row(s) (about {(n_rec - n) / rate:.1f} s) are lost"
        cut = "holds no record count (iRacing did not close it)" if n_rec == 0 else \
            f"says {n_rec} rows but the file holds {whole} whole row(s)"
        diag.warn(f"the iRacing file ends early: its header {cut}; {n} row(s) read, up to session time "
                  f"{col['SessionTime'][-1]:.3f} s; {lost}")
    units = {k: u for k, (_type, u) in headers.items()}
    if "SessionTime" not in col:
        raise FileFormatError(f"{path}: the iRacing file has no SessionTime variable")
    t = col["SessionTime"]
    keep = increasing(t)
    if not keep.all():
        diag.warn(f"{int((~keep).sum())} row(s) with a SessionTime not after the one before dropped")
    t = t[keep]
    col = {k: v[keep] for k, v in col.items()}
    rec = RawRecording(source=str(path), format="iracing-ibt")

    def unit(key: str, documented: str) -> str:
        u = units.get(key, "").strip()
        return u if u and u not in ("%",) else documented

    def add(canon: str, key: str, documented: str, value=None) -> None:
        if key in col:
            add_channel(rec, canon, t, col[key] if value is None else value, unit(key, documented) or None, key)

    for canon, (key, documented) in SCALARS.items():
        add(canon, key, documented)
    add("track_temp", "TrackTempCrew" if "TrackTempCrew" in col else "TrackTemp", "C")
    for w, c in WHEELS.items():
        surface = [f"{w}temp{z}" for z in "LMR"]
        if all(k in col for k in surface):
            add_channel(rec, f"tread_temp_{c}", t, sum(col[k] for k in surface) / 3.0, unit(surface[1], "C"),
                        f"mean({', '.join(surface)})")
            left_wheel = w[0] == "L"  # L and R are the car's sides: a left wheel's L zone is its outer one
            zones = {"inner": surface[2 if left_wheel else 0], "middle": surface[1],
                     "outer": surface[0 if left_wheel else 2]}
            for z, key in zones.items():
                add(f"tread_temp_{z}_{c}", key, "C")
        carcass = [f"{w}tempC{z}" for z in "LMR"]
        if all(k in col for k in carcass):
            add_channel(rec, f"carcass_temp_{c}", t, sum(col[k] for k in carcass) / 3.0, unit(carcass[1], "C"),
                        f"mean({', '.join(carcass)})")
        if f"{w}shockDefl" in col and "Speed" in col:
            add(f"damper_{c}", f"{w}shockDefl", "m",
                value=zero_at_rest(col[f"{w}shockDefl"], col["Speed"], f"damper_{c} ({w}shockDefl)", diag))
        add(f"pressure_{c}", f"{w}pressure", "kPa")
    used = {e.name for e in rec.entries}
    for k in headers:
        if k not in used:
            rec.entries.append(entry_for(k, "column", t, col[k] if k in col else None, units.get(k, "")))
    if not any(f"tread_temp_{c}" in rec.channels for c in WHEELS.values()):
        diag.warn("no tyre surface temperatures (LFtempL/M/R ...) in the file: iRacing writes them to disk "
                  "telemetry only; the carcass zones (LFtempCL ...) are the carcass, not the tread")
    if all(k in col for k in ("Speed", "LatAccel", "YawRate")):
        check_signs(col["Speed"], col["LatAccel"], col["YawRate"], col.get("SteeringWheelAngle"),
                    "LatAccel, YawRate, SteeringWheelAngle", diag)
    warn_no_forces("iRacing telemetry", rec, diag)
    rec.provenance.update({"source": "iRacing disk telemetry (.ibt)", "reader": "pyirsdk (irsdk.IBT)",
                           "tread_temp": "mean of the surface zones L, M, R; zones in tread_temp_inner/middle/outer"})
    return rec


register_game(Game("iracing", "an iRacing .ibt file",
                   (Reader("iracing-ibt", "iRacing disk telemetry (.ibt, read with pyirsdk)", is_ibt, read_ibt,
                           priority=50),),
                   "iRacing writes .ibt files to Documents/iRacing/telemetry (Alt-L in the car)"))

__all__ = ["WHEELS", "is_ibt", "read_ibt"]
