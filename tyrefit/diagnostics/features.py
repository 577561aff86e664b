"""The feature library of :mod:`.discover`: candidate tread heat flows written as Context expressions.

Every feature is a small expression of the model's own quantities (``x.q``, ``x.u``,
``x.c``, ``x.p``, ``x.T_tread``, ``x.T_carcass``) in the text a generated term file
contains.  :class:`FeatureTerm` turns one into a model term, so the values the
regression sees are the values the written term produces.  A feature may carry
*shape* parameters (a slip threshold, the edges of a stretch of track): their start
values are parameters of the feature's term, refined by the regression and then
free parameters of the discovered term when it is refitted.

Groups (``Feature.group``):

* ``flow``: the paper's flows and their building blocks (sliding power and its
  longitudinal and lateral parts, brake power, the deflection heat's ``u_n Fx^2/|Fz|``);
* ``temperature``: products of the conductances and plain channels with the tread's
  temperature differences to air, track and carcass;
* ``sensor``: a sensor offset or gain written as the heat it takes to hold the tread
  that far off, ``G_total * 1 K`` and ``G_total * T_tread`` (``G_total`` the tread's
  conductance to air, track and carcass);
* ``slip_load``: ramps ``max(|alpha| - a, 0)`` and ``max(|kappa| - k, 0)``, their squares, times
  the load, and powers of the load;
* ``position``: harmonics of the lap position and smooth boxes over stretches of track.

:class:`FeatureSampler` evaluates features and the missing tread heat along one
corner's replayed fit laps.
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Sequence

import casadi as ca

import numpy as np
from scipy.signal import savgol_coeffs
from scipy.sparse import csr_matrix

from ..exceptions import ModelError, TyrefitError
from ..model.model import BuiltModel, ThermalModel
from ..model.parameters import Parameter
from ..model.simulate import model_inputs
from ..model.terms import Context, Convection, Deflection, Friction, Term, TrackConduction, TreadCarcass
from .dense import call, dense_function
from .heat import missing_heat, smooth, smoothing_window
from .sparse import RegressionData

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import CornerFit, FittedModel
    from ..io.telemetry import Telemetry

#: prefix of the feature terms' names while the library is evaluated
FEATURE_PREFIX = "discover_feature_"
#: slip-angle thresholds of the ramps [rad]
ALPHA_THRESHOLDS = (0.03, 0.06, 0.1)
#: slip-ratio thresholds of the ramps [-]
KAPPA_THRESHOLDS = (0.02, 0.05)
#: lap-position harmonics
HARMONICS = (1, 2, 3)
#: number of stretches of track the lap is cut into for the position boxes
N_SECTIONS = 16
#: lengths of the stretches of track, in sections
SECTION_SPANS = (1, 2, 3)
#: smoothing width of a ramp's kink [rad or -]
RAMP_EPS = 0.005
#: edge width of a position box [m]
BOX_EDGE_M = 10.0
#: range a slip threshold may move in a refit [rad]
ALPHA_THRESHOLD_RANGE = (0.0, 0.4)
#: range a slip-ratio threshold may move in a refit [-]
KAPPA_THRESHOLD_RANGE = (0.0, 0.3)

#: fewest usable samples on the fit laps
MIN_SAMPLES = 200
#: relative step of a free parameter for the directions a refit absorbs
ABSORB_STEP = 1e-6
#: the smoothed series are used every this many seconds [s] (the filter window is 0.5 s)
DECIMATE_S = 0.1
#: factor values the sampler keeps before it forgets them all
MAX_CACHED_FACTORS = 400
#: samples further apart than this many median steps start a new segment (filters restart)
SEGMENT_GAP = 5.0

_PLACEHOLDER = re.compile(r"\{(\w+)\}")


@dataclass(frozen=True)
class Feature:
    """One candidate heat flow: ``name`` (an identifier), the Context ``expr`` and what it reads.

    ``expr`` may hold placeholders ``{shape_name}`` for the entries of ``shape``
    (``Parameter`` objects, their value the start).
    """

    name: str
    expr: str
    unit: str
    group: str
    channels: tuple[str, ...]
    shape: tuple[Parameter, ...] = ()
    note: str = ""
    #: the printed law, e.g. ``Q_friction * (u - 45 m/s)`` (empty: the expression)
    symbol: str = ""
    #: the features whose product this one is (:mod:`.library`); evaluated apart and multiplied
    factors: tuple["Feature", ...] = ()

    @property
    def reads_model(self) -> bool:
        """Whether the expression reads the model's parameters or flows (beyond its own shape values)."""
        src = self.source()
        return "x.p(" in src or "x.flow(" in src or ".heat(x)" in src

    def source(self, values: dict[str, float] | None = None, symbolic: bool = False) -> str:
        """The expression with shape placeholders as numbers (``values`` or the start) or ``x.p(...)``."""
        given = {p.name: p.value for p in self.shape}
        given.update(values or {})

        def sub(m: re.Match) -> str:
            key = m.group(1)
            if key not in given:
                raise ModelError(f"feature {self.name!r}: unknown placeholder {key!r}")
            return f'x.p("{key}")' if symbolic else repr(float(given[key]))

        return _PLACEHOLDER.sub(sub, self.expr)


#: the names an expression may use besides ``x`` (the paper's terms: a sensor's feature computes a flow
#: as its term's heat, a sensor's Context having no ``x.flow``)
EXPR_GLOBALS = {"ca": ca, "__builtins__": {}, "Friction": Friction, "Convection": Convection,
                "TrackConduction": TrackConduction, "TreadCarcass": TreadCarcass, "Deflection": Deflection}


def evaluate(expr: str, x: Context) -> ca.SX:
    """Evaluate a feature expression (text) with the Context ``x``."""
    try:
        return eval(compile(expr, "<feature>", "eval"), dict(EXPR_GLOBALS), {"x": x})  # noqa: S307
    except (NameError, SyntaxError, TypeError, AttributeError) as exc:
        raise ModelError(f"feature expression {expr!r}: {type(exc).__name__}: {exc}") from exc


class FeatureTerm(Term):
    """A library feature as a tread heat flow with unit coefficient (evaluation only).

    Its shape values are parameters, as in the written term, so one built model
    evaluates the feature at any shape values.
    """

    into: ClassVar[dict[str, int]] = {"tread": +1}

    def __init__(self, feature: Feature) -> None:
        self.feature = feature
        self.name = FEATURE_PREFIX + feature.name  # type: ignore[misc]
        self.parameters = feature.shape  # type: ignore[misc]
        self.expr = feature.source(symbolic=True)
        super().__init__()

    def config(self) -> dict:
        return {"expr": self.expr}

    def heat(self, x: Context) -> ca.SX:
        return evaluate(self.expr, x)


# ----------------------------------------------------------------- library
_KN = '(x.q("fz_pos") / 1000.0)'
_G_TOTAL = '(x.q("G_conv") + x.q("G_track") + x.p("p3") * x.q("A_tot"))'
_DIST = 'x.u("distance")'


def _flows() -> list[Feature]:
    return [
        Feature("sliding_power", 'x.q("sliding_power")', "W", "flow", ("fx", "fy", "slip_ratio", "slip_angle"),
                note="friction building block u_n (|Fx kappa| + |Fy tan alpha|)"),
        Feature("long_sliding", 'x.q("un_abs") * x.smooth_abs(x.u("fx") * x.u("slip_ratio"), 1.0)', "W", "flow",
                ("fx", "slip_ratio"), note="longitudinal sliding power u_n |Fx kappa|"),
        Feature("lat_sliding", 'x.q("un_abs") * x.smooth_abs(x.u("fy") * ca.tan(x.u("slip_angle")), 1.0)', "W",
                "flow", ("fy", "slip_angle"), note="lateral sliding power u_n |Fy tan alpha|"),
        Feature("brake_power", 'x.q("brake_power")', "W", "flow", ("fx",), note="brake power of the wheel"),
        Feature("deflection_power", 'x.q("un_abs") * x.u("fx") ** 2 / ca.sqrt(x.u("fz") ** 2 + 2500.0)', "W",
                "flow", ("fx", "fz"), note="deflection building block u_n Fx^2/|Fz|"),
        Feature("constant", "ca.SX(1.0)", "W", "flow", (), note="a constant heat"),
    ]


def _temperatures() -> list[Feature]:
    return [
        Feature("conv_loss", '-x.q("G_conv") * (x.T_tread - x.u("ambient_temp"))', "W", "temperature",
                ("speed", "ambient_temp"), note="convection to air scaled"),
        Feature("track_loss", '-x.q("G_track") * (x.T_tread - x.u("track_temp"))', "W", "temperature",
                ("fz", "slip_angle", "track_temp"), note="conduction to the track scaled"),
        Feature("carcass_gain", 'x.q("A_tot") * (x.T_carcass - x.T_tread)', "W m^-2 K^-1", "temperature",
                ("carcass",), note="tread-carcass conduction scaled"),
        Feature("track_offset", 'x.q("G_track")', "W K^-1", "temperature", ("fz", "slip_angle"),
                note="a track temperature offset"),
        Feature("speed_air_loss", '-x.u("speed") * (x.T_tread - x.u("ambient_temp"))', "m s^-1 K", "temperature",
                ("speed", "ambient_temp"), note="air cooling linear in speed"),
        Feature("load_track_loss", f'-{_KN} * (x.T_tread - x.u("track_temp"))', "kN K", "temperature",
                ("fz", "track_temp"), note="track cooling linear in load"),
        Feature("radiation_loss", '-((x.T_tread + 273.15) ** 4 - (x.u("ambient_temp") + 273.15) ** 4) * 1e-8',
                "1e8 K^4", "temperature", ("ambient_temp",), note="radiation to the surroundings"),
    ]


def _sensor() -> list[Feature]:
    return [
        Feature("sensor_offset_heat", _G_TOTAL, "W K^-1", "sensor", (),
                note="a sensor offset: the heat that holds the tread 1 K off"),
        Feature("sensor_gain_heat", f"{_G_TOTAL} * x.T_tread", "W", "sensor", (),
                note="a sensor gain: the heat that holds the tread off in proportion to its temperature"),
    ]


def _slip_load() -> list[Feature]:
    out: list[Feature] = [
        Feature("load", _KN, "kN", "slip_load", ("fz",), note="the vertical load"),
        Feature("load_sq", f"{_KN} ** 2", "kN^2", "slip_load", ("fz",), note="the load squared"),
        Feature("speed_load", f'x.q("un_abs") * {_KN}', "m s^-1 kN", "slip_load", ("fz", "wheel_vx"),
                note="rolling: wheel speed times load"),
        Feature("alpha_load", f'x.q("alpha_abs") * {_KN}', "rad kN", "slip_load", ("slip_angle", "fz"),
                note="|alpha| times load"),
    ]
    for i, a in enumerate(ALPHA_THRESHOLDS):
        for power, suffix in ((1, ""), (2, "_sq")):
            name = f"alpha_ramp{i}{suffix}_load"
            ramp, shape = alpha_ramp(name, a)
            body = ramp if power == 1 else f"{ramp} ** 2"
            out.append(Feature(name, f"{body} * {_KN}", f"rad^{power} kN", "slip_load", ("slip_angle", "fz"),
                               shape, note=f"max(|alpha| - a, 0)^{power} Fz, a from {a} rad"))
    for i, k in enumerate(KAPPA_THRESHOLDS):
        name = f"kappa_ramp{i}_load"
        ramp, shape = kappa_ramp(name, k)
        out.append(Feature(name, f"{ramp} * {_KN}", "kN", "slip_load", ("slip_ratio", "fz"), shape,
                           note=f"max(|kappa| - k, 0) Fz, k from {k}"))
    return out


def alpha_ramp(name: str, start: float) -> tuple[str, tuple[Parameter, ...]]:
    """``max(|alpha| - a, 0)`` (smooth) with the threshold ``a`` the shape value ``{name}_th``."""
    shape = (Parameter(f"{name}_th", start, ALPHA_THRESHOLD_RANGE, "rad", "slip-angle threshold"),)
    return f'x.smooth_pos(x.q("alpha_abs") - {{{name}_th}}, {RAMP_EPS})', shape


def kappa_ramp(name: str, start: float) -> tuple[str, tuple[Parameter, ...]]:
    """``max(|kappa| - k, 0)`` (smooth) with the threshold ``k`` the shape value ``{name}_th``."""
    shape = (Parameter(f"{name}_th", start, KAPPA_THRESHOLD_RANGE, "1", "slip-ratio threshold"),)
    return f'x.smooth_pos(x.smooth_abs(x.u("slip_ratio"), 1e-4) - {{{name}_th}}, {RAMP_EPS})', shape


def position_features(lap_length: float | None) -> list[Feature]:
    """Harmonics of the lap position and smooth boxes over stretches of track (unit 1); none unless
    ``lap_length`` [m] is finite and positive."""
    out: list[Feature] = []
    if lap_length is None or not math.isfinite(lap_length) or lap_length <= 0:
        return out
    lap_length = float(lap_length)
    for h in HARMONICS:
        phase = f"2.0 * ca.pi * {h} * {_DIST} / {lap_length!r}"
        out.append(Feature(f"pos_cos{h}", f"ca.cos({phase})", "1", "position", ("distance",),
                           note=f"cos(2 pi {h} s/L)"))
        out.append(Feature(f"pos_sin{h}", f"ca.sin({phase})", "1", "position", ("distance",),
                           note=f"sin(2 pi {h} s/L)"))
    width = lap_length / N_SECTIONS
    for span in SECTION_SPANS:
        for j in range(N_SECTIONS - span + 1):
            name = f"patch{j}w{span}"
            a, b = j * width, (j + span) * width
            shape = (Parameter(f"{name}_from", a, (0.0, lap_length), "m", "start of the stretch"),
                     Parameter(f"{name}_to", b, (0.0, lap_length), "m", "end of the stretch"))
            out.append(Feature(name, f"0.5 * (ca.tanh(({_DIST} - {{{name}_from}}) / {BOX_EDGE_M}) - "
                                     f"ca.tanh(({_DIST} - {{{name}_to}}) / {BOX_EDGE_M}))", "1", "position",
                               ("distance",), shape, note=f"a heat on the stretch {a:.0f}-{b:.0f} m"))
    return out


def feature_library(lap_length: float | None = None) -> list[Feature]:
    """Every feature; the position group only with a finite, positive ``lap_length`` [m]."""
    return _flows() + _temperatures() + _sensor() + _slip_load() + position_features(lap_length)


# ----------------------------------------------------------------- sampling
def _segments(t: np.ndarray, run: np.ndarray) -> list[np.ndarray]:
    """Index ranges of contiguous samples (one run, no gap longer than ``SEGMENT_GAP`` steps)."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    cut = np.flatnonzero((np.diff(t) > SEGMENT_GAP * dt) | (np.diff(run) != 0)) + 1
    return [s for s in np.split(np.arange(t.size), cut) if s.size]


class FeatureSampler:
    """Features and the missing tread heat along the replayed fit laps of one corner.

    The missing heat is ``m_t c_t de/dt + G e`` from the smoothed residual.  Features are
    evaluated by building the baseline plus one :class:`FeatureTerm` each (their shape
    values as model parameters) and calling the built model's ``flows`` along the
    measured (smoothed) tread and the replayed carcass, then smoothed alike; only rows
    away from the filter's edges are used.  :meth:`with_target` gives the same sampler with
    another target (the sensor form of :mod:`.reading`: what the reading misses).
    """

    def __init__(self, tel: "Telemetry", base: "FittedModel", corner: str, cf: "CornerFit") -> None:
        res = cf.residuals
        t = res["time"].to_numpy(dtype=float)
        if t.size < MIN_SAMPLES:
            raise TyrefitError(f"corner {corner}: {t.size} tread samples on the fit laps; discovery needs "
                               f"at least {MIN_SAMPLES}")
        self.tel, self.base, self.corner = tel, base, corner
        self.dt = dt = float(np.median(np.diff(t)))
        self.win = smoothing_window(dt)
        self.segs = _segments(t, res["run"].to_numpy())
        self.rows = np.searchsorted(tel.time, t)
        meas = res["measured"].to_numpy(dtype=float)
        smooth = self.smooth(meas)
        self.tread = np.where(np.isfinite(smooth), smooth, meas)
        self.carcass = res["carcass"].to_numpy(dtype=float)
        self._inputs: dict[tuple[str, ...], np.ndarray] = {}
        built = base.model.build()
        U, p, cvec = self._arrays(built, {})
        X = self._states(built)
        flows = built.flows.map(t.size)
        Q = np.asarray(flows(X.T, U.T, p, cvec)).T
        sign = np.array([tm.into.get("tread", 0) for tm in built.terms], dtype=float)
        absorbed = []
        for name in base.free(corner):
            if name not in built.param_names:
                continue
            j = built.param_names.index(name)
            step = ABSORB_STEP * max(abs(p[j]), 1.0)
            p1 = p.copy()
            p1[j] += step
            dq = (np.asarray(flows(X.T, U.T, p1, cvec)).T - Q) @ sign / step
            if np.any(dq != 0):
                absorbed.append(dq)
        qv = np.asarray(built.quantities.map(t.size)(X.T, U.T, p, cvec)).T
        const, qn = built.constant_names, built.quantity_names
        #: the tread's conductance to the carcass [W/K] and the carcass's heat capacity [J/K]
        self.carcass_conductance = base.values(corner).get("p3", 0.0) * float(qv[0, qn.index("A_tot")])
        self.carcass_capacity = cvec[const.index("m_c")] * cvec[const.index("c_c")]
        mc = built.tread_heat_capacity(corner)
        G = qv[:, qn.index("G_tread")]
        #: sample times [s], the tread's heat capacity [J/K] and its conductance to air, track and carcass [W/K]
        self.t, self.heat_capacity, self.conductance = t, mc, G
        #: the baseline's modelled tread (its reading) and what the reading misses, measured - modelled [degC]
        self.modelled = res["modelled"].to_numpy(dtype=float)
        err_raw = meas - self.modelled
        self.missed_reading = err_raw
        target = missing_heat(err_raw, dt, mc, G, segments=self.segs)
        D = self.smooth(np.column_stack(absorbed)) if absorbed else np.zeros((t.size, 0))
        ok = np.isfinite(target) & np.all(np.isfinite(D), axis=1)
        half = self.win // 2
        every = max(1, int(round(DECIMATE_S / dt)))
        for seg in self.segs:
            ok[seg[:half]] = False
            ok[seg[-half:]] = False
            ok[seg[np.arange(seg.size) % every != 0]] = False
        #: mapped flow functions by built model (the model is held so its id stays unique)
        self._maps: dict[object, tuple] = {}
        #: values of the composed features' factors, by expression (shape values as numbers)
        self._factor_cache: dict[str, np.ndarray] = {}
        #: models of feature terms, by structure (see :meth:`_built`)
        self._builds: dict[tuple, tuple] = {}
        self.ok = ok
        self._smoother = None
        self.target = target[ok]
        self.absorbed = D[ok]
        self.laps = res["lap"].to_numpy()[ok]

    def smooth(self, v: np.ndarray, deriv: int = 0) -> np.ndarray:
        """``v`` smoothed (or differentiated) as the missing heat is, run by run and gap by gap."""
        return smooth(v, self.dt, deriv=deriv, segments=self.segs)

    def _states(self, built) -> np.ndarray:
        return np.column_stack([self.tread, self.carcass] + [self.tread] * (built.nx - 2))

    def _arrays(self, built, shape: dict[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = tuple(built.input_names)
        if key not in self._inputs:
            self._inputs[key] = model_inputs(built, self.tel, self.corner)[self.rows]
        params = built.default_parameters(self.corner)
        for k, v in {**self.base.values(self.corner), **shape}.items():
            if k in params:
                params.set(k, value=v)
        return self._inputs[key], built.param_vector(params), built.constants(self.corner)

    def evaluate(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> np.ndarray:
        """Smoothed feature values (usable rows x features), shape values from ``shape`` or the start.

        Features that read a baseline parameter (``x.p`` beyond their own shape values) are
        evaluated in the baseline model plus their terms, the others in a model of their
        terms alone (the same Context, quantities and options; fewer flows to compute).
        """
        return self.usable(self.values(features, shape))

    def values(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> np.ndarray:
        """Feature values at every sample of the fit laps (samples x features), neither smoothed nor thinned.

        A composed feature (``factors``) is the product of its factors' values.  Every value is
        cached by its expression with the shape values as numbers, so the libraries, evaluated
        again at the same shapes (by the screen, the regression and the choice of form), are
        computed once."""
        shape = shape or {}

        def numeric(f: Feature) -> Feature:
            src = f.source({sp.name: shape.get(sp.name, sp.value) for sp in f.shape})
            return Feature(f.name, src, f.unit, f.group, f.channels)

        rows = [[numeric(part) for part in f.factors] if f.factors else [numeric(f)] for f in features]
        cache = self._factor_cache
        if len(cache) > MAX_CACHED_FACTORS:
            cache.clear()
        todo = [Feature(f"value{i}", src, "1", "value", ()) for i, src in
                enumerate(dict.fromkeys(g.expr for row in rows for g in row if g.expr not in cache))]
        for group in ([g for g in todo if not g.reads_model], [g for g in todo if g.reads_model]):
            if group:
                vals = self._values(group, {}, alone=not group[0].reads_model)
                cache.update({g.expr: vals[:, i] for i, g in enumerate(group)})
        out = np.ones((self.t.size, len(features)))
        for j, row in enumerate(rows):
            for g in row:
                out[:, j] *= cache[g.expr]
        return out

    def _values(self, features: Sequence[Feature], shape: dict[str, float], alone: bool) -> np.ndarray:
        terms, built = self._built(features, alone)
        # the values are passed on explicitly: a built model is shared by terms of the same structure
        values = {sp.name: float(shape.get(sp.name, sp.value)) for f in features for sp in f.shape}
        U, p, cvec = self._arrays(built, values)
        X = self._states(built)
        fn = self._selected(built, [built.term_names.index(term.name) for term in terms], None, X.shape[0])
        return call(fn, X.T, U.T, p, cvec)[0].T

    def _built(self, features: Sequence[Feature], alone: bool) -> tuple[list[FeatureTerm], "BuiltModel"]:
        """The feature terms and a model of them (``alone``) or of the baseline plus them, built once per
        structure for this sampler (not in the process-wide build cache: discovery builds hundreds)."""
        key = (alone, tuple((f.name, f.source(symbolic=True)) for f in features))
        if key not in self._builds:
            terms = [FeatureTerm(f) for f in features]
            model = ThermalModel(terms, options=self.base.model.options) if alone else self.base.model.add(*terms)
            self._builds[key] = (terms, BuiltModel(model, compile=False))
        return self._builds[key]

    def _selected(self, built, idx: list[int], pidx: list[int] | None, n: int):
        """The flows ``idx`` of ``built`` (and, with ``pidx``, their Jacobian to those parameters) mapped over
        ``n`` samples: only what is asked for is computed and converted."""
        key = (id(built), tuple(idx), None if pidx is None else tuple(pidx), n)
        if key not in self._maps:
            sym = [ca.SX.sym(name, built.flows.size1_in(i)) for i, name in enumerate(("x", "u", "p", "c"))]
            Q = built.flows(*sym)[idx]
            outs = [Q] if pidx is None else [Q, ca.jacobian(Q, sym[2])[:, pidx]]
            self._maps[key] = (built, dense_function("selected_flows", sym, outs, n))
        return self._maps[key][1]

    def usable(self, v: np.ndarray) -> np.ndarray:
        """``v`` (samples x k) smoothed alike the target, on the usable rows, non-finite values as 0.

        Usable rows lie a half window inside their segment, where the Savitzky-Golay filter is one
        fixed dot product: a sparse matrix of those rows gives the same numbers as :meth:`smooth`
        without smoothing the rows left out."""
        if self._smoother is None:
            half = self.win // 2
            rows = np.flatnonzero(self.ok)
            coef = savgol_coeffs(self.win, 2, use="dot")
            cols = rows[:, None] + np.arange(-half, half + 1)[None, :]
            self._smoother = csr_matrix((np.tile(coef, rows.size), (np.repeat(np.arange(rows.size), coef.size),
                                                                     cols.ravel())), shape=(rows.size, self.t.size))
        out = self._smoother @ np.asarray(v, dtype=float)
        return np.where(np.isfinite(out), out, 0.0)

    def with_target(self, target: np.ndarray, absorbed: np.ndarray, tread: np.ndarray) -> "FeatureSampler":
        """This sampler with another target and absorbed directions (every sample of the fit laps,
        smoothed here) and features evaluated along another tread temperature."""
        view = copy.copy(self)
        view._factor_cache = {}
        view.tread = np.asarray(tread, dtype=float)
        view.target = self.usable(np.asarray(target, dtype=float)[:, None])[:, 0]
        view.absorbed = self.usable(np.asarray(absorbed, dtype=float).reshape(self.t.size, -1))
        return view

    def evaluate_with_jacobian(self, features: Sequence[Feature], shape: dict[str, float]
                               ) -> tuple[np.ndarray, np.ndarray]:
        """Smoothed values of features that read only their own shape values, and their derivatives.

        Returns ``Phi`` (rows x features) and ``dPhi`` (rows x features x shape values, in the
        order of the features' ``shape``), from the built model's flows and their exact Jacobian.
        """
        Q, J = self.raw_with_jacobian(features, shape)
        n, k, m = J.shape
        return self.usable(Q), self.usable(J.reshape(n, -1)).reshape(-1, k, m)

    def raw_with_jacobian(self, features: Sequence[Feature], shape: dict[str, float]
                          ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate_with_jacobian` at every sample of the fit laps, neither smoothed nor thinned."""
        terms, built = self._built(features, not any(f.reads_model for f in features))
        names = [sp.name for f in features for sp in f.shape]
        values = {n: float(shape[n]) for n in names}
        U, p, cvec = self._arrays(built, values)
        X = self._states(built)
        n = X.shape[0]
        idx = [built.term_names.index(term.name) for term in terms]
        pidx = [built.param_names.index(m) for m in names]
        Q, J = call(self._selected(built, idx, pidx, n), X.T, U.T, p, cvec)
        return Q.T, J.reshape(len(idx), n, len(pidx)).transpose(1, 0, 2)

    def data(self, features: Sequence[Feature], shape: dict[str, float] | None = None) -> RegressionData:
        return RegressionData(self.evaluate(features, shape), self.target, self.laps, self.absorbed)


