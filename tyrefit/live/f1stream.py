"""The F1 game's UDP packets decoded one at a time, causally, into :class:`~tyrefit.live.frames.Frame`\\ s.

The packets and fields are those of the capture reader (:mod:`tyrefit.io.games.f1`, the pinned
``f1-packets`` release): motion ex (13) gives the wheel forces, slips and the car's forward speed,
car telemetry (6) the tread (surface) temperatures in whole degrees, lap data (2) the lap and its
distance, session (1) the air and track temperatures.  Every packet of one game frame carries the
same ``session_time``; a frame is handed on when a packet of a later frame arrives (one frame of
latency), so the order of the packets inside a frame does not matter.

What is dropped or handled is counted (:class:`~tyrefit.live.frames.StreamLog`), never raised:

* a datagram too short for a header, or not an F1 packet (a foreign game), or of another year's
  packet format (naming the ``f1-packets`` release that reads it);
* a used packet whose length is not its type's (truncated, or oversized);
* packets of another car (another player index in the session) or of a second game (a session
  seen before, interleaved with the current one);
* packets whose session time is not after the last frame's (late, reordered, a flashback, or a
  paused game repeating its time), and frames missing between two (dropped, by frame number);
* a new session (a restart): the frames after it carry ``restart``.
"""

from __future__ import annotations

from ..extras import require
from ..io.games.f1 import CAR_TELEMETRY, LAP_DATA, MOTION_EX, PACKET_FORMAT, REST_JITTER, RELEASES, SESSION, WHEELS
from .frames import Frame, StreamLog

__all__ = ["F1Stream", "CHANNELS", "READING_RESOLUTION_C"]

#: canonical channels the stream carries (per corner where the base is per corner)
CHANNELS = ("speed", "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio", "ambient_temp", "track_temp",
            "lap", "distance")
#: the game sends whole degrees
READING_RESOLUTION_C = 1.0
_HEADER_BYTES = 29
_FORMATS = range(2018, 2100)


class F1Stream:
    """Feed datagrams with :meth:`feed`; it returns the frames completed so far (:meth:`flush` at the end)."""

    def __init__(self, log: StreamLog | None = None) -> None:
        packets = require("games", "f1.packets", what="reading the F1 game's UDP stream")

        self.log = log or StreamLog()
        self._header = packets.PacketHeader
        self._types = {MOTION_EX: packets.PacketMotionExData, CAR_TELEMETRY: packets.PacketCarTelemetryData,
                       LAP_DATA: packets.PacketLapData, SESSION: packets.PacketSessionData}
        self._sizes = {k: v.size() for k, v in self._types.items()}
        self.session: int | None = None
        self.player: int | None = None
        self._seen: set[int] = set()
        self._pending: dict | None = None      # the frame being assembled: t, channels, readings
        self._last_t: float | None = None      # the last frame handed on
        self._last_frame_id: int | None = None
        self._channels: dict[str, float] = {}  # the latest value of every channel (held between packets)
        self._lap: int | None = None
        self._distance: float | None = None
        self._restart = False
        self._done: list[Frame] = []  # frames completed while checking a packet (a restart's)
        self.packets = 0

    # ------------------------------------------------------------ packets
    def feed(self, data: bytes) -> list[Frame]:
        self.packets += 1
        h = self._check(data)
        out, self._done = self._done, []
        if h is None:
            return out
        t = float(h.session_time)
        if self._pending is not None and t > self._pending["t"]:
            out += self._emit()
        if self._pending is None:
            if self._last_t is not None and t <= self._last_t:
                self.log.warn("late", "packet(s) with a session time not after the last frame's (late, reordered, "
                                      "a flashback or a paused game) dropped")
                return out
            self._pending = {"t": t, "inputs": False, "readings": {}}
        elif t < self._pending["t"]:
            self.log.warn("late", "packet(s) with a session time not after the last frame's (late, reordered, "
                                  "a flashback or a paused game) dropped")
            return out
        pkt = self._types[h.packet_id].from_buffer_copy(data)
        getattr(self, f"_packet_{h.packet_id}")(pkt, h)
        return out

    def flush(self) -> list[Frame]:
        """The frame being assembled, handed on (at the end of a stream)."""
        return self._emit() if self._pending is not None else []

    def _check(self, data: bytes):
        """The header of a packet to use, or None (counted)."""
        if len(data) < _HEADER_BYTES:
            self.log.warn("malformed", f"datagram(s) of {len(data)} bytes, shorter than an F1 packet header, dropped")
            return None
        h = self._header.from_buffer_copy(data)
        if h.packet_format != PACKET_FORMAT:
            if h.packet_format in _FORMATS:
                release = RELEASES.get(h.packet_format, "(no release known)")
                self.log.warn(f"format {h.packet_format}", f"packets in the F1 game's format {h.packet_format} "
                              f"dropped: this tyrefit reads format {PACKET_FORMAT}; set the game's UDP format to "
                              f"{PACKET_FORMAT} (f1-packets {release} reads {h.packet_format})")
            else:
                self.log.warn("foreign", "datagram(s) that are not F1 packets (another game on this port?) dropped")
            return None
        if h.packet_id not in self._types:
            return None
        size = self._sizes[h.packet_id]
        if len(data) != size:
            kind = "truncated" if len(data) < size else "oversized"
            self.log.warn(kind, f"{kind} packet(s) (id {h.packet_id}: {len(data)} bytes, not {size}) dropped")
            return None
        if self.session is None or (h.session_uid != self.session and h.session_uid not in self._seen):
            if self.session is not None:
                self.log.warn("restart", "a new session started: the filters start again")
                self._done += self.flush()  # the old session's last frame
                self._restart = True
                self._last_t = None
                self._last_frame_id = None
            self.session = h.session_uid
            self._seen.add(h.session_uid)
            self.player = h.player_car_index
        elif h.session_uid != self.session:
            self.log.warn("second game", "packets of another session (a second game sending to this port) dropped")
            return None
        if h.player_car_index != self.player:
            self.log.warn("second car", f"packets of another car (player index {h.player_car_index}; following "
                                        f"{self.player}) dropped")
            return None
        return h

    def _packet_13(self, p, h) -> None:
        """Motion ex: the wheel inputs."""
        ch = self._channels
        v = float(p.local_velocity_z)
        if -REST_JITTER < v < 0:
            v = 0.0
        ch["speed"] = v
        for i, w in enumerate(WHEELS):
            ch[f"wheel_vx_{w}"] = v
            ch[f"fx_{w}"] = float(p.wheel_long_force[i])
            ch[f"fy_{w}"] = float(p.wheel_lat_force[i])
            ch[f"fz_{w}"] = float(p.wheel_vert_force[i])
            ch[f"slip_ratio_{w}"] = float(p.wheel_slip_ratio[i])
            ch[f"slip_angle_{w}"] = float(p.wheel_slip_angle[i])
        self._pending["inputs"] = True
        fid = int(h.frame_identifier)
        if self._last_frame_id is not None and fid > self._last_frame_id + 1:
            self.log.warn("dropped", "frame(s) missing (dropped packets): the filters integrate across them",
                          fid - self._last_frame_id - 1)
        self._last_frame_id = fid

    def _packet_6(self, p, h) -> None:
        """Car telemetry: the tread readings."""
        car = p.car_telemetry_data[self.player]
        self._pending["readings"] = {w: float(car.tyres_surface_temperature[i]) for i, w in enumerate(WHEELS)}

    def _packet_2(self, p, h) -> None:
        lap = p.lap_data[self.player]
        self._lap = int(lap.current_lap_num)
        self._distance = float(lap.lap_distance)

    def _packet_1(self, p, h) -> None:
        self._channels["ambient_temp"] = float(p.air_temperature)
        self._channels["track_temp"] = float(p.track_temperature)

    def _emit(self) -> list[Frame]:
        pend, self._pending = self._pending, None
        if not pend["inputs"] and "speed" not in self._channels:
            return []  # readings before any input: nothing to integrate with yet
        if not pend["inputs"]:
            self.log.warn("held inputs", "frame(s) with readings but no motion packet: the last inputs held")
        self._last_t = pend["t"]
        frame = Frame(pend["t"], dict(self._channels), pend["readings"], self._lap, self._distance, self._restart)
        self._restart = False
        return [frame]
