"""tyrefit: fit tyre thermal models to race-car telemetry, find what they miss, feed a race optimiser.

The handful of names most users need::

    tyrefit.load(path, channel_map=None)      -> Telemetry
    tyrefit.fit(telemetry, ...)               -> FitResult (its .fitted is a FittedModel)
    tyrefit.replay(fitted, telemetry, corner) -> Replay
    tyrefit.simulate(telemetry, corner, ...)  -> Simulation
    tyrefit.diagnose(telemetry, params)       -> Diagnosis
    tyrefit.params.load(path) / .write(...)   parameter YAML <-> FittedModel
    tyrefit.ThermalModel, tyrefit.Term, tyrefit.Parameter
"""

from __future__ import annotations

from ._version import __version__

_LAZY = {
    "load": ("tyrefit.io", "load"),
    "fit": ("tyrefit.fitting", "fit"),
    "FitResult": ("tyrefit.fitting", "FitResult"),
    "FittedModel": ("tyrefit.fitting", "FittedModel"),
    "replay": ("tyrefit.fitting", "replay"),
    "simulate": ("tyrefit.model.simulate", "simulate"),
    "diagnose": ("tyrefit.diagnostics.diagnose", "diagnose"),
    "ThermalModel": ("tyrefit.model.model", "ThermalModel"),
    "Term": ("tyrefit.model.terms", "Term"),
    "Parameter": ("tyrefit.model.parameters", "Parameter"),
    "Telemetry": ("tyrefit.io.telemetry", "Telemetry"),
}

__all__ = sorted(_LAZY) + ["params", "__version__"]


def __getattr__(name: str):
    import importlib

    if name == "params":
        return importlib.import_module("tyrefit.params")
    if name in _LAZY:
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'tyrefit' has no attribute {name!r}")
