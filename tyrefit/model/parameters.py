"""Model parameters: value, bounds, unit, whether it varies in a fit."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable, Iterator, Mapping

import numpy as np

from ..exceptions import ModelError


@dataclass(frozen=True)
class Parameter:
    """One named model parameter, declared or fitted: the one value type of tyrefit.

    ``bounds`` are inclusive physical limits used by the fitter; ``vary=False``
    holds the parameter at ``value``.  A fitted parameter also carries its
    standard error, the value the fit started from, whether it ended on a bound,
    and a note saying why it has no standard error.
    """

    name: str
    value: float
    bounds: tuple[float, float] = (-math.inf, math.inf)
    unit: str = "1"
    description: str = ""
    vary: bool = True
    #: the fit's standard error (None: not estimated, held, or on a bound)
    stderr: float | None = None
    #: why there is no standard error ("fixed", "at lower bound", "not estimable: ...")
    note: str = ""
    #: the value the fit started from (NaN: not fitted)
    init: float = math.nan
    #: the fit ended on a bound
    at_bound: bool = False

    def __post_init__(self) -> None:
        lo, hi = self.bounds
        if not lo <= hi:
            raise ModelError(f"parameter {self.name!r}: lower bound {lo} is above upper bound {hi}")
        if not math.isfinite(self.value):
            raise ModelError(f"parameter {self.name!r}: value {self.value} is not finite")

    def with_(self, **changes) -> "Parameter":
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """value, stderr, unit, bounds, at_bound, vary (and note when there is one); non-finite -> None."""
        out = {"value": self.value, "stderr": _finite(self.stderr), "unit": self.unit,
               "bounds": [_finite(self.bounds[0]), _finite(self.bounds[1])], "at_bound": bool(self.at_bound),
               "vary": bool(self.vary)}
        if self.note:
            out["note"] = self.note
        return out


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


class Parameters(Mapping[str, Parameter]):
    """An ordered collection of :class:`Parameter` objects, addressed by name.

    ``Parameters`` is a mapping; :meth:`set` changes one entry in place (the
    entries themselves are immutable).
    """

    def __init__(self, params: Iterable[Parameter] = ()) -> None:
        self._p: dict[str, Parameter] = {}
        for p in params:
            self.add(p)

    # mapping protocol
    def __getitem__(self, name: str) -> Parameter:
        try:
            return self._p[name]
        except KeyError:
            raise KeyError(f"no parameter {name!r}; known: {', '.join(self._p) or 'none'}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._p)

    def __len__(self) -> int:
        return len(self._p)

    def __repr__(self) -> str:
        inner = ", ".join(f"{p.name}={p.value:g}{'' if p.vary else ' (fixed)'}" for p in self._p.values())
        return f"Parameters({inner})"

    def add(self, p: Parameter) -> None:
        if p.name in self._p:
            raise ModelError(f"parameter {p.name!r} is defined twice (two terms use the same name?)")
        self._p[p.name] = p

    def set(self, name: str, **changes) -> None:
        """Change fields of one parameter, e.g. ``params.set('p2', value=0, vary=False)``."""
        self._p[name] = self[name].with_(**changes)

    def copy(self) -> "Parameters":
        return Parameters(self._p.values())

    def valuesdict(self) -> dict[str, float]:
        return {n: p.value for n, p in self._p.items()}

    def vector(self) -> np.ndarray:
        return np.array([p.value for p in self._p.values()], dtype=float)

    @property
    def free(self) -> list[str]:
        return [n for n, p in self._p.items() if p.vary]
