"""Race plans from stint times known at some lengths: estimates, bounds and the best split.

A compound's stint time ``T(L)`` (the optimal ``L``-lap stint on new tyres) is known exactly at the
solved lengths.  In between and beyond, :class:`StintCurve` gives

* an **estimate**: the shape-preserving cubic (PCHIP) through the solved points, and beyond the
  longest solved stint the straight line through its last two points;
* **bounds** that hold when ``T`` is convex in ``L`` -- each lap of a longer stint is driven on
  older tyres, so the time a stint gains by one lap grows with its length (``T(L+1) - T(L)``
  increasing).  Between two solved lengths the chord is an upper bound and the neighbouring
  chords, extended, are lower bounds; beyond the longest solved stint the last chord extended is a
  lower bound and there is no upper bound.

:func:`best_split` finds the fastest plan by dynamic programming over laps covered, stints used and
compounds used (the order of the stints does not change the race time: each starts on new tyres),
so any number of stops costs ``O(R^2 * stops * compounds)``, not the number of splits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping

import numpy as np
from scipy.interpolate import PchipInterpolator

__all__ = ["StintCurve", "Plan", "best_split"]


@dataclass(frozen=True)
class StintCurve:
    """One compound's stint times: the lengths solved, and what follows from them for any length."""

    compound: str
    solved: Mapping[int, float]                       #: stint length -> driving time [s]
    lap_times: Mapping[int, np.ndarray] = field(default_factory=dict)  #: stint length -> its lap times [s]
    failed: frozenset = frozenset()                    #: lengths whose solve failed (no plan uses them)

    @property
    def lengths(self) -> np.ndarray:
        """The solved lengths, shortest first [laps]."""
        return np.array(sorted(self.solved), float)

    @property
    def times(self) -> np.ndarray:
        """The driving time of each solved length, in the order of :attr:`lengths` [s]."""
        return np.array([self.solved[int(v)] for v in self.lengths], float)

    def mean_lap(self) -> np.ndarray:
        return self.times / self.lengths

    def bounds(self, race_laps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(estimate, lower, upper)``, each of length ``race_laps + 1`` indexed by the stint length
        (index 0 unused, inf); beyond the longest solved stint the last chord extended is both the
        estimate and the lower bound; lengths below the shortest solved one and failed lengths are inf."""
        R = race_laps
        est, lo, hi = (np.full(R + 1, math.inf) for _ in range(3))
        L, T = self.lengths, self.times
        if L.size == 0:
            return est, lo, hi
        Ls = np.arange(R + 1, dtype=float)
        inside = (Ls >= L[0]) & (Ls <= L[-1])
        if L.size > 1:
            est[inside] = PchipInterpolator(L, T)(Ls[inside])
            hi[inside] = np.interp(Ls[inside], L, T)
            slope = np.diff(T) / np.diff(L)
            low = np.full(R + 1, -math.inf)
            for i in range(L.size - 1):
                seg = (Ls > L[i]) & (Ls < L[i + 1])
                if i > 0:    # the chord on the left, extended to the right
                    low[seg] = np.maximum(low[seg], T[i] + slope[i - 1] * (Ls[seg] - L[i]))
                if i + 2 < L.size:  # the chord on the right, extended to the left
                    low[seg] = np.maximum(low[seg], T[i + 1] - slope[i + 1] * (L[i + 1] - Ls[seg]))
            lo[inside] = np.minimum(low[inside], hi[inside])
            beyond = Ls > L[-1]
            est[beyond] = lo[beyond] = T[-1] + slope[-1] * (Ls[beyond] - L[-1])
        for i, t in zip(L.astype(int), T):
            if i <= R:
                est[i] = lo[i] = hi[i] = t
        for f in self.failed:
            if 1 <= f <= R:
                est[f] = lo[f] = hi[f] = math.inf
        est[0] = lo[0] = hi[0] = math.inf
        return est, lo, hi

    def array(self, race_laps: int) -> np.ndarray:
        """Stint time for ``0..race_laps`` laps: the solved ones and the shape-preserving cubic through
        them in between; inf outside the solved range (no plan leans on an extrapolation)."""
        out = np.full(race_laps + 1, math.inf)
        est = self._within
        n = min(race_laps + 1, est.size)
        out[:n] = est[:n]
        return out

    def time(self, laps: int) -> float:
        """Stint time for ``laps`` laps (interpolated between the solved lengths; inf beyond them)."""
        est = self._within
        return float(est[int(laps)]) if 0 <= laps < est.size else math.inf

    @cached_property
    def _within(self) -> np.ndarray:
        return self.bounds(int(self.lengths[-1]))[0] if self.solved else np.full(1, math.inf)


@dataclass(frozen=True)
class Plan:
    """A race plan: stints (compound, laps) in order, the pit laps, and the race time (stints plus stops)."""

    stints: tuple[tuple[str, int], ...]
    race_time: float
    pit_loss: float

    @property
    def stops(self) -> int:
        return len(self.stints) - 1

    @property
    def pit_laps(self) -> tuple[int, ...]:
        return tuple(int(v) for v in np.cumsum([n for _, n in self.stints])[:-1])

    def describe(self) -> str:
        parts = " + ".join(f"{n} {c}" for c, n in self.stints)
        pits = ", ".join(str(p) for p in self.pit_laps) or "none"
        return f"{parts} (pit after lap {pits}): {self.race_time:.3f} s"


def best_split(times: Mapping[str, np.ndarray], race_laps: int, pit_loss: float, *, max_stops: int,
               two_compounds: bool = False, stops: int | None = None,
               open_: Mapping[str, np.ndarray] | None = None) -> Plan | None:
    """The fastest split of ``race_laps`` laps into stints with up to ``max_stops`` stops (exactly
    ``stops`` if given), ``times[c][L]`` the time of an ``L``-lap stint on compound ``c`` (inf: not
    possible).  ``two_compounds``: use at least two compounds.  ``open_[c][L]`` (booleans): only
    plans with at least one such stint count (the search for a plan that an unsolved stint could
    still make the fastest).  None when no plan is possible."""
    names = list(times)
    R, C = race_laps, len(names)
    flag = 2 if open_ is not None else 1
    masks = 1 << C
    # F[k][n, m, f]: best time covering n laps with k stints, compounds used m, an open stint used f
    INF = math.inf
    F = np.full((R + 1, masks, flag), INF)
    F[0, 0, 0] = 0.0
    back: list[np.ndarray] = []
    results: list[tuple[float, int, int, int]] = []
    top = max_stops + 1 if stops is None else stops + 1
    tab = np.stack([np.asarray(times[c], float)[:R + 1] for c in names])          # (C, R+1)
    opn = (np.stack([np.asarray(open_[c], bool)[:R + 1] for c in names]) if open_ is not None
           else np.zeros((C, R + 1), bool))
    for k in range(1, top + 1):
        G = np.full_like(F, INF)
        arg = np.zeros(F.shape + (3,), dtype=np.int64)  # (compound, stint laps, previous mask*flag+f)
        for n in range(1, R + 1):
            L = np.arange(1, n + 1)
            prev = F[n - L]                                      # (len L, masks, flag)
            for ci in range(C):
                t = tab[ci, L]                                   # (len L,)
                bit = 1 << ci
                for m in range(masks):
                    for f in range(flag):
                        cand = prev[:, m, f] + t
                        if not np.isfinite(cand).any():
                            continue
                        if flag == 2:
                            f_new = np.where(opn[ci, L], 1, f)
                        else:
                            f_new = np.zeros(L.size, int)
                        m_new = m | bit
                        for fn in range(flag):
                            sel = np.where(f_new == fn, cand, INF)
                            j = int(np.argmin(sel))
                            if sel[j] < G[n, m_new, fn]:
                                G[n, m_new, fn] = sel[j]
                                arg[n, m_new, fn] = (ci, L[j], m * flag + f)
        F = G
        back.append(arg)
        if stops is None or k == top:
            for m in range(masks):
                if two_compounds and bin(m).count("1") < 2:
                    continue
                f = flag - 1
                if math.isfinite(F[R, m, f]):
                    results.append((F[R, m, f] + (k - 1) * pit_loss, k, m, f))
    if not results:
        return None
    total, k, m, f = min(results)
    stints, n = [], R
    for level in range(k - 1, -1, -1):
        ci, L, pm = back[level][n, m, f]
        stints.append((names[ci], int(L)))
        n, m, f = n - int(L), int(pm) // flag, int(pm) % flag
    order = {c: i for i, c in enumerate(names)}
    stints.sort(key=lambda s: (order[s[0]], -s[1]))
    return Plan(tuple(stints), float(total), float(pit_loss))
