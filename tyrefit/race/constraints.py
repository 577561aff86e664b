"""Path constraints of the race problem as declared objects: a name, an expression and bounds.

A :class:`NodeConstraint` holds at every node of the race (or at the nodes its ``where``
selects): ``lower <= expression(node) <= upper``.  Its expression reads the unscaled quantities
of one node (:class:`NodeValues`: states by block, the control, the node parameters and the
per-wheel outputs of the car) and returns one expression or a list of them (one row each).
The race model stacks every constraint into the node function's output ``h``, so a declared
constraint is transcribed, differentiated, compiled and convexified like the built-in ones::

    from tyrefit.race import NodeConstraint, RaceOptions, solve_race

    cap = NodeConstraint("tread_cap", lambda n: n.x["tread"], upper=110.0)   # degC, every tyre
    sol = solve_race(pf, RaceOptions(laps=1, constraints=(cap,)))

Bounds may be a number or one per row; they and ``where`` are bounds of the compiled problem,
not part of it, so changing them does not recompile.  The built-in constraints are
:data:`FRICTION_CIRCLE` and :data:`POWER` (:data:`BUILTIN`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import RaceError

__all__ = ["NodeConstraint", "NodeValues", "FRICTION_CIRCLE", "POWER", "BUILTIN", "stack_constraints", "path_bounds"]


@dataclass(frozen=True)
class NodeValues:
    """The unscaled quantities of one node a constraint may use: ``x`` states by block (see
    :meth:`RaceLayout.split <tyrefit.race.layout.RaceLayout.split>`: ``x["v"]``, ``x["tread"][i]``),
    ``force`` [N], ``q`` node parameters by name, ``wheels`` per-wheel outputs by name (lists in
    corner order) and ``car`` (:class:`tyrefit.vehicle.Car`)."""

    x: Mapping[str, Any]
    force: Any
    q: Mapping[str, Any]
    wheels: Mapping[str, Sequence[Any]]
    car: Any


@dataclass(frozen=True)
class NodeConstraint:
    """``lower <= expression(node) <= upper`` at the nodes ``where(grid)`` selects (all without it).

    ``where(grid)``: a boolean array over the grid's nodes (``grid.s``, ``grid.distance`` and
    ``grid.lap`` locate them); between two selected nodes the constraint also holds at the
    midpoint when ``IpoptSettings(midpoints=True)``."""

    name: str
    expression: Callable[[NodeValues], Any]
    lower: float | Sequence[float] = -math.inf
    upper: float | Sequence[float] = 0.0
    where: Callable[[Any], np.ndarray] | None = None

    def rows(self, node: NodeValues) -> list:
        e = self.expression(node)
        return list(e) if isinstance(e, (list, tuple)) else [e]

    def bounds(self, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.broadcast_to(np.asarray(self.lower, float), (n_rows,)).copy()
        hi = np.broadcast_to(np.asarray(self.upper, float), (n_rows,)).copy()
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise RaceError(f"constraint {self.name!r}: its bounds must be numbers with lower <= upper, "
                            f"got {self.lower!r} and {self.upper!r}")
        return lo, hi

    def active(self, grid) -> np.ndarray:
        """Boolean (K+1,): the nodes where the constraint holds."""
        if self.where is None:
            return np.ones(grid.K + 1, dtype=bool)
        mask = np.asarray(self.where(grid), dtype=bool)
        if mask.shape != (grid.K + 1,):
            raise RaceError(f"constraint {self.name!r}: where(grid) must give one boolean per node "
                            f"({grid.K + 1}), got shape {mask.shape}")
        return mask


#: each wheel inside its friction circle: share - 1 <= 0 (the circle radius is grip(T, w) mu(Fz) Fz)
FRICTION_CIRCLE = NodeConstraint("friction_circle", lambda n: [s - 1.0 for s in n.wheels["share"]])

#: the engine's power: F v / P - 1 <= 0
POWER = NodeConstraint("power", lambda n: n.force * n.x["v"] / n.car.power - 1.0)

#: the constraints of every race model
BUILTIN = (FRICTION_CIRCLE, POWER)


def stack_constraints(constraints: Sequence[NodeConstraint], node: NodeValues) -> tuple[list, list[int]]:
    """All rows of ``constraints`` at ``node`` and the number of rows of each."""
    names = [c.name for c in constraints]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise RaceError(f"race constraints need distinct names; repeated: {', '.join(dup)}")
    rows, sizes = [], []
    for c in constraints:
        r = c.rows(node)
        if not r:
            raise RaceError(f"constraint {c.name!r}: its expression gave no rows")
        rows.extend(r)
        sizes.append(len(r))
    return rows, sizes


def path_bounds(constraints: Sequence[NodeConstraint], sizes: Sequence[int], grid,
                midpoints: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(nh, K+1)`` of the stacked rows at the nodes (``midpoints``: ``(nh, K)`` between
    them, where both ends are selected); ``-inf, inf`` where a constraint is not selected."""
    n = grid.K if midpoints else grid.K + 1
    lo_rows, hi_rows = [], []
    for c, m in zip(constraints, sizes):
        lo, hi = c.bounds(m)
        act = c.active(grid)
        if midpoints:
            act = act[:-1] & act[1:]
        lo_rows.append(np.where(act[None, :], lo[:, None], -np.inf) * np.ones((m, n)))
        hi_rows.append(np.where(act[None, :], hi[:, None], np.inf) * np.ones((m, n)))
    return np.vstack(lo_rows), np.vstack(hi_rows)
