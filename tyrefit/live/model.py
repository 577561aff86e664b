"""What the live estimator takes from a parameter file, read once through :func:`tyrefit.params.load`.

:func:`live_params` is the one place the live package reads a parameter file: the built model,
each corner's parameter vector, the noise floor the fit recorded (``fit.noise_floor_C``) and
the gap policy.  :func:`check_inputs` says why a model cannot run on a stream that lacks one of
its inputs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..exceptions import LiveError
from ..model.model import BuiltModel
from ..model.simulator import GapPolicy
from ..model.terms import baseline_terms
from ..params import ParamsFile, load

__all__ = ["LiveParams", "live_params", "check_inputs", "ALWAYS_AVAILABLE"]

#: inputs every stream has: the clock, and the temperatures with their defaults (25/35 degC)
ALWAYS_AVAILABLE = ("time", "ambient_temp", "track_temp")
BASELINE = tuple(t.name for t in baseline_terms())


@dataclass(frozen=True)
class LiveParams:
    """One parameter file's model and per-corner values, as the filter uses them."""

    path: str
    model: BuiltModel
    params: dict[str, np.ndarray]            #: corner -> parameter vector (``model.param_names``)
    noise_floor: dict[str, float | None]     #: corner -> the fit's noise floor [degC], None if not recorded
    gaps: GapPolicy

    @property
    def corners(self) -> tuple[str, ...]:
        return tuple(self.params)


def live_params(params: "LiveParams | ParamsFile | str | os.PathLike", *, trust_terms: bool = False) -> LiveParams:
    """The live view of a parameter file (a path, a loaded :class:`~tyrefit.params.ParamsFile`, or one already)."""
    if isinstance(params, LiveParams):
        return params
    pf = params if isinstance(params, ParamsFile) else load(params, trust_terms=trust_terms)
    model = pf.build()
    vectors, floors = {}, {}
    for corner in pf.corners:
        vectors[corner] = model.param_vector(pf.parameters(corner))
        floor = pf.corners[corner].fit.get("noise_floor_C")
        floors[corner] = float(floor) if isinstance(floor, (int, float)) and math.isfinite(floor) else None
    return LiveParams(pf.path, model, vectors, floors, pf.gap_policy())


def check_inputs(lp: LiveParams, available: Iterable[str], stream: str) -> None:
    """:class:`LiveError` when the model needs an input that ``stream`` does not carry."""
    have = set(available) | set(ALWAYS_AVAILABLE)
    missing = [n for n in lp.model.input_names if n not in have]
    if missing:
        extra = [t for t in lp.model.term_names if t not in BASELINE]
        by = f" (its extra terms: {', '.join(extra)})" if extra else ""
        raise LiveError(f"{lp.path}: the model needs input(s) {', '.join(missing)}{by}, which {stream} does not "
                        f"carry, so it cannot run live on it; refit without the term(s) that use them, or replay a "
                        f"recording that has them (`tyrefit live replay FILE.mcap`)")

