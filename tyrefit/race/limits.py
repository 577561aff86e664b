"""The plausible ranges of the race and strategy settings, checked before any work.

A race of more than a few hundred laps, or with more stops than laps, is not a race: such a value is
a typo, and taken at its word it would fill the memory or keep the solver busy for days.  Every
check raises :class:`~tyrefit.race.errors.RaceError` with the range in its message.
"""

from __future__ import annotations

from typing import Sequence

from .errors import RaceError

__all__ = ["MAX_RACE_LAPS", "MAX_STOPS", "MAX_CHECK", "GRID_RANGE_M", "race_laps", "max_stops", "check_factor",
           "stint_lengths"]

#: the most laps a race (``race --laps``, ``strategy --race-laps``) may have: the longest Formula 1
#: races run 78 laps, the Indianapolis 500 runs 200
MAX_RACE_LAPS = 200
#: the most pit stops a strategy may consider (a Formula 1 race has 1-3; wet races and penalties 5 or 6)
MAX_STOPS = 10
#: the finest re-simulation check (``race --check``): this many times the race grid
MAX_CHECK = 20
#: the grid step of the race line [m], both ends included
GRID_RANGE_M = (0.5, 50.0)

_SHOWN = 5


def _whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def race_laps(laps, what: str = "the race") -> int:
    """``laps`` if it is a whole number from 1 to :data:`MAX_RACE_LAPS`."""
    if not (_whole(laps) and 1 <= laps <= MAX_RACE_LAPS):
        why = (f" (a race of more laps is not a race: the longest, such as the Indianapolis 500, run {MAX_RACE_LAPS})"
               if _whole(laps) and laps > MAX_RACE_LAPS else "")
        raise RaceError(f"{what} needs a whole number of laps from 1 to {MAX_RACE_LAPS}, got {laps!r}{why}")
    return laps


def max_stops(stops, laps: int) -> int:
    """The largest number of stops of a ``laps``-lap race: ``stops`` (None: 2, or fewer on a short race), from 0
    to the smaller of ``laps - 1`` (each stint runs at least one lap) and :data:`MAX_STOPS`."""
    top = min(laps - 1, MAX_STOPS)
    if stops is None:
        return min(2, top)
    if not (_whole(stops) and 0 <= stops <= top):
        why = (f"a {laps}-lap race has at most {laps - 1} (each stint runs a lap or more)" if laps - 1 < MAX_STOPS
               else f"more than {MAX_STOPS} stops is not a race plan")
        raise RaceError(f"the largest number of stops must be a whole number from 0 to {top}, got {stops!r}: {why}")
    return stops


def check_factor(factor) -> int:
    """A re-simulation refinement from 1 to :data:`MAX_CHECK` (``race --check``; 0 skips the check, outside this)."""
    if not (_whole(factor) and 1 <= factor <= MAX_CHECK):
        raise RaceError(f"--check {factor!r}: give 0 (no check) or a refinement from 1 to {MAX_CHECK} (the race "
                        "is re-simulated on a grid this many times finer)")
    return factor


def stint_lengths(laps: int, lengths: Sequence[int]) -> list[int]:
    """The distinct stint lengths of ``lengths``, sorted, each from 1 to ``laps`` (the race's laps)."""
    race_laps(laps)
    Ls = sorted({int(v) for v in lengths})
    bad = [v for v in Ls if not 1 <= v <= laps]
    if not Ls or bad:
        shown = ", ".join(map(str, bad[:_SHOWN])) + (f", … ({len(bad)} in all)" if len(bad) > _SHOWN else "")
        raise RaceError(f"stint lengths must be from 1 to {laps} (the race's laps), got "
                        f"{shown or 'none'}")
    return Ls
