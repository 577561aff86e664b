"""The canonical telemetry schema: one registry of every channel tyrefit knows.

Every loader converts whatever it reads into these channel names and units.
Each channel knows its canonical unit, whether it exists once per corner, whether
a fit needs it, and how it is put onto the common time grid:

``linear``
    a continuous input (speed, forces, slips): interpolated linearly onto the grid.
``sampled``
    a measurement (tread temperature): never interpolated.  Each real reading is
    kept at the grid row nearest its timestamp and a boolean mask records which
    rows hold a real reading.
``step``
    integer-like channels (lap number): previous value carried forward.

Canonical names of per-corner channels are ``<base>_<corner>``, e.g. ``fx_FL``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

CORNERS: tuple[str, ...] = ("FL", "FR", "RL", "RR")
FRONT = ("FL", "FR")
REAR = ("RL", "RR")

Interpolation = Literal["linear", "sampled", "step"]


@dataclass(frozen=True)
class Channel:
    """One canonical channel (for per-corner channels: the base name)."""

    name: str
    unit: str  #: canonical unit, a pint-parsable string ("" for dimensionless)
    per_corner: bool
    required: bool
    interpolation: Interpolation
    description: str
    #: MCAP default layout: topic (``{corner}`` is replaced) and field name
    topic: str = ""
    field: str = ""


_CHANNELS = [
    Channel("time", "s", False, True, "linear", "sample time, monotonic"),
    Channel("lap", "", False, False, "step", "lap number, counted from 1", "/vehicle", "lap"),
    Channel("distance", "m", False, False, "linear", "distance into the lap", "/vehicle", "distance"),
    Channel("speed", "m/s", False, True, "linear", "car longitudinal velocity u", "/vehicle", "speed"),
    Channel("ambient_temp", "degC", False, False, "linear", "air temperature", "/vehicle", "ambient_temp"),
    Channel("track_temp", "degC", False, False, "linear", "track surface temperature", "/vehicle", "track_temp"),
    Channel("accel_x", "m/s^2", False, False, "linear",
            "longitudinal acceleration of the car (body x, forward positive; IMU or GPS)", "/imu", "accel_x"),
    Channel("accel_y", "m/s^2", False, False, "linear",
            "lateral acceleration of the car (body y, positive to the left)", "/imu", "accel_y"),
    Channel("yaw_rate", "rad/s", False, False, "linear", "yaw rate, counter-clockwise (to the left) positive",
            "/imu", "yaw_rate"),
    Channel("steering", "rad", False, False, "linear", "steering-wheel angle, positive to the left",
            "/vehicle", "steering"),
    Channel("wheel_vx", "m/s", True, True, "linear",
            "longitudinal velocity of the wheel centre in the wheel frame (u_n)", "/tyre/{corner}", "wheel_vx"),
    Channel("fx", "N", True, True, "linear", "longitudinal tyre force", "/tyre/{corner}", "fx"),
    Channel("fy", "N", True, True, "linear", "lateral tyre force", "/tyre/{corner}", "fy"),
    Channel("fz", "N", True, True, "linear", "normal tyre force", "/tyre/{corner}", "fz"),
    Channel("slip_angle", "rad", True, True, "linear", "lateral slip angle alpha", "/tyre/{corner}", "slip_angle"),
    Channel("slip_ratio", "", True, True, "linear", "longitudinal slip ratio kappa", "/tyre/{corner}", "slip_ratio"),
    Channel("wheel_speed", "rad/s", True, False, "linear", "wheel angular speed omega", "/wheel/{corner}", "speed"),
    Channel("wheel_road_speed", "m/s", True, False, "linear",
            "wheel speed logged as a road speed (omega R, m/s or km/h); the car's wheel radius turns it into "
            "omega when the inputs are derived", "/wheel/{corner}", "road_speed"),
    Channel("body_slip", "rad", False, False, "linear",
            "body slip angle beta at the centre of gravity, atan(v_y / v_x), positive when the car moves to "
            "its left (optical or GPS/IMU slip sensor)", "/imu", "body_slip"),
    Channel("damper", "m", True, False, "linear",
            "damper position, compression positive, 0 at the static ride height", "/wheel/{corner}", "damper"),
    Channel("tread_temp", "degC", True, True, "sampled", "measured tread (surface) temperature",
            "/tyre/{corner}/temperature", "tread"),
    *[Channel(f"tread_temp_{z}", "degC", True, False, "sampled",
              f"measured tread (surface) temperature of the {z} zone (e.g. iRacing's three zones)",
              "/tyre/{corner}/temperature", z) for z in ("inner", "middle", "outer")],
    Channel("carcass_temp", "degC", True, False, "sampled", "carcass or TPMS gas temperature",
            "/tyre/{corner}/carcass", "carcass"),
    Channel("brake_temp", "degC", True, False, "linear", "brake disc temperature", "/brake/{corner}", "temp"),
    Channel("pressure", "kPa", True, False, "linear", "tyre inflation pressure", "/tyre/{corner}/pressure",
            "pressure"),
]

CHANNELS: dict[str, Channel] = {c.name: c for c in _CHANNELS}

#: the tread reading the model is fitted to (required, but not an input)
READING = "tread_temp"
#: inputs the baseline thermal model needs per corner (besides speed and the temperatures): the
#: required per-corner channels but the reading, declared once by the ``required`` flags above
MODEL_INPUTS: tuple[str, ...] = tuple(c.name for c in _CHANNELS if c.required and c.per_corner and c.name != READING)
#: what :func:`tyrefit.vehicle.derive.derive` reads besides speed to estimate :data:`MODEL_INPUTS`
#: (each optional on its own; see :mod:`tyrefit.vehicle.derive` for what it needs)
DERIVE_INPUTS: tuple[str, ...] = ("accel_x", "accel_y", "yaw_rate", "steering", "wheel_speed", "wheel_road_speed",
                                  "damper", "body_slip")


def column(base: str, corner: str | None = None) -> str:
    """Canonical column name: ``column('fx', 'FL') == 'fx_FL'``."""
    ch = CHANNELS[base]
    if ch.per_corner:
        if corner not in CORNERS:
            raise ValueError(f"channel {base!r} needs a corner out of {CORNERS}, got {corner!r}")
        return f"{base}_{corner}"
    return base


def split_column(name: str) -> tuple[str, str | None]:
    """Inverse of :func:`column`: ``'fx_FL' -> ('fx', 'FL')``, ``'speed' -> ('speed', None)``."""
    base, _, corner = name.rpartition("_")
    if corner in CORNERS and base in CHANNELS and CHANNELS[base].per_corner:
        return base, corner
    if name in CHANNELS and not CHANNELS[name].per_corner:
        return name, None
    raise KeyError(name)


def canonical_columns(include_optional: bool = True) -> list[str]:
    """All canonical column names in their documented order."""
    out: list[str] = []
    for ch in _CHANNELS:
        if not include_optional and not ch.required:
            continue
        if ch.per_corner:
            out.extend(f"{ch.name}_{c}" for c in CORNERS)
        else:
            out.append(ch.name)
    return out


def unit_of(name: str) -> str:
    """Canonical unit of a canonical column name."""
    return CHANNELS[split_column(name)[0]].unit


def interpolation_of(name: str) -> Interpolation:
    return CHANNELS[split_column(name)[0]].interpolation
