"""Least-squares estimation of the thermal parameters, per corner (:func:`fit`).

``tyrefit.fit`` is :func:`tyrefit.fitting.fit`.  Modules: :mod:`.options` (how to fit),
:mod:`.problem` (residuals and the exact Jacobian through the one simulator), :mod:`.solve`
(the solver, the covariance) and :mod:`.result` (the frozen results).
"""

from .options import CARCASS0, LOSSES, TREAD0, FitOptions
from .result import CornerFit, FitResult
from .solve import fit

__all__ = ["fit", "FitOptions", "FitResult", "CornerFit", "CARCASS0", "TREAD0", "LOSSES"]
