"""The CasADi symbols a model is built from, and the lookups a term uses to reach them.

A term asks for an input, a parameter or a constant by name (``ctx.u``, ``ctx.p``, ``ctx.c``); the
lookups here give the symbol, declare an input the first time it is used, and refuse an unknown name
with the names that exist.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import casadi as ca

from ..exceptions import ModelError
from ..io.schema import CHANNELS

__all__ = ["Symbols"]


class Symbols:
    """States ``x``, parameters ``p``, constants ``c`` and the inputs in first-use order (``inputs``)."""

    def __init__(self, state_names: Sequence[str], param_names: Sequence[str], constant_names: Sequence[str],
                 base_inputs: Iterable[str], extra_inputs: Iterable[str]) -> None:
        self.state_names = list(state_names)
        self.param_names = list(param_names)
        self.constant_names = list(constant_names)
        self.extra_inputs = tuple(extra_inputs)
        self.x = ca.SX.sym("x", len(self.state_names))
        self.p = ca.SX.sym("p", len(self.param_names))
        self.c = ca.SX.sym("c", len(self.constant_names))
        self.inputs: dict[str, ca.SX] = {n: ca.SX.sym(n) for n in base_inputs}
        self._pidx = {n: i for i, n in enumerate(self.param_names)}
        self._cidx = {n: i for i, n in enumerate(self.constant_names)}

    @property
    def states(self) -> dict[str, ca.SX]:
        return {n: self.x[i] for i, n in enumerate(self.state_names)}

    def u(self) -> ca.SX:
        """The input vector, in the order the inputs were first used."""
        return ca.vertcat(*self.inputs.values())

    def has_param(self, name: str) -> bool:
        return name in self._pidx

    def inp(self, name: str) -> ca.SX:
        if name not in self.inputs:
            if name not in CHANNELS and name not in self.extra_inputs:
                raise ModelError(f"input {name!r} is not a telemetry channel; use one of "
                                 f"{', '.join(sorted(set(CHANNELS) | set(self.extra_inputs)))}")
            self.inputs[name] = ca.SX.sym(name)
        return self.inputs[name]

    def par(self, name: str) -> ca.SX:
        if name not in self._pidx:
            raise ModelError(f"parameter {name!r} is used but not declared by any term; "
                             f"declared: {', '.join(self.param_names)}")
        return self.p[self._pidx[name]]

    def con(self, name: str) -> ca.SX:
        if name not in self._cidx:
            raise ModelError(f"unknown constant {name!r}; known: {', '.join(self.constant_names)}")
        return self.c[self._cidx[name]]
