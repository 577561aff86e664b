"""Synthetic telemetry: quasi-steady lap simulation and stint kinematics of the car of :mod:`tyrefit.vehicle`.

>>> from tyrefit.synth import simulate_stint
>>> frame = simulate_stint(5, rate_hz=100.0, seed=0)   # doctest: +SKIP

The thermal truth, hidden effects and file output live in
:mod:`tyrefit.synth.generator`, on top of :func:`solve_stint`.
"""

from ..vehicle import Car, Track, TrackError, Tyre, VehicleError, WheelStates
from .envelope import Envelope, build_envelope
from .errors import SynthError
from .lapsim import (STINT_COLUMNS, WHEEL_CHANNELS, LapVariation, StintSolution, simulate_stint,
                     sliding_power, solve_stint)

__all__ = [
    "Car", "Envelope", "LapVariation", "STINT_COLUMNS", "StintSolution", "SynthError", "Track",
    "TrackError", "Tyre", "VehicleError", "WHEEL_CHANNELS", "WheelStates", "build_envelope", "simulate_stint",
    "sliding_power", "solve_stint",
]
