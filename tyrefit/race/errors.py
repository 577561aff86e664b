"""Errors of the race optimiser (user-fixable, see :mod:`tyrefit.exceptions`)."""

from __future__ import annotations

from ..exceptions import TyrefitError


class RaceError(TyrefitError):
    """A race setting is out of range or cannot be used with the given model (laps, grid, inputs)."""


class InfeasibleError(RaceError):
    """IPOPT could not find a feasible solution of the race problem."""
