"""Replay a fitted model over a recording: the one way tyrefit scores a fit on data.

The rule for the initial state (a recording does not measure the carcass, so it has to come from
somewhere): the state is set **at the start of the span that is simulated** (the first lap of
``laps``), and it is

- ``"fitted"``: the fit's own initial state.  Only for the recording and laps the model was fitted
  on; the replay is then exactly the fit's trajectory.
- ``"estimate"``: estimated with every model parameter held, from the tread readings of the
  *estimation laps* only (by default the fitted laps inside the span when this is the recording
  the model was fitted on, else every lap of the span), while the model is integrated from the
  start of the span.  A held-out lap before the fitted laps is therefore simulated from a state
  that its own readings did not choose, and no state found later in the recording is applied
  earlier.  The carcass is always estimated; the tread too when the estimation laps begin the
  span (its first reading's noise would otherwise leave a transient), else the tread starts
  from its first reading.
- a mapping ``{"carcass_temp_C": ..., "tread_temp_C": ...}`` (the tread may be left out: its
  first reading then).
- ``"auto"`` (the default): ``"fitted"`` when it applies, else ``"estimate"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Mapping

import numpy as np

from ..exceptions import FitSetupError
from ..model.constants import INITIAL_TEMP_RANGE_C
from .fitted import FitStats, FittedModel
from .options import CARCASS0, TREAD0, FitOptions
from .result import CornerFit
from .solve import fit

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry

INITIAL_RULES = ("auto", "fitted", "estimate")


@dataclass(frozen=True)
class Replay:
    """One corner of a fitted model replayed over a recording."""

    corner: str
    #: how the initial state was set: "fitted", "estimated" or "given"
    initial: str
    #: the state at the start of the span: {"tread_temp_C": ..., "carcass_temp_C": ...}
    initial_state: Mapping[str, float]
    #: the laps whose readings estimated it (empty unless estimated)
    estimated_on: tuple[int, ...]
    #: the replay as a fit with everything held: statistics over the span, the residual series
    fit: CornerFit
    #: the fitted model's own statistics (on the data it was fitted on)
    fitted: FitStats

    @property
    def stats(self) -> FitStats:
        return self.fit.stats

    def rmse_on(self, laps: Iterable[int]) -> float | None:
        """RMSE over the readings of ``laps`` (None when the span has none there)."""
        res = self.fit.residuals
        r = res["residual"].to_numpy()[np.isin(res["lap"].to_numpy(), list(laps))]
        return float(np.sqrt(np.mean(r ** 2))) if r.size else None

    def to_dict(self) -> dict:
        return {"corner": self.corner, "initial": self.initial, "initial_state": dict(self.initial_state),
                "estimated_on": list(self.estimated_on), "fit": self.stats.to_dict(),
                "fitted": self.fitted.to_dict()}


def replay(fitted: FittedModel, telemetry: "Telemetry", corner: str, *, laps: Iterable[int] | None = None,
           initial: str | Mapping[str, float] = "auto", estimate_on: Iterable[int] | None = None) -> Replay:
    """Simulate one corner of ``fitted`` along ``telemetry`` (the laps ``laps``, default all) and compare
    it with the tread readings; the initial state follows the module's rule (``initial``).

    ``estimate_on``: the estimation laps (default: see the module docstring).
    """
    cm = fitted.corner(corner)
    if corner not in telemetry.corners:
        raise FitSetupError(f"corner {corner}: {telemetry.meta.source} has no usable tread temperature there")
    tel = telemetry.select_laps(sorted({int(v) for v in laps})) if laps is not None else telemetry
    span = list(tel.lap_numbers)
    values = cm.params.valuesdict()
    built = fitted.build()
    rule = _rule(initial)
    if rule == "auto":
        rule = "fitted" if fitted.fitted_on(tel) and len(cm.initial_states) == 1 else "estimate"
    estimated_on: tuple[int, ...] = ()
    if rule == "fitted":
        if not fitted.fitted_on(tel):
            raise FitSetupError(f"corner {corner}: the fitted initial state belongs to the recording and laps "
                                f"{list(fitted.laps)} the model was fitted on, not to {tel.meta.source} laps {span}; "
                                "use initial='estimate'")
        start = dict(cm.initial_states[0])
    elif rule == "estimate":
        estimated_on = tuple(_estimation_laps(fitted, tel, estimate_on))
        options = FitOptions(fix=dict(values), estimate_tread0=estimated_on[0] == span[0], gaps=fitted.gaps,
                             residual_laps=estimated_on)
        start = dict(fit(tel, model=built, corners=[corner], options=options)[corner].initial_states[0])
        rule = "estimated"
    else:
        start = _given(initial)
        rule = "given"
    held = {**values, CARCASS0: start["carcass_temp_C"]}
    if "tread_temp_C" in start:
        held[TREAD0] = start["tread_temp_C"]
    whole = fit(tel, model=built, corners=[corner], options=FitOptions(fix=held, gaps=fitted.gaps))[corner]
    return Replay(corner, rule, dict(whole.initial_states[0]), estimated_on, whole, cm.stats)


def replay_corners(fitted: FittedModel, telemetry: "Telemetry", *, corners: Iterable[str] | None = None,
                   **kwargs) -> dict[str, Replay]:
    """:func:`replay` of every corner of ``fitted`` (or of ``corners``) the recording can score."""
    wanted = [c for c in (corners or fitted.corners) if c in fitted.corners and c in telemetry.corners]
    return {c: replay(fitted, telemetry, c, **kwargs) for c in wanted}


def _rule(initial) -> str:
    if isinstance(initial, str):
        if initial not in INITIAL_RULES:
            raise FitSetupError(f"initial state {initial!r}: use one of {', '.join(INITIAL_RULES)} or a mapping "
                                "{carcass_temp_C: ..., tread_temp_C: ...}")
        return initial
    return "given"


def _given(initial: Mapping[str, float]) -> dict[str, float]:
    lo, hi = INITIAL_TEMP_RANGE_C
    if not isinstance(initial, Mapping) or "carcass_temp_C" not in initial or \
            set(initial) - {"carcass_temp_C", "tread_temp_C"}:
        raise FitSetupError(f"initial state {initial!r}: give carcass_temp_C (and optionally tread_temp_C)")
    out = {}
    for key, v in initial.items():
        try:
            t = float(v)
        except (TypeError, ValueError):
            t = math.nan
        if not (math.isfinite(t) and lo <= t <= hi):
            raise FitSetupError(f"initial {key.replace('_temp_C', '')} temperature {v!r}: give a temperature "
                                f"from {lo:g} to {hi:g} °C (or leave it out to estimate it)")
        out[key] = t
    return out


def _estimation_laps(fitted: FittedModel, tel: "Telemetry", given: Iterable[int] | None) -> list[int]:
    span = list(tel.lap_numbers)
    if given is not None:
        laps = [lp for lp in sorted({int(v) for v in given}) if lp in span]
        if not laps:
            raise FitSetupError(f"no estimation lap {sorted(given)} is in the replayed laps {span}")
        return laps
    inputs = fitted.provenance.get("inputs") or []
    same = len(inputs) == 1 and isinstance(inputs[0], dict) and inputs[0].get("sha256") == tel.meta.sha256
    laps = [lp for lp in fitted.laps if lp in span] if same else []
    return laps or span


__all__ = ["replay", "replay_corners", "Replay", "INITIAL_RULES"]
