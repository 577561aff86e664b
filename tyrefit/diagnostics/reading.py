"""The sensor form of discovery: what the reading misses, and the choice between a tread heat and a sensor.

An effect in the sensor reading (an IR sensor that reads high at speed, an offset that
follows the track's temperature) leaves the heat balance alone: the reading is
``y = T_tread + s(x)``.  :func:`reading_sampler` turns the discovery's
:class:`~.features.FeatureSampler` into one whose target is what the reading misses,
``measured - modelled`` (smoothed alike), whose features are evaluated along the modelled
tread (what the sensor looks at), and whose absorbed directions are the reading's exact
sensitivities to the baseline's free parameters and initial states (the fit's Jacobian
on the fit laps).  The same sparse regression then runs on :func:`reading_library`.

:func:`choose_form` decides between the two proposals in one space, the reading [degC],
with the same lap-wise cross-validation, target and absorbed directions: the sensor
form's features as they are, the tread form's features through the tread's linearised
answer to a heat (:func:`tread_response`).  The lower cross-validated error wins.  The forms
are compared first at the library's shape values; only a form within ``FORM_MARGIN`` of the
better one has its shapes refined before the final comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..exceptions import TyrefitError
from ..model.parameters import Parameter
from .features import _KN, KAPPA_THRESHOLDS, Feature, FeatureSampler, alpha_ramp, kappa_ramp, position_features
from .sparse import RegressionData, cv_errors

#: speed thresholds of the reading's speed ramps [m/s]
SPEED_THRESHOLDS = (30.0, 50.0, 70.0)
#: range a speed threshold may move in a refit [m/s]
SPEED_THRESHOLD_RANGE = (0.0, 120.0)
#: smoothing width of a speed ramp's kink [m/s]
SPEED_EPS = 0.5
#: slip-angle thresholds of the reading's slip ramps [rad]
READING_ALPHA_THRESHOLDS = (0.05, 0.1)
#: at the library's shapes, a form whose cross-validated error is more than this many times the other's
#: cannot win: its shapes are not refined (see ``FormChoice.contenders``)
FORM_MARGIN = 1.5

_SPEED = 'x.u("speed")'


def reading_library(lap_length: float | None = None) -> list[Feature]:
    """Sensor-side features: what the reading may add to the tread temperature [K per coefficient unit].

    An offset and a gain; speed, its ramps and its product with the tread's difference to
    the air; the tread's differences to the track, the air and the carcass, and the track's
    times the load; slip-angle and slip-ratio ramps; the load; and, with a finite positive
    ``lap_length`` [m], the lap-position harmonics and boxes of the heat library.  Every
    feature is affine in the tread temperature, as the model's inversion of the first
    reading requires.
    """
    out = [
        Feature("offset", "ca.SX(1.0)", "1", "sensor", (), note="a constant offset"),
        Feature("gain", "x.T_tread", "degC", "sensor", (), note="a gain error"),
        Feature("speed", _SPEED, "m s^-1", "speed", ("speed",), note="an offset growing with speed"),
        Feature("speed_air_diff", f'{_SPEED} * (x.u("ambient_temp") - x.T_tread)', "m s^-1 K", "temperature",
                ("speed", "ambient_temp"), note="speed times the air's difference to the tread"),
        Feature("track_diff", '(x.u("track_temp") - x.T_tread)', "K", "temperature", ("track_temp",),
                note="the track's difference to the tread (a reflection, a view of the track)"),
        Feature("air_diff", '(x.u("ambient_temp") - x.T_tread)', "K", "temperature", ("ambient_temp",),
                note="the air's difference to the tread"),
        Feature("carcass_diff", "(x.T_carcass - x.T_tread)", "K", "temperature", ("carcass",),
                note="the carcass's difference to the tread (the sensor sees below the surface)"),
        Feature("load_track_diff", f'{_KN} * (x.u("track_temp") - x.T_tread)', "kN K", "temperature",
                ("fz", "track_temp"), note="the load times the track's difference to the tread"),
        Feature("load", _KN, "kN", "slip_load", ("fz",), note="an offset growing with the load"),
        Feature("alpha", 'x.q("alpha_abs")', "rad", "slip_load", ("slip_angle",),
                note="an offset growing with |alpha|"),
    ]
    for i, v in enumerate(SPEED_THRESHOLDS):
        name = f"speed_ramp{i}"
        shape = (Parameter(f"{name}_th", v, SPEED_THRESHOLD_RANGE, "m s^-1", "speed threshold"),)
        out.append(Feature(name, f"x.smooth_pos({_SPEED} - {{{name}_th}}, {SPEED_EPS})", "m s^-1", "speed",
                           ("speed",), shape, note=f"max(speed - v, 0), v from {v} m/s"))
    slips = (("alpha_ramp", READING_ALPHA_THRESHOLDS, alpha_ramp, "rad", "slip_angle",
              "max(|alpha| - a, 0), a from {} rad"),
             ("kappa_ramp", KAPPA_THRESHOLDS, kappa_ramp, "1", "slip_ratio", "max(|kappa| - k, 0), k from {}"))
    for prefix, thresholds, make, unit, channel, note in slips:
        for i, start in enumerate(thresholds):
            ramp, shape = make(f"{prefix}{i}", start)
            out.append(Feature(f"{prefix}{i}", ramp, unit, "slip_load", (channel,), shape, note=note.format(start)))
    return out + position_features(lap_length)


def reading_sampler(sampler: FeatureSampler, jacobian: np.ndarray) -> FeatureSampler:
    """``sampler`` with what the reading misses as its target and ``jacobian`` (samples x unknowns:
    d reading / d free parameters and initial states, on the fit laps) as its absorbed directions."""
    J = np.asarray(jacobian, dtype=float)
    if J.ndim != 2 or J.shape[0] != sampler.t.size:
        raise TyrefitError(f"corner {sampler.corner}: the reading's sensitivities have {J.shape[0]} rows for "
                           f"{sampler.t.size} readings; this is a bug, please report it")
    return sampler.with_target(sampler.missed_reading, J, sampler.modelled)


def tread_response(sampler: FeatureSampler, Q: np.ndarray) -> np.ndarray:
    """The modelled tread's answer [K] to extra tread heats ``Q`` (samples x k) [W].

    The tread/carcass balance linearised along the replay: ``m_t c_t dT' = Q - G dT + G_c dC``
    and ``m_c c_c dC' = G_c (dT - dC)``, ``G`` the tread's conductance to air, track and
    carcass and ``G_c`` that to the carcass; the tread step is exact for ``Q`` and ``dC`` held
    over a sample step.  Both start from 0 in every segment (the absorbed initial states
    take the rest).
    """
    Q = np.asarray(Q, dtype=float).reshape(sampler.t.size, -1)
    G, mc = sampler.conductance, sampler.heat_capacity
    gc, mcc = sampler.carcass_conductance, sampler.carcass_capacity
    out = np.zeros_like(Q)
    for seg in sampler.segs:
        h = np.diff(sampler.t[seg], prepend=sampler.t[seg[0]])
        decay = np.exp(-G[seg] * h / mc)
        dT = np.zeros(Q.shape[1])
        dC = np.zeros(Q.shape[1])
        for j, i in enumerate(seg):
            dT = decay[j] * dT + (1.0 - decay[j]) * (Q[i] + gc * dC) / G[i]
            dC = dC + h[j] * gc * (dT - dC) / mcc
            out[i] = dT
    return out


@dataclass(frozen=True)
class FormChoice:
    """Which form explains the reading better in lap-wise cross-validation, and the errors [degC]."""

    kind: str
    cv_error_term_C: float
    cv_error_sensor_C: float
    cv_error_empty_C: float

    def summary(self) -> dict:
        return {"term": self.cv_error_term_C, "sensor": self.cv_error_sensor_C, "none": self.cv_error_empty_C}

    def contenders(self, margin: float = FORM_MARGIN) -> tuple[str, ...]:
        """The forms that may still win once their shapes are refined: the better one alone when the
        other's error is more than ``margin`` times its own, otherwise both."""
        errors = {"term": self.cv_error_term_C, "sensor": self.cv_error_sensor_C}
        other = "sensor" if self.kind == "term" else "term"
        return (self.kind,) if errors[other] > margin * errors[self.kind] else ("term", "sensor")


def choose_form(reading: FeatureSampler, heat: FeatureSampler, term: Sequence[Feature],
                sensor: Sequence[Feature]) -> FormChoice:
    """``"sensor"`` when the sensor form's features (``sensor``, on ``reading``) explain what the reading
    misses better than the tread heat's (``term``, on ``heat``, through :func:`tread_response`);
    otherwise ``"term"``.  A form without features scores the empty model's error."""
    empty = cv_errors(RegressionData(np.zeros((reading.target.size, 0)), reading.target, reading.laps,
                                     reading.absorbed))[1]
    term_err = sensor_err = empty
    if term:
        answer = reading.usable(tread_response(heat, heat.values(term)))
        term_err = cv_errors(RegressionData(answer, reading.target, reading.laps, reading.absorbed))[0]
    if sensor:
        sensor_err = cv_errors(reading.data(sensor))[0]
    kind = "sensor" if sensor and sensor_err < term_err else "term"
    return FormChoice(kind, term_err, sensor_err, empty)
