"""Replay fitted parameters over another recording (held-out validation)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable

from .exceptions import FitSetupError
from .fitting import CornerFit, FitOptions, fit
from .model.constants import INITIAL_TEMP_RANGE_C

if TYPE_CHECKING:  # pragma: no cover
    from .io.telemetry import Telemetry
    from .params import ParamsFile


@dataclass(frozen=True)
class Replay:
    """One corner's fitted parameters replayed over a recording."""

    corner: str
    rmse: float
    bias: float
    max_error: float
    n_samples: int
    carcass0: float
    #: RMSE the parameter file reports for the data it was fitted on
    fitted_rmse: float | None
    fit: CornerFit  #: the replay as a fit with every parameter held (residual series, plots)

    def to_dict(self) -> dict:
        return {"rmse_C": self.rmse, "bias_C": self.bias, "max_error_C": self.max_error,
                "n_samples": self.n_samples, "carcass0_C": self.carcass0, "fitted_rmse_C": self.fitted_rmse}


def replay(pf: "ParamsFile", tel: "Telemetry", *, laps: Iterable[int] | None = None,
           carcass0: float | None = None, corners: Iterable[str] | None = None) -> dict[str, Replay]:
    """Simulate each corner of ``pf`` along ``tel`` and compare with its tread readings.

    Every model parameter is held at the file's value.  The initial carcass
    temperature of a new recording is not known: unless given, it is the one
    unknown estimated (a one-dimensional least-squares fit); the initial tread
    temperature is the first reading.
    """
    if carcass0 is not None:
        lo, hi = INITIAL_TEMP_RANGE_C
        if not (math.isfinite(float(carcass0)) and lo <= float(carcass0) <= hi):
            raise FitSetupError(f"initial carcass temperature {carcass0!r}: give a temperature from {lo:g} to "
                                f"{hi:g} °C (or leave it out to estimate it)")
    built = pf.build()
    wanted = [c for c in (corners or pf.corners) if c in pf.corners]
    out: dict[str, Replay] = {}
    for c in wanted:
        if c not in tel.corners:
            continue
        values = pf.parameters(c).valuesdict()
        if carcass0 is not None:
            values["carcass0"] = float(carcass0)
        opts = FitOptions(fix=values)
        res = fit(tel, model=built, corners=[c], laps=laps, options=opts)
        f = res[c]
        fitted = pf.corners[c].fit.get("rmse_C")
        out[c] = Replay(c, f.rmse, f.bias, f.max_error, f.n_samples, f.initial_states[0]["carcass_temp_C"],
                        float(fitted) if fitted is not None else None, f)
    return out
