"""The car, its tyres and the track: what the synthetic generator drives and the race optimiser optimises.

>>> from tyrefit.vehicle import Car, Track
>>> car, track = Car(), Track.catalunya()

:mod:`.car` (an F1-like car as a quasi-steady point mass with four wheels),
:mod:`.tyre` (load-sensitive friction and a Magic-Formula-like slip curve),
:mod:`.track` (closed circuits with arc length and curvature), :mod:`.suspension` (springs and
anti-roll bars), :mod:`.carfile` (the car description YAML), :mod:`.derive` (wheel inputs
estimated from the car's motion).  Both
:mod:`tyrefit.synth` (lap simulation, telemetry) and :mod:`tyrefit.race`
(the minimum-time problem) build on this package; it imports neither.
"""

from .car import DRIVEN_AXLES, FRONT, Car, WheelStates, sliding_power
from .carfile import load_car, sample_car_path, write_car
from .errors import TrackError, VehicleError
from .suspension import Suspension
from .track import CATALUNYA_FILES, Track
from .tyre import Tyre

__all__ = ["CATALUNYA_FILES", "DRIVEN_AXLES", "FRONT", "Car", "Suspension", "Track", "TrackError", "Tyre",
           "VehicleError", "WheelStates", "load_car", "sample_car_path", "sliding_power", "write_car"]
