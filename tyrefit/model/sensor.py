"""Sensor models: what the tread-temperature sensor reports given the true tread temperature.

A sensor is separate from the heat balance and replaceable.  It may add states
(a first-order lag) and parameters (an offset).  Sensors compose: ``lag + offset``
(:class:`SensorChain`) passes the true tread temperature through the lag and
the lagged value through the offset.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

import casadi as ca

from ..exceptions import ModelError
from .parameters import Parameter
from .terms import Context

if TYPE_CHECKING:  # pragma: no cover
    from .data import DataContext


class Sensor(ABC):
    """Maps the true tread temperature (``signal``) to the reported one."""

    name: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    #: names of extra states; their initial value equals the initial signal
    states: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def output(self, x: Context, signal: ca.SX) -> ca.SX:
        """The reported temperature [degC]."""

    def derivatives(self, x: Context, signal: ca.SX) -> list[ca.SX]:
        """Time derivatives of this sensor's states (same order as ``states``)."""
        return []

    def discrete_update(self, x: Context, signal0: ca.SX, signal1: ca.SX, dt: ca.SX) -> list[ca.SX] | None:
        """Exact update of this sensor's states over a step of length ``dt``, or None to use RK4.

        ``x`` holds the states at the start of the step; the incoming signal goes
        linearly from ``signal0`` to ``signal1``.  Override for stiff sensor states.
        """
        return None

    def config(self) -> dict:
        return {}

    def configure(self, data: "DataContext") -> "Sensor":
        """This sensor set up for a recording; the default needs nothing and returns itself."""
        return self

    def __add__(self, other: "Sensor") -> "SensorChain":
        return SensorChain([self, other])

    def components(self) -> list["Sensor"]:
        return [self]

    def __repr__(self) -> str:
        return f"<Sensor {self.name}>"


class IdentitySensor(Sensor):
    """The sensor reports the true tread temperature (the reference paper's assumption)."""

    name = "identity"

    def output(self, x: Context, signal: ca.SX) -> ca.SX:
        return signal


class SensorChain(Sensor):
    """Sensors applied in order."""

    name = "chain"

    def __init__(self, sensors: list[Sensor]) -> None:
        flat: list[Sensor] = []
        for s in sensors:
            flat.extend(s.components())
        self._sensors = [s for s in flat if not isinstance(s, IdentitySensor)] or [IdentitySensor()]
        names = [s.name for s in self._sensors]
        if len(set(names)) != len(names):
            raise ModelError(f"sensor chain uses the same sensor twice: {names}")

    def components(self) -> list[Sensor]:
        return list(self._sensors)

    def output(self, x: Context, signal: ca.SX) -> ca.SX:  # pragma: no cover - model walks components
        for s in self._sensors:
            signal = s.output(x, signal)
        return signal

    def __repr__(self) -> str:
        return "<Sensor " + " -> ".join(s.name for s in self._sensors) + ">"
