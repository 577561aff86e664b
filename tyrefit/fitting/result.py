"""The frozen results of a fit: one :class:`CornerFit` per corner, gathered in a :class:`FitResult`.

A fit's fitted model (:class:`~tyrefit.fitting.fitted.FittedModel`, what the parameter file holds) is
``FitResult.fitted``; a corner's is ``CornerFit.fitted``.  The heavy arrays (residual series,
covariance, Jacobian) stay here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pandas as pd

from ..exceptions import FitError
from ..model.model import BuiltModel
from ..model.parameters import Parameters
from ..printfuncs import corner_report, fit_report
from .fitted import CornerModel, FitStats, FittedModel
from .options import CARCASS0, TREAD0, FitOptions

@dataclass(frozen=True)
class CornerFit:
    """The frozen result of one corner's fit."""

    corner: str
    model: BuiltModel
    #: the fitted parameters (value, stderr, init, note, at_bound), in the model's order
    params: Parameters
    #: per run: {"tread_temp_C": ..., "carcass_temp_C": ...}
    initial_states: list[dict[str, float]]
    correlation_names: list[str]
    correlation: np.ndarray
    condition_number: float
    stats: FitStats
    cost: float
    #: residual series: run, time, lap, distance, measured, modelled, residual, carcass
    residuals: pd.DataFrame
    #: covariance over ``correlation_names`` (NaN where not estimable)
    covariance: np.ndarray
    #: Jacobian of the weighted tread residuals at the solution, columns ``jacobian_names``
    jacobian: np.ndarray
    jacobian_names: list[str]
    #: per run: the tread time constant the gaps were judged against and what was done across them
    gaps: list[dict] = field(default_factory=list)

    def parameters(self) -> Parameters:
        """The fitted parameters (a copy, ready to simulate)."""
        return self.params.copy()

    def value(self, name: str) -> float:
        if name in self.params:
            return self.params[name].value
        if name == CARCASS0:
            return self.initial_states[0]["carcass_temp_C"]
        if name == TREAD0:
            return self.initial_states[0]["tread_temp_C"]
        raise KeyError(name)

    def _initial_stderr(self, run: int) -> float | None:
        """Standard error of run ``run``'s estimated initial carcass (None when held or not estimable)."""
        key = CARCASS0 if len(self.initial_states) == 1 else f"{CARCASS0}[{run + 1}]"
        if key not in self.correlation_names:
            return None
        j = self.correlation_names.index(key)
        var = float(self.covariance[j, j])
        return math.sqrt(var) if math.isfinite(var) and var >= 0 else None

    # the fit statistics, read through: they are held once, in ``stats``
    rmse = property(lambda self: self.stats.rmse)
    bias = property(lambda self: self.stats.bias)
    max_error = property(lambda self: self.stats.max_error)
    per_lap_rmse = property(lambda self: self.stats.per_lap_rmse)
    n_samples = property(lambda self: self.stats.n_samples)
    converged = property(lambda self: self.stats.converged)
    message = property(lambda self: self.stats.message)
    nfev = property(lambda self: self.stats.nfev)
    noise_floor = property(lambda self: self.stats.noise_floor)

    @cached_property
    def fitted(self) -> CornerModel:
        """This corner of the fitted model (what the parameter file holds)."""
        return CornerModel(self.params.copy(), tuple(dict(s) for s in self.initial_states), self.stats,
                           {"names": list(self.correlation_names), "matrix": self.correlation.tolist(),
                            "condition_number": self.condition_number})

    def to_dict(self) -> dict:
        """The corner block of the parameter file, plus the initial carcass's standard errors and the gaps."""
        return {**self.fitted.to_dict(),
                "initial_stderr_C": [self._initial_stderr(i) for i in range(len(self.initial_states))],
                "gaps": list(self.gaps)}

    def fit_report(self, min_correl: float = 0.3) -> str:
        """The fit as text (:func:`tyrefit.printfuncs.corner_report`)."""
        return corner_report(self.corner, self.to_dict(), min_correl)


@dataclass(frozen=True)
class FitResult:
    """Fits of all corners plus what was skipped and where the data came from."""

    corners: dict[str, CornerFit]
    skipped: dict[str, str]
    model: BuiltModel
    options: FitOptions
    sources: list[dict]
    laps: list[int]

    @property
    def converged(self) -> bool:
        return all(c.converged for c in self.corners.values())

    @cached_property
    def fitted(self) -> FittedModel:
        """The fitted model: what :func:`tyrefit.params.write` writes."""
        return FittedModel.from_fit(self)

    def __getitem__(self, corner: str) -> CornerFit:
        return self.corners[corner]

    def fit_report(self) -> str:
        """Every corner's fit as text (:func:`tyrefit.printfuncs.fit_report`)."""
        return fit_report(self.to_dict())

    def require_converged(self) -> None:
        """FitError naming the corners whose fit did not converge, and why."""
        bad = [c for c, f in self.corners.items() if not f.converged]
        if bad:
            reasons = "; ".join(f"{c}: {self.corners[c].message}" for c in bad)
            raise FitError(f"the fit did not converge for {', '.join(bad)} ({reasons}); no parameter file written "
                           "(use --force to write it marked converged: false)")

    def to_dict(self) -> dict:
        return {"corners": {c: f.to_dict() for c, f in self.corners.items()}, "skipped": dict(self.skipped),
                "laps": list(self.laps), "sources": list(self.sources)}
