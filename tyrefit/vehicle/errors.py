"""Errors of the car, tyre and track (user-fixable, see :mod:`tyrefit.exceptions`)."""

from __future__ import annotations

from ..exceptions import TyrefitError


class VehicleError(TyrefitError):
    """A car or tyre parameter is out of range."""


class TrackError(VehicleError):
    """A track file cannot be read or does not describe a usable closed circuit."""
