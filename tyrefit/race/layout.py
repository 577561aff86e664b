"""The shape of the race problem, declared once: state blocks, control, node parameters, per-wheel outputs.

Every module that builds, solves, checks or reports the optimal control problem reads its
positions from a :class:`RaceLayout` instead of counting rows itself -- the generated C of
:mod:`.hessian` included (its node stride is :attr:`RaceLayout.nq`).

States, in this order (scaled by ``scale`` in the optimiser, bounded by ``lower``/``upper``)::

    v [m/s], t [s], tread FL..RR [degC], carcass FL..RR [degC], wear FL..RR [mm]

(the wear block is left out when wear is switched off).  Control: the total longitudinal tyre
force ``F`` [N].  Node parameters (known at every node, not optimised): :data:`NODE_PARAMS`.
Per-wheel outputs of the model (rows of :attr:`RaceModel.diagnostics_function`, one row per
corner each): :data:`WHEEL_OUTPUTS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from ..io.schema import CORNERS

__all__ = ["Block", "RaceLayout", "NODE_PARAMS", "WHEEL_OUTPUTS", "STATE_BLOCKS", "CONTROL"]


@dataclass(frozen=True)
class Block:
    """A block of optimisation variables: one value, or one per corner (``per_wheel``).

    ``scale``: the optimiser works on ``value / scale`` (of order 1); ``lower``, ``upper``: bounds
    of the unscaled value at every node; ``tyre``: the block belongs to the tyres and restarts from
    the initial state when new tyres are fitted (a pit stop)."""

    name: str
    unit: str
    scale: float
    lower: float = -math.inf
    upper: float = math.inf
    per_wheel: bool = False
    tyre: bool = False

    @property
    def size(self) -> int:
        return len(CORNERS) if self.per_wheel else 1

    @property
    def names(self) -> list[str]:
        return [f"{self.name}_{c}" for c in CORNERS] if self.per_wheel else [self.name]


#: the state blocks, in order (``wear`` only with wear)
STATE_BLOCKS = (
    Block("v", "m/s", 50.0, 5.0, 110.0),
    Block("t", "s", 100.0, 0.0),
    Block("tread", "degC", 100.0, -20.0, 300.0, per_wheel=True, tyre=True),
    Block("carcass", "degC", 100.0, -20.0, 300.0, per_wheel=True, tyre=True),
    Block("wear", "mm", 1.0, -1.0, per_wheel=True, tyre=True),
)

#: the control: total longitudinal tyre force (> 0 drive, < 0 brake)
CONTROL = Block("F", "N", 1.0e4, -9.0e4, 3.0e4)

#: node parameters: curvature [1/m], distance into the lap [m], lap number (from 1), factor on the
#: wear rate (a parameter, so that one compiled problem serves every wear scale)
NODE_PARAMS = ("kappa", "distance", "lap", "wear_scale")

#: per-wheel outputs of the race model, one row per corner each
WHEEL_OUTPUTS = ("fz", "fx", "fy", "slip_angle", "slip_ratio", "wheel_vx", "share", "grip", "q_frict")

#: the temperature blocks (fixed to the initial state, or periodic, at the start)
TEMPERATURES = ("tread", "carcass")


@dataclass(frozen=True)
class RaceLayout:
    """Positions of the states, node parameters and per-wheel outputs of a race model."""

    wear: bool = True

    # ------------------------------------------------------------------ states
    @cached_property
    def blocks(self) -> tuple[Block, ...]:
        return tuple(b for b in STATE_BLOCKS if b.name != "wear" or self.wear)

    @cached_property
    def state_names(self) -> list[str]:
        return [n for b in self.blocks for n in b.names]

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nv(self) -> int:
        """Variables per node: the states, then the control."""
        return self.nx + 1

    @property
    def u(self) -> int:
        """Row of the control among a node's variables."""
        return self.nx

    @property
    def nq(self) -> int:
        return len(NODE_PARAMS)

    @property
    def nw(self) -> int:
        return len(CORNERS)

    def has(self, block: str) -> bool:
        return any(b.name == block for b in self.blocks)

    def slice(self, block: str) -> slice:
        """Rows of ``block`` among the states."""
        start = 0
        for b in self.blocks:
            if b.name == block:
                return slice(start, start + b.size)
            start += b.size
        raise KeyError(f"the race model has no state block {block!r} (it has {[b.name for b in self.blocks]})")

    def index(self, name: str) -> int:
        """Row of one state, e.g. ``"v"`` or ``"tread_FL"``."""
        return self.state_names.index(name)

    def rows(self, *blocks: str) -> list[int]:
        """Rows of the given blocks, in the order given (blocks the layout lacks are skipped)."""
        out: list[int] = []
        for name in blocks:
            if self.has(name):
                s = self.slice(name)
                out.extend(range(s.start, s.stop))
        return out

    @cached_property
    def tyre_rows(self) -> list[int]:
        """Rows that restart from the initial state at a pit stop."""
        return self.rows(*(b.name for b in self.blocks if b.tyre))

    @cached_property
    def tyre_column(self) -> np.ndarray:
        """(nx, 1): 1 in the rows of :attr:`tyre_rows`, 0 elsewhere."""
        col = np.zeros((self.nx, 1))
        col[self.tyre_rows] = 1.0
        return col

    @cached_property
    def temperature_rows(self) -> list[int]:
        return self.rows(*TEMPERATURES)

    @cached_property
    def x_scale(self) -> np.ndarray:
        return np.array([b.scale for b in self.blocks for _ in range(b.size)], dtype=float)

    def x_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Unscaled lower and upper bounds of the states."""
        lo = np.array([b.lower for b in self.blocks for _ in range(b.size)], dtype=float)
        hi = np.array([b.upper for b in self.blocks for _ in range(b.size)], dtype=float)
        return lo, hi

    def split(self, x) -> dict:
        """A state vector (symbolic or numeric) by block: scalars for single blocks, lists of one
        entry per corner for per-wheel blocks."""
        out = {}
        for b in self.blocks:
            s = self.slice(b.name)
            out[b.name] = [x[i] for i in range(s.start, s.stop)] if b.per_wheel else x[s.start]
        return out

    def stack(self, values: Mapping[str, object]) -> list:
        """The inverse of :meth:`split`: a flat list in state order from values by block."""
        out: list = []
        for b in self.blocks:
            v = values[b.name]
            out.extend(v if b.per_wheel else [v])
        return out

    # ------------------------------------------------------------------ node parameters
    @staticmethod
    def params(q) -> dict:
        """The node parameters (a vector, or the rows of an array) by name."""
        return {n: q[i] for i, n in enumerate(NODE_PARAMS)}

    # ------------------------------------------------------------------ per-wheel outputs
    def wheel_rows(self, name: str) -> slice:
        """Rows of the per-wheel output ``name`` in the stacked diagnostics."""
        i = WHEEL_OUTPUTS.index(name)
        return slice(self.nw * i, self.nw * (i + 1))

    def unstack_wheels(self, rows: np.ndarray, names: Sequence[str] = WHEEL_OUTPUTS) -> dict:
        """Stacked diagnostics rows -> ``{name: (corners, nodes)}``."""
        rows = np.asarray(rows)
        return {n: rows[self.wheel_rows(n)] for n in names}
