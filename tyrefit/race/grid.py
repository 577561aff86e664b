"""The arc-length grid of the race problem: nodes along the laps, and the node parameters there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vehicle import Track
from .errors import RaceError
from .layout import NODE_PARAMS

__all__ = ["Grid"]


@dataclass(frozen=True, eq=False)
class Grid:
    """Nodes ``k = 0..K`` (``K = n * laps``) along ``laps`` laps of ``track``."""

    track: Track
    n: int
    laps: int

    @classmethod
    def for_step(cls, track: Track, ds: float, laps: int) -> "Grid":
        if not (np.isfinite(ds) and ds > 0):
            raise RaceError(f"grid step must be a positive number of metres, got {ds!r}")
        n = int(round(track.length / ds))
        if n < 20:
            raise RaceError(f"a grid step of {ds} m leaves {n} nodes on a {track.length:.0f} m lap; use <= "
                            f"{track.length / 20:.0f} m")
        return cls(track, n, int(laps))

    @property
    def ds(self) -> float:
        return self.track.length / self.n

    @property
    def K(self) -> int:
        return self.n * self.laps

    @property
    def s(self) -> np.ndarray:
        """Distance from the start of the race [m] at each node."""
        return np.arange(self.K + 1) * self.ds

    @property
    def lap(self) -> np.ndarray:
        """Lap number (from 1) of each node; the last node ends the last lap."""
        k = np.arange(self.K + 1)
        return np.minimum(k // self.n, self.laps - 1) + 1

    @property
    def distance(self) -> np.ndarray:
        """Distance into the lap [m]."""
        return self.s - (self.lap - 1) * self.track.length

    @property
    def kappa(self) -> np.ndarray:
        """Track curvature at the nodes [1/m]."""
        return self.track.curvature_at(self.s)

    def _params(self, s: np.ndarray, distance: np.ndarray, lap: np.ndarray, wear_scale: float) -> np.ndarray:
        values = {"kappa": self.track.curvature_at(s), "distance": distance, "lap": lap.astype(float),
                  "wear_scale": np.full(s.size, wear_scale)}
        return np.vstack([values[name] for name in NODE_PARAMS])

    def node_params(self, wear_scale: float = 1.0) -> np.ndarray:
        """(nq, K+1): the node parameters (:data:`tyrefit.race.layout.NODE_PARAMS`) at the nodes."""
        return self._params(self.s, self.distance, self.lap, wear_scale)

    def midpoint_params(self, wear_scale: float = 1.0) -> np.ndarray:
        """(nq, K): the node parameters halfway between the nodes -- curvature and distance at
        ``s + ds/2``, the lap of the interval's start."""
        h = 0.5 * self.ds
        return self._params(self.s[:-1] + h, self.distance[:-1] + h, self.lap[:-1], wear_scale)

    def refined(self, factor: int) -> "Grid":
        return Grid(self.track, self.n * int(factor), self.laps)
