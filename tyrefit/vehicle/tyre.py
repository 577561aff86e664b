"""Tyre of the car: load-sensitive friction and a Pacejka-like slip curve.

Friction
    peak friction coefficient, linear in load and higher at low load::

        mu(Fz) = mu_nominal * (1 - load_sensitivity * (Fz - fz_nominal) / fz_nominal)

    With the defaults mu = 1.84 at Fz = 0, 1.80 at 1.5 kN, 1.75 at 4 kN and
    1.64 at 9 kN (the range of wheel loads of the lap simulation).  A lap-wise
    grip factor multiplies it.

Slip curve (Magic-Formula shape; combined slip by one of :data:`COMBINED_SLIP_LAWS`)
    with ``combined_slip = "similarity"`` (the default) the normalised combined slip ``sigma = hypot(kappa / kappa_peak,
    tan(alpha) / tan(alpha_peak))`` sets the size of the force,
    ``F / (mu Fz) = sin(C atan(B sigma - E (B sigma - atan(B sigma))))``, and
    the force points along the normalised slip, ``(Fx, Fy) / F = (kappa /
    kappa_peak, tan(alpha) / tan(alpha_peak)) / sigma``.  Pure slip gives the
    familiar ``F = mu Fz sin(C atan(B x - E (B x - atan(B x))))`` with ``x = s /
    s_peak``.  ``"independent"``: each force from its own pure-slip curve, ``Fx =
    mu Fz f(kappa / kappa_peak)``, ``Fy = mu Fz f(tan(alpha) / tan(alpha_peak))``
    (no interaction: a braking tyre keeps its lateral force).  ``"ellipse"``: the
    friction-ellipse law of simple vehicle models, ``Fx`` from its pure curve and
    ``Fy = mu Fz f(sy) sqrt(1 - (Fx / (mu Fz))^2)`` (the longitudinal force uses
    part of the friction and the lateral force gets the rest of the ellipse).
    The three agree in pure slip and differ in combined slip (braking into and
    driving out of a bend), where the inverse returns different slips for the same
    forces.  The knobs are the peak slips, the shape factor ``C`` and the
    ``stiffness_ratio`` ``k = B C`` (slope at zero slip over the secant slope
    to the peak, ``mu Fz / s_peak``); ``B = k / C`` and ``E`` follows from
    putting the peak at ``sigma = 1``.  ``k = C tan(pi / (2 C))`` is the plain
    ``sin(C atan(B x))`` curve (E = 0, k about 3.4 for C = 1.3); smaller ``k``
    (E < 0) makes the curve nearly linear up to a rounded peak, which is what
    lets the tyre slide (and heat) at part load.  Too small a ``k`` gives an
    S-shaped start (stiffness rising with slip): for C = 1.7 the curve is
    concave for k >= 1.6.  Below the peak the curve is inverted exactly
    (:meth:`Tyre.slips`: closed form to the MF argument, then Newton's method,
    monotone from the first guess).

Calibration
    The frictional heating of the thermal model is ``p1 u_n (|Fx kappa| + |Fy
    tan(alpha)|)``, so the slips at part load set how warm the treads run.  The
    defaults (C = 1.7, k = 1.6, peaks 0.17 rad and 0.17) are a soft concave
    curve whose slips reach about 0.16 rad and 0.15 (heavy braking) at the limit
    of the lap simulation.  With the reference paper's Table 1 parameters the
    treads then run at lap means of about 80 degC (FL, RL, RR) with the most
    loaded front tyre peaking near 120 degC; Catalunya runs clockwise, so the
    front right is mostly the inside front and runs cooler (about 60 degC).
    Smaller peaks (0.15/0.165) keep every slip below 0.14 rad but leave the
    treads at about 75 degC.
    raise the sliding power about in proportion.

Sign conventions
    ``Fx > 0`` drives, ``Fx < 0`` brakes; the slip ratio ``kappa = (omega R -
    u_n) / u_n`` has the sign of ``Fx``.  ``Fy > 0`` points to the left; the
    slip angle is defined by ``tan(alpha) = -v_y / v_x`` of the wheel centre in
    the wheel frame (Pacejka's convention), so ``alpha`` has the sign of ``Fy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import VehicleError

__all__ = ["COMBINED_SLIP_LAWS", "Tyre"]

#: the combined-slip laws (module docstring)
COMBINED_SLIP_LAWS = ("similarity", "independent", "ellipse")

#: largest share of the peak force inverted (keeps the slip finite at the very limit)
_RHO_MAX = 1.0 - 1e-9
_NEWTON_ITERS = 30


@dataclass(frozen=True)
class Tyre:
    """Friction and slip-curve knobs of the tyre.

    Attributes
    ----------
    radius:
        loaded rolling radius [m] (0.33 m: D = 0.66 m of the paper's Table A.4).
    mu_nominal:
        peak friction coefficient at ``fz_nominal`` [-].
    fz_nominal:
        reference load of the load sensitivity [N].
    load_sensitivity:
        relative drop of mu per ``fz_nominal`` of extra load [-].
    peak_slip_angle:
        slip angle of the lateral force peak [rad].
    peak_slip_ratio:
        slip ratio of the longitudinal force peak [-].
    shape:
        Magic-Formula shape factor C, in (1, 2) [-]: sets how fast the force
        falls past the peak.
    stiffness_ratio:
        k = B C, slip stiffness at zero slip relative to ``mu Fz / s_peak``, >= 1 [-].
        The main knob of the sliding power: the slip at part load scales about as 1 / k.
    combined_slip:
        how the two slips share the friction: one of :data:`COMBINED_SLIP_LAWS`.
    """

    radius: float = 0.33
    mu_nominal: float = 1.75
    fz_nominal: float = 4000.0
    load_sensitivity: float = 0.05
    peak_slip_angle: float = 0.17
    peak_slip_ratio: float = 0.17
    shape: float = 1.7
    stiffness_ratio: float = 1.6
    combined_slip: str = "similarity"

    def __post_init__(self) -> None:
        if self.combined_slip not in COMBINED_SLIP_LAWS:
            raise VehicleError(f"tyre combined_slip={self.combined_slip!r}: use one of "
                               f"{', '.join(COMBINED_SLIP_LAWS)}")
        checks = {
            "radius": 0.1 <= self.radius <= 1.0,
            "mu_nominal": 0.1 <= self.mu_nominal <= 5.0,
            "fz_nominal": self.fz_nominal > 0,
            "load_sensitivity": 0.0 <= self.load_sensitivity < 0.5,
            "peak_slip_angle": 0.0 < self.peak_slip_angle < 0.5,
            "peak_slip_ratio": 0.0 < self.peak_slip_ratio < 0.5,
            "shape": 1.0 < self.shape < 2.0,
            "stiffness_ratio": 1.0 <= self.stiffness_ratio <= 10.0,
        }
        bad = [k for k, ok in checks.items() if not (ok and math.isfinite(getattr(self, k)))]
        if bad:
            raise VehicleError("tyre parameter(s) out of range: "
                             + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad))
        if self.curvature_e > 1.0:
            raise VehicleError(f"tyre stiffness_ratio={self.stiffness_ratio} is too high for shape C={self.shape}: "
                             "the Magic-Formula curvature E would exceed 1")

    @property
    def stiffness_b(self) -> float:
        """Magic-Formula B of the normalised slip, ``stiffness_ratio / C`` [-]."""
        return self.stiffness_ratio / self.shape

    @property
    def curvature_e(self) -> float:
        """Magic-Formula E that puts the peak at normalised slip 1 [-]."""
        b = self.stiffness_b
        return (math.tan(math.pi / (2.0 * self.shape)) - b) / (math.atan(b) - b)

    def _argument(self, sigma: np.ndarray) -> np.ndarray:
        """MF argument phi(sigma) = B sigma - E (B sigma - atan(B sigma)), increasing in sigma."""
        bs = self.stiffness_b * sigma
        return bs - self.curvature_e * (bs - np.arctan(bs))

    def _inverse_argument(self, phi: np.ndarray) -> np.ndarray:
        """sigma >= 0 with phi(sigma) = phi (Newton's method).

        phi is convex for E < 0 and concave for E > 0 with phi'(0) = B, so the
        start phi / B lies above the root (E < 0) or below it (E > 0) and the
        iterates approach the root monotonically.
        """
        b, e = self.stiffness_b, self.curvature_e
        sigma = phi / b
        for _ in range(_NEWTON_ITERS):
            bs = b * sigma
            slope = b * ((1.0 - e) + e / (1.0 + bs * bs))
            step = (self._argument(sigma) - phi) / slope
            sigma = sigma - step
            if np.all(np.abs(step) <= 1e-13 * (1.0 + np.abs(sigma))):
                break
        return sigma

    def mu(self, fz: np.ndarray) -> np.ndarray:
        """Peak friction coefficient at load ``fz`` [N] (grip factor 1)."""
        fz = np.asarray(fz, float)
        return self.mu_nominal * (1.0 - self.load_sensitivity * (fz - self.fz_nominal) / self.fz_nominal)

    def peak_force(self, fz: np.ndarray, grip: float | np.ndarray = 1.0) -> np.ndarray:
        """Radius of the friction circle, ``grip * mu(Fz) * Fz`` [N] (0 for a wheel off the ground)."""
        fz = np.maximum(np.asarray(fz, float), 0.0)
        return np.asarray(grip) * self.mu(fz) * fz

    def _curve(self, s: np.ndarray) -> np.ndarray:
        """Pure-slip force share ``sign(s) sin(C atan(phi(|s|)))`` at normalised slip ``s``."""
        return np.sign(s) * np.sin(self.shape * np.arctan(self._argument(np.abs(s))))

    def _inverse_curve(self, share: np.ndarray) -> np.ndarray:
        """Normalised slip of a pure-slip force share (clipped just below 1 in size)."""
        size = np.minimum(np.abs(share), _RHO_MAX)
        return np.sign(share) * self._inverse_argument(np.tan(np.arcsin(size) / self.shape))

    def forces(self, slip_angle, slip_ratio, fz, grip=1.0) -> tuple[np.ndarray, np.ndarray]:
        """Forward model: (Fx, Fy) [N] from slip angle [rad], slip ratio [-] and load [N]."""
        sx = np.asarray(slip_ratio, float) / self.peak_slip_ratio
        sy = np.tan(np.asarray(slip_angle, float)) / math.tan(self.peak_slip_angle)
        d = self.peak_force(fz, grip)
        if self.combined_slip != "similarity":
            nx, ny = self._curve(sx), self._curve(sy)
            if self.combined_slip == "ellipse":
                ny = ny * np.sqrt(np.maximum(1.0 - nx * nx, 0.0))
            return d * nx, d * ny
        sigma = np.hypot(sx, sy)
        c = self.shape
        # F / sigma stays finite at sigma -> 0 (slope k = B C)
        ratio = np.where(sigma > 1e-12,
                         np.sin(c * np.arctan(self._argument(sigma))) / np.maximum(sigma, 1e-12),
                         self.stiffness_ratio)
        return d * ratio * sx, d * ratio * sy

    def slips(self, fx, fy, fz, grip=1.0) -> tuple[np.ndarray, np.ndarray]:
        """Inverse model: (slip angle [rad], slip ratio [-]) that produce (Fx, Fy) [N] at load Fz [N].

        Valid below the peak: the force share ``hypot(Fx, Fy) / (grip mu Fz)`` (per direction for
        the ``independent`` and ``ellipse`` laws) is clipped just below 1, so a demand above the
        friction circle returns the peak slips in the direction of the force rather than failing.
        """
        fx, fy = np.asarray(fx, float), np.asarray(fy, float)
        d = self.peak_force(fz, grip)
        safe_d = np.where(d > 0, d, 1.0)
        nx, ny = fx / safe_d, fy / safe_d
        if self.combined_slip != "similarity":
            if self.combined_slip == "ellipse":
                room = np.sqrt(np.maximum(1.0 - np.minimum(nx * nx, _RHO_MAX), 0.0))
                ny = ny / room
            sx = np.where(d > 0, self._inverse_curve(nx), 0.0)
            sy = np.where(d > 0, self._inverse_curve(ny), 0.0)
            return np.arctan(math.tan(self.peak_slip_angle) * sy), self.peak_slip_ratio * sx
        share = np.hypot(nx, ny)
        sigma = self._inverse_argument(np.tan(np.arcsin(np.minimum(share, _RHO_MAX)) / self.shape))
        # sigma / share -> 1 / k for share -> 0
        gain = np.where(share > 1e-12, sigma / np.maximum(share, 1e-12), 1.0 / self.stiffness_ratio)
        gain = np.where(d > 0, gain, 0.0)
        slip_ratio = self.peak_slip_ratio * gain * nx
        slip_angle = np.arctan(math.tan(self.peak_slip_angle) * gain * ny)
        return slip_angle, slip_ratio
