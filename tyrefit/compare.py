"""Compare fitted models on the same data: fitted and held-out laps, AIC/BIC, new parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .exceptions import TyrefitError
from .fitting import FittedModel, replay
from .io.schema import CORNERS
from .model.spec import model_spec

if TYPE_CHECKING:  # pragma: no cover
    from .io.telemetry import Telemetry


@dataclass(frozen=True)
class ModelScore:
    label: str
    rmse_fit: float
    rmse_holdout: float | None
    n_fit: int
    k: int
    aic: float
    bic: float
    new_parameters: dict
    residuals: object  # DataFrame of the whole recording

    def to_dict(self) -> dict:
        return {"label": self.label, "rmse_fit": self.rmse_fit, "rmse_holdout": self.rmse_holdout,
                "n_fit": self.n_fit, "k": self.k, "aic": self.aic, "bic": self.bic,
                "new_parameters": self.new_parameters}


def _fitted_laps(fm: FittedModel, tel: "Telemetry", holdout: Sequence[int]) -> list[int]:
    laps = [lp for lp in (fm.laps or tel.lap_numbers) if lp in tel.lap_numbers and lp not in set(holdout)]
    return laps or [lp for lp in tel.lap_numbers if lp not in set(holdout)]


def score(fm: FittedModel, tel: "Telemetry", corner: str, holdout: Sequence[int], label: str,
          reference_params: set[str] | None = None) -> ModelScore:
    """RMSE of a fitted model on its fitted laps and on held-out laps of ``tel``.

    The whole recording is replayed from its start, the initial state estimated on the fitted
    laps only (:func:`tyrefit.fitting.replay`): a held-out lap before them is scored fairly.
    """
    values = fm.parameters(corner).valuesdict()
    fit_laps = _fitted_laps(fm, tel, holdout)
    whole = replay(fm, tel, corner, initial="estimate", estimate_on=fit_laps).fit
    res = whole.residuals
    lap = res["lap"].to_numpy()
    r = res["residual"].to_numpy()
    in_fit = np.isin(lap, fit_laps)
    in_hold = np.isin(lap, list(holdout))
    n = int(in_fit.sum())
    ssr = float(np.sum(r[in_fit] ** 2))
    fitted = fm.parameters(corner)
    k = len(fitted.free) + 2  # + initial carcass and tread
    aic = n * math.log(ssr / n) + 2 * k
    bic = n * math.log(ssr / n) + k * math.log(n)
    new = {}
    for n_ in values:
        if reference_params is not None and n_ not in reference_params:
            new[n_] = {"value": values[n_], "stderr": fitted[n_].stderr, "unit": fitted[n_].unit}
    return ModelScore(label, float(np.sqrt(ssr / n)),
                      float(np.sqrt(np.mean(r[in_hold] ** 2))) if in_hold.any() else None, n, k, aic, bic, new, res)


@dataclass(frozen=True)
class Comparison:
    """Per corner, the score of every parameter file (the reference first)."""

    corners: dict[str, list[ModelScore]]
    holdout: tuple[int, ...]

    def __getitem__(self, corner: str) -> list[ModelScore]:
        return self.corners[corner]

    def to_dict(self) -> dict:
        return {c: {"models": [m.to_dict() for m in ms], "verdict": verdict(ms)} for c, ms in self.corners.items()}


def compare(files: Sequence[FittedModel], tel: "Telemetry", *, holdout: Sequence[int] = (),
            corners: Sequence[str] | None = None) -> Comparison:
    """Score every fitted model (parameter file) per corner; the first is the reference."""
    if len(files) < 2:
        raise TyrefitError("compare needs at least two parameter files (the baseline first)")
    missing = [lp for lp in holdout if lp not in tel.lap_numbers]
    if missing:
        raise TyrefitError(f"held-out lap(s) {missing} are not in {tel.meta.source}; laps: {tel.lap_numbers}")
    if holdout and not [lp for lp in tel.lap_numbers if lp not in set(holdout)]:
        raise TyrefitError(f"--holdout-laps holds out every lap of {tel.meta.source} ({', '.join(map(str, holdout))}): "
                           "no lap is left to fit; hold out fewer laps, e.g. the last one")
    common = set.intersection(*[set(f.corners) for f in files]) & set(tel.corners)
    wanted = [c for c in (corners or CORNERS) if c in common]
    if not wanted:
        raise TyrefitError("no corner is in every parameter file and usable in the recording")
    out: dict[str, list[ModelScore]] = {}
    for c in wanted:
        ref = set(files[0].parameters(c).valuesdict())
        rows = []
        for i, pf in enumerate(files):
            label = "baseline" if i == 0 else "+ " + ", ".join(
                e["name"] for e in model_spec(pf.model)["effects"]) or pf.source
            rows.append(score(pf, tel, c, holdout, f"{label} [{pf.source}]", ref if i else None))
        out[c] = rows
    return Comparison(out, tuple(holdout))


def verdict(rows: list[ModelScore], min_gain: float = 0.01) -> str:
    """Plain-language call on the last model against the first."""
    a, b = rows[0], rows[-1]
    parts = [f"fitted laps RMSE {a.rmse_fit:.3f} → {b.rmse_fit:.3f} °C, ΔAIC {b.aic - a.aic:+.1f}, "
             f"ΔBIC {b.bic - a.bic:+.1f}"]
    if a.rmse_holdout is not None and b.rmse_holdout is not None:
        gain = (a.rmse_holdout - b.rmse_holdout) / a.rmse_holdout
        parts.append(f"held-out RMSE {a.rmse_holdout:.3f} → {b.rmse_holdout:.3f} °C ({-100 * gain:+.1f} %)")
        if gain < min_gain:
            parts.append("the added term does NOT pay for itself on held-out data: keep the simpler model")
        elif b.bic > a.bic:
            parts.append("better on held-out laps, but BIC does not favour it: check on more data")
        else:
            parts.append("the added term pays for itself (held-out error falls, BIC favours it)")
    elif b.bic > a.bic:
        parts.append("BIC does not favour the extra term (no held-out laps to check)")
    return "; ".join(parts)
