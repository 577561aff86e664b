"""The ranges of the race and strategy settings: each edge accepted, one past it refused with the range."""

from __future__ import annotations

import pytest

from tyrefit.race import limits
from tyrefit.race.errors import RaceError


def test_race_laps_from_1_to_200():
    assert limits.race_laps(1) == 1 and limits.race_laps(200) == 200
    for bad in (0, 201, 10**9, 2.0, True, None):
        with pytest.raises(RaceError, match=r"the race needs a whole number of laps from 1 to 200, got "):
            limits.race_laps(bad)
    with pytest.raises(RaceError, match=r"got 201 \(a race of more laps is not a race: the longest, such as the "
                                        r"Indianapolis 500, run 200\)"):
        limits.race_laps(201)


@pytest.mark.parametrize("laps, default", [(1, 0), (2, 1), (3, 2), (66, 2)])
def test_the_default_stops_fit_the_race(laps, default):
    assert limits.max_stops(None, laps) == default


def test_stops_are_fewer_than_laps_and_at_most_10():
    assert limits.max_stops(9, 10) == 9 and limits.max_stops(10, 66) == 10 and limits.max_stops(0, 1) == 0
    with pytest.raises(RaceError, match=r"from 0 to 9, got 10: a 10-lap race has at most 9 \(each stint runs a lap"):
        limits.max_stops(10, 10)
    with pytest.raises(RaceError, match=r"from 0 to 10, got 11: more than 10 stops is not a race plan"):
        limits.max_stops(11, 66)
    with pytest.raises(RaceError, match=r"from 0 to 0, got 1: a 1-lap race has at most 0"):
        limits.max_stops(1, 1)


def test_check_factor_from_1_to_20():
    assert limits.check_factor(1) == 1 and limits.check_factor(20) == 20
    for bad in (0, -1, 21, 1.5):
        with pytest.raises(RaceError, match=r"give 0 \(no check\) or a refinement from 1 to 20"):
            limits.check_factor(bad)


def test_stint_lengths_name_the_first_ones_outside_the_race():
    assert limits.stint_lengths(10, [3, 1, 3, 10]) == [1, 3, 10]
    with pytest.raises(RaceError, match=r"from 1 to 10 \(the race's laps\), got 0, 11, 12, 13, 14, … \(6 in all\)$"):
        limits.stint_lengths(10, [0, 5, 11, 12, 13, 14, 15])
    with pytest.raises(RaceError, match=r"got none$"):
        limits.stint_lengths(10, [])
