"""An honest verdict per corner: the noise floor, the share of the error a refit explains, and signs.

The noise floor is estimated from the data alone: the second differences of the
residual on the sensor's own, evenly spaced samples, ``d_i = r_{i+1} - 2 r_i + r_{i-1}``,
have a standard deviation of ``sqrt(6) sigma`` for white noise of standard deviation
``sigma``, while the slow part of the residual (whatever the model misses, which
changes over seconds) all but cancels in them.  The spread is taken robustly (the
median absolute deviation times 1.4826), so spikes and a few steps do not inflate it.
A sensor whose noise is itself filtered (correlated from sample to sample) gives a
floor below its true noise; the verdict then errs towards "not clean".

The verdict rules are in :func:`verdict` and docs/diagnostics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..model import effects as fx

if TYPE_CHECKING:  # pragma: no cover
    from .candidates import Candidate
    from .stats import Thresholds

#: an RMSE "reaches the floor" when it is at most this share above it
FLOOR_MARGIN = 0.10
#: a refit explains a "meaningful share" of the structured variance from this share on
MEANINGFUL_SHARE = 0.30

CLEAN = "clean"
EXPLAINED = "explained"
PARTLY_EXPLAINED = "partly_explained"
UNEXPLAINED = "unexplained"
VERDICTS = (CLEAN, EXPLAINED, PARTLY_EXPLAINED, UNEXPLAINED)

WITHIN_BOUNDS = "within bounds"
OUTSIDE_BOUNDS = "outside bounds"


def explained_share(rmse_base: float, rmse_refit: float | None, floor: float) -> float | None:
    """Share of the structured variance ``rmse_base**2 - floor**2`` a refit removes.

    ``(rmse_base**2 - rmse_refit**2) / (rmse_base**2 - floor**2)``, clipped to [0, 1];
    None when there is no refit, no floor, or no structured variance to explain.
    """
    if rmse_refit is None or not math.isfinite(floor) or not math.isfinite(rmse_refit):
        return None
    structured = rmse_base**2 - floor**2
    if structured <= 0:
        return None
    return float(min(1.0, max(0.0, (rmse_base**2 - rmse_refit**2) / structured)))


def structured_variance(rmse_base: float, floor: float) -> float | None:
    """``rmse_base**2 - floor**2`` [degC^2], floored at 0 (None without a floor)."""
    if not math.isfinite(floor):
        return None
    return float(max(0.0, rmse_base**2 - floor**2))


def reaches_floor(rmse: float, floor: float) -> bool:
    """Whether ``rmse`` is at most ``FLOOR_MARGIN`` above the noise floor."""
    return math.isfinite(floor) and rmse <= (1.0 + FLOOR_MARGIN) * floor


@dataclass(frozen=True)
class Verdict:
    """What the diagnosis concludes for one corner."""

    verdict: str
    noise_floor_C: float
    structured_variance_C2: float | None
    #: the best refitted, significant, within-bounds candidate (None if none was refitted)
    best_effect: str | None
    best_refit_rmse_C: float | None
    explained_share: float | None


def verdict(rmse_base: float, floor: float, white: bool, any_significant: bool,
            best_effect: str | None, best_refit_rmse: float | None) -> Verdict:
    """The verdict of one corner (rules in docs/diagnostics.md).

    ``white``: the residual passes the Ljung-Box test; ``any_significant``: some
    identifiable candidate, inside or outside its bounds, is significant after the
    Bonferroni correction; ``best_effect``/``best_refit_rmse``: the significant,
    within-bounds candidate whose refit reached the lowest RMSE.
    """
    share = explained_share(rmse_base, best_refit_rmse, floor)
    if reaches_floor(rmse_base, floor) and white and not any_significant:
        v = CLEAN
    elif best_refit_rmse is not None and reaches_floor(best_refit_rmse, floor):
        v = EXPLAINED
    elif share is not None and share >= MEANINGFUL_SHARE:
        v = PARTLY_EXPLAINED
    else:
        v = UNEXPLAINED
    return Verdict(v, floor, structured_variance(rmse_base, floor), best_effect, best_refit_rmse, share)


#: physical readings of a library effect whose score-test direction leaves its bounds,
#: keyed by (effect, parameter, side); side "below" the lower bound or "above" the upper one
BOUND_READINGS: dict[tuple[str, str, str], str] = {
    ("sensor_lag", "tau_sensor", "below"):
        "the reading leads the model: the sensor sees something faster than the tread (a thin surface layer "
        "reacting before the bulk tread the model follows, or tread time stamps late against the other channels)",
    ("brake_heat", "k_brake", "below"):
        "the tread is cooler than the model where the brakes work: the model already puts more heat into the "
        "tyre under braking than it gets, or braking cools it (ducts blowing air onto the tyre)",
    ("hysteresis", "k_hyst", "below"):
        "the carcass heats less with rolling load than the model says: its deflection heat is too large, "
        "not too small",
    ("radiation", "emissivity", "below"):
        "the hot tread keeps more heat than the model says, as if it gained heat with temperature: no "
        "radiative loss does that; the model's losses at high temperature are too large",
    ("convection_scale", "k_conv", "below"):
        "the tread would lose less than 10 % of eq. 6's convection: the convection law or the speed channel "
        "is wrong, not its scale",
    ("sensor_gain", "sensor_gain", "below"):
        "the reading's excursions would be less than half the tread's: a wrong channel or unit, not a gain error",
    ("sensor_gain", "sensor_gain", "above"):
        "the reading's excursions would be more than 1.5 times the tread's: a wrong channel or unit, "
        "not a gain error",
}


def bound_reading(effect: str, parameter: str, side: str, value: float, bounds: tuple[float, float]) -> str:
    """One line saying what a candidate's out-of-bounds direction means physically."""
    known = BOUND_READINGS.get((effect, parameter, side))
    where = f"{parameter} would have to be {value:.3g}, {side} its bounds [{bounds[0]:g}, {bounds[1]:g}]"
    if known:
        return f"{where}: {known}"
    return (f"{where}: the data ask for the effect to act the other way, or far beyond any plausible size; "
            "it is no improvement a refit can reach")


def _temperature(value: float) -> str:
    """A temperature in degC for the advice ("an unknown" when it could not be estimated)."""
    return f"a {value:.3f} degC" if math.isfinite(value) else "an unknown"


def decide(pw: float, rep_share: float, rmse_base: float, floor: float, cands: "list[Candidate]",
           drift: dict, th: "Thresholds", user_candidates: bool = False) -> tuple[Verdict, list[str], list[str]]:
    """The verdict of one corner, the reasoning behind it and the advice that follows."""
    reasoning: list[str] = []
    advice: list[str] = []
    white = pw >= th.whiteness_alpha
    reasoning.append(f"residual {'is' if white else 'is not'} white (Ljung-Box p = {pw:.2g}, "
                     f"threshold {th.whiteness_alpha:g})")
    if math.isfinite(floor):
        reasoning.append(f"noise floor {floor:.3f} degC (from the residual's second differences); baseline RMSE "
                         f"{rmse_base:.3f} degC")
    if math.isfinite(rep_share):
        reasoning.append(f"{100 * rep_share:.0f} % of the residual variance repeats with lap position")
    significant = [c for c in cands if c.p_value_corrected < th.candidate_alpha and c.identifiable]
    sig = [c for c in significant if c.direction == WITHIN_BOUNDS]
    refitted = [c for c in sig if c.refit and "rmse_C" in c.refit]
    best = min(refitted, key=lambda c: c.refit["rmse_C"]) if refitted else None
    v = verdict(rmse_base, floor, white, bool(significant), best.name if best else None,
                best.refit["rmse_C"] if best else None)
    if sig:
        lead = best or sig[0]
        reasoning.append(f"best candidate {lead.name}: predicted RMSE {lead.predicted_rmse_C:.3f} degC, "
                         f"chi2({lead.dof}) = {lead.statistic:.4g}, corrected p = {lead.p_value_corrected:.2g}")
        if best is not None:
            share = "" if v.explained_share is None else f", {100 * v.explained_share:.0f} % of the structured variance"
            reasoning.append(f"refitting with {best.name} gives RMSE {best.refit['rmse_C']:.3f} degC{share}")
    else:
        reasoning.append("no candidate effect within its bounds is significant after the Bonferroni correction")
    unstable = [n for n, d in drift.items() if d.get("p_value") is not None and d["p_value"] < th.candidate_alpha]
    if unstable:
        reasoning.append(f"parameter(s) {', '.join(unstable)} change from lap to lap beyond their uncertainty")
    where = "any effect in the library" + (" or among the candidates given" if user_candidates else "")
    if v.verdict == CLEAN:
        advice.append("the model explains the data to the noise: nothing to add")
    elif v.verdict == EXPLAINED:
        advice.append(f"add {best.name} (tyrefit fit FILE --add {best.name}): its refit leaves "
                      f"{best.refit['rmse_C']:.3f} degC against {_temperature(floor)} floor; compare on held-out "
                      "laps (tyrefit compare)")
    elif best is not None:
        kind = "library effect" if best.name in fx.names() else "candidate"
        advice.append(f"the best {kind} ({best.name}) leaves {best.refit['rmse_C']:.3f} degC against "
                      f"{_temperature(floor)} floor ({100 * (v.explained_share or 0.0):.0f} % of the structured "
                      f"variance explained); the error is not explained by {where}: write a term of your own "
                      "(see docs) guided by the worst sections and phase table")
    else:
        advice.append(f"the residual ({rmse_base:.3f} degC against {_temperature(floor)} floor) is structured "
                      f"but the error is not explained by {where}: write a term of your own (see docs) guided by "
                      "the worst sections and phase table")
    for c in significant:
        if c.direction == OUTSIDE_BOUNDS:
            advice.append(f"{c.name} points outside its bounds (chi2({c.dof}) = {c.statistic:.4g}), so adding it "
                          f"cannot help: {c.bound_reading}")
    for c in cands:
        if c.absorbed:
            with_c = c.surviving_share_with_carcass
            help_c = (f"a measured carcass temperature would leave {100 * with_c:.0f} % of it"
                      if with_c is not None else "")
            advice.append(f"{c.name} cannot be separated from {c.correlated_with} on this data: a refit keeps only "
                          f"{100 * c.surviving_share:.1f} % of its signal (|corr| {c.max_correlation:.2f}); "
                          + (help_c + "; " if help_c else "")
                          + "a run with different braking or loads would change its signature")
    reasoning.append(f"verdict: {v.verdict}")
    return v, reasoning, advice
