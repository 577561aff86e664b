"""A first guess of the speed profile: point-mass forward/backward passes (no tyre model).

Used only to start IPOPT on the first (one-lap, coarse) problem.  The car is a
point mass with a friction circle ``mu (m g + downforce)`` (``mu`` a little
below the tyre's, so the guess is feasible-ish), engine power and drag.
"""

from __future__ import annotations

import numpy as np

from ..synth.vehicle import Car

__all__ = ["speed_guess"]


def speed_guess(car: Car, kappa: np.ndarray, ds: float, *, mu_share: float = 0.85, laps: int = 2) -> np.ndarray:
    """Speed [m/s] at each node of a closed lap with curvature ``kappa`` [1/m] at spacing ``ds`` [m]."""
    m, g = car.mass, car.gravity
    mu = mu_share * car.tyre.mu_nominal
    k_lift = 0.5 * car.air_density * car.cla / m   # downforce per unit mass and v^2
    k_drag = 0.5 * car.air_density * car.cda / m
    ak = np.abs(np.asarray(kappa, float))
    denom = ak - mu * k_lift
    with np.errstate(divide="ignore"):
        v_apex_sq = np.where(denom > 1e-9, mu * g / np.where(denom > 1e-9, denom, 1.0), 95.0 ** 2)
    v_sq = np.minimum(v_apex_sq, 95.0 ** 2)
    n = v_sq.size

    def a_grip(vsq, i):
        total = mu * (g + k_lift * vsq)
        lat = vsq * ak[i]
        return np.sqrt(max(total * total - lat * lat, 0.0))

    # forward (traction + power) then backward (braking), wrapped round the lap twice
    cur = v_sq.copy()
    for _ in range(laps):
        for j in range(1, n + 1):
            i0, i1 = (j - 1) % n, j % n
            v0 = max(np.sqrt(cur[i0]), 5.0)
            acc = min(a_grip(cur[i0], i0), car.power / (m * v0)) - k_drag * cur[i0]
            cur[i1] = min(cur[i1], cur[i0] + 2.0 * acc * ds)
    for _ in range(laps):
        for j in range(n - 1, -1, -1):
            i0, i1 = j % n, (j + 1) % n
            dec = a_grip(cur[i1], i1) + k_drag * cur[i1]
            cur[i0] = min(cur[i0], cur[i1] + 2.0 * dec * ds)
    return np.sqrt(np.maximum(cur, 25.0))
