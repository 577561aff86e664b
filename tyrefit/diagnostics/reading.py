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
#: forms whose cross-validated errors differ by less than this share explain the reading equally well: the
#: simpler wins, in the order tread heat, carcass heat (the tread heat seen through the carcass), sensor
FORM_TIE = 0.05
#: where a heat form's heat enters the balance, and the phrase for it
HEAT_FORMS = {"tread": "the tread", "carcass": "the carcass"}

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


def tread_response(sampler: FeatureSampler, Q: np.ndarray, into: str = "tread") -> np.ndarray:
    """The modelled tread's answer [K] to extra heats ``Q`` (samples x k) [W] into the tread or the carcass.

    The tread/carcass balance linearised along the replay: ``m_t c_t dT' = Q_t - G dT + G_c dC``
    and ``m_c c_c dC' = G_c (dT - dC) + Q_c``, ``G`` the tread's conductance to air, track and
    carcass and ``G_c`` that to the carcass; the tread step is exact for ``Q_t`` and ``dC`` held
    over a sample step, the carcass step explicit.  ``into``: where ``Q`` enters, "tread" (``Q_t``)
    or "carcass" (``Q_c``).  Both start from 0 in every segment (the absorbed initial states
    take the rest).

    The step is ``s_j = M_j s_(j-1) + b_j q_j`` with ``s = (dT, dC)``.  It is solved block by
    block (``RESPONSE_BLOCK`` steps): within a block ``s_j = P_j (s_0 + sum_(i<=j) P_i^-1 b_i q_i)``
    with ``P_j = M_j ... M_1`` (well conditioned over a block), for every block and heat at once;
    the blocks are then chained.
    """
    if into not in HEAT_FORMS:
        raise TyrefitError(f"a heat enters {' or '.join(HEAT_FORMS.values())}, not {into!r}")
    Q = np.asarray(Q, dtype=float).reshape(sampler.t.size, -1)
    out = np.zeros_like(Q)
    for seg, plan in zip(sampler.segs, _plans(sampler, into)):
        for lo in range(0, Q.shape[1], RESPONSE_COLUMNS):
            out[seg, lo:lo + RESPONSE_COLUMNS] = _chained(plan, Q[seg, lo:lo + RESPONSE_COLUMNS])
    return out


#: steps per block of :func:`tread_response`, and heats answered at once
RESPONSE_BLOCK = 256
RESPONSE_COLUMNS = 128


def _plans(sampler: FeatureSampler, into: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per segment, the block products ``P_j`` and the weights ``P_j^-1 b_j`` of :func:`tread_response`:
    they depend on the replay only, not on the heats, so a sampler computes them once per ``into``."""
    cache = vars(sampler).setdefault("_response_plans", {})
    if into in cache:
        return cache[into]
    G, mc = sampler.conductance, sampler.heat_capacity
    gc, mcc = sampler.carcass_conductance, sampler.carcass_capacity
    plans = []
    for seg in sampler.segs:
        h = np.diff(sampler.t[seg], prepend=sampler.t[seg[0]])
        a = np.exp(-G[seg] * h / mc)
        b = (1.0 - a) / G[seg]
        c = h * gc / mcc
        M = np.empty((seg.size, 2, 2))
        M[:, 0, 0], M[:, 0, 1] = a, b * gc
        M[:, 1, 0], M[:, 1, 1] = c * a, 1.0 - c + c * b * gc
        B = np.column_stack([b, c * b]) if into == "tread" else np.column_stack([np.zeros(seg.size), h / mcc])
        L = RESPONSE_BLOCK
        nb = -(-seg.size // L)
        pad = nb * L - seg.size
        Mb = np.concatenate([M, np.broadcast_to(np.eye(2), (pad, 2, 2))]).reshape(nb, L, 2, 2)
        Bb = np.concatenate([B, np.zeros((pad, 2))]).reshape(nb, L, 2)
        P = np.empty_like(Mb)
        P[:, 0] = Mb[:, 0]
        for j in range(1, L):
            P[:, j] = Mb[:, j] @ P[:, j - 1]
        plans.append((P, np.linalg.solve(P, Bb[..., None])[..., 0]))
    cache[into] = plans
    return plans


def _chained(plan: tuple[np.ndarray, np.ndarray], q: np.ndarray) -> np.ndarray:
    """dT of ``s_j = M_j s_(j-1) + B_j q_j`` from ``s = 0`` (``plan``: :func:`_plans`' for the segment,
    ``q``: n x k)."""
    P, W = plan
    n, k = q.shape
    nb, L = P.shape[:2]
    qb = np.concatenate([q, np.zeros((nb * L - n, k))]).reshape(nb, L, k)
    C0 = np.cumsum(W[:, :, 0, None] * qb, axis=1)
    C1 = np.cumsum(W[:, :, 1, None] * qb, axis=1)
    # s_j = P_j (s_0 + C_j): chain the blocks' start states
    s0 = np.zeros((nb, k))
    s1 = np.zeros((nb, k))
    for i in range(1, nb):
        e0, e1 = C0[i - 1, -1] + s0[i - 1], C1[i - 1, -1] + s1[i - 1]
        s0[i] = P[i - 1, -1, 0, 0] * e0 + P[i - 1, -1, 0, 1] * e1
        s1[i] = P[i - 1, -1, 1, 0] * e0 + P[i - 1, -1, 1, 1] * e1
    dT = P[:, :, 0, 0, None] * (C0 + s0[:, None]) + P[:, :, 0, 1, None] * (C1 + s1[:, None])
    return dT.reshape(nb * L, k)[:n]


@dataclass(frozen=True)
class FormChoice:
    """Which form explains the reading best in lap-wise cross-validation, and each form's error [degC]."""

    kind: str
    #: cross-validated error of each form proposed ("term", "carcass", "sensor") [degC]
    errors: dict[str, float]
    cv_error_empty_C: float

    def summary(self) -> dict:
        return {**self.errors, "none": self.cv_error_empty_C}

    def contenders(self, margin: float = FORM_MARGIN) -> tuple[str, ...]:
        """The forms that may still win once their shapes are refined: those whose error is at most
        ``margin`` times the best one's."""
        best = self.errors[self.kind]
        return tuple(k for k, e in self.errors.items() if k == self.kind or e <= margin * best)


def choose_form(reading: FeatureSampler, proposals: dict[str, tuple[object, Sequence[Feature]]]) -> FormChoice:
    """The form whose features explain what the reading misses best: ``proposals`` maps each form to its
    sampler in the reading's space (a :class:`ResponseSampler` for a heat, ``reading`` for the sensor)
    and its features.  A form without features scores the empty model's error.  Forms whose errors are
    within ``FORM_TIE`` of each other explain the reading equally well, and the earlier in ``proposals``
    wins: a later form must be ``FORM_TIE`` better than the one chosen so far."""
    empty = cv_errors(RegressionData(np.zeros((reading.target.size, 0)), reading.target, reading.laps,
                                     reading.absorbed))[1]
    errors = {k: (cv_errors(smp.data(list(feats)))[0] if feats else empty) for k, (smp, feats) in proposals.items()}
    kind = next(iter(errors))
    for k, e in errors.items():
        if e < (1.0 - FORM_TIE) * errors[kind]:
            kind = k
    return FormChoice(kind, errors, empty)


#: answers a :class:`ResponseSampler` keeps before it forgets them all
MAX_CACHED_RESPONSES = 2000


class ResponseSampler:
    """The tread form seen in the reading: heat features through the tread's linearised answer.

    The tread form's features are heats [W]; what they must explain is what the reading misses
    [degC].  This sampler gives the heat features of ``heat`` as the reading's answer to them
    (:func:`tread_response`), with the target, laps and absorbed directions of ``reading`` (the
    reading's exact sensitivities to the free parameters and initial states).  A coefficient here
    is the heat's own (the answer is linear in the heat).  The missing heat ``m_t c_t de/dt + G e``
    along the measured tread would be simpler, but it also carries the carcass's lagged answer to
    the tread's error, which no heat feature should explain; the reading does not.
    """

    def __init__(self, heat: FeatureSampler, reading: FeatureSampler, into: str = "tread") -> None:
        self.heat, self.reading, self.into = heat, reading, into
        self.target, self.absorbed, self.laps = reading.target, reading.absorbed, reading.laps
        self.base, self.tel, self.corner, self.ok, self.t = heat.base, heat.tel, heat.corner, heat.ok, heat.t
        self._cache: dict[tuple, np.ndarray] = {}

    def values(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> np.ndarray:
        """The heat features at every sample of the fit laps [W] (as :meth:`FeatureSampler.values`)."""
        return self.heat.values(features, shape)

    def evaluate(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> np.ndarray:
        """The reading's answer to each heat feature (usable rows), cached by feature and shape values."""
        shape = shape or {}
        keys = [(f.expr, tuple(float(shape.get(sp.name, sp.value)) for sp in f.shape)) for f in features]
        if len(self._cache) > MAX_CACHED_RESPONSES:
            self._cache.clear()
        todo = {k: f for k, f in zip(keys, features) if k not in self._cache}
        if todo:
            answer = self.reading.usable(tread_response(self.heat, self.heat.values(list(todo.values()), shape),
                                                        self.into))
            self._cache.update({k: answer[:, i] for i, k in enumerate(todo)})
        out = np.zeros((self.target.size, len(features)))
        for j, k in enumerate(keys):
            out[:, j] = self._cache[k]
        return out

    def evaluate_with_jacobian(self, features: Sequence[Feature], shape: dict[str, float]
                               ) -> tuple[np.ndarray, np.ndarray]:
        Q, J = self.heat.raw_with_jacobian(features, shape)
        n, k, m = J.shape
        answer = self.reading.usable(tread_response(self.heat, np.column_stack([Q, J.reshape(n, -1)]), self.into))
        return answer[:, :k], answer[:, k:].reshape(-1, k, m)

    def data(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> RegressionData:
        return RegressionData(self.evaluate(features, shape), self.target, self.laps, self.absorbed)
