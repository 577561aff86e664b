"""Staged solution of the N-lap race problem, and its result.

Stages (each warm-starts the next):

1. one periodic lap on a grid ``coarse`` times coarser than the final one,
   started from a point-mass speed profile and uniform temperatures;
2. the same periodic lap on the final grid (linear interpolation of stage 1); when IPOPT has not
   solved it within :data:`WARM_LAP_MAX_ITER` iterations, it is solved again from a point-mass
   profile on the final grid;
3. the race: stage 2 tiled ``laps`` times (wear tiled as the lap's wear
   profile plus the wear of the laps before), with the given initial
   temperatures and wear.

``laps=1`` with ``periodic=True`` stops after stage 2 (a "flying" lap whose
tyres are in thermal equilibrium with the lap).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Optional

import numpy as np

from ..io.schema import CORNERS
from ..fitting import FittedModel
from ..model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from ..vehicle import Car, Track
from . import limits
from .car_choice import race_car
from .constraints import NodeConstraint
from .errors import RaceError
from .grid import Grid
from .grip import Compound, load_compound
from .guess import first_guess, interpolate, simulated_guess, stretched_guess, tiled_guess
from .ipopt import IpoptSettings
from .layout import CONTROL
from .model import RaceModel
from .ocp import NlpResult, solve_nlp

__all__ = ["RaceOptions", "RaceSolution", "WarmStart", "solve_race"]

#: iterations allowed to the periodic lap on the final grid started from the coarse one (it takes
#: 30-60 when the start is good; past this it is solved afresh from a point-mass profile)
WARM_LAP_MAX_ITER = 150


@dataclass(frozen=True)
class RaceOptions:
    """Settings of a race solve (see :func:`solve_race`).

    laps: number of laps; ds: final grid step [m]; tread0, carcass0 [degC] and
    wear0 [mm]: initial tyre state (a number for all corners or a mapping per
    corner); wear: model wear (False: no wear states, grip at the wear curve's
    peak); wear_scale: factor on the compound's wear rate; coarse: the first
    periodic lap is solved on a grid this many times coarser; periodic: for
    ``laps=1``, solve a periodic lap instead of one from the initial state;
    pit_laps: laps at whose end new tyres (the initial state) are fitted, each
    costing ``pit_loss`` [s] (one compound for the whole race); constraints:
    node constraints added to the built-in ones (:mod:`tyrefit.race.constraints`);
    car: the car to race (None: the one the parameter file records,
    :func:`~tyrefit.race.car_choice.race_car`).
    """

    laps: int = 15
    ds: float = 5.0
    tread0: float | Mapping[str, float] = 60.0
    carcass0: float | Mapping[str, float] = 60.0
    wear0: float | Mapping[str, float] = 0.0
    wear: bool = True
    wear_scale: float = 1.0
    ambient_temp: float = DEFAULT_AMBIENT_C
    track_temp: float = DEFAULT_TRACK_C
    coarse: int = 2
    periodic: bool = False
    pit_laps: tuple[int, ...] = ()
    pit_loss: float = 0.0
    ipopt: IpoptSettings = field(default_factory=IpoptSettings)
    constraints: tuple[NodeConstraint, ...] = ()
    car: Car | None = None

    def __post_init__(self) -> None:
        limits.race_laps(self.laps)
        lo, hi = limits.GRID_RANGE_M
        if not (np.isfinite(self.ds) and lo <= self.ds <= hi):
            raise RaceError(f"the grid step must be between {lo:g} and {hi:g} m, got {self.ds!r}")
        if not (np.isfinite(self.wear_scale) and self.wear_scale >= 0):
            raise RaceError(f"the wear scale must be a number >= 0, got {self.wear_scale!r}")
        if not (isinstance(self.coarse, int) and self.coarse >= 1):
            raise RaceError(f"coarse must be a whole number >= 1, got {self.coarse!r}")
        bad = [p for p in self.pit_laps if not (isinstance(p, int) and 1 <= p < self.laps)]
        if bad or len(set(self.pit_laps)) != len(self.pit_laps):
            raise RaceError(f"pit laps must be distinct whole laps from 1 to {self.laps - 1}, got {self.pit_laps!r}")
        if not (np.isfinite(self.pit_loss) and self.pit_loss >= 0):
            raise RaceError(f"the pit loss must be a number of seconds >= 0, got {self.pit_loss!r}")
        object.__setattr__(self, "constraints", tuple(self.constraints))
        bad = [c for c in self.constraints if not isinstance(c, NodeConstraint)]
        if bad:
            raise RaceError(f"constraints must be NodeConstraint objects (tyrefit.race.NodeConstraint), got {bad[0]!r}")
        for name in ("tread0", "carcass0", "wear0"):
            for c in CORNERS:
                v = self.corner_value(name, c)
                lo, hi = (-1.0, 50.0) if name == "wear0" else (-20.0, 250.0)
                if not (np.isfinite(v) and lo <= v <= hi):
                    raise RaceError(f"{name} for {c} must be in [{lo}, {hi}], got {v!r}")

    def initial_state(self, model: RaceModel) -> np.ndarray:
        """The unscaled initial state (nx,) of ``model``: the tyre temperatures and wear of these
        options (speed and time 0, set by the problem)."""
        x0 = np.zeros(model.nx)
        for c in CORNERS:
            x0[model.index(f"tread_{c}")] = self.corner_value("tread0", c)
            x0[model.index(f"carcass_{c}")] = self.corner_value("carcass0", c)
            if model.wear:
                x0[model.index(f"wear_{c}")] = self.corner_value("wear0", c)
        return x0

    def pit_nodes(self, grid: Grid) -> tuple[int, ...]:
        """Nodes of ``grid`` where new tyres are fitted."""
        return tuple(p * grid.n for p in self.pit_laps)

    def corner_value(self, name: str, corner: str) -> float:
        v = getattr(self, name)
        if isinstance(v, Mapping):
            if corner not in v:
                raise RaceError(f"{name} has no value for corner {corner}")
            return float(v[corner])
        return float(v)


@dataclass(frozen=True)
class WarmStart:
    """What a solve can start from instead of solving its own periodic lap: the periodic lap of the
    same model and grid step (scaled, one lap) and, optionally, a solved stint of another length
    (scaled) that the new stint is cut from or extended from (:func:`~tyrefit.race.guess.stretched_guess`)."""

    lap: np.ndarray
    nx: int
    stint: np.ndarray | None = None


@dataclass(frozen=True)
class RaceSolution:
    """The optimal race: node values on the final grid, lap times, and the solver's record."""

    model: RaceModel
    grid: Grid
    options: RaceOptions
    x: np.ndarray          #: unscaled states (nx, K+1)
    force: np.ndarray      #: control F [N] (K+1)
    wheels: dict           #: per-wheel outputs name -> (corners, K+1) (tyrefit.race.layout.WHEEL_OUTPUTS)
    stages: list[NlpResult]
    seconds: float
    lap_guess: np.ndarray | None = None  #: scaled one-lap periodic solution (warm start of other solves)

    @property
    def s(self) -> np.ndarray:
        return self.grid.s

    def state(self, name: str) -> np.ndarray:
        return self.x[self.model.index(name)]

    @property
    def speed(self) -> np.ndarray:
        return self.state("v")

    @property
    def time(self) -> np.ndarray:
        return self.state("t")

    @property
    def lap_times(self) -> np.ndarray:
        t = self.time[:: self.grid.n]
        return np.diff(t)

    @property
    def total_time(self) -> float:
        """Driving time of the race [s] (without pit losses)."""
        return float(self.time[-1])

    @property
    def race_time(self) -> float:
        """Driving time plus the pit losses [s]."""
        return self.total_time + self.options.pit_loss * len(self.options.pit_laps)

    def lap_slice(self, lap: int) -> slice:
        """Nodes of lap ``lap`` (from 1), both ends included."""
        return slice((lap - 1) * self.grid.n, lap * self.grid.n + 1)

    def warm_start(self, *, with_stint: bool = False) -> WarmStart:
        """This solution's periodic lap (and, with ``with_stint``, its whole scaled solution) for
        starting other solves of the same model."""
        if self.lap_guess is None:
            raise RaceError("this solution has no periodic lap to start other solves from")
        return WarmStart(self.lap_guess, self.model.nx, self.final.W if with_stint else None)

    @property
    def final(self) -> NlpResult:
        return self.stages[-1]

    def to_dict(self) -> dict:
        """The race in plain types: settings, result, laps, solver stages (with its fine-grid check and the
        parameter file's path: :func:`~tyrefit.race.results.summary`)."""
        from .results import summary

        return summary(self)


def solve_race(pf: FittedModel, options: RaceOptions = RaceOptions(), *, compound: Compound | str = "supersoft",
               track: Track | None = None, car: Car | None = None,
               progress: Optional[Callable[[str, int, float, float], None]] = None,
               warm: WarmStart | None = None) -> RaceSolution:
    """Minimise the race time over ``options.laps`` laps (staged, see the module docstring).

    ``progress(stage, iteration, objective, constraint_violation)`` is called at
    every IPOPT iteration.  ``warm``: the periodic lap of another solve of the same model
    (:meth:`RaceSolution.warm_start`), used instead of stages 1-2 (e.g. when solving many stint
    lengths); with its ``stint``, the race starts from that stint cut or extended to ``options.laps``
    (no pit stops) instead of from the tiled lap.
    """
    t0 = _time.perf_counter()
    comp = load_compound(compound) if isinstance(compound, str) else compound
    if car is not None:  # given here: checked against the recorded car (options.car is taken as chosen)
        race_car(pf, car)
    model = RaceModel(pf, comp, car=car if car is not None else options.car, wear=options.wear, ambient_temp=options.ambient_temp,
                      track_temp=options.track_temp, wear_scale=options.wear_scale,
                      constraints=options.constraints)
    track = track if track is not None else Track.catalunya()
    final_lap = Grid.for_step(track, options.ds, 1)
    x0 = options.initial_state(model)
    stages: list[NlpResult] = []

    def cb(stage):
        return None if progress is None else (lambda i, f, v: progress(stage, i, f, v))

    if warm is not None and warm.lap.shape[1] == final_lap.n + 1 and warm.nx == model.nx:
        W_lap = warm.lap
        lap_result = None
    else:
        coarse_lap = Grid(track, max(20, final_lap.n // options.coarse), 1)
        guess = first_guess(model, coarse_lap, x0)
        r1 = solve_nlp(model, coarse_lap, guess, x0=x0, periodic=True, settings=options.ipopt,
                       progress=cb("periodic lap, coarse grid"), label="periodic lap, coarse grid")
        stages.append(r1)
        W_lap = r1.W
        if coarse_lap.n != final_lap.n:
            capped = replace(options.ipopt, max_iter=min(options.ipopt.max_iter, WARM_LAP_MAX_ITER))
            r2 = solve_nlp(model, final_lap, interpolate(r1.W, coarse_lap, final_lap), x0=x0, periodic=True,
                           settings=capped, progress=cb("periodic lap"), label="periodic lap", warm=True)
            stages.append(r2)
            if not r2.success:  # the interpolated start can lead IPOPT astray: start afresh on the final grid
                r2 = solve_nlp(model, final_lap, first_guess(model, final_lap, x0), x0=x0, periodic=True,
                               settings=options.ipopt, progress=cb("periodic lap, fresh start"),
                               label="periodic lap, fresh start")
                stages.append(r2)
            W_lap = r2.W
        lap_result = stages[-1]
    if options.laps == 1 and options.periodic:
        if lap_result is None:
            raise RaceError("a periodic lap cannot be warm-started from another solution; pass warm=None")
        grid, final = final_lap, lap_result
    else:
        grid = Grid(track, final_lap.n, options.laps)
        if warm is not None and warm.stint is not None and not options.pit_laps and warm.nx == model.nx \
                and (warm.stint.shape[1] - 1) % final_lap.n == 0:
            guess = stretched_guess(model, warm.stint, final_lap.n, options.laps)
        else:
            guess = tiled_guess(model, W_lap, final_lap, options.laps, options.pit_laps, x0)
        # slowing each lap to its tyres' grip pays off with wear (late laps on worn tyres); without wear
        # only the cold first lap is off and the tiled speeds are the better start (docs/race.md)
        resets = options.pit_nodes(grid)
        guess = simulated_guess(model, grid, guess, x0, resets, passes=2 if model.wear else 0)
        final = solve_nlp(model, grid, guess, x0=x0, periodic=False, settings=options.ipopt,
                          progress=cb(f"{options.laps} laps"), label=f"{options.laps} laps", warm=True,
                          resets=resets, mu_strategy=options.ipopt.wear_mu_strategy if model.wear else "adaptive")
        # the reported objective: driving time, penalty and the time lost in the pits
        final = replace(final, objective=final.objective + options.pit_loss * len(resets))
        stages.append(final)
    if not final.success:
        raise RaceError(f"IPOPT did not solve the race problem ({final.status} after {final.iterations} "
                        "iterations); try a coarser grid (--grid), fewer laps or another wear scale")
    lay = model.layout
    x = final.W[:lay.nx] * lay.x_scale[:, None]
    force = final.W[lay.u] * CONTROL.scale
    wheels = model.wheels(x, force, grid.node_params(model.wear_scale))
    return RaceSolution(model, grid, options, x, force, wheels, stages, _time.perf_counter() - t0, W_lap)
