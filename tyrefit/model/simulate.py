"""Simulate the thermal model along recorded traces.

Integration is the classical 4th-order Runge-Kutta scheme on the telemetry's
own time grid, with the inputs linear between two samples (the midpoint stages
use the mean of the two samples).  With the tread's time constant of a few
seconds this is accurate to well under 0.01 degC at 10-500 Hz (the test suite
compares 100 Hz with 1 kHz).

:func:`simulate` goes through :class:`~tyrefit.model.simulator.Simulator`, as
the fit and the diagnosis do, so gaps in a recording are handled by the one
:class:`~tyrefit.model.simulator.GapPolicy` (bridged, or the tread restarted
from the next reading after a long gap).  :func:`simulate_arrays` integrates
plain arrays with no gap handling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
import pandas as pd

from ..exceptions import TelemetryError
from .inputs import frame_inputs, model_inputs
from .model import BuiltModel, ThermalModel
from .parameters import Parameters
from .simulator import GapPolicy, Simulator

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


@dataclass(frozen=True)
class Simulation:
    """States and sensor output of one corner along a trace."""

    model: BuiltModel
    corner: str
    time: np.ndarray          #: (N,) s
    states: np.ndarray        #: (N, nx) degC, columns ``model.state_names``
    output: np.ndarray        #: (N,) what the sensor reports, degC
    inputs: np.ndarray        #: (N, nu) in ``model.input_names`` order
    params: np.ndarray        #: parameter values in ``model.param_names`` order

    @property
    def tread(self) -> np.ndarray:
        return self.states[:, 0]

    @property
    def carcass(self) -> np.ndarray:
        return self.states[:, 1]

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.states, index=pd.Index(self.time, name="time"),
                          columns=[f"{s}_temp" if s in ("tread", "carcass") else s for s in self.model.state_names])
        df["sensor"] = self.output
        return df

    def heat_flows(self) -> pd.DataFrame:
        """Every term's heat flow [W] per sample, plus the net heat into each balance.

        Columns: one per term (its Q, positive in its own direction, see
        ``Term.into``), then ``net_tread`` and ``net_carcass`` [W].
        """
        m = self.model
        fl = m.flows.map(len(self.time))
        c = m.constants(self.corner)
        Q = np.asarray(fl(self.states.T, self.inputs.T, self.params, c)).T
        df = pd.DataFrame(Q, index=pd.Index(self.time, name="time"), columns=m.term_names)
        for b in ("tread", "carcass"):
            df[f"net_{b}"] = sum(t.into.get(b, 0) * df[t.name] for t in m.terms)
        return df

    def quantities(self) -> pd.DataFrame:
        """Intermediate quantities (h_forc, contact areas, conductances, sliding power) per sample."""
        m = self.model
        fn = m.quantities.map(len(self.time))
        c = m.constants(self.corner)
        q = np.asarray(fn(self.states.T, self.inputs.T, self.params, c)).T
        return pd.DataFrame(q, index=pd.Index(self.time, name="time"), columns=m.quantity_names)


def simulate_arrays(model: BuiltModel, corner: str, time: np.ndarray, inputs: np.ndarray,
                    params: Parameters | Mapping[str, float] | Sequence[float],
                    x0: Sequence[float]) -> Simulation:
    """Simulate from arrays: ``inputs`` (N, nu) in ``model.input_names`` order, ``x0`` full state, no gaps."""
    time = np.asarray(time, dtype=float)
    U = np.ascontiguousarray(inputs, dtype=float)
    p = np.ascontiguousarray(model.param_vector(params))
    x = np.asarray(x0, dtype=float)
    if x.size != model.nx:
        raise ValueError(f"x0 needs {model.nx} values ({model.state_names}), got {x.size}")
    run = Simulator(model).run_arrays(corner, time, U, p, x)
    return Simulation(model, corner, time, run.states, run.output, U, p)


def first_reading(tel: "Telemetry", corner: str) -> float:
    """The first real tread-temperature reading of a corner."""
    mask = tel.mask("tread_temp", corner)
    if not mask.any():
        raise TelemetryError(f"corner {corner} has no tread-temperature reading")
    return float(tel.channel("tread_temp", corner)[np.flatnonzero(mask)[0]])


def simulate(tel: "Telemetry", corner: str, params: Parameters | Mapping[str, float] | None = None, *,
             model: BuiltModel | ThermalModel | None = None, tread0: float | None = None,
             carcass0: float | None = None, gaps: GapPolicy | None = None) -> Simulation:
    """Simulate one corner along a telemetry trace.

    ``params`` default to the model's defaults (Table 1 for p1-p3); ``tread0``
    defaults to the first tread reading (through the sensor model), ``carcass0``
    to the first reading; ``gaps`` is the gap policy (default :class:`GapPolicy`).
    """
    sim = Simulator(model, gaps)
    m = sim.model
    if params is None:
        params = m.default_parameters(corner)
    p = m.param_vector(params)
    trace = sim.trace(tel, corner, p)
    c0 = trace.tread0_reading if carcass0 is None else float(carcass0)
    run = sim.run(trace, p, sim.start_state(trace, p, c0, tread0))
    return Simulation(m, corner, tel.time, run.states, run.output, trace.inputs, p)


__all__ = ["Simulation", "simulate", "simulate_arrays", "first_reading", "model_inputs", "frame_inputs"]
