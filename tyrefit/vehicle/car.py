"""An F1-like car as a quasi-steady point mass with four wheels.

Given speed ``v`` [m/s], longitudinal acceleration ``ax`` [m/s^2] along the
path and lateral acceleration ``ay = v^2 kappa`` [m/s^2] (> 0 to the left),
:class:`Car` returns the forces on each wheel, in the corner order
``FL, FR, RL, RR`` of :data:`tyrefit.io.schema.CORNERS`:

Normal load ``Fz``
    static load ``m g`` split by ``weight_front``, plus downforce
    ``0.5 rho ClA v^2`` split by ``aero_balance`` (front share), plus the
    longitudinal load transfer ``sum(Fx) h / L`` (from front to rear when
    driving; drag is taken to act at the centre of gravity, so the pitch
    moment is that of the tyre forces at the ground) and the lateral load
    transfer ``m ay h`` shared between the axles by ``roll_balance`` (front
    share), ``dFz_axle = share * m ay h / track_axle`` from the inner to the
    outer wheel.  ``sum(Fz) = m g + downforce`` exactly.
Lateral force ``Fy``
    ``m ay`` split between the axles by the steady yaw-moment balance (front
    share ``b / L = weight_front``), and between left and right in proportion
    to the wheel loads.  ``sum(Fy) = m ay``.
Longitudinal force ``Fx``
    the tyres supply ``sum(Fx) = m ax + drag`` (no rolling resistance, flat
    road).  Driving (> 0): on the ``driven_axle`` (``rear``, ``front``, or
    ``all``: shared between the axles as the static weight is), split
    left/right by a differential between open (equal torque, ``diff_lock = 0``)
    and locked (in proportion to load, ``diff_lock = 1``).  Braking (< 0):
    ``brake_bias`` of it on the front axle, equal on left and right (equal brake
    pressure).
Downforce
    ``0.5 rho ClA v^2``; with a ``ride_height_sensitivity`` s the car sinks on
    its springs under the downforce and ClA grows by ``s`` (relative) per metre
    of mean ride-height drop, ``F = q ClA (1 + s c F)`` with ``c`` the
    suspension's compliance for that load (:class:`~tyrefit.vehicle.suspension.Suspension`).

Signs: x forward, y to the left, yaw rate ``r = v kappa`` counter-clockwise.
``Fx > 0`` drives, ``Fx < 0`` brakes; ``Fy > 0`` to the left; slip angle and
slip ratio follow the signs of ``Fy`` and ``Fx`` (see :mod:`tyrefit.vehicle.tyre`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ..io.schema import CORNERS
from .errors import VehicleError
from ..outputs import atomic_write_text
from .carschema import car_yaml
from .suspension import Suspension
from .tyre import Tyre

__all__ = ["Car", "DRIVEN_AXLES", "FRONT", "WheelStates", "sliding_power"]

#: values of :attr:`Car.driven_axle`
DRIVEN_AXLES = ("rear", "front", "all")

#: the front wheels, in corner order
FRONT = np.array([True, True, False, False])
_LEFT = np.array([True, False, True, False])


def sliding_power(wheel_vx, fx, fy, slip_angle, slip_ratio):
    """Frictional sliding power ``u_n (|Fx kappa| + |Fy tan(alpha)|)`` [W]: the heat of
    eq. 1 of the thermal model before its factor p1 (SI inputs, any array shape)."""
    return wheel_vx * (np.abs(fx * slip_ratio) + np.abs(fy * np.tan(slip_angle)))


@dataclass(frozen=True)
class WheelStates:
    """Per-wheel quantities, each an array of shape ``(..., 4)`` in the order FL, FR, RL, RR.

    Attributes
    ----------
    fz, fx, fy:
        normal, longitudinal and lateral tyre force [N] (signs: module docstring).
    slip_angle:
        lateral slip angle alpha [rad], same sign as ``fy``.
    slip_ratio:
        longitudinal slip ratio kappa [-], same sign as ``fx``.
    wheel_vx:
        u_n, longitudinal velocity of the wheel centre in the wheel frame [m/s].
    brake_power:
        power dissipated in the wheel's brake [W], ``-Fx u_n (1 + kappa)`` when
        braking, else 0.  The tyre's sliding share ``-Fx kappa u_n`` is not in it.
    """

    fz: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    slip_angle: np.ndarray
    slip_ratio: np.ndarray
    wheel_vx: np.ndarray
    brake_power: np.ndarray

    def sliding_power(self) -> np.ndarray:
        """Frictional sliding power [W], see :func:`sliding_power`."""
        return sliding_power(self.wheel_vx, self.fx, self.fy, self.slip_angle, self.slip_ratio)

    def corner(self, name: str) -> dict[str, np.ndarray]:
        """The quantities of one corner (``'FL'``, ...) as a dict of arrays."""
        i = CORNERS.index(name)
        return {f.name: getattr(self, f.name)[..., i] for f in fields(self)}


@dataclass(frozen=True)
class Car:
    """F1-like car (defaults: a 2019-20 car at Catalunya).

    Attributes
    ----------
    mass:
        total mass with driver and the fuel on board at the start of the stint [kg].
    wheelbase:
        L [m].
    weight_front:
        static front share of the weight, b / L [-].
    cog_height:
        h, height of the centre of gravity [m].
    track_front, track_rear:
        track widths [m].
    cla, cda:
        downforce and drag areas ClA, CdA [m^2].
    air_density:
        rho [kg/m^3].
    aero_balance:
        front share of the downforce [-].
    power:
        engine power at the wheels [W].
    brake_bias:
        front share of the braking force [-].
    roll_balance:
        front share of the lateral load transfer [-].
    diff_lock:
        0 for an open differential (equal drive force on both rears), 1 for a
        locked one (drive force in proportion to the rear loads) [-].
    gravity:
        g [m/s^2].
    tyre:
        the four tyres (:class:`~tyrefit.vehicle.tyre.Tyre`).
    driven_axle:
        ``rear``, ``front`` or ``all`` (see the module docstring).
    steering_ratio:
        steering-wheel angle per road-wheel angle [-].
    ride_height_sensitivity:
        relative change of ClA per metre of mean ride-height drop [1/m] (0: none).
    suspension:
        spring and anti-roll-bar rates (:class:`~tyrefit.vehicle.suspension.Suspension`).
    """

    mass: float = 740.0
    wheelbase: float = 3.6
    weight_front: float = 0.46
    cog_height: float = 0.30
    track_front: float = 1.60
    track_rear: float = 1.55
    cla: float = 4.5
    cda: float = 1.4
    air_density: float = 1.2
    aero_balance: float = 0.45
    power: float = 700e3
    brake_bias: float = 0.58
    roll_balance: float = 0.52
    diff_lock: float = 0.5
    gravity: float = 9.81
    tyre: Tyre = field(default_factory=Tyre)
    driven_axle: str = "rear"
    steering_ratio: float = 12.0
    ride_height_sensitivity: float = 0.0
    suspension: Suspension = field(default_factory=Suspension)

    def __post_init__(self) -> None:
        positive = ("mass", "wheelbase", "cog_height", "track_front", "track_rear", "cla", "cda",
                    "air_density", "power", "gravity", "steering_ratio")
        shares = ("weight_front", "aero_balance", "brake_bias", "roll_balance")
        bad = [k for k in positive if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0)]
        bad += [k for k in shares if not (0.0 < getattr(self, k) < 1.0)]
        if not 0.0 <= self.diff_lock <= 1.0:
            bad.append("diff_lock")
        if not (math.isfinite(self.ride_height_sensitivity) and abs(self.ride_height_sensitivity) <= 100.0):
            bad.append("ride_height_sensitivity")
        if bad:
            raise VehicleError("car parameter(s) out of range: "
                             + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
                             + " (masses, lengths, areas, power and steering ratio > 0; shares in (0, 1); "
                               "diff_lock in [0, 1]; |ride_height_sensitivity| <= 100 1/m)")
        if self.driven_axle not in DRIVEN_AXLES:
            raise VehicleError(f"car driven_axle={self.driven_axle!r}: use one of {', '.join(DRIVEN_AXLES)}")
        if not isinstance(self.tyre, Tyre):
            raise TypeError(f"Car.tyre must be a Tyre, got {type(self.tyre).__name__}")
        if not isinstance(self.suspension, Suspension):
            raise TypeError(f"Car.suspension must be a Suspension, got {type(self.suspension).__name__}")

    def to_yaml(self, path: str | None = None, *, name: str = "") -> str:
        """The car description (YAML text, :mod:`tyrefit.vehicle.carfile`); written atomically to
        ``path`` when given.  :func:`~tyrefit.vehicle.carfile.load_car` reads back an equal car."""
        text = car_yaml(self, name)
        if path is not None:
            atomic_write_text(path, text)
        return text

    # ------------------------------------------------------------------ geometry and aero
    @property
    def wheel_x(self) -> np.ndarray:
        """Longitudinal wheel positions from the centre of gravity [m], forward positive."""
        a = self.wheelbase * (1.0 - self.weight_front)
        b = self.wheelbase * self.weight_front
        return np.array([a, a, -b, -b])

    @property
    def wheel_y(self) -> np.ndarray:
        """Lateral wheel positions from the centre line [m], left positive."""
        tf, tr = 0.5 * self.track_front, 0.5 * self.track_rear
        return np.array([tf, -tf, tr, -tr])

    def downforce(self, v) -> np.ndarray:
        """Aerodynamic downforce [N]: ``0.5 rho ClA v^2``, raised by the ride-height drop it causes
        when ``ride_height_sensitivity`` is not 0 (module docstring)."""
        plain = 0.5 * self.air_density * self.cla * np.square(v)
        if self.ride_height_sensitivity == 0.0:
            return plain
        gain = self.ride_height_sensitivity * self.suspension.ride_drop_per_newton(self.aero_balance)
        return plain / np.maximum(1.0 - gain * plain, 0.5)

    def drag(self, v) -> np.ndarray:
        """Aerodynamic drag ``0.5 rho CdA v^2`` [N]."""
        return 0.5 * self.air_density * self.cda * np.square(v)

    def _mass(self, mass) -> np.ndarray:
        return np.asarray(self.mass if mass is None else mass, float)

    # ------------------------------------------------------------------ forces
    def forces(self, v, ax, ay, mass=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tyre forces (Fx, Fy, Fz) [N], each of shape ``broadcast(v, ax, ay, mass) + (4,)``.

        ``v`` speed [m/s], ``ax`` longitudinal and ``ay`` lateral (> 0 left)
        acceleration [m/s^2], ``mass`` [kg] (default ``self.mass``).
        """
        m = self._mass(mass)
        v, ax, ay, m = np.broadcast_arrays(np.asarray(v, float), np.asarray(ax, float),
                                           np.asarray(ay, float), m)
        wf, h, L = self.weight_front, self.cog_height, self.wheelbase
        weight = m * self.gravity
        lift = self.downforce(v)
        fx_total = m * ax + self.drag(v)
        transfer_long = fx_total * h / L
        z_front = wf * weight + self.aero_balance * lift - transfer_long
        z_rear = (1.0 - wf) * weight + (1.0 - self.aero_balance) * lift + transfer_long
        dz_front = self.roll_balance * m * ay * h / self.track_front
        dz_rear = (1.0 - self.roll_balance) * m * ay * h / self.track_rear
        # left wheels are inner in a left-hand bend (ay > 0)
        fz = np.stack([0.5 * z_front - dz_front, 0.5 * z_front + dz_front,
                       0.5 * z_rear - dz_rear, 0.5 * z_rear + dz_rear], axis=-1)
        z_axle = np.stack([z_front, z_front, z_rear, z_rear], axis=-1)
        fy_axle = m * ay
        fy_axle = np.stack([wf * fy_axle, wf * fy_axle, (1 - wf) * fy_axle, (1 - wf) * fy_axle], axis=-1)
        fy = fy_axle * fz / np.where(z_axle != 0, z_axle, 1.0)

        drive = np.maximum(fx_total, 0.0)[..., None]
        brake = np.minimum(fx_total, 0.0)[..., None]
        side_share = (1.0 - self.diff_lock) * 0.5 + self.diff_lock * fz / np.where(z_axle != 0, z_axle, 1.0)
        front_drive = {"rear": 0.0, "front": 1.0, "all": wf}[self.driven_axle]
        drive_split = np.where(FRONT, front_drive, 1.0 - front_drive) * side_share
        brake_split = np.where(FRONT, 0.5 * self.brake_bias, 0.5 * (1.0 - self.brake_bias))
        fx = drive * drive_split + brake * brake_split
        return fx, fy, fz

    def utilisation(self, v, ax, ay, mass=None, grip=1.0) -> np.ndarray:
        """Share of each tyre's friction circle in use, ``hypot(Fx, Fy) / (grip mu(Fz) Fz)``
        (shape ``(..., 4)``; ``inf`` for a wheel with a force but no load).

        ``grip`` [-] is a scalar or an array broadcastable with ``v`` (one factor per sample).
        """
        fx, fy, fz = self.forces(v, ax, ay, mass)
        cap = self.tyre.peak_force(fz, np.asarray(grip, float)[..., None])
        demand = np.hypot(fx, fy)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(cap > 0, demand / np.where(cap > 0, cap, 1.0), np.where(demand > 0, np.inf, 0.0))

    def wheel_states(self, v, ax, curvature, mass=None, grip=1.0) -> WheelStates:
        """Everything per wheel at speed ``v`` [m/s], acceleration ``ax`` [m/s^2] and path
        curvature [1/m] (> 0 left), with ``mass`` [kg] and a friction factor ``grip`` [-]
        (scalars or arrays broadcastable with ``v``): :meth:`wheel_states_from_motion` with the
        lateral acceleration ``v^2 kappa`` and the yaw rate ``v kappa`` of the path.
        """
        v = np.asarray(v, float)
        kappa_path = np.asarray(curvature, float)
        return self.wheel_states_from_motion(v, ax, np.square(v) * kappa_path, v * kappa_path, mass, grip,
                                             curvature=kappa_path)

    def wheel_states_from_motion(self, v, ax, ay, yaw_rate, mass=None, grip=1.0, *,
                                 curvature=None) -> WheelStates:
        """Everything per wheel from the car's motion: speed ``v`` [m/s], longitudinal and lateral
        acceleration ``ax``, ``ay`` [m/s^2] and yaw rate [rad/s] (> 0 left).

        Forces from :meth:`forces`, slips from the tyre (:meth:`Tyre.slips`).  ``wheel_vx``
        (u_n): the wheel centre moves at ``v - r y_i`` forward.  The rears are not steered and
        their slip angle is defined in their own frame, so u_n is that value; the fronts also
        move sideways at ``L r - v tan(alpha_rear)`` (rigid body, small body-slip angles) and
        are steered, so u_n = |wheel velocity| cos(alpha).  ``curvature`` (= ``r / v`` of a path)
        only fixes the order of the floating-point operations of :meth:`wheel_states`.
        """
        v = np.asarray(v, float)
        yaw_rate = np.asarray(yaw_rate, float)
        fx, fy, fz = self.forces(v, ax, ay, mass)
        slip_angle, slip_ratio = self.tyre.slips(fx, fy, fz, np.asarray(grip, float)[..., None])
        vy_front = self.front_lateral_velocity(v, yaw_rate, slip_angle, curvature)
        wheel_vx = self.wheel_vx(v, yaw_rate, vy_front, slip_angle)
        brake_power = np.maximum(-fx, 0.0) * wheel_vx * (1.0 + slip_ratio)
        return WheelStates(fz, fx, fy, slip_angle, slip_ratio, wheel_vx, brake_power)

    def front_lateral_velocity(self, v, yaw_rate, slip_angle, curvature=None) -> np.ndarray:
        """Lateral velocity of the front axle [m/s], ``L r - v tan(alpha_rear)`` with the mean rear
        slip angle of ``slip_angle`` (shape ``(..., 4)``)."""
        tan_rear = 0.5 * (np.tan(slip_angle[..., 2]) + np.tan(slip_angle[..., 3]))
        if curvature is not None:
            return v * (self.wheelbase * curvature - tan_rear)
        return self.wheelbase * np.asarray(yaw_rate, float) - np.asarray(v, float) * tan_rear

    def wheel_vx(self, v, yaw_rate, vy_front, slip_angle) -> np.ndarray:
        """u_n of each wheel [m/s] (shape ``(..., 4)``), see :meth:`wheel_states_from_motion`."""
        vx = np.asarray(v, float)[..., None] - np.asarray(yaw_rate, float)[..., None] * self.wheel_y
        u_front = np.hypot(vx, np.asarray(vy_front, float)[..., None]) * np.cos(slip_angle)
        return np.where(FRONT, u_front, vx)

    def steer_angles(self, v, yaw_rate, vy_front, slip_angle) -> np.ndarray:
        """Road-wheel steer angle of each front wheel [rad] (shape ``(..., 2)``, FL, FR) that gives
        the fronts ``slip_angle``: ``delta = alpha + atan(v_y / v_x)`` of the wheel centre."""
        vx = np.asarray(v, float)[..., None] - np.asarray(yaw_rate, float)[..., None] * self.wheel_y[:2]
        return slip_angle[..., :2] + np.arctan2(np.asarray(vy_front, float)[..., None], vx)
