"""Tyre wear rate (West & Limebeer 2020, eqs. 15-17, Table A.3).

One wear state ``w`` [mm of tread lost] per corner, growing at::

    dw/dt = wear_scale * (wdot_p + wdot_g + wdot_b)                      [mm/s]

    wdot_p = w_p1 (Q_frict / Q_ref)^w_p2                  abrasion       (15)
    wdot_g = w_g1 pos(t_tp - T_tread)^w_g2                graining       (16)
    wdot_b = w_b1 pos(T_tread - t_tp)^w_b2                blistering     (17)

``Q_frict`` is the frictional heat flow of the thermal model's ``friction``
term (eq. 1, W), ``T_tread`` the tread temperature [degC].

Smoothing (the paper's footnotes 2 and 3)
-----------------------------------------
``pos(d) = (d + sqrt(d^2 + eps)) / 2`` replaces ``max(d, 0)``.  We take
``eps = 1 degC^2``: ``pos`` differs from ``max(d, 0)`` by at most
``sqrt(eps)/2 = 0.5 degC`` (at d = 0) and by less than ``eps / (4 |d|)``
elsewhere (0.025 degC at 10 degC from t_tp), so the wear rate near the
transition is raised by ``w_g1 * 0.25 = 1e-6 mm/s`` at most -- nothing on the
scale of a lap -- while the second derivative stays bounded (``1/sqrt(eps)``)
for the optimiser.

The abrasion power law has an unbounded second derivative at ``Q_frict = 0``
(``x^0.6`` for w_p2 = 1.6 has a singular derivative): ``Q_frict / Q_ref`` is
replaced by ``sqrt(x^2 + delta^2)`` with ``delta = 1e-2`` (Q = 1.5 kW) and the
constant ``w_p1 delta^w_p2`` is subtracted, so the rate is exactly 0 for no
sliding and differs from eq. 15 by less than ``w_p1 delta^w_p2 = 5.7e-5 mm/s``
(0.005 mm over a lap, against 0.3-0.7 mm of wear per lap).  A narrower
smoothing (``delta = 1e-4``, 15 W) makes the curvature on the straights, where
Q_frict is near 0, 40 times larger, and IPOPT then needs Hessian
regularisation at every iteration: an 8-lap stint at 25 m had not converged
after 190 iterations, against 110 with ``delta = 1e-2``.

Units (Table A.3 prints ``mm/(degC s)`` for w_g1 and w_b1; with the exponent 2
they must be ``mm/(degC^2 s)``, which is how they are used here)::

    w_p1 0.09 mm/s, w_p2 1.6, Q_ref 150 kW,
    w_g1 0.4e-5 mm/(degC^2 s), w_g2 2, w_b1 0.8e-5 mm/(degC^2 s), w_b2 2,
    t_tp 100 degC.

``g_s`` (Table A.3, "temperature gain factor 0.5") is not used: the paper's
text does not say where it enters.

The functions accept floats, numpy arrays and CasADi symbols alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..exceptions import ModelError

__all__ = ["WearModel", "TABLE_A3", "smooth_pos"]


def _is_casadi(*values: Any) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def _sqrt(x):
    return ca.sqrt(x) if _is_casadi(x) else np.sqrt(x)


def smooth_pos(d, eps: float):
    """The footnotes' smooth ``max(d, 0)``: ``(d + sqrt(d^2 + eps)) / 2`` (``eps`` in d's unit squared)."""
    return 0.5 * (d + _sqrt(d * d + eps))


@dataclass(frozen=True)
class WearModel:
    """Wear-rate constants of one compound (defaults: the paper's Table A.3, a supersoft).

    Attributes (units in brackets)
    ------------------------------
    w_p1 [mm/s], w_p2 [-], Q_ref [W]:
        abrasion power law, eq. 15.
    w_g1 [mm/(degC^2 s)], w_g2 [-]:
        graining below ``t_tp``, eq. 16.
    w_b1 [mm/(degC^2 s)], w_b2 [-]:
        blistering above ``t_tp``, eq. 17.
    t_tp [degC]:
        transition temperature between graining and blistering.
    eps [degC^2]:
        smoothing of ``max(., 0)`` (footnotes 2-3), see the module docstring.
    wear_scale [-]:
        factor on the whole rate (0 switches wear off; large values make the
        paper's "tyre worn out within a lap" case).
    """

    w_p1: float = 0.09
    w_p2: float = 1.6
    Q_ref: float = 150e3
    w_g1: float = 0.4e-5
    w_g2: float = 2.0
    w_b1: float = 0.8e-5
    w_b2: float = 2.0
    t_tp: float = 100.0
    eps: float = 1.0
    wear_scale: float = 1.0

    #: smoothing of Q_frict / Q_ref at 0 (see the module docstring)
    DELTA = 1e-2

    def __post_init__(self) -> None:
        bad = [f.name for f in fields(self)
               if not (isinstance(getattr(self, f.name), (int, float)) and math.isfinite(getattr(self, f.name)))]
        if bad:
            raise ModelError(f"wear constant(s) {bad} must be finite numbers")
        neg = [n for n in ("w_p1", "w_g1", "w_b1", "wear_scale") if getattr(self, n) < 0]
        pos = [n for n in ("w_p2", "Q_ref", "w_g2", "w_b2", "eps") if getattr(self, n) <= 0]
        if neg or pos:
            raise ModelError("wear constants out of range: "
                             + ", ".join(f"{n}={getattr(self, n)!r}" for n in neg + pos)
                             + " (gains and wear_scale >= 0; exponents, Q_ref and eps > 0)")

    # ------------------------------------------------------------ rates [mm/s]
    def abrasion(self, q_frict):
        """eq. 15, ``w_p1 (Q_frict/Q_ref)^w_p2`` [mm/s], smoothed at Q_frict = 0."""
        x = q_frict / self.Q_ref
        d = self.DELTA
        return self.w_p1 * ((x * x + d * d) ** (0.5 * self.w_p2) - d ** self.w_p2)

    def graining(self, t_tread):
        """eq. 16 with footnote 2, ``w_g1 pos(t_tp - T)^w_g2`` [mm/s]."""
        return self.w_g1 * smooth_pos(self.t_tp - t_tread, self.eps) ** self.w_g2

    def blistering(self, t_tread):
        """eq. 17 with footnote 3, ``w_b1 pos(T - t_tp)^w_b2`` [mm/s]."""
        return self.w_b1 * smooth_pos(t_tread - self.t_tp, self.eps) ** self.w_b2

    def rate(self, t_tread, q_frict):
        """Total wear rate ``wear_scale * (abrasion + graining + blistering)`` [mm/s]."""
        return self.wear_scale * (self.abrasion(q_frict) + self.graining(t_tread) + self.blistering(t_tread))

    # ------------------------------------------------------------ helpers
    def scaled(self, wear_scale: float) -> "WearModel":
        """A copy with another ``wear_scale``."""
        return replace(self, wear_scale=float(wear_scale))

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "wear") -> "WearModel":
        """Build from a mapping of the field names (missing ones: Table A.3)."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ModelError(f"{where}: unknown wear constant(s) {sorted(unknown)}; known: {sorted(known)}")
        try:
            values = {k: float(v) for k, v in data.items()}
        except (TypeError, ValueError):
            raise ModelError(f"{where}: wear constants must be numbers, got {dict(data)!r}") from None
        return cls(**values)


#: the paper's Table A.3 (a supersoft compound)
TABLE_A3 = WearModel()

#: units of the constants, for tables and documentation
UNITS = {"w_p1": "mm/s", "w_p2": "1", "Q_ref": "W", "w_g1": "mm degC^-2 s^-1", "w_g2": "1",
         "w_b1": "mm degC^-2 s^-1", "w_b2": "1", "t_tp": "degC", "eps": "degC^2", "wear_scale": "1"}
