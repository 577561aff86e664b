"""Errors of the synthetic-telemetry generator (user-fixable, see :mod:`tyrefit.exceptions`).

Car, tyre and track errors are :class:`tyrefit.vehicle.VehicleError` and :class:`tyrefit.vehicle.TrackError`.
"""

from __future__ import annotations

from ..exceptions import TyrefitError


class SynthError(TyrefitError):
    """A generator setting is out of range (lap count, rate, variation)."""
