"""The car, its tyres and the track: what the synthetic generator drives and the race optimiser optimises.

>>> from tyrefit.vehicle import Car, Track
>>> car, track = Car(), Track.catalunya()

:mod:`.car` (an F1-like car as a quasi-steady point mass with four wheels),
:mod:`.tyre` (load-sensitive friction and a Magic-Formula-like slip curve),
:mod:`.track` (closed circuits with arc length and curvature).  Both
:mod:`tyrefit.synth` (lap simulation, telemetry) and :mod:`tyrefit.race`
(the minimum-time problem) build on this package; it imports neither.
"""

from .car import FRONT, Car, WheelStates, sliding_power
from .errors import TrackError, VehicleError
from .track import CATALUNYA_FILES, Track
from .tyre import Tyre

__all__ = ["CATALUNYA_FILES", "FRONT", "Car", "Track", "TrackError", "Tyre", "VehicleError", "WheelStates", "sliding_power"]
