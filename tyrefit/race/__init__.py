"""Race optimiser: a multi-lap minimum-time optimal control problem with tyre temperatures and wear.

>>> from tyrefit import params
>>> from tyrefit.race import RaceOptions, solve_race, resimulate, write_results
>>> pf = params.load("fitted.yaml")
>>> sol = solve_race(pf, RaceOptions(laps=15, ds=5.0, wear=False), compound="supersoft")
>>> sol.lap_times, resimulate(sol).to_dict()

Modules: :mod:`.layout` (the problem's shape: state blocks, node parameters, per-wheel
outputs), :mod:`.vehicle` (smooth car), :mod:`.model` (dynamics in distance),
:mod:`.constraints` (declared node constraints), :mod:`.grid` (the arc-length grid),
:mod:`.ocp` (transcription), :mod:`.ipopt` (solver settings and progress), :mod:`.hessian`
(convexified Hessian), :mod:`.guess` and :mod:`.solve` (staged solving), :mod:`.check`
(re-simulation on a finer grid), :mod:`.results` / :mod:`.plots` (tables, files, figures),
:mod:`.strategy` (pit stops and compounds).  The car and track come from
:mod:`tyrefit.vehicle`.  See ``docs/race.md``.
"""

from .check import CheckResult, resimulate
from .constraints import FRICTION_CIRCLE, POWER, NodeConstraint, NodeValues
from .errors import InfeasibleError, RaceError
from .grid import Grid
from .ipopt import IpoptSettings
from .layout import NODE_PARAMS, WHEEL_OUTPUTS, RaceLayout
from .model import RaceModel
from .results import PAPER, lap_table, summary, write_results
from .solve import RaceOptions, RaceSolution, solve_race

__all__ = ["CheckResult", "resimulate", "InfeasibleError", "RaceError", "RaceModel", "Grid", "IpoptSettings",
           "PAPER", "lap_table", "summary", "write_results", "RaceOptions", "RaceSolution", "solve_race",
           "NodeConstraint", "NodeValues", "FRICTION_CIRCLE", "POWER", "RaceLayout", "NODE_PARAMS", "WHEEL_OUTPUTS"]
