"""Derived inputs as suspects: score-test candidates for an error in the estimated wheel inputs.

When the wheel inputs were derived from the car's motion (:mod:`tyrefit.vehicle.derive`), a residual
may come from a wrong estimate rather than from missing physics.  Each candidate here is a tread heat
``p1`` times the change of the sliding power ``u_n (|Fx kappa| + |Fy tan alpha|)`` that a wrong input
gives, in a form p1-p3 cannot absorb (a common scale of both slips is p1 itself):

====================  ==========================================================  ===============
candidate             heat (p1 x change of the sliding power)                      suspect
====================  ==========================================================  ===============
slip_scale_ratio      r u_n (|Fy tan alpha| - |Fx kappa|)                          slip angle
slip_angle_offset     u_n (|Fy tan(alpha + d)| - |Fy tan alpha|)                   slip angle
load_split_lr         k tanh(Fy / F0) P_slide  (odd in the bend direction)         wheel loads
load_split_fr         k (u_n / V_REF)^2 P_slide  (the speed-dependent axle split)   wheel loads
====================  ==========================================================  ===============

``slip_scale_ratio`` is the ratio of the slip-angle and slip-ratio scales, ``slip_angle_offset`` a
constant slip-angle error (toe, a steering offset, a biased body slip), ``load_split_lr`` moves load
between the inner and outer wheel (CoG height, roll balance), ``load_split_fr`` between the axles in
proportion to the downforce (aero balance).  :func:`input_candidates` offers those whose input was
derived; the diagnosis marks them ``kind: input`` and reads them as :func:`reading` says.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from ..model.parameters import Parameter
from ..model.terms import EPS_FORCE_SLIP, Context, Term

__all__ = ["INPUT_CANDIDATES", "InputCandidate", "input_candidates", "marked", "reading", "suspect_of",
           "with_input_reading"]

#: force scale of the bend-direction switch of ``load_split_lr`` [N]
F_SWITCH = 500.0
#: reference speed of ``load_split_fr`` [m/s]
V_REF = 50.0


class InputCandidate(Term):
    """A tread heat that stands for an error in one derived input."""

    into = {"tread": +1}
    #: the derived input channel it suspects (base name)
    suspect = ""
    #: what the suspect is, in the verdict
    described = ""

    def _lateral(self, x: Context) -> ca.SX:
        return x.smooth_abs(x.u("fy") * ca.tan(x.u("slip_angle")), EPS_FORCE_SLIP)

    def _longitudinal(self, x: Context) -> ca.SX:
        return x.smooth_abs(x.u("fx") * x.u("slip_ratio"), EPS_FORCE_SLIP)


class SlipScaleRatio(InputCandidate):
    name = "slip_scale_ratio"
    suspect, described = "slip_angle", "the derived slip angle (tyre model)"
    parameters = (Parameter("r_slip", 0.0, (-0.9, 0.9), "1",
                            "slip-angle scale relative to the slip-ratio scale, minus 1 (a common scale is p1)"),)

    def heat(self, x: Context) -> ca.SX:
        return x.p("r_slip") * x.p("p1") * x.q("un_abs") * (self._lateral(x) - self._longitudinal(x))


class SlipAngleOffset(InputCandidate):
    name = "slip_angle_offset"
    suspect, described = "slip_angle", "the derived slip angle (tyre model)"
    parameters = (Parameter("d_alpha", 0.0, (-0.05, 0.05), "rad", "constant error of the slip angle"),)

    def heat(self, x: Context) -> ca.SX:
        shifted = x.smooth_abs(x.u("fy") * ca.tan(x.u("slip_angle") + x.p("d_alpha")), EPS_FORCE_SLIP)
        return x.p("p1") * x.q("un_abs") * (shifted - self._lateral(x))


class LoadSplitLeftRight(InputCandidate):
    name = "load_split_lr"
    suspect, described = "fz", "the derived left/right load split (car description)"
    parameters = (Parameter("k_lr", 0.0, (-0.5, 0.5), "1", "relative heat change with the bend direction"),)

    def heat(self, x: Context) -> ca.SX:
        return x.p("k_lr") * ca.tanh(x.u("fy") / F_SWITCH) * x.p("p1") * x.q("sliding_power")


class LoadSplitFrontRear(InputCandidate):
    name = "load_split_fr"
    suspect, described = "fz", "the derived front/rear load split (aero balance)"
    parameters = (Parameter("k_fr", 0.0, (-0.5, 0.5), "1", "relative heat change per (u_n / 50 m/s)^2"),)

    def heat(self, x: Context) -> ca.SX:
        return x.p("k_fr") * (x.q("un_abs") / V_REF) ** 2 * x.p("p1") * x.q("sliding_power")


#: every input candidate, in the order of the module docstring
INPUT_CANDIDATES: tuple[type[InputCandidate], ...] = (SlipScaleRatio, SlipAngleOffset, LoadSplitLeftRight,
                                                      LoadSplitFrontRear)


def input_candidates(tel) -> list[InputCandidate]:
    """The candidates whose suspect input ``tel`` derived (none for measured inputs)."""
    derived = {name.rsplit("_", 1)[0] for name in tel.meta.derived}
    return [cls() for cls in INPUT_CANDIDATES if cls.suspect in derived]


def suspect_of(name: str) -> InputCandidate | None:
    """The input candidate called ``name`` (None for an effect)."""
    return next((cls() for cls in INPUT_CANDIDATES if cls.name == name), None)


def reading(name: str) -> str:
    """The verdict's reading of a leading input candidate."""
    cand = suspect_of(name)
    return (f"the error may come from {cand.described}, not from missing physics: {name} leads the ranking; "
            "check the car description (docs/car.md) or log the sensor that measures it before adding an effect")


def marked(cands: list) -> list:
    """The score-test candidates with the input candidates marked ``kind="input"``."""
    return [replace(c, kind="input") if suspect_of(c.name) is not None else c for c in cands]


def with_input_reading(cands: list, reasoning: list[str], advice: list[str], alpha: float
                       ) -> tuple[list[str], list[str]]:
    """Reasoning and advice of a corner whose leading candidate (significant at ``alpha``) is an input
    candidate: its :func:`reading` leads the advice and joins the reasoning (an input candidate is not
    an effect to ``--add``)."""
    lead = cands[0] if cands else None
    if lead is None or lead.kind != "input" or lead.p_value_corrected >= alpha:
        return reasoning, advice
    text = reading(lead.name)
    kept = [a for a in advice if not a.startswith(f"add {lead.name} ")]
    return [*reasoning[:-1], text, *reasoning[-1:]], [text, *kept]
