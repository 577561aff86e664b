"""Least-squares estimation of the thermal parameters, per corner (:func:`fit`).

``tyrefit.fit`` is :func:`tyrefit.fitting.fit`.  Modules: :mod:`.options` (how to fit),
:mod:`.fitted` (the fitted model and its serialisation), :mod:`.replay` (the one replay of a fitted model over a recording), :mod:`.problem` (residuals and the exact Jacobian through the one simulator), :mod:`.solve`
(the solver, the covariance) and :mod:`.result` (the frozen results).
"""

from .fitted import CornerModel, FitStats, FittedModel
from .options import CARCASS0, LOSSES, TREAD0, FitOptions
from .replay import Replay, replay, replay_corners
from .result import CornerFit, FitResult
from .solve import fit

__all__ = ["fit", "replay", "replay_corners", "Replay", "FitOptions", "FitResult", "CornerFit", "FittedModel", "CornerModel", "FitStats", "CARCASS0",
           "TREAD0", "LOSSES"]
