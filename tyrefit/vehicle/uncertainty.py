"""What is not known about the car and its tyre: the ranges the input uncertainty refits over.

A fit on derived inputs (:mod:`tyrefit.vehicle.derive`) is only as good as the car description.
:data:`PERTURBATIONS` says, per car or tyre parameter, how far the description is taken to be off
(a relative half-range, read as one standard deviation); :data:`SOURCES` says where each range comes
from (docs/car.md gives the references).  The combined-slip law is a choice, not a number: the
uncertainty refits with each of the other laws of :data:`~tyrefit.vehicle.tyre.COMBINED_SLIP_LAWS`
(:func:`other_laws`).

The tyre matters most: the friction heat of the thermal model is ``p1 u_n (|Fx kappa| + |Fy
tan(alpha)|)``, so a slip scale that is 20 % too large gives a p1 about 20 % too small, and
temperatures alone cannot tell the two apart.
"""

from __future__ import annotations

from dataclasses import replace

from .car import Car
from .carfile import perturbed
from .tyre import COMBINED_SLIP_LAWS

__all__ = ["LAW_KEY", "PERTURBATIONS", "SOURCES", "TYRE_KEYS", "other_laws", "perturbed_car", "with_law"]

#: the tyre parameters among :data:`PERTURBATIONS`
TYRE_KEYS = ("peak_slip_angle", "peak_slip_ratio", "stiffness_ratio")

#: car or tyre parameter (``aero``: ClA and CdA together) -> relative half-range of the perturbation
PERTURBATIONS: dict[str, float] = {"mass": 0.02, "cog_height": 0.10, "aero": 0.10, "roll_balance": 0.10,
                                   "peak_slip_angle": 0.15, "peak_slip_ratio": 0.20, "stiffness_ratio": 0.15}

#: the name under which the combined-slip law's share of the spread is reported
LAW_KEY = "combined_slip"

#: where each range comes from (the references are in docs/car.md, "Uncertainty from the car description")
SOURCES: dict[str, str] = {
    "mass": "scales with driver; fuel load known to about 15 kg",
    "cog_height": "rarely measured; published ranges per car class span about +-10 %",
    "aero": "ClA from an aero map or coast-down, +-10 % between methods",
    "roll_balance": "from spring and anti-roll-bar rates, +-10 % for compliance and motion ratios",
    "peak_slip_angle": "published force-slip data: the peak slip angle of one tyre moves by about +-15 % "
                       "with load, pressure and camber (Pacejka 2012 ch. 4; FSAE TTC data)",
    "peak_slip_ratio": "published brake/drive data: the peak slip ratio moves by about +-20 % with load "
                       "and surface (Milliken & Milliken 1995 ch. 2; Pacejka 2012 ch. 1)",
    "stiffness_ratio": "shape of the slip curve (initial slope over the secant to the peak): Magic-Formula "
                       "fits give C = 1.3 lateral and 1.65 longitudinal (Bakker, Nyborg & Pacejka 1987), "
                       "whose plain curves differ by about +-20 % in this ratio",
    LAW_KEY: "combined slip: similarity (Pacejka 2012 sec. 4.3), friction ellipse, or none (independent)",
}


def perturbed_car(car: Car, key: str, factor: float) -> Car:
    """``car`` with one parameter of :data:`PERTURBATIONS` scaled by ``factor`` (tyre keys scale the tyre)."""
    if key in TYRE_KEYS:
        return replace(car, tyre=replace(car.tyre, **{key: getattr(car.tyre, key) * float(factor)}))
    return perturbed(car, **{key: factor})


def other_laws(car: Car) -> list[str]:
    """The combined-slip laws other than the car's, in the order of ``COMBINED_SLIP_LAWS``."""
    return [law for law in COMBINED_SLIP_LAWS if law != car.tyre.combined_slip]


def with_law(car: Car, law: str) -> Car:
    """``car`` with the tyre's combined-slip law replaced."""
    return replace(car, tyre=replace(car.tyre, combined_slip=law))
