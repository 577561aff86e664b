"""g-g-v envelope of the synthetic car, tabulated from its four friction circles.

At each speed ``v`` of a grid the envelope holds

``ay_max(v)``
    the largest lateral acceleration with no tyre force along the path
    (coasting: ``ax = -drag / m``), the "apex limit";
``ax_max(v, theta)``, ``ax_min(v, theta)``
    for a lateral acceleration ``ay = ay_max sin(theta)``, the largest
    acceleration and the strongest deceleration the tyres allow.

"Allow" means that no tyre uses more than ``limit`` of its friction circle,
``hypot(Fx, Fy) <= limit * grip * mu(Fz) * Fz``, with the wheel forces of
:meth:`Car.forces <tyrefit.vehicle.Car.forces>` (load transfer, brake
bias, differential).  The engine power limit is applied by the lap passes.
The boundaries are found elementwise by Illinois (regula falsi) steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vehicle import Car
from .errors import SynthError

__all__ = ["Envelope", "apex_speed_sq", "build_envelope", "build_envelopes"]

V_GRID = np.arange(2.0, 121.0, 2.0)  #: speeds of the envelope tables [m/s]
N_THETA = 17  #: lateral shares r = sin(theta), theta uniform in [0, pi/2]
_ROOT_ITERS = 60
_SHARE_TOL = 1e-7  #: friction-circle share below the limit at which a boundary is accepted


@dataclass(frozen=True, eq=False)
class Envelope:
    """g-g-v envelope of a car at one mass and grip factor.

    Attributes
    ----------
    v:
        speed grid [m/s].
    ay_max:
        largest lateral acceleration with no tyre force along the path [m/s^2], per speed.
    theta:
        grid of ``asin(|ay| / ay_max)`` [rad].
    ax_max:
        largest acceleration the tyres allow (before the power limit) [m/s^2], shape (v, theta).
    ax_min:
        strongest deceleration the tyres allow [m/s^2] (negative), shape (v, theta).
    mass, grip, limit:
        mass [kg], friction factor [-] and the largest share of a friction circle used [-].
    """

    v: np.ndarray
    ay_max: np.ndarray
    theta: np.ndarray
    ax_max: np.ndarray
    ax_min: np.ndarray
    mass: float
    grip: float
    limit: float


def _boundary(excess, x_ok: np.ndarray, x_bad: np.ndarray, tol: float) -> np.ndarray:
    """Elementwise root of ``excess`` between ``x_ok`` (excess <= 0) and ``x_bad`` (> 0).

    Illinois (modified regula falsi) steps keep the bracket; the feasible end
    is returned once its excess is within ``tol`` of zero (or after
    ``_ROOT_ITERS`` steps).  Where ``x_bad`` is feasible too, it is returned.
    """
    x_ok, x_bad = x_ok.copy(), x_bad.copy()
    f_ok, f_bad = excess(x_ok), excess(x_bad)
    done = f_bad <= 0
    x_ok = np.where(done, x_bad, x_ok)
    true_ok = np.where(done, 0.0, f_ok)
    side = np.zeros(x_ok.shape, dtype=np.int8)
    for _ in range(_ROOT_ITERS):
        if np.all(true_ok >= -tol):
            break
        width = x_bad - x_ok
        denom = f_bad - f_ok
        x = x_ok - f_ok * width / np.where(denom > 0, denom, 1.0)
        # stay inside the bracket (bisect where the secant does not)
        frac = (x - x_ok) / np.where(width != 0, width, 1.0)
        x = np.where((denom > 0) & (frac > 0.0) & (frac < 1.0), x, x_ok + 0.5 * width)
        f = excess(x)
        good = f <= 0
        # Illinois: halve the retained end's value when the same end is kept twice
        f_bad = np.where(good & (side == 1), 0.5 * f_bad, f_bad)
        f_ok = np.where(~good & (side == -1), 0.5 * f_ok, f_ok)
        x_ok, f_ok = np.where(good, x, x_ok), np.where(good, f, f_ok)
        true_ok = np.where(done, 0.0, np.where(good, f, true_ok))
        x_bad, f_bad = np.where(good, x_bad, x), np.where(good, f_bad, f)
        side = np.where(good, 1, -1).astype(np.int8)
    return x_ok


def build_envelope(car: Car, mass: float | None = None, grip: float = 1.0, limit: float = 0.995) -> Envelope:
    """Tabulate the g-g-v envelope of ``car`` from its per-wheel friction circles.

    ``mass`` [kg] defaults to ``car.mass``; ``grip`` [-] multiplies the tyre
    friction; ``limit`` is the largest share of any tyre's friction circle the
    envelope uses (kept just below 1 so that samples between nodes stay inside
    and the slip curves are inverted below their peak).
    """
    m = car.mass if mass is None else float(mass)
    return build_envelopes(car, np.array([m]), np.array([float(grip)]), limit)[0]


def build_envelopes(car: Car, masses: np.ndarray, grips: np.ndarray, limit: float) -> list[Envelope]:
    """One envelope per (mass, grip) pair, computed together (leading axis: the pair)."""
    if not 0.0 < limit <= 1.0:
        raise SynthError(f"limit must be a share of the friction circle in (0, 1], got {limit!r}")
    m = masses[:, None]
    grip = grips[:, None]
    v = V_GRID[None, :] * np.ones_like(m)
    a_coast = -car.drag(v) / m
    # no acceleration can exceed all four friction circles pushing the same way
    reach = 1.01 * grip * float(car.tyre.mu(0.0)) * (m * car.gravity + car.downforce(v)) / m

    def share_excess(vv, ax, ay, mm, gg):
        # capped so that a lifted wheel (infinite share) leaves the secant steps usable
        return np.minimum(np.max(car.utilisation(vv, ax, ay, mm, gg), axis=-1) - limit, 10.0)

    ay_max = _boundary(lambda ay: share_excess(v, a_coast, ay, m, grip), np.zeros_like(v), reach,
                       0.01 * _SHARE_TOL)
    theta = np.linspace(0.0, 0.5 * np.pi, N_THETA)
    ones = np.ones_like(theta)
    vv, ac, rr = v[..., None] * ones, a_coast[..., None] * ones, reach[..., None] * ones
    ay = ay_max[..., None] * np.sin(theta)
    mm, gg = m[..., None], grip[..., None]
    ax_max = _boundary(lambda ax: share_excess(vv, ax, ay, mm, gg), ac, ac + rr, _SHARE_TOL)
    ax_min = _boundary(lambda ax: share_excess(vv, ax, ay, mm, gg), ac, ac - rr, _SHARE_TOL)
    return [Envelope(V_GRID, ay_max[i], theta, ax_max[i], ax_min[i], float(masses[i]), float(grips[i]),
                     float(limit)) for i in range(masses.size)]


def apex_speed_sq(env: Envelope, abs_kappa: np.ndarray, lateral_usage: np.ndarray) -> np.ndarray:
    """Largest v^2 [m^2/s^2] with v^2 |kappa| <= usage * ay_max(v), per node."""

    def excess(vsq):
        return vsq * abs_kappa - lateral_usage * np.interp(np.sqrt(vsq), env.v, env.ay_max)

    return _boundary(excess, np.zeros_like(abs_kappa), np.full_like(abs_kappa, env.v[-1] ** 2), 1e-6)
