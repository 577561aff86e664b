"""A recording played as a game would send it: canonical rows encoded as F1 (or Forza) UDP packets.

To test the live path end to end without the game: every row of a canonical frame becomes a motion
ex packet (wheel forces, slips, the car's speed), a car telemetry packet (the tread readings in
whole degrees, as the game sends them) and a lap data packet; every tenth row also a session packet
(air and track temperature, whole degrees).  The packets are built with the pinned ``f1-packets``
release's own structures, in the wheel order of :data:`tyrefit.io.games.f1.WHEELS`.  The inner (carcass)
temperature is sent as zero unless ``carcass`` is given: the filter never reads it.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np
import pandas as pd

from ..extras import require
from ..io.games.f1 import PACKET_FORMAT, WHEELS

__all__ = ["f1_datagrams", "forza_datagrams"]


def _get(row: dict, name: str, default: float = 0.0) -> float:
    v = row.get(name, default)
    return float(v) if v is not None and math.isfinite(v) else default


def f1_datagrams(frame: pd.DataFrame, *, session_uid: int = 1, player: int = 0, frame0: int = 0,
                 time_offset: float = 0.0, carcass: bool = False, session_every: int = 10,
                 fmt: int = PACKET_FORMAT) -> Iterator[tuple[float, bytes]]:
    """(session time [s], datagram) per packet of every row of ``frame`` (canonical columns)."""
    packets = require("games", "f1.packets", what="encoding F1 UDP packets")
    PacketCarTelemetryData, PacketHeader, PacketLapData = (packets.PacketCarTelemetryData, packets.PacketHeader,
                                                           packets.PacketLapData)
    PacketMotionExData, PacketSessionData = packets.PacketMotionExData, packets.PacketSessionData

    def header(pid: int, t: float, k: int) -> PacketHeader:
        return PacketHeader(packet_format=fmt, game_year=fmt % 100, packet_version=1, packet_id=pid,
                            session_uid=session_uid, session_time=t, frame_identifier=frame0 + k,
                            overall_frame_identifier=frame0 + k, player_car_index=player)

    last_reading = {w: 0.0 for w in WHEELS}
    for k, row in enumerate(frame.to_dict("records")):
        t = float(row["time"]) + time_offset
        ct = PacketCarTelemetryData(header=header(6, t, k))
        car = ct.car_telemetry_data[player]
        mx = PacketMotionExData(header=header(13, t, k))
        v = _get(row, "speed")
        mx.local_velocity_z = v
        car.speed = int(round(max(v, 0.0) * 3.6))
        for i, w in enumerate(WHEELS):
            r = row.get(f"tread_temp_{w}")
            if r is not None and math.isfinite(r):
                last_reading[w] = r
            car.tyres_surface_temperature[i] = int(np.clip(round(last_reading[w]), 0, 255))
            if carcass:
                car.tyres_inner_temperature[i] = int(np.clip(round(_get(row, f"carcass_temp_{w}")), 0, 255))
            mx.wheel_long_force[i] = _get(row, f"fx_{w}")
            mx.wheel_lat_force[i] = _get(row, f"fy_{w}")
            mx.wheel_vert_force[i] = _get(row, f"fz_{w}")
            mx.wheel_slip_ratio[i] = _get(row, f"slip_ratio_{w}")
            mx.wheel_slip_angle[i] = _get(row, f"slip_angle_{w}")
        lap = PacketLapData(header=header(2, t, k))
        lap.lap_data[player].current_lap_num = int(_get(row, "lap", 1))
        lap.lap_data[player].lap_distance = _get(row, "distance")
        yield t, ct.pack()
        yield t, mx.pack()
        yield t, lap.pack()
        if k % session_every == 0:
            ses = PacketSessionData(header=header(1, t, k))
            ses.air_temperature = int(round(_get(row, "ambient_temp", 25.0)))
            ses.track_temperature = int(round(_get(row, "track_temp", 35.0)))
            yield t, ses.pack()


def forza_datagrams(frame: pd.DataFrame, *, race_on: bool = True) -> Iterator[tuple[float, bytes]]:
    """(time [s], datagram) of a Forza Motorsport (2023) "Dash" packet (331 bytes) per row of ``frame``.

    The motion in the game's axes (X right, Y up, Z forward: ``AccelerationX = -accel_y``,
    ``AngularVelocityY = -yaw_rate``), wheel speeds, suspension travel (``damper_C`` on 0.05 m), tread
    temperatures in degF, ``LapNumber = lap - 1`` and ``DistanceTraveled`` over the laps.
    """
    from ..io.games.forza import LAYOUTS, WHEELS as FORZA_WHEELS

    dtype = LAYOUTS[331][1]
    rows = frame.to_dict("records")
    laps = frame["lap"].to_numpy() if "lap" in frame else np.ones(len(frame))
    dist = frame["distance"].to_numpy() if "distance" in frame else np.zeros(len(frame))
    lap_length = float(np.nanmax(dist)) if dist.size else 0.0
    last = {c: 80.0 for c in FORZA_WHEELS.values()}
    for k, row in enumerate(rows):
        p = np.zeros(1, dtype=dtype)
        p["IsRaceOn"] = int(race_on)
        p["TimestampMS"] = int(round(float(row["time"]) * 1000.0))
        p["VelocityZ"] = _get(row, "speed")
        p["AccelerationZ"] = _get(row, "accel_x")
        p["AccelerationX"] = -_get(row, "accel_y")
        p["AngularVelocityY"] = -_get(row, "yaw_rate")
        for w, c in FORZA_WHEELS.items():
            p[f"WheelRotationSpeed{w}"] = _get(row, f"wheel_speed_{c}")
            p[f"SuspensionTravelMeters{w}"] = 0.05 + _get(row, f"damper_{c}")
            r = row.get(f"tread_temp_{c}")
            if r is not None and math.isfinite(r):
                last[c] = r
            p[f"TireTemp{w}"] = last[c] * 9.0 / 5.0 + 32.0
        p["LapNumber"] = int(laps[k]) - 1
        p["DistanceTraveled"] = (laps[k] - 1) * lap_length + dist[k]
        yield float(row["time"]), p.tobytes()
