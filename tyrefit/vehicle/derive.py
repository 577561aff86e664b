"""Wheel inputs estimated from the car's motion, for loggers that record no wheel forces.

``derive(tel, car)`` fills the per-corner model inputs (``wheel_vx fx fy fz slip_angle
slip_ratio``, :data:`~tyrefit.io.schema.MODEL_INPUTS`) from speed and the car's
accelerations, with the car of a car description (:mod:`tyrefit.vehicle.carfile`):

1. **Motion.** ``accel_x`` (else the time derivative of ``speed``), ``accel_y`` (else
   ``speed * yaw_rate``) and ``yaw_rate`` (else ``accel_y / speed``, speed floored at
   :data:`V_MIN`).  Logged accelerations, yaw rate and steering are **low-pass
   filtered**: a 2nd-order Butterworth run forwards and backwards (zero phase, so
   4th-order roll-off; amplitude gain ``1 / (1 + (w / w_c)^4)``, ``w = tan(pi f / f_s)``),
   cut-off :data:`IMU_CUTOFF_HZ` = 5 Hz, per segment.  5 Hz keeps
   the car's load transfer (braking onsets take about 0.1 s) and removes engine and
   kerb vibration and sensor noise; a derivative of speed is filtered the same way.
2. **Loads, forces.** :meth:`Car.wheel_states_from_motion
   <tyrefit.vehicle.car.Car.wheel_states_from_motion>`: Fz from the static load, the
   downforce and the longitudinal and lateral load transfer (``roll_balance`` shares
   it between the axles); Fx from ``m ax + drag`` split by the driven axle, the
   differential and the brake bias; Fy from ``m ay``, shared between the axles by the
   steady yaw balance and between the wheels by load.
3. **Dampers** (``damper_C`` on all four wheels): Fz is the static load (of the car
   description's mass) plus what the springs and anti-roll bars carry
   (:meth:`Suspension.load_change <tyrefit.vehicle.suspension.Suspension.load_change>`);
   the axle's lateral force is then split by these loads.
4. **Slips.** Slip ratio from the wheel speeds where logged, ``(omega R - u_n) / u_n``
   (``u_n`` below :data:`V_MIN` gives 0), or from ``wheel_road_speed_C`` (a wheel speed logged
   in m/s or km/h) divided by the wheel radius; else from the tyre model.  Slip angle from
   the tyre model (:meth:`Tyre.slips <tyrefit.vehicle.tyre.Tyre.slips>`, the car
   description's tyre or tyrefit's generic one); with ``steering`` and ``yaw_rate``
   logged the front axle's mean slip angle is kinematic instead: the mean over the
   fronts of ``delta - atan(v_y / v_x)`` of the wheel centre, ``delta = steering /
   steering_ratio`` (one road-wheel angle: no Ackermann), the body's lateral velocity
   from the rear (unsteered) axle's slip angle; the left/right difference stays the
   tyre model's.  With ``body_slip`` (beta, from an optical or GPS/IMU slip sensor) every
   wheel's slip angle is kinematic: the wheel centre moves at ``(v - r y_i, v tan(beta) + r
   x_i)``, the rears' slip angle is ``-atan(v_y / v_x)`` and the fronts' ``delta - atan(v_y /
   v_x)`` (``delta`` needs ``steering``; without it the fronts keep the tyre model's).

A channel the file measured is kept; a channel derived before (``meta.derived``) is
derived again.  Every derived channel is listed in ``meta.derived`` with how it was
estimated; :func:`derive_file` writes that list into the MCAP provenance, the loader
reads it back, and the parameter file records it per input (``provenance.inputs``).
"""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from ..exceptions import ChannelMissingError
from ..io.schema import CORNERS, DERIVE_INPUTS, MODEL_INPUTS
from ..io.telemetry import Telemetry, derived_to_provenance
from .car import FRONT, Car
from .errors import VehicleError

__all__ = ["IMU_CUTOFF_HZ", "V_MIN", "derive", "derive_file", "lowpass", "wheel_inputs", "measured_slip_ratio"]

#: cut-off of the low-pass filter of logged accelerations, yaw rate and steering [Hz]
IMU_CUTOFF_HZ = 5.0
#: speed floor of the divisions by speed [m/s]
V_MIN = 1.0
_ORDER = 2


def lowpass(x: np.ndarray, rate_hz: float, segments: list[slice], cutoff_hz: float = IMU_CUTOFF_HZ) -> np.ndarray:
    """``x`` low-pass filtered per segment (zero-phase Butterworth, see the module docstring).

    NaN values inside a segment are bridged linearly first; a segment too short for the
    filter (or a cut-off at or above the Nyquist frequency) is left as it is.
    """
    out = np.asarray(x, float).copy()
    if not cutoff_hz < 0.5 * rate_hz:
        return out
    sos = butter(_ORDER, cutoff_hz / (0.5 * rate_hz), output="sos")
    pad = 3 * (2 * len(sos) + 1)
    for seg in segments:
        y = out[seg]
        ok = np.isfinite(y)
        if ok.sum() <= pad:
            continue
        idx = np.arange(y.size)
        y = np.interp(idx, idx[ok], y[ok])
        out[seg] = sosfiltfilt(sos, y)
    return out


def _motion(tel: Telemetry, cutoff_hz: float) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Speed, filtered accelerations, yaw rate and steering, and where each came from."""
    v = tel.channel("speed")
    segs = tel.segment_slices()
    rate = tel.meta.grid_rate_hz
    filt = f"{cutoff_hz:g} Hz low-pass"
    out: dict[str, np.ndarray] = {"speed": v}
    how: dict[str, str] = {}
    for name in ("accel_x", "accel_y", "yaw_rate", "steering", "body_slip"):
        if tel.has(name) and np.isfinite(tel.channel(name)).any():
            out[name] = lowpass(tel.channel(name), rate, segs, cutoff_hz)
            how[name] = f"{name} ({filt})"
    if "accel_x" not in out:
        dvdt = np.full(v.size, np.nan)
        t = tel.time
        for seg in segs:
            if seg.stop - seg.start > 1:
                dvdt[seg] = np.gradient(v[seg], t[seg])
        out["accel_x"] = lowpass(dvdt, rate, segs, cutoff_hz)
        how["accel_x"] = f"d(speed)/dt ({filt})"
    v_floor = np.maximum(np.abs(v), V_MIN)
    if "accel_y" not in out:
        if "yaw_rate" not in out:
            raise ChannelMissingError(
                f"{tel.meta.source or 'telemetry'}: deriving the wheel inputs needs the lateral acceleration "
                "(accel_y) or the yaw rate (yaw_rate); the file has neither. Map one with a channel-map entry "
                "such as `accel_y: {column: \"G Force Lat\", unit: g}`")
        out["accel_y"] = v * out["yaw_rate"]
        how["accel_y"] = f"speed x {how['yaw_rate']}"
    if "yaw_rate" not in out:
        out["yaw_rate"] = out["accel_y"] / v_floor
        how["yaw_rate"] = f"{how['accel_y']} / speed"
    return out, how


def _dampers(tel: Telemetry) -> np.ndarray | None:
    if not all(tel.has("damper", c) for c in CORNERS):
        return None
    d = np.stack([tel.channel("damper", c) for c in CORNERS], axis=-1)
    return d if np.isfinite(d).all() else None


def _static_loads(car: Car) -> np.ndarray:
    w = car.mass * car.gravity
    return np.array([0.5 * car.weight_front * w] * 2 + [0.5 * (1.0 - car.weight_front) * w] * 2)


def check_cutoff(cutoff_hz: float) -> float:
    """``cutoff_hz`` if it is a low-pass cut-off: a finite frequency above 0 Hz."""
    if not (isinstance(cutoff_hz, (int, float)) and math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise VehicleError(f"--imu-cutoff {cutoff_hz!r}: give the low-pass cut-off of the IMU channels as a frequency "
                           f"above 0 Hz, e.g. {IMU_CUTOFF_HZ:g} (a cut-off at or above half the sample rate leaves "
                           "them unfiltered)")
    return float(cutoff_hz)


def wheel_inputs(car: Car, v, ax, ay, r, *, damper=None, steering=None, body_slip=None) -> dict[str, np.ndarray]:
    """The wheel inputs (``wheel_vx fx fy fz slip_angle slip_ratio``, each shape ``(..., 4)``) from the car's
    (filtered) motion, with the dampers' loads, and kinematic slip angles where ``body_slip`` (every wheel) or
    ``steering`` (the front axle's mean) is given (the module docstring; the slip ratio is the tyre model's).
    :func:`derive` calls it on a whole recording, the live Forza stream on one sample."""
    ws = car.wheel_states_from_motion(v, ax, ay, r)
    fx, fy, fz, alpha, kappa = ws.fx, ws.fy, ws.fz, ws.slip_angle, ws.slip_ratio
    if damper is not None:
        fz = _static_loads(car) + car.suspension.load_change(damper)
        axle = np.where(FRONT, fy[..., :2].sum(-1, keepdims=True), fy[..., 2:].sum(-1, keepdims=True))
        axle_fz = np.where(FRONT, fz[..., :2].sum(-1, keepdims=True), fz[..., 2:].sum(-1, keepdims=True))
        fy = axle * fz / np.where(axle_fz != 0, axle_fz, 1.0)
        alpha, kappa = car.tyre.slips(fx, fy, fz)
    vy_front = car.front_lateral_velocity(v, r, alpha)
    if body_slip is not None:
        alpha, vy_front = _body_slip_angles(car, v, r, body_slip, steering, alpha)
    elif steering is not None:
        delta = steering / car.steering_ratio
        vx = v[..., None] - r[..., None] * car.wheel_y[:2]
        kinematic = (delta[..., None] - np.arctan2(vy_front[..., None], vx)).mean(axis=-1)
        alpha = alpha.copy()
        alpha[..., :2] += (kinematic - alpha[..., :2].mean(axis=-1))[..., None]
    return {"wheel_vx": car.wheel_vx(v, r, vy_front, alpha), "fx": fx, "fy": fy, "fz": fz, "slip_angle": alpha,
            "slip_ratio": kappa}


def measured_slip_ratio(omega, radius: float, u) -> np.ndarray:
    """Slip ratio ``(omega R - u_n) / u_n`` from a wheel speed [rad/s], 0 where ``|u_n|`` is below :data:`V_MIN`."""
    u = np.asarray(u, float)
    fast = np.abs(u) >= V_MIN
    return np.where(fast, (np.asarray(omega, float) * radius - u) / np.where(fast, u, 1.0), 0.0)


def derive(tel: Telemetry, car: Car, *, cutoff_hz: float = IMU_CUTOFF_HZ) -> Telemetry:
    """A copy of ``tel`` with the wheel inputs it lacks estimated from its motion (module docstring)."""
    check_cutoff(cutoff_hz)
    m, how = _motion(tel, cutoff_hz)
    v, ax, ay, r = m["speed"], m["accel_x"], m["accel_y"], m["yaw_rate"]
    motion = f"speed, {how['accel_x']}, {how['accel_y']}"
    methods = {
        "fz": f"car model: static load, downforce, longitudinal and lateral load transfer from {motion}",
        "fx": f"car model: m ax + drag split by driven axle, differential and brake bias, from {motion}",
        "fy": f"car model: m ay split by the steady yaw balance and by wheel load, from {motion}",
        "slip_angle": "tyre model inverse (Tyre.slips) at the estimated forces and load",
        "slip_ratio": "tyre model inverse (Tyre.slips) at the estimated forces and load",
        "wheel_vx": (f"car model: speed - yaw rate x half track, fronts in the steered wheel's frame "
                     f"({how['yaw_rate']})"),
    }
    damper = _dampers(tel)
    if damper is not None:
        methods["fz"] = "static load + suspension springs and anti-roll bars at damper_C (car description)"
        methods["fy"] = f"car model: m ay split by the steady yaw balance, by the damper loads, from {motion}"
    body = m["body_slip"] if "body_slip" in how else None
    steered = "steering" in how and (body is not None or how["yaw_rate"].startswith("yaw_rate"))
    if body is not None:
        methods["slip_angle"] = (f"kinematic from {how['body_slip']}, {how['yaw_rate']}, wheelbase and track"
                                 + (f"; fronts steered by {how['steering']} / steering_ratio" if steered else
                                    "; fronts: tyre model inverse (no steering channel)"))
    elif steered:
        methods["slip_angle"] = (f"fronts: axle mean kinematic ({how['steering']} / steering_ratio - direction "
                                 f"of the wheel-centre velocity, {how['yaw_rate']}), left/right difference from "
                                 "the tyre model; rears: tyre model inverse")
    values = wheel_inputs(car, v, ax, ay, r, damper=damper, steering=m["steering"] if steered else None,
                          body_slip=body)
    wheel_vx, kappa = values["wheel_vx"], values["slip_ratio"]
    out = tel.data.copy()
    derived = dict(tel.meta.derived)
    for i, c in enumerate(CORNERS):
        per = dict(methods)
        omega, omega_how = _wheel_speed(tel, c, car)
        if omega is not None:
            measured = measured_slip_ratio(omega, car.tyre.radius, wheel_vx[..., i])
            values_k = np.where(np.isfinite(measured), measured, kappa[..., i])
            per["slip_ratio"] = f"{omega_how} against the estimated wheel_vx"
        else:
            values_k = kappa[..., i]
        for base in MODEL_INPUTS:
            col = f"{base}_{c}"
            if col in tel.data.columns and col not in tel.meta.derived:
                continue  # measured: kept
            out[col] = values_k if base == "slip_ratio" else values[base][..., i]
            derived[col] = per[base]
    flags = tel.flags.copy()
    for c in CORNERS:
        flags[f"fz_nonpositive_{c}"] = out[f"fz_{c}"].to_numpy() <= 0
    meta = replace(tel.meta, derived=derived, provenance=dict(tel.meta.provenance))
    return Telemetry(out, tel.measured.copy(), flags, meta)


def _wheel_speed(tel: Telemetry, corner: str, car: Car) -> tuple[np.ndarray | None, str]:
    """The wheel's angular speed [rad/s] from ``wheel_speed_C``, else ``wheel_road_speed_C`` / radius."""
    for name, how, scale in (("wheel_speed", f"wheel_speed_{corner} x wheel radius", 1.0),
                             ("wheel_road_speed", f"wheel_road_speed_{corner} (a road speed, so omega = it / "
                                                  f"wheel radius {car.tyre.radius:g} m, times the radius)",
                              1.0 / car.tyre.radius)):
        if tel.has(name, corner) and np.isfinite(tel.channel(name, corner)).any():
            return tel.channel(name, corner) * scale, how
    return None, ""


def _body_slip_angles(car: Car, v, r, beta, steering, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slip angles of every wheel from the body slip angle ``beta`` (module docstring; the fronts keep
    ``alpha`` without ``steering``), and the front axle's lateral velocity."""
    vy = v[..., None] * np.tan(beta)[..., None] + r[..., None] * car.wheel_x
    vx = v[..., None] - r[..., None] * car.wheel_y
    out = -np.arctan2(vy, vx)
    if steering is not None:
        out[..., :2] += (steering / car.steering_ratio)[..., None]
    else:
        out[..., :2] = alpha[..., :2]
    return out, v * np.tan(beta) + r * car.wheel_x[0]


def derive_file(path: str | os.PathLike, car_path: str | os.PathLike, out_path: str | os.PathLike,
                channel_map=None, *, cutoff_hz: float = IMU_CUTOFF_HZ) -> Telemetry:
    """Load ``path`` (speed, accelerations, tread temperatures, ...), derive its wheel inputs with the car of
    ``car_path`` and write canonical MCAP to ``out_path`` atomically (never over an input).

    The MCAP provenance keeps the input's entries and adds the derived channels, the input file and the car
    description (with their sha256).  Returns the derived telemetry.
    """
    from ..io import load, write_mcap
    from ..io.loader import sha256_of
    from ..outputs import check_outputs
    from .carfile import load_car

    check_cutoff(cutoff_hz)
    check_outputs([path, car_path], {"output": out_path})
    car = load_car(car_path)
    tel = derive(load(path, channel_map, inputs=DERIVE_INPUTS), car, cutoff_hz=cutoff_hz)
    frame = tel.data.copy()
    for name in tel.measured.columns:  # sampled channels: NaN where no reading
        frame[name] = frame[name].where(tel.measured[name])
    meta = dict(tel.meta.provenance)
    meta.update(derived_to_provenance(tel.meta.derived))
    meta.update({"derived_from": str(path), "derived_from_sha256": tel.meta.sha256,
                 "car_description": str(car_path), "car_sha256": sha256_of(Path(car_path)),
                 "imu_cutoff_hz": f"{cutoff_hz:g}"})
    write_mcap(frame, out_path, metadata=meta)
    return tel
