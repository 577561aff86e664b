"""Staged solution of the N-lap race problem, and its result.

Stages (each warm-starts the next):

1. one periodic lap on a grid ``coarse`` times coarser than the final one,
   started from a point-mass speed profile and uniform temperatures;
2. the same periodic lap on the final grid (linear interpolation of stage 1);
3. the race: stage 2 tiled ``laps`` times (wear tiled as the lap's wear
   profile plus the wear of the laps before), with the given initial
   temperatures and wear.

``laps=1`` with ``periodic=True`` stops after stage 2 (a "flying" lap whose
tyres are in thermal equilibrium with the lap).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional

import numpy as np

from ..io.schema import CORNERS
from ..model.grip import Compound, load_compound
from ..params import ParamsFile
from ..synth.track import Track
from ..synth.vehicle import Car
from .errors import RaceError
from .guess import speed_guess
from .model import F_SCALE, RaceModel
from .ocp import Grid, IpoptSettings, NlpResult, solve_nlp

__all__ = ["RaceOptions", "RaceSolution", "solve_race"]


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
    costing ``pit_loss`` [s] (one compound for the whole race).
    """

    laps: int = 15
    ds: float = 5.0
    tread0: float | Mapping[str, float] = 60.0
    carcass0: float | Mapping[str, float] = 60.0
    wear0: float | Mapping[str, float] = 0.0
    wear: bool = True
    wear_scale: float = 1.0
    ambient_temp: float = 25.0
    track_temp: float = 35.0
    coarse: int = 2
    periodic: bool = False
    pit_laps: tuple[int, ...] = ()
    pit_loss: float = 0.0
    ipopt: IpoptSettings = field(default_factory=IpoptSettings)

    def __post_init__(self) -> None:
        if not (isinstance(self.laps, int) and 1 <= self.laps <= 200):
            raise RaceError(f"laps must be a whole number from 1 to 200, got {self.laps!r}")
        if not (np.isfinite(self.ds) and 0.5 <= self.ds <= 50.0):
            raise RaceError(f"the grid step must be between 0.5 and 50 m, got {self.ds!r}")
        if not (np.isfinite(self.wear_scale) and self.wear_scale >= 0):
            raise RaceError(f"the wear scale must be a number >= 0, got {self.wear_scale!r}")
        if not (isinstance(self.coarse, int) and self.coarse >= 1):
            raise RaceError(f"coarse must be a whole number >= 1, got {self.coarse!r}")
        bad = [p for p in self.pit_laps if not (isinstance(p, int) and 1 <= p < self.laps)]
        if bad or len(set(self.pit_laps)) != len(self.pit_laps):
            raise RaceError(f"pit laps must be distinct whole laps from 1 to {self.laps - 1}, got {self.pit_laps!r}")
        if not (np.isfinite(self.pit_loss) and self.pit_loss >= 0):
            raise RaceError(f"the pit loss must be a number of seconds >= 0, got {self.pit_loss!r}")
        for name in ("tread0", "carcass0", "wear0"):
            for c in CORNERS:
                v = self.corner_value(name, c)
                lo, hi = (-1.0, 50.0) if name == "wear0" else (-20.0, 250.0)
                if not (np.isfinite(v) and lo <= v <= hi):
                    raise RaceError(f"{name} for {c} must be in [{lo}, {hi}], got {v!r}")

    def corner_value(self, name: str, corner: str) -> float:
        v = getattr(self, name)
        if isinstance(v, Mapping):
            if corner not in v:
                raise RaceError(f"{name} has no value for corner {corner}")
            return float(v[corner])
        return float(v)


@dataclass
class RaceSolution:
    """The optimal race: node values on the final grid, lap times, and the solver's record."""

    model: RaceModel
    grid: Grid
    options: RaceOptions
    x: np.ndarray          #: unscaled states (nx, K+1)
    force: np.ndarray      #: control F [N] (K+1)
    wheels: dict           #: per-wheel diagnostics name -> (4, K+1)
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

    @property
    def final(self) -> NlpResult:
        return self.stages[-1]


def _initial_state(model: RaceModel, opts: RaceOptions) -> np.ndarray:
    x0 = np.zeros(model.nx)
    for c in CORNERS:
        x0[model.index(f"tread_{c}")] = opts.corner_value("tread0", c)
        x0[model.index(f"carcass_{c}")] = opts.corner_value("carcass0", c)
        if model.wear:
            x0[model.index(f"wear_{c}")] = opts.corner_value("wear0", c)
    return x0


def _first_guess(model: RaceModel, grid: Grid, x0: np.ndarray) -> np.ndarray:
    v = speed_guess(model.car, grid.kappa[:-1], grid.ds)
    v = np.append(v, v[0])
    G = np.zeros((model.nx + 1, grid.K + 1))
    sc = model.x_scale
    G[0] = v / sc[0]
    t = np.concatenate([[0.0], np.cumsum(grid.ds * 0.5 * (1 / v[1:] + 1 / v[:-1]))])
    G[1] = t / sc[1]
    for c in CORNERS:
        for k in ("tread", "carcass"):
            i = model.index(f"{k}_{c}")
            G[i] = 80.0 / sc[i]
        if model.wear:
            i = model.index(f"wear_{c}")
            G[i] = x0[i] / sc[i]
    dv = np.gradient(v, grid.ds)
    G[-1] = (model.car.mass * v * dv + model.smooth_car.drag(v)) / F_SCALE
    return G


def _interpolate(W: np.ndarray, src: Grid, dst: Grid) -> np.ndarray:
    return np.vstack([np.interp(dst.s, src.s, row) for row in W])


def _tile(model: RaceModel, W: np.ndarray, lap_grid: Grid, laps: int, x0: np.ndarray) -> np.ndarray:
    """Repeat a one-lap solution ``laps`` times: time and wear accumulate, the rest repeats."""
    n = lap_grid.n
    nv = W.shape[0]
    out = np.empty((nv, n * laps + 1))
    sc = model.x_scale
    it = model.index("t")
    wears = [model.index(f"wear_{c}") for c in CORNERS] if model.wear else []
    for j in range(laps):
        block = W[:, :n].copy()
        block[it] += j * (W[it, n] - W[it, 0])
        for i in wears:
            block[i] = x0[i] / sc[i] + (W[i, :n] - W[i, 0]) + j * (W[i, n] - W[i, 0])
        out[:, j * n:(j + 1) * n] = block
    out[:, -1] = W[:, n]
    out[it, -1] = laps * (W[it, n] - W[it, 0])
    for i in wears:
        out[i, -1] = x0[i] / sc[i] + laps * (W[i, n] - W[i, 0])
    return out


def _tile_stints(model: RaceModel, W_lap: np.ndarray, lap_grid: Grid, laps: int, pit_laps, x0) -> np.ndarray:
    """The tiled guess, with the tyre states restarting after each pit stop."""
    out = _tile(model, W_lap, lap_grid, laps, x0)
    n = lap_grid.n
    rows = [model.index(f"{k}_{c}") for k in ("tread", "carcass", "wear") for c in CORNERS
            if k != "wear" or model.wear]
    bounds = [0, *sorted(pit_laps), laps]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a:
            out[rows, a * n:b * n + 1] = out[rows, 0:(b - a) * n + 1]
    return out


#: share of the friction circle the per-lap slowed guess aims at
_GUESS_MARGIN = 0.99


def _simulated_guess(model: RaceModel, grid: Grid, guess: np.ndarray, x0: np.ndarray, resets,
                     passes: int = 0) -> np.ndarray:
    """The tiled guess with its tyre states replaced by a simulation from the initial state under the
    tiled control (so the guess satisfies the tyre dynamics), and each lap slowed to the grip its
    tyres have: a cold first lap or worn tyres late in a stint would otherwise start IPOPT far
    outside the friction circles (up to 30 % on a 15-lap stint with wear).  Per lap, speed is
    scaled by ``c`` and the control by ``c^2`` with ``c^2 = margin / (largest share of a friction
    circle in the lap)`` -- for the quasi-static car, forces and downforce all scale with ``v^2`` --
    and the tyre states are simulated again (``passes`` times).  Falls back to the tiled guess if
    a simulation leaves the bounds."""
    from .check import simulate_controls

    sc = model.x_scale
    out = guess.copy()
    n, laps = grid.n, grid.laps
    it = model.index("t")
    tyre = slice(2, model.nx)
    i_share = list(model.diagnostic_names).index("share")
    for p in range(passes + 1):
        start = x0.copy()
        start[0] = out[0, 0] * sc[0]
        start[1] = 0.0
        X = simulate_controls(model, grid, start, out[-1] * F_SCALE, resets)
        T = X[2:10]
        if not (np.all(np.isfinite(X)) and T.min() > -20.0 and T.max() < 300.0):
            return guess if p == 0 else out
        out[tyre] = X[tyre] / sc[tyre, None]
        if p == passes:
            break
        x = out[:-1] * sc[:, None]
        rows, _ = model.diagnostics_function.map(grid.K + 1)(x, out[-1][None, :] * F_SCALE,
                                                             grid.node_params(model.wear_scale))
        share = np.asarray(rows)[4 * i_share:4 * i_share + 4].max(axis=0)
        c2 = np.ones(grid.K + 1)
        for j in range(laps):
            sl = slice(j * n, (j + 1) * n + (1 if j == laps - 1 else 0))
            c2[sl] = min(1.0, _GUESS_MARGIN / max(float(share[sl].max()), 1e-9))
        if np.all(c2 >= 1.0):
            break
        out[0] *= np.sqrt(c2)
        out[-1] *= c2
        v = out[0] * sc[0]
        dt = grid.ds * 0.5 * (1.0 / v[1:] + 1.0 / v[:-1])
        out[it] = np.concatenate([[0.0], np.cumsum(dt)]) / sc[it]
    return out


def solve_race(pf: ParamsFile, options: RaceOptions = RaceOptions(), *, compound: Compound | str = "supersoft",
               track: Track | None = None, car: Car | None = None,
               progress: Optional[Callable[[str, int, float, float], None]] = None,
               warm: "RaceSolution | None" = None) -> RaceSolution:
    """Minimise the race time over ``options.laps`` laps (staged, see the module docstring).

    ``progress(stage, iteration, objective, constraint_violation)`` is called at
    every IPOPT iteration.  ``warm``: a solution of the same model whose first
    lap is used instead of stages 1-2 (e.g. when solving many stint lengths).
    """
    t0 = _time.perf_counter()
    comp = load_compound(compound) if isinstance(compound, str) else compound
    model = RaceModel(pf, comp, car=car, wear=options.wear, ambient_temp=options.ambient_temp,
                      track_temp=options.track_temp, wear_scale=options.wear_scale)
    track = track if track is not None else Track.catalunya()
    final_lap = Grid.for_step(track, options.ds, 1)
    x0 = _initial_state(model, options)
    stages: list[NlpResult] = []

    def cb(stage):
        return None if progress is None else (lambda i, f, v: progress(stage, i, f, v))

    if warm is not None and warm.lap_guess is not None and warm.lap_guess.shape[1] == final_lap.n + 1 \
            and warm.model.nx == model.nx:
        W_lap = warm.lap_guess
        lap_result = None
    else:
        coarse_lap = Grid(track, max(20, final_lap.n // options.coarse), 1)
        guess = _first_guess(model, coarse_lap, x0)
        r1 = solve_nlp(model, coarse_lap, guess, x0=x0, periodic=True, settings=options.ipopt,
                       progress=cb("periodic lap, coarse grid"), label="periodic lap, coarse grid")
        stages.append(r1)
        W_lap = r1.W
        if coarse_lap.n != final_lap.n:
            r2 = solve_nlp(model, final_lap, _interpolate(r1.W, coarse_lap, final_lap), x0=x0, periodic=True,
                           settings=options.ipopt, progress=cb("periodic lap"), label="periodic lap", warm=True)
            stages.append(r2)
            W_lap = r2.W
        lap_result = stages[-1]
    if options.laps == 1 and options.periodic:
        if lap_result is None:
            raise RaceError("a periodic lap cannot be warm-started from another solution; pass warm=None")
        grid, final = final_lap, lap_result
    else:
        grid = Grid(track, final_lap.n, options.laps)
        guess = _tile_stints(model, W_lap, final_lap, options.laps, options.pit_laps, x0)
        # slowing each lap to its tyres' grip pays off with wear (late laps on worn tyres: an 8-lap stint
        # at 25 m takes 67 instead of 110 iterations); without wear only the cold first lap is off and the
        # tiled speeds are the better start (15 laps at 10 m: 45 against 113 iterations)
        resets = tuple(p * grid.n for p in options.pit_laps)
        guess = _simulated_guess(model, grid, guess, x0, resets, passes=2 if model.wear else 0)
        final = solve_nlp(model, grid, guess, x0=x0, periodic=False, settings=options.ipopt,
                          progress=cb(f"{options.laps} laps"), label=f"{options.laps} laps", warm=True,
                          resets=resets, pit_loss=options.pit_loss,
                          mu_strategy=options.ipopt.wear_mu_strategy if model.wear else "adaptive")
        stages.append(final)
    if not final.success:
        raise RaceError(f"IPOPT did not solve the race problem ({final.status} after {final.iterations} "
                        "iterations); try a coarser grid (--grid), fewer laps or another wear scale")
    x = final.W[:-1] * model.x_scale[:, None]
    force = final.W[-1] * F_SCALE
    wheels = _diagnostics(model, grid, x, force)
    return RaceSolution(model, grid, options, x, force, wheels, stages, _time.perf_counter() - t0, W_lap)


def _diagnostics(model: RaceModel, grid: Grid, x: np.ndarray, force: np.ndarray) -> dict:
    fn = model.diagnostics_function.map(x.shape[1])
    rows, _ = fn(x, force[None, :], grid.node_params(model.wear_scale))
    rows = np.asarray(rows)
    return {name: rows[4 * i:4 * i + 4] for i, name in enumerate(model.diagnostic_names)}
