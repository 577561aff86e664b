"""Errors of the synthetic-telemetry generator (user-fixable, see :mod:`tyrefit.exceptions`)."""

from __future__ import annotations

from ..exceptions import TyrefitError


class SynthError(TyrefitError):
    """A generator setting is out of range (car parameter, lap count, rate, variation)."""


class TrackError(SynthError):
    """A track file cannot be read or does not describe a usable closed circuit."""
