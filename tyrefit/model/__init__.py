"""The tread/carcass tyre thermal model (West & Limebeer 2020, eqs. 1-14) on CasADi."""

from .constants import TABLE1, TyreConstants, constants_for
from .model import BuiltModel, ThermalModel, default_model
from .options import OPTIONS, ModelOption, ModelOptions
from .parameters import Parameter, Parameters
from .sensor import IdentitySensor, Sensor, SensorChain
from .simulate import Simulation, model_inputs, simulate, simulate_arrays
from .terms import Context, Term, baseline_terms

__all__ = [
    "TABLE1", "OPTIONS", "ModelOption", "ModelOptions", "TyreConstants", "constants_for", "BuiltModel", "ThermalModel", "default_model",
    "Parameter", "Parameters", "IdentitySensor", "Sensor", "SensorChain", "Simulation",
    "model_inputs", "simulate", "simulate_arrays", "Context", "Term", "baseline_terms",
]
