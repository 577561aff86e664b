"""Forza "Data Out" packets decoded one at a time, with the wheel inputs derived causally from the car's motion.

The layout and the field mapping are those of the capture reader (:mod:`tyrefit.io.games.forza`): speed
``VelocityZ``, ``accel_x = AccelerationZ``, ``accel_y = -AccelerationX``, ``yaw_rate = -AngularVelocityY``,
tread ``TireTemp`` in degF, wheel speeds, suspension travel, ``LapNumber + 1`` and the lap distance
from ``DistanceTraveled``.  Forza sends no loads or forces, so the wheel inputs come from the car
description (``--car``), with :func:`tyrefit.vehicle.derive.wheel_inputs` as ``tyrefit derive`` does,
but **causally**: the accelerations and yaw rate go through the same 2nd-order Butterworth low-pass
(5 Hz) run forwards only, its state kept from packet to packet, instead of the zero-phase filter that
needs the future; it delays them by about 0.05 s.  The dampers are zeroed at the median of the first
readings at rest (below 0.5 m/s); until the car has been at rest the loads come from the car model
(a damper zeroed while moving would miss the downforce's compression).

Counted and dropped: datagrams of another length (a Sled packet carries no tyre temperature),
packets with ``IsRaceOn = 0`` (menus and pauses), and packets whose ``TimestampMS`` is not after the
last one's; a timestamp that runs back by more than :data:`RESTART_S` is a new race (``restart``).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfilt, sosfilt_zi

from ..io.games.forza import LAYOUTS, WHEELS
from ..io.games.common import REST_READINGS, REST_SPEED
from ..io.schema import CORNERS, MODEL_INPUTS
from ..vehicle.car import Car
from ..vehicle.derive import IMU_CUTOFF_HZ, measured_slip_ratio, wheel_inputs
from .frames import Frame, StreamLog

__all__ = ["ForzaStream", "CHANNELS", "RATE_HZ", "RESTART_S"]

#: canonical channels the stream carries (the wheel inputs derived)
CHANNELS = ("speed", *MODEL_INPUTS, "lap", "distance")
#: the rate Forza sends at, which the low-pass filter is designed for [Hz]
RATE_HZ = 60.0
#: a timestamp this far back [s] is a new race
RESTART_S = 5.0
_DASH = {n: dt for n, (_, dt) in LAYOUTS.items() if n != 232}
_ORDER = {c: k for k, c in enumerate(CORNERS)}
_FAHRENHEIT = 5.0 / 9.0


class _Lowpass:
    """A causal 2nd-order Butterworth low-pass of one channel, its state kept between samples."""

    def __init__(self, cutoff_hz: float, rate_hz: float) -> None:
        self.sos = butter(2, cutoff_hz / (0.5 * rate_hz), output="sos")
        self.zi = None

    def __call__(self, x: float) -> float:
        if self.zi is None:
            self.zi = sosfilt_zi(self.sos) * x  # start at rest at the first value
        y, self.zi = sosfilt(self.sos, [x], zi=self.zi)
        return float(y[0])


class ForzaStream:
    """Feed Forza datagrams with :meth:`feed`; each good packet is one frame (:meth:`flush` returns none)."""

    def __init__(self, car: Car, log: StreamLog | None = None, *, cutoff_hz: float = IMU_CUTOFF_HZ,
                 rate_hz: float = RATE_HZ) -> None:
        self.car = car
        self.log = log or StreamLog()
        self._filters = {n: _Lowpass(cutoff_hz, rate_hz) for n in ("accel_x", "accel_y", "yaw_rate")}
        self._last_ms: float | None = None
        self._wraps = 0
        self._rest: list[np.ndarray] = []
        self._static: np.ndarray | None = None
        self._lap: int | None = None
        self._lap_start = 0.0
        self._restart = False
        self.packets = 0

    def flush(self) -> list[Frame]:
        return []

    def feed(self, data: bytes) -> list[Frame]:
        self.packets += 1
        dtype = _DASH.get(len(data))
        if dtype is None:
            what = "Sled packets (232 bytes: no tyre temperature; set Data Out to Dash)" if len(data) == 232 else \
                f"datagram(s) of {len(data)} bytes (not a Forza Dash packet)"
            self.log.warn(f"length {len(data)}", f"{what} dropped")
            return []
        f = np.frombuffer(data, dtype=dtype)[0]
        if f["IsRaceOn"] == 0:
            self.log.warn("paused", "packets with IsRaceOn = 0 (menus, a paused game) dropped")
            return []
        ms = float(f["TimestampMS"]) + self._wraps * 2.0 ** 32
        if self._last_ms is not None and ms < self._last_ms - 2.0 ** 31:
            self._wraps += 1
            ms += 2.0 ** 32
        if self._last_ms is not None and ms <= self._last_ms:
            if ms < self._last_ms - RESTART_S * 1e3:
                self.log.warn("restart", "the race restarted (TimestampMS ran back): the filters start again")
                self.__init__(self.car, self.log)
                self._restart = True
            else:
                self.log.warn("late", "packets with a TimestampMS not after the last one's dropped")
                return []
        self._last_ms = ms
        return [self._frame(f, ms * 1e-3)]

    def _frame(self, f, t: float) -> Frame:
        v = float(f["VelocityZ"])
        ax = self._filters["accel_x"](float(f["AccelerationZ"]))
        ay = self._filters["accel_y"](-float(f["AccelerationX"]))
        r = self._filters["yaw_rate"](-float(f["AngularVelocityY"]))
        order = [w for w, c in sorted(WHEELS.items(), key=lambda wc: _ORDER[wc[1]])]
        travel = np.array([float(f[f"SuspensionTravelMeters{w}"]) for w in order])
        if self._static is None and abs(v) < REST_SPEED:
            self._rest.append(travel)
            if len(self._rest) >= REST_READINGS:
                self._static = np.median(self._rest, axis=0)
        elif self._static is None and not self._rest:
            self.log.warn("no rest", "the stream started with the car moving: the dampers cannot be zeroed at "
                                     "rest, so the loads come from the car model (downforce, load transfer) "
                                     "until the car stops")
        damper = travel - self._static if self._static is not None else None
        arr = np.array
        values = wheel_inputs(self.car, arr([v]), arr([ax]), arr([ay]), arr([r]),
                              damper=None if damper is None else damper[None, :])
        ch = {"speed": v, "accel_x": ax, "accel_y": ay, "yaw_rate": r}
        for i, c in enumerate(CORNERS):
            for base in MODEL_INPUTS:
                ch[f"{base}_{c}"] = float(values[base][0, i])
            omega = float(f[f"WheelRotationSpeed{order[i]}"])
            ch[f"slip_ratio_{c}"] = float(measured_slip_ratio(omega, self.car.tyre.radius, ch[f"wheel_vx_{c}"]))
        lap = int(f["LapNumber"]) + 1
        if lap != self._lap:  # the first lap joined in its middle has no lap distance
            start = float(f["DistanceTraveled"]) if self._lap is not None else float("nan")
            self._lap, self._lap_start = lap, start
        readings = {c: (float(f[f"TireTemp{w}"]) - 32.0) * _FAHRENHEIT for w, c in WHEELS.items()}
        distance = float(f["DistanceTraveled"]) - self._lap_start
        frame = Frame(t, ch, readings, lap, distance if np.isfinite(distance) else None, self._restart)
        self._restart = False
        return frame
