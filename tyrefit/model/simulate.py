"""Simulate the thermal model along recorded traces.

Integration is the classical 4th-order Runge-Kutta scheme on the telemetry's
own time grid, with the inputs linear between two samples (the midpoint stages
use the mean of the two samples).  With the tread's time constant of a few
seconds this is accurate to well under 0.01 degC at 10-500 Hz (the test suite
compares 100 Hz with 1 kHz).

Where a long gap cut the recording into segments (``Telemetry.meta.segments``),
the state is carried across the cut unchanged (the gap is assumed short
compared with the carcass time constant); pass ``restart`` states to start a
segment afresh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
import pandas as pd

from ..exceptions import ChannelMissingError, TelemetryError
from ..io.schema import CHANNELS, column
from .constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from .model import BuiltModel, ThermalModel
from .parameters import Parameters

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry


def model_inputs(model: BuiltModel, tel: "Telemetry", corner: str) -> np.ndarray:
    """The model's input matrix (N, nu) for one corner, from a Telemetry.

    Ambient and track temperature fall back to the constants recorded in the
    telemetry (``meta.constants``) or the paper's 25/35 degC.
    """
    return frame_inputs(model, tel.data, corner, time=tel.time, constants=tel.meta.constants,
                        source=tel.meta.source or "the telemetry")


def frame_inputs(model: BuiltModel, frame: pd.DataFrame, corner: str, *, time: np.ndarray | None = None,
                 constants: Mapping[str, float] | None = None, source: str = "the data") -> np.ndarray:
    """The model's input matrix (N, nu) from a DataFrame of canonical columns.

    ``time`` defaults to a ``time`` column or the index.
    """
    n = len(frame)
    constants = constants or {}
    out = np.empty((n, model.nu))
    for j, name in enumerate(model.input_names):
        if name == "time":
            if time is None:
                time = (frame["time"] if "time" in frame.columns else frame.index).to_numpy(dtype=float)
            out[:, j] = time
            continue
        col = column(name, corner) if CHANNELS[name].per_corner else name
        if col in frame.columns:
            values = frame[col].to_numpy(dtype=float)
        elif name in ("ambient_temp", "track_temp"):
            default = DEFAULT_AMBIENT_C if name == "ambient_temp" else DEFAULT_TRACK_C
            values = np.full(n, float(constants.get(name, default)))
        else:
            raise ChannelMissingError(
                f"the model needs channel {col!r} (used by a term) but {source} "
                f"has none; present: {', '.join(map(str, frame.columns))}")
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            where = f"row {i}" if time is None else f"t = {time[i]:.3f} s"
            raise TelemetryError(
                f"channel {col!r} has {int(bad.sum())} missing value(s), first at {where}; "
                "model inputs must be complete (the loader interpolates short gaps and cuts long ones)")
        out[:, j] = values
    return np.ascontiguousarray(out)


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


def _resolve(model: BuiltModel | ThermalModel | None) -> BuiltModel:
    if model is None:
        return ThermalModel().build()
    if isinstance(model, ThermalModel):
        return model.build()
    return model


def simulate_arrays(model: BuiltModel, corner: str, time: np.ndarray, inputs: np.ndarray,
                    params: Parameters | Mapping[str, float] | Sequence[float],
                    x0: Sequence[float], *, segments: Sequence[tuple[int, int]] | None = None) -> Simulation:
    """Simulate from arrays: ``inputs`` (N, nu) in ``model.input_names`` order, ``x0`` full state."""
    time = np.asarray(time, dtype=float)
    U = np.ascontiguousarray(inputs, dtype=float)
    p = np.ascontiguousarray(model.param_vector(params))
    c = np.ascontiguousarray(model.constants(corner))
    x = np.asarray(x0, dtype=float)
    if x.size != model.nx:
        raise ValueError(f"x0 needs {model.nx} values ({model.state_names}), got {x.size}")
    N = len(time)
    X = np.zeros((N, model.nx))
    Y = np.zeros(N)
    for a, b in (segments or [(0, N)]):
        dt = np.ascontiguousarray(np.diff(time[a:b]))
        Xs, Ys = model._kernels.simulate(np.ascontiguousarray(U[a:b]), dt, p, c, x)
        X[a:b] = Xs
        Y[a:b] = Ys
        x = Xs[-1]
    return Simulation(model, corner, time, X, Y, U, p)


def first_reading(tel: "Telemetry", corner: str) -> float:
    """The first real tread-temperature reading of a corner."""
    mask = tel.mask("tread_temp", corner)
    if not mask.any():
        raise TelemetryError(f"corner {corner} has no tread-temperature reading")
    return float(tel.channel("tread_temp", corner)[np.flatnonzero(mask)[0]])


def simulate(tel: "Telemetry", corner: str, params: Parameters | Mapping[str, float] | None = None, *,
             model: BuiltModel | ThermalModel | None = None, tread0: float | None = None,
             carcass0: float | None = None) -> Simulation:
    """Simulate one corner along a telemetry trace.

    ``params`` default to the model's defaults (Table 1 for p1-p3); ``tread0``
    defaults to the first tread reading, ``carcass0`` to ``tread0``.
    """
    m = _resolve(model)
    if params is None:
        params = m.default_parameters(corner)
    t0 = first_reading(tel, corner) if tread0 is None else float(tread0)
    c0 = t0 if carcass0 is None else float(carcass0)
    U = model_inputs(m, tel, corner)
    segs = tel.meta.segments or [(0, len(tel.data))]
    if len(segs) == 1:
        return simulate_arrays(m, corner, tel.time, U, params, m.initial_state(t0, c0), segments=segs)
    # at a cut: carry the carcass, restart the tread from the first reading after the gap (as the fitter)
    p = m.param_vector(params)
    mask = tel.mask("tread_temp", corner)
    meas = tel.channel("tread_temp", corner)
    parts = []
    x = m.initial_state(t0, c0)
    for i, (a, b) in enumerate(segs):
        if i > 0:
            rows = np.flatnonzero(mask[a:b])
            if rows.size:
                T0 = float(m.tread0_from_reading(meas[a + rows[0]], x[1], U[a], p, m.constants(corner))[0])
                x = m.initial_state(T0, x[1])
        part = simulate_arrays(m, corner, tel.time[a:b], U[a:b], params, x)
        parts.append(part)
        x = part.states[-1]
    return Simulation(m, corner, tel.time, np.vstack([q.states for q in parts]),
                      np.concatenate([q.output for q in parts]), U, p)
