"""Starting points of the race problem's stages.

:func:`speed_guess`: a speed profile from point-mass forward/backward passes (no tyre model),
used only to start IPOPT on the first (one-lap, coarse) problem (:func:`first_guess`).  The
car is a point mass with a friction circle ``mu (m g + downforce)`` (``mu`` a little below the
tyre's, so the guess is feasible-ish), engine power and drag.

:func:`interpolate` carries a solution to a finer grid; :func:`tiled_guess` repeats a one-lap
solution over a race (tyre states restarting at the pit stops); :func:`stretched_guess` cuts or
extends a stint of another length; :func:`simulated_guess` replaces the tyre states of a guess by a
simulation under its control and slows each lap to its grip.
"""

from __future__ import annotations

import numpy as np

from ..vehicle import Car
from .check import simulate_controls
from .grid import Grid
from .layout import CONTROL

__all__ = ["speed_guess", "first_guess", "interpolate", "tiled_guess", "stretched_guess", "simulated_guess"]

#: uniform tyre temperature of the first guess [degC]
_FIRST_GUESS_TEMP = 80.0
#: share of the friction circle the per-lap slowed guess aims at
_GUESS_MARGIN = 0.99


def speed_guess(car: Car, kappa: np.ndarray, ds: float, *, mu_share: float = 0.85, laps: int = 2) -> np.ndarray:
    """Speed [m/s] at each node of a closed lap with curvature ``kappa`` [1/m] at spacing ``ds`` [m]."""
    m, g = car.mass, car.gravity
    mu = mu_share * car.tyre.mu_nominal
    k_lift = 0.5 * car.air_density * car.cla / m   # downforce per unit mass and v^2
    k_drag = 0.5 * car.air_density * car.cda / m
    ak = np.abs(np.asarray(kappa, float))
    denom = ak - mu * k_lift
    with np.errstate(divide="ignore"):
        v_apex_sq = np.where(denom > 1e-9, mu * g / np.where(denom > 1e-9, denom, 1.0), 95.0 ** 2)
    v_sq = np.minimum(v_apex_sq, 95.0 ** 2)
    n = v_sq.size

    def a_grip(vsq, i):
        total = mu * (g + k_lift * vsq)
        lat = vsq * ak[i]
        return np.sqrt(max(total * total - lat * lat, 0.0))

    # forward (traction + power) then backward (braking), wrapped round the lap twice
    cur = v_sq.copy()
    for _ in range(laps):
        for j in range(1, n + 1):
            i0, i1 = (j - 1) % n, j % n
            v0 = max(np.sqrt(cur[i0]), 5.0)
            acc = min(a_grip(cur[i0], i0), car.power / (m * v0)) - k_drag * cur[i0]
            cur[i1] = min(cur[i1], cur[i0] + 2.0 * acc * ds)
    for _ in range(laps):
        for j in range(n - 1, -1, -1):
            i0, i1 = j % n, (j + 1) % n
            dec = a_grip(cur[i1], i1) + k_drag * cur[i1]
            cur[i0] = min(cur[i0], cur[i1] + 2.0 * dec * ds)
    return np.sqrt(np.maximum(cur, 25.0))


def first_guess(model, grid: Grid, x0: np.ndarray) -> np.ndarray:
    """Scaled variables (nv, K+1) of a periodic lap: the point-mass speed profile, its time, uniform
    tyre temperatures, the wear of ``x0`` and the force that drives the profile."""
    lay = model.layout
    v = speed_guess(model.car, grid.kappa[:-1], grid.ds)
    v = np.append(v, v[0])
    G = np.zeros((lay.nv, grid.K + 1))
    sc = lay.x_scale
    iv, it = lay.index("v"), lay.index("t")
    G[iv] = v / sc[iv]
    t = np.concatenate([[0.0], np.cumsum(grid.ds * 0.5 * (1 / v[1:] + 1 / v[:-1]))])
    G[it] = t / sc[it]
    for i in lay.temperature_rows:
        G[i] = _FIRST_GUESS_TEMP / sc[i]
    for i in lay.rows("wear"):
        G[i] = x0[i] / sc[i]
    dv = np.gradient(v, grid.ds)
    G[lay.u] = (model.car.mass * v * dv + model.smooth_car.drag(v)) / CONTROL.scale
    return G


def interpolate(W: np.ndarray, src: Grid, dst: Grid) -> np.ndarray:
    return np.vstack([np.interp(dst.s, src.s, row) for row in W])


def _tile(model, W: np.ndarray, lap_grid: Grid | None, laps: int, x0: np.ndarray, *,
          n: int | None = None) -> np.ndarray:
    """Repeat a one-lap solution ``laps`` times (``n`` nodes, default ``lap_grid.n``): time and wear
    accumulate from ``x0``'s wear, the rest repeats."""
    lay = model.layout
    n = lap_grid.n if n is None else n
    out = np.empty((W.shape[0], n * laps + 1))
    sc = lay.x_scale
    it = lay.index("t")
    wears = lay.rows("wear")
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


def tiled_guess(model, W_lap: np.ndarray, lap_grid: Grid, laps: int, pit_laps, x0) -> np.ndarray:
    """A one-lap solution tiled over ``laps`` laps, with the tyre states restarting after each pit stop."""
    out = _tile(model, W_lap, lap_grid, laps, x0)
    n = lap_grid.n
    rows = model.layout.tyre_rows
    bounds = [0, *sorted(pit_laps), laps]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a:
            out[rows, a * n:b * n + 1] = out[rows, 0:(b - a) * n + 1]
    return out


def stretched_guess(model, W: np.ndarray, n: int, laps: int) -> np.ndarray:
    """A stint of ``laps`` laps from a solved stint ``W`` (scaled, ``n`` nodes per lap) of another length:
    its first ``laps`` laps, or all of it followed by its last lap repeated (time and wear going on)."""
    have = (W.shape[1] - 1) // n
    if laps <= have:
        return W[:, :laps * n + 1].copy()
    lay = model.layout
    it = lay.index("t")
    last = W[:, (have - 1) * n:].copy()
    last[it] -= last[it, 0]
    extra = _tile(model, last, None, laps - have, W[:lay.nx, -1] * lay.x_scale, n=n)
    extra[it] += W[it, -1]
    return np.hstack([W[:, :-1], extra])


def simulated_guess(model, grid: Grid, guess: np.ndarray, x0: np.ndarray, resets, passes: int = 0) -> np.ndarray:
    """The tiled guess with its tyre states replaced by a simulation from the initial state under the
    tiled control (so the guess satisfies the tyre dynamics), and each lap slowed to the grip its
    tyres have: a cold first lap or worn tyres late in a stint would otherwise start IPOPT far
    outside the friction circles.  Per lap, speed is scaled by ``c`` and the control by ``c^2``
    with ``c^2 = margin / (largest share of a friction circle in the lap)`` -- for the quasi-static
    car, forces and downforce all scale with ``v^2`` -- and the tyre states are simulated again
    (``passes`` times).  Falls back to the tiled guess if a simulation leaves the temperature bounds."""
    lay = model.layout
    sc = lay.x_scale
    out = guess.copy()
    n, laps = grid.n, grid.laps
    iv, it, iu = lay.index("v"), lay.index("t"), lay.u
    tyre, temps = lay.tyre_rows, lay.temperature_rows
    lo, hi = lay.x_bounds()
    for p in range(passes + 1):
        start = x0.copy()
        start[iv] = out[iv, 0] * sc[iv]
        start[it] = 0.0
        X = simulate_controls(model, grid, start, out[iu] * CONTROL.scale, resets)
        T = X[temps]
        if not (np.all(np.isfinite(X)) and np.all(T > lo[temps, None]) and np.all(T < hi[temps, None])):
            return guess if p == 0 else out
        out[tyre] = X[tyre] / sc[tyre, None]
        if p == passes:
            break
        x = out[:lay.nx] * sc[:, None]
        share = model.wheels(x, out[iu] * CONTROL.scale, grid.node_params(model.wear_scale))["share"].max(axis=0)
        c2 = np.ones(grid.K + 1)
        for j in range(laps):
            sl = slice(j * n, (j + 1) * n + (1 if j == laps - 1 else 0))
            c2[sl] = min(1.0, _GUESS_MARGIN / max(float(share[sl].max()), 1e-9))
        if np.all(c2 >= 1.0):
            break
        out[iv] *= np.sqrt(c2)
        out[iu] *= c2
        v = out[iv] * sc[iv]
        dt = grid.ds * 0.5 * (1.0 / v[1:] + 1.0 / v[:-1])
        out[it] = np.concatenate([[0.0], np.cumsum(dt)]) / sc[it]
    return out
