"""What the live estimator takes from a parameter file, read once through :func:`tyrefit.params.load`.

:func:`live_params` is the one place the live package reads a parameter file: the built model,
each corner's parameter vector, the noise floor the fit recorded (``fit.noise_floor_C``) and
the gap policy.  :func:`check_inputs` says why a model cannot run on a stream that lacks one of
its inputs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..exceptions import LiveError
from ..model.model import BuiltModel
from ..model.simulator import GapPolicy
from ..model.terms import baseline_terms
from ..fitting.fitted import FittedModel
from ..params import load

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


def live_params(params: "LiveParams | FittedModel | str | os.PathLike", *, trust_terms: bool = False) -> LiveParams:
    """The live view of a parameter file (a path, a loaded :class:`~tyrefit.fitting.FittedModel`, or one already)."""
    if isinstance(params, LiveParams):
        return params
    fm = params if isinstance(params, FittedModel) else load(params, trust_terms=trust_terms)
    model = fm.build()
    vectors = {c: model.param_vector(fm.parameters(c)) for c in fm.corners}
    floors = {c: cm.stats.noise_floor for c, cm in fm.corners.items()}
    return LiveParams(fm.source, model, vectors, floors, fm.gaps)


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

