"""How to fit: :class:`FitOptions`, and the checks of fixed and starting values against the model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

from ..exceptions import FitSetupError
from ..model.constants import INITIAL_TEMP_RANGE_C
from ..model.model import BuiltModel
from ..model.simulator import GapPolicy

#: names of the fitted initial states
CARCASS0 = "carcass0"
TREAD0 = "tread0"


LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


@dataclass(frozen=True)
class FitOptions:
    """How to fit.  All fields have sensible defaults."""

    #: parameters held fixed, name -> value
    fix: Mapping[str, float] = field(default_factory=dict)
    #: starting values, name -> value (default: the model's defaults, Table 1 for p1-p3)
    start: Mapping[str, float] = field(default_factory=dict)
    #: estimate the initial tread temperature too (default: first reading of each run)
    estimate_tread0: bool = False
    #: scipy loss: "linear" (least squares), "soft_l1", "huber", "cauchy", "arctan"
    loss: str = "linear"
    #: residual scale [degC] where the robust loss turns (for loss != linear)
    f_scale: float = 1.0
    #: noise of a carcass / TPMS measurement relative to the tread sensor, degC / degC
    carcass_sigma_ratio: float = 2.0
    max_nfev: int = 200
    #: what the model does across a gap cut out of the recording (see :class:`GapPolicy`)
    gaps: GapPolicy = field(default_factory=GapPolicy)
    #: solver tolerances (scipy ftol, xtol, gtol; 1e-8 is scipy's default)
    tol: float = 1e-8
    threads: int | None = None
    #: laps whose readings enter the residual (default: every lap fitted).  The model is still
    #: integrated over every lap fitted, so an initial state estimated on later laps is the state
    #: at the start of the first (what :func:`~tyrefit.fitting.replay.replay` needs)
    residual_laps: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise FitSetupError(f"loss {self.loss!r} is unknown; use one of {', '.join(LOSSES)}")
        if isinstance(self.max_nfev, bool) or not isinstance(self.max_nfev, int) or self.max_nfev < 1:
            raise FitSetupError(f"max evaluations {self.max_nfev!r}: give a whole number of at least 1 (default 200)")
        for name in ("f_scale", "tol", "carcass_sigma_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FitSetupError(f"{name} {v!r}: give a positive number")


def check_options(options: FitOptions, built: BuiltModel) -> None:
    """FitSetupError for an unknown loss, a bad evaluation budget, or fixed/start values that are
    unknown, non-finite or outside the parameter's bounds."""
    defaults = built.default_parameters("FL")
    for kind, values in (("fix", options.fix), ("start", options.start)):
        for name, value in values.items():
            if name not in built.param_names and name not in (CARCASS0, TREAD0):
                raise FitSetupError(f"{kind}: unknown parameter {name!r}; the model has "
                                    f"{', '.join(built.param_names)} (and {CARCASS0}, {TREAD0})")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise FitSetupError(f"{kind} {name}={value!r}: not a number") from None
            if name in (CARCASS0, TREAD0):
                lo, hi = INITIAL_TEMP_RANGE_C
                unit = "degC"
            else:
                lo, hi = defaults[name].bounds
                unit = defaults[name].unit
            if not math.isfinite(v):
                raise FitSetupError(f"{kind} {name}={v}: not a finite number")
            if not lo <= v <= hi:
                raise FitSetupError(f"{kind} {name}={v:g} is outside the bounds of {name}, [{lo:g}, {hi:g}] {unit}")
