"""tyrefit: fit tyre thermal models to race-car telemetry."""

__version__ = "0.1.0"
