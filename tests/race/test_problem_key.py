"""The fingerprint under which a compiled race problem is cached: equal problems share it, any change
that is built into the compiled code changes it."""

from __future__ import annotations

from dataclasses import replace

from tyrefit.race.grip import load_compound
from tyrefit.race import Grid, IpoptSettings, RaceModel
from tyrefit.race.ocp import problem_key
from tyrefit.vehicle import Track


def test_problem_key_separates_what_is_compiled_in(pf):
    track = Track.catalunya()
    ss = load_compound("supersoft")
    key = problem_key(RaceModel(pf, ss, wear=False), Grid(track, 60, 1), IpoptSettings())
    assert key == problem_key(RaceModel(pf, ss, wear=False), Grid(track, 60, 1), IpoptSettings())  # a new model
    # the barrier, tolerances and the Hessian choice are solver options, not compiled code
    assert key == problem_key(RaceModel(pf, ss, wear=False), Grid(track, 60, 1),
                              replace(IpoptSettings(), tol=1e-8, hessian="exact"))
    others = [
        problem_key(RaceModel(pf, ss, wear=False), Grid(track, 61, 1), IpoptSettings()),  # step and size
        problem_key(RaceModel(pf, ss, wear=True), Grid(track, 60, 1), IpoptSettings()),  # wear states
        problem_key(RaceModel(pf, load_compound("medium"), wear=False), Grid(track, 60, 1), IpoptSettings()),
        problem_key(RaceModel(pf, ss, wear=False, ambient_temp=30.0), Grid(track, 60, 1), IpoptSettings()),
        problem_key(RaceModel(pf, ss, wear=False), Grid(track, 60, 1), replace(IpoptSettings(), rate_weight=2e-5)),
    ]
    assert len({key, *others}) == 1 + len(others)
