"""The model's input matrix from a recording or a DataFrame of canonical channels."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

import numpy as np
import pandas as pd

from ..exceptions import ChannelMissingError, TelemetryError
from ..io.schema import CHANNELS, column
from .constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from .model import BuiltModel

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
