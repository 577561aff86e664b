"""Race optimiser: a multi-lap minimum-time optimal control problem with tyre temperatures and wear.

>>> from tyrefit import params
>>> from tyrefit.race import RaceOptions, solve_race, resimulate, write_results
>>> pf = params.load("fitted.yaml")
>>> sol = solve_race(pf, RaceOptions(laps=15, ds=5.0, wear=False), compound="supersoft")
>>> sol.lap_times, resimulate(sol).summary()

Modules: :mod:`.vehicle` (smooth car), :mod:`.model` (states, dynamics in
distance, constraints), :mod:`.ocp` (transcription and IPOPT), :mod:`.solve`
(staged solving), :mod:`.check` (re-simulation on a finer grid),
:mod:`.results` / :mod:`.plots` (tables, files, figures), :mod:`.strategy`
(pit stops and compounds).  See ``docs/race.md``.
"""

from .check import CheckResult, resimulate
from .errors import InfeasibleError, RaceError
from .model import RaceModel
from .ocp import Grid, IpoptSettings
from .results import PAPER, lap_table, summary, write_results
from .solve import RaceOptions, RaceSolution, solve_race

__all__ = ["CheckResult", "resimulate", "InfeasibleError", "RaceError", "RaceModel", "Grid", "IpoptSettings",
           "PAPER", "lap_table", "summary", "write_results", "RaceOptions", "RaceSolution", "solve_race"]
