"""The car's suspension as a linear spring at each wheel: what turns damper positions into wheel loads.

Each axle has a spring rate ``k_s`` and an anti-roll-bar rate ``k_arb``, both measured at
the wheel [N/m], and a motion ratio (damper travel per wheel travel [-]).  With wheel
travel ``z`` (compression positive, 0 at the static ride height, at rest) the
suspension carries, on top of the static load,

    dFz_left  = k_s z_left  + k_arb (z_left - z_right)
    dFz_right = k_s z_right + k_arb (z_right - z_left)

so an axle's heave ``(z_left + z_right) / 2`` carries ``2 k_s`` per metre and its roll
travel ``(z_right - z_left) / 2`` moves ``k_s + 2 k_arb`` per metre from one wheel to the
other.  Damper forces (velocity) and the tyres' own stiffness are ignored: the model
is quasi-static, like :class:`~tyrefit.vehicle.car.Car`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import VehicleError

__all__ = ["Suspension"]


@dataclass(frozen=True)
class Suspension:
    """Spring and anti-roll-bar rates at the wheel [N/m] and motion ratios [-], per axle.

    Defaults: a stiff F1-like car (about 20 mm of static aero compression at 300 km/h).
    """

    spring_rate_front: float = 200e3
    spring_rate_rear: float = 180e3
    arb_rate_front: float = 150e3
    arb_rate_rear: float = 100e3
    motion_ratio_front: float = 1.0
    motion_ratio_rear: float = 1.0

    def __post_init__(self) -> None:
        positive = ("spring_rate_front", "spring_rate_rear", "motion_ratio_front", "motion_ratio_rear")
        bad = [k for k in positive if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0)]
        bad += [k for k in ("arb_rate_front", "arb_rate_rear")
                if not (math.isfinite(getattr(self, k)) and getattr(self, k) >= 0)]
        if bad:
            raise VehicleError("suspension parameter(s) out of range: "
                               + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
                               + " (spring rates and motion ratios > 0, anti-roll-bar rates >= 0)")

    def _rates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per wheel (FL, FR, RL, RR): spring rate, anti-roll-bar rate, motion ratio."""
        ks = np.array([self.spring_rate_front] * 2 + [self.spring_rate_rear] * 2)
        ka = np.array([self.arb_rate_front] * 2 + [self.arb_rate_rear] * 2)
        mr = np.array([self.motion_ratio_front] * 2 + [self.motion_ratio_rear] * 2)
        return ks, ka, mr

    def load_change(self, damper) -> np.ndarray:
        """Wheel-load change from the static load [N] at damper positions ``damper`` [m] (shape ``(..., 4)``)."""
        ks, ka, mr = self._rates()
        z = np.asarray(damper, float) / mr
        other = z[..., [1, 0, 3, 2]]
        return ks * z + ka * (z - other)

    def damper_positions(self, load_change) -> np.ndarray:
        """Inverse of :meth:`load_change`: damper positions [m] that carry ``load_change`` [N] (shape ``(..., 4)``)."""
        ks, ka, mr = self._rates()
        dfz = np.asarray(load_change, float)
        other = dfz[..., [1, 0, 3, 2]]
        heave = 0.5 * (dfz + other) / ks
        roll = 0.5 * (dfz - other) / (ks + 2.0 * ka)
        return (heave + roll) * mr

    def ride_drop_per_newton(self, front_share: float) -> float:
        """Mean ride-height drop (over the two axles) per newton of a vertical load whose
        ``front_share`` acts on the front axle [m/N] (heave only: the load is symmetric)."""
        return 0.5 * (front_share / (2.0 * self.spring_rate_front)
                      + (1.0 - front_share) / (2.0 * self.spring_rate_rear))
