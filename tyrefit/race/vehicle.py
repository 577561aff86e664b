"""A smooth (CasADi-friendly) version of the car of :mod:`tyrefit.vehicle` for the optimiser.

The car is :class:`tyrefit.vehicle.Car` (same mass, aero, geometry,
power, brake bias, roll balance, differential, tyre); its parameters are read
from the ``Car`` instance, the formulas are re-written here with smooth
functions so that IPOPT can differentiate them twice.  Given speed ``v``
[m/s], the total longitudinal tyre force ``F`` [N] (the control: > 0 drive,
< 0 brake), path curvature ``kappa`` [1/m] and a grip factor per wheel:

* ``ax = (F - drag) / m``, ``ay = v^2 kappa`` (quasi-static, no yaw inertia);
* loads: ``Car.forces`` exactly (static weight split, downforce by
  ``aero_balance``, longitudinal transfer ``F h / L``, lateral transfer by
  ``roll_balance``);
* lateral forces ``m ay`` split by axle (``weight_front``) and by wheel load,
  as ``Car.forces``;
* longitudinal forces: the drive part ``pos(F)`` (smooth max with 1 N
  width) to the rears through the differential, the brake part ``F - pos(F)``
  by ``brake_bias``, equal left and right -- as ``Car.forces`` but smooth at
  ``F = 0``;
* slips: the inverse of the tyre's combined Magic-Formula curve
  (:meth:`tyrefit.vehicle.Tyre.slips`) with its Newton iteration unrolled
  (:data:`NEWTON_STEPS` steps from the same monotone start: the error is at
  rounding level in the normalised slip at force shares up to 0.999; why six
  and not fewer: docs/race.md) and the share of the friction circle saturated
  smoothly below ``RHO_SAT = 0.999`` (so iterates outside the circle keep a
  finite slip; at share 0.98 the change is 1e-4);
* wheel speeds ``u_n = v (1 - kappa y_i)`` (the yaw-rate correction of each
  wheel centre; the fronts' small lateral velocity component is neglected,
  a < 0.5 % change of u_n).

Friction ellipse: the tyre's combined-slip curve is a circle in the
normalised forces, so the ellipse has equal semi-axes ``grip mu(Fz) Fz``;
``share = hypot(Fx, Fy) / (grip mu(Fz) Fz) <= 1`` is the constraint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..io.schema import CORNERS
from ..model.terms import smooth_pos
from ..vehicle import FRONT, Car

__all__ = ["SmoothCar", "NEWTON_STEPS", "RHO_SAT"]

NEWTON_STEPS = 6
RHO_SAT = 0.999
_RHO_EPS = 0.002
_F_EPS = 1.0  # N, width of the smooth split between drive and brake
_SHARE_FLOOR = 1e-6


def _smooth_min(a, b, eps):
    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps * eps))


@dataclass(frozen=True)
class SmoothCar:
    """Smooth wheel forces, slips and friction-circle shares of a :class:`Car` (module docstring)."""

    car: Car

    @classmethod
    def default(cls) -> "SmoothCar":
        return cls(Car())

    @property
    def wheel_y(self) -> np.ndarray:
        return self.car.wheel_y

    def drag(self, v):
        return 0.5 * self.car.air_density * self.car.cda * v * v

    def wheels(self, v, F, kappa, grip):
        """Per-wheel quantities as CasADi expressions.

        ``grip``: a list of 4 grip factors (FL, FR, RL, RR).  Returns a dict of
        lists of 4 expressions: ``fz, fx, fy, slip_angle, slip_ratio,
        wheel_vx, share`` (share of the friction circle, 1 at the limit).
        """
        c = self.car
        m, g, h, L = c.mass, c.gravity, c.cog_height, c.wheelbase
        wf = c.weight_front
        lift = 0.5 * c.air_density * c.cla * v * v
        ay = v * v * kappa
        transfer_long = F * h / L
        z_front = wf * m * g + c.aero_balance * lift - transfer_long
        z_rear = (1.0 - wf) * m * g + (1.0 - c.aero_balance) * lift + transfer_long
        dz_front = c.roll_balance * m * ay * h / c.track_front
        dz_rear = (1.0 - c.roll_balance) * m * ay * h / c.track_rear
        fz = [0.5 * z_front - dz_front, 0.5 * z_front + dz_front,
              0.5 * z_rear - dz_rear, 0.5 * z_rear + dz_rear]
        z_axle = [z_front, z_front, z_rear, z_rear]
        wheels = range(len(CORNERS))
        fy = [(wf if FRONT[i] else 1.0 - wf) * m * ay * fz[i] / z_axle[i] for i in wheels]
        drive = smooth_pos(F, _F_EPS)
        brake = F - drive
        fx = []
        for i in wheels:
            if FRONT[i]:
                fx.append(brake * 0.5 * c.brake_bias)
            else:
                share = (1.0 - c.diff_lock) * 0.5 + c.diff_lock * fz[i] / z_axle[i]
                fx.append(drive * share + brake * 0.5 * (1.0 - c.brake_bias))
        out = {"fz": fz, "fx": fx, "fy": fy, "slip_angle": [], "slip_ratio": [], "wheel_vx": [], "share": []}
        for i in wheels:
            alpha, kap, share = self.slips(fx[i], fy[i], fz[i], grip[i])
            out["slip_angle"].append(alpha)
            out["slip_ratio"].append(kap)
            out["share"].append(share)
            out["wheel_vx"].append(v * (1.0 - kappa * float(self.wheel_y[i])))
        return out

    def peak_force(self, fz, grip):
        t = self.car.tyre
        return grip * t.mu_nominal * (1.0 - t.load_sensitivity * (fz - t.fz_nominal) / t.fz_nominal) * fz

    def slips(self, fx, fy, fz, grip):
        """(slip angle [rad], slip ratio [-], share of the friction circle [-]) for forces at load ``fz``."""
        t = self.car.tyre
        d = self.peak_force(fz, grip)
        nx, ny = fx / d, fy / d
        share = ca.sqrt(nx * nx + ny * ny + _SHARE_FLOOR ** 2)
        rho = _smooth_min(share, RHO_SAT, _RHO_EPS)
        phi = ca.tan(ca.asin(rho) / t.shape)
        b, e = t.stiffness_b, t.curvature_e
        sigma = phi / b
        for _ in range(NEWTON_STEPS):
            bs = b * sigma
            val = bs - e * (bs - ca.atan(bs)) - phi
            slope = b * ((1.0 - e) + e / (1.0 + bs * bs))
            sigma = sigma - val / slope
        gain = sigma / share
        slip_ratio = t.peak_slip_ratio * gain * nx
        slip_angle = ca.atan(math.tan(t.peak_slip_angle) * gain * ny)
        return slip_angle, slip_ratio, share
