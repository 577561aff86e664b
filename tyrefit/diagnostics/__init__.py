"""Find what the model is missing: residual diagnostics and candidate-effect ranking."""

from .candidates import Candidate, library, score_tests, sensitivities
from .diagnose import CornerDiagnosis, Diagnosis, diagnose
from .stats import Thresholds, ljung_box

__all__ = ["Candidate", "CornerDiagnosis", "Diagnosis", "Thresholds", "diagnose", "library", "ljung_box",
           "score_tests", "sensitivities"]
