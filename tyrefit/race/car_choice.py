"""Which car the race optimiser drives: the one the parameters were fitted with, unless told otherwise.

A p1 fitted on derived slips belongs to the car description that derived them
(:mod:`tyrefit.vehicle.record`), so :func:`race_car` takes the parameter file's recorded car by
default.  A car given explicitly is used, with one :class:`CarMismatchWarning` naming the keys in
which it differs from the recorded one.  A tyre whose combined-slip law the optimiser has no smooth
inverse for is refused (:func:`check_slip_law`), never replaced.
"""

from __future__ import annotations

import hashlib
import warnings

from ..exceptions import TyrefitWarning
from ..vehicle import Car
from ..vehicle.carschema import car_yaml
from ..vehicle.record import car_differences
from .errors import RaceError

__all__ = ["RACE_SLIP_LAWS", "CarMismatchWarning", "car_summary", "check_slip_law", "race_car"]

#: the combined-slip laws whose inverse the optimiser has in smooth form (:mod:`tyrefit.race.vehicle`)
RACE_SLIP_LAWS = ("similarity",)


class CarMismatchWarning(TyrefitWarning):
    """The race's car differs from the one the parameters were fitted with."""


def check_slip_law(car: Car) -> None:
    """Refuse a tyre whose combined-slip law the race model cannot invert smoothly."""
    law = car.tyre.combined_slip
    if law not in RACE_SLIP_LAWS:
        raise RaceError(f"the car's tyre uses combined_slip: {law}, but the race optimiser has a smooth slip "
                        f"inverse only for {', '.join(RACE_SLIP_LAWS)}; a p1 fitted with {law} slips does not "
                        f"carry over to another law. Refit with `combined_slip: similarity` in the car file "
                        "(docs/car.md) to race these parameters")


def race_car(pf, car: Car | None = None, *, source: str | None = None, warn: bool = True) -> tuple[Car, dict]:
    """The car to race ``pf`` with, and where it came from (``{"source", "sha256", "differs_in", ...}``).

    ``car`` None: the car recorded in ``pf`` (its ``car.description``), else tyrefit's sample car.
    ``source``: how to name an explicit ``car`` in the warning (e.g. its file); ``warn``: issue the
    :class:`CarMismatchWarning` (callers that resolved the car once already pass False).
    """
    recorded = pf.car()
    default = recorded if recorded is not None else Car()
    if car is None or car == default:  # a car resolved before (RaceOptions.car) is named the same way
        chosen = default
        info = {"source": f"recorded in {pf.source}" if recorded is not None else "tyrefit sample car (none recorded)",
                "differs_in": []}
    else:
        chosen = car
        differs = car_differences(car, recorded) if recorded is not None else []
        if differs and warn:
            warnings.warn(CarMismatchWarning(
                f"the race uses {source or 'the car given'}, not the car {pf.source} was fitted with; they differ in "
                f"{', '.join(differs)}; the fitted p1-p3 belong to the recorded car's slips"), stacklevel=2)
        info = {"source": source or "given", "differs_in": differs}
    check_slip_law(chosen)
    return chosen, {**info, **car_summary(chosen)}


def car_summary(car: Car) -> dict:
    """The sha256 of the car's canonical description and its combined-slip law (for race results)."""
    return {"sha256": hashlib.sha256(car_yaml(car).encode()).hexdigest(), "combined_slip": car.tyre.combined_slip}
