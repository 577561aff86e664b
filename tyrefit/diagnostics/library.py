"""The composed library of discovery: candidate features generated from the model's own quantities.

The hand-written lists of :mod:`.features` and :mod:`.reading` cover the shapes someone thought
of.  Missing physics is mostly a known quantity whose coefficient depends on something else (the
friction heat's share grows with speed, convection with the load, a sensor sees a heat flow), so
here a feature is a **base** times a **modulation**, in the spirit of pysindy's tensored
libraries::

    library = (HeatFlows() + Quantities() + States() + Inputs() + LapPosition() + Constant())
              * (Unity() + Linear(VARIABLES) + Ramps(VARIABLES))

* bases (:class:`Base`): every heat flow of the model as built, by name (the paper's terms and any
  user or discovered term), the tread's temperature differences, the inputs, the derived quantities
  (``A_cp``, ``c_l``, ``h_forc``, ``G_track``, ``G_conv``, sliding and brake power), lap position and
  a constant;
* modulations (:class:`Modulation`): 1; for each variable ``z`` (speed, wheel speed, load, slip angle
  and ratio, tread and carcass temperature, track and air temperature, elapsed time) ``z - median``
  and ramps ``max(z - z0, 0)`` / ``max(z0 - z, 0)`` whose threshold ``z0`` starts at a quantile of
  ``z`` on the fit laps and is a shape value the refit moves; and the lap-distance harmonics.

``*`` multiplies every factor of one side with every factor of the other, ``+`` joins; both carry
names, printed symbols, pint units and phrases into the product, so a feature reads
``Q_friction * (u - 45.2 m/s)`` [W m/s], "the friction heat x the speed above its median".  The same
composition serves the tread heat balance (bases are heat flows ``x.flow(name)``) and the sensor
reading (``form="sensor"``: the reading may lead the model by ``k Q``; a flow is written as its
term's heat, so only the paper's terms serve there).

A library of a thousand features is screened before the sparse regression: :func:`screen` keeps the
features whose lap-wise correlation with what is missing (the missing heat or the missed reading,
with what a refit absorbs projected out of both) is largest and of one sign on every lap.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..model.parameters import Parameter
from .discovered_source import SENSOR_FLOW_CLASSES
from .features import Feature
from .sparse import project_out
from .units import unit_of

if TYPE_CHECKING:  # pragma: no cover
    from .features import FeatureSampler

__all__ = ["Base", "Constant", "Factor", "HeatFlows", "Inputs", "LapPosition", "Library", "Linear", "Modulation",
           "Quantities", "Ramps", "Screen", "States", "Unity", "VARIABLES", "Variable", "composed_library",
           "screen", "unit_of"]

#: quantiles of a variable on the fit laps where its ramps' thresholds start
RAMP_QUANTILES = (0.33, 0.67)
#: quantile where the falling ramp's threshold starts
FALLING_QUANTILE = 0.33
#: width of a ramp's smooth kink, as a share of the variable's 5-95 % spread
RAMP_EPS_SHARE = 0.02
#: the widest onset of a ramp's kink, as a share of the variable's 5-95 % spread
RAMP_WIDTH_MAX = 0.5
#: a variable whose 5-95 % spread on the fit laps is below this share of its typical size is not varied
MIN_SPREAD_SHARE = 1e-3
#: composed features kept by the screen
SCREEN_KEEP = 40
#: a feature correlated beyond this with one the screen already kept is not kept again
SCREEN_DUPLICATE = 0.995


def _times(a: str, b: str) -> str:
    """The pint expression of the product of two units (simplified by :func:`unit_of` when printed)."""
    if a == "1":
        return b
    if b == "1":
        return a
    return f"({a}) * ({b})"


@dataclass(frozen=True)
class Factor:
    """One base or modulation: an identifier, a Context expression, its unit, symbol and phrase.

    ``expr`` may hold placeholders ``{name}`` for the ``shape`` parameters (a ramp's threshold).
    """

    name: str
    expr: str
    unit: str
    symbol: str
    phrase: str
    channels: tuple[str, ...] = ()
    shape: tuple[Parameter, ...] = ()
    #: the primitive factors of a product (empty for a primitive one)
    parts: tuple["Factor", ...] = ()

    def renamed(self, old: str, new: str) -> "Factor":
        """This factor with the shape value ``old`` called ``new`` (in its expression and its parts)."""
        swap = (lambda sp: sp.with_(name=new) if sp.name == old else sp)
        sub = (lambda text: text.replace("{" + old + "}", "{" + new + "}"))
        return Factor(self.name, sub(self.expr), self.unit, sub(self.symbol),
                      self.phrase, self.channels, tuple(swap(sp) for sp in self.shape),
                      tuple(p.renamed(old, new) for p in self.parts))

    def __mul__(self, other: "Factor") -> "Factor":
        if other.name == "one":
            return self
        if self.name == "one":
            return other
        mine = {sp.name for sp in self.shape}
        for sp in other.shape:
            if sp.name in mine:
                other = other.renamed(sp.name, f"{sp.name}{len(mine) + 1}")
        return Factor(f"{self.name}_x_{other.name}", f"({self.expr}) * ({other.expr})", _times(self.unit, other.unit),
                      f"{self.symbol} * {other.symbol}", f"{self.phrase} x {other.phrase}",
                      tuple(dict.fromkeys(self.channels + other.channels)), self.shape + other.shape,
                      (self.parts or (self,)) + (other.parts or (other,)))


@dataclass(frozen=True)
class Variable:
    """A quantity a modulation varies with: its Context expression, unit, symbol and phrase."""

    name: str
    expr: str
    unit: str
    symbol: str
    phrase: str
    channels: tuple[str, ...] = ()


#: the variables the modulations read (lap-distance harmonics are their own modulation)
VARIABLES = (
    Variable("speed", 'x.u("speed")', "m/s", "u", "speed", ("speed",)),
    Variable("wheel_speed", 'x.q("un_abs")', "m/s", "u_n", "wheel speed", ("wheel_vx",)),
    Variable("load", '(x.q("fz_pos") / 1000.0)', "kN", "Fz", "load", ("fz",)),
    Variable("slip_angle", 'x.q("alpha_abs")', "rad", "|alpha|", "slip angle", ("slip_angle",)),
    Variable("slip_ratio", 'x.smooth_abs(x.u("slip_ratio"), 1e-4)', "1", "|kappa|", "slip ratio", ("slip_ratio",)),
    Variable("tread", "x.T_tread", "K", "T_t", "tread temperature"),
    Variable("carcass", "x.T_carcass", "K", "T_c", "carcass temperature", ("carcass",)),
    Variable("track", 'x.u("track_temp")', "K", "T_track", "track temperature", ("track_temp",)),
    Variable("air", 'x.u("ambient_temp")', "K", "T_air", "air temperature", ("ambient_temp",)),
    Variable("time", 'x.u("time")', "s", "t", "elapsed time", ("time",)),
)


@dataclass
class LibraryContext:
    """What the factors are generated from: the model, the form, the variables' statistics, the lap."""

    model: object
    form: str = "term"
    #: variable name -> (median, 5 %, 95 %, start thresholds at RAMP_QUANTILES, falling start)
    stats: dict | None = None
    lap_length: float | None = None
    #: the name of the corner's discovered effect (``discovered_<corner>``), left out of the bases
    own: str = "discovered_"


class Library(ABC):
    """A node of the composition: yields factors; ``a * b`` multiplies, ``a + b`` joins."""

    @abstractmethod
    def factors(self, ctx: LibraryContext) -> list[Factor]: ...

    def __mul__(self, other: "Library") -> "Library":
        return _Tensored(self, other)

    def __add__(self, other: "Library") -> "Library":
        return _Joined(self, other)


class _Tensored(Library):
    def __init__(self, left: Library, right: Library) -> None:
        self.left, self.right = left, right

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [a * b for a in self.left.factors(ctx) for b in self.right.factors(ctx)]


class _Joined(Library):
    def __init__(self, left: Library, right: Library) -> None:
        self.left, self.right = left, right

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        out = {f.name: f for f in self.left.factors(ctx)}
        out.update({f.name: f for f in self.right.factors(ctx) if f.name not in out})
        return list(out.values())


# ----------------------------------------------------------------- bases
class Base(Library):
    """Extension point for bases: subclass and return the factors (no shape values) in ``factors``."""


class HeatFlows(Base):
    """Every heat flow of the model as built, by name (``x.flow``; the sensor form: the paper's terms)."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        out = []
        for term in ctx.model.terms:
            name = term.name
            # this corner's own discovered effects (earlier rounds) are not a base: their class would
            # read its own flow once the rounds join
            if name.startswith("discover_feature_") or name == ctx.own or name.startswith(f"{ctx.own}_"):
                continue
            if ctx.form == "sensor":
                if name not in SENSOR_FLOW_CLASSES:
                    continue
                expr = f"{SENSOR_FLOW_CLASSES[name]}().heat(x)"
            else:
                expr = f'x.flow("{name}")'
            symbol = getattr(term, "symbol", "") or f"Q_{name}"
            out.append(Factor(f"Q_{name}", expr, "W", symbol, f"the {name.replace('_', ' ')} heat"))
        return out


class Quantities(Base):
    """The model's derived quantities (contact patch, film coefficient, conductances, sliding power)."""

    TABLE = (("A_cp", "m**2", "the non-sliding contact area", ("fz", "slip_angle")),
             ("c_l", "m", "the contact-patch length", ("fz",)),
             ("h_forc", "W/m**2/K", "the film coefficient", ("speed",)),
             ("G_track", "W/K", "the tread-track conductance", ("fz", "slip_angle")),
             ("G_conv", "W/K", "the tread-air conductance", ("speed",)),
             ("sliding_power", "W", "the sliding power", ("fx", "fy", "slip_ratio", "slip_angle")),
             ("brake_power", "W", "the brake power", ("fx",)))

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [Factor(q, f'x.q("{q}")', unit, q, phrase, ch) for q, unit, phrase, ch in self.TABLE]


class States(Base):
    """The tread's temperature differences to the air, the track and the carcass."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [Factor("dT_air", '(x.T_tread - x.u("ambient_temp"))', "K", "(T_t - T_air)",
                       "the tread's excess over the air", ("ambient_temp",)),
                Factor("dT_track", '(x.T_tread - x.u("track_temp"))', "K", "(T_t - T_track)",
                       "the tread's excess over the track", ("track_temp",)),
                Factor("dT_carcass", "(x.T_carcass - x.T_tread)", "K", "(T_c - T_t)",
                       "the carcass's excess over the tread", ("carcass",))]


class Inputs(Base):
    """The wheel's inputs: speed, load, slip angle and ratio."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [Factor(f"in_{v.name}", v.expr, v.unit, v.symbol, f"the {v.phrase}", v.channels)
                for v in VARIABLES if v.name in ("speed", "load", "slip_angle", "slip_ratio")]


class LapPosition(Base):
    """The first two harmonics of the lap position (none without a lap length)."""

    HARMONICS = (1, 2)

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        L = ctx.lap_length
        if L is None or not np.isfinite(L) or L <= 0:
            return []
        out = []
        for h in self.HARMONICS:
            phase = f'2.0 * ca.pi * {h} * x.u("distance") / {float(L)!r}'
            for fn in ("cos", "sin"):
                out.append(Factor(f"pos_{fn}{h}", f"ca.{fn}({phase})", "1", f"{fn}(2 pi {h} s/L)",
                                  f"the lap position ({fn} {h})", ("distance",)))
        return out


class Constant(Base):
    """1 W (times a modulation: a heat that varies with the modulation's variable alone)."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [Factor("const", "1.0", "1", "1", "a constant")]


# ----------------------------------------------------------------- modulations
class Modulation(Library):
    """Extension point for modulations: subclass and return factors, which may carry shape values."""

    def __init__(self, variables: Sequence[Variable] = VARIABLES) -> None:
        self.variables = tuple(variables)

    def _varied(self, ctx: LibraryContext) -> list[tuple[Variable, tuple]]:
        stats = ctx.stats or {}
        return [(v, stats[v.name]) for v in self.variables if v.name in stats]


class Unity(Modulation):
    """The modulation 1: the base as it is."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        return [Factor("one", "1.0", "1", "1", "1")]


class Linear(Modulation):
    """``z - median(z)``: the base's share grows (or falls) linearly with ``z``."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        out = []
        for v, (med, *_rest) in self._varied(ctx):
            out.append(Factor(f"lin_{v.name}", f"({v.expr} - {med!r})", v.unit, f"({v.symbol} - {med:.4g} {v.unit})",
                              f"the {v.phrase} about its median", v.channels))
        return out


class Ramps(Modulation):
    """``max(z - z0, 0)`` from the quantiles ``RAMP_QUANTILES`` and ``max(z0 - z, 0)``: an effect above (below)
    a threshold ``z0``.  Both the threshold and the width ``w`` of the smooth kink (``smooth_pos``, a
    hyperbola whose asymptotes are the ramp) are shape values the refit moves: a wide kink turns the
    ramp into a gradual onset."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        out = []
        for v, (med, lo, hi, starts, fall) in self._varied(ctx):
            spread = float(hi - lo)
            width = Parameter("w", RAMP_EPS_SHARE * spread, (RAMP_EPS_SHARE * spread, RAMP_WIDTH_MAX * spread),
                              v.unit, f"width of the {v.phrase} threshold's onset")
            for i, z0 in enumerate(starts):
                th = Parameter("th", float(z0), (float(lo), float(hi)), v.unit, f"{v.phrase} threshold")
                out.append(Factor(f"up{i}_{v.name}", f"x.smooth_pos({v.expr} - {{th}}, {{w}})", v.unit,
                                  f"max({v.symbol} - {{th}} {v.unit}, 0)", f"the {v.phrase} above a threshold",
                                  v.channels, (th, width)))
            th = Parameter("th", float(fall), (float(lo), float(hi)), v.unit, f"{v.phrase} threshold")
            out.append(Factor(f"down_{v.name}", f"x.smooth_pos({{th}} - {v.expr}, {{w}})", v.unit,
                              f"max({{th}} {v.unit} - {v.symbol}, 0)", f"the {v.phrase} below a threshold", v.channels,
                              (th, width)))
        return out


class Harmonics(Modulation):
    """``cos`` and ``sin`` of the lap distance (first harmonic): a share that changes along the lap."""

    def factors(self, ctx: LibraryContext) -> list[Factor]:
        L = ctx.lap_length
        if L is None or not np.isfinite(L) or L <= 0:
            return []
        phase = f'2.0 * ca.pi * x.u("distance") / {float(L)!r}'
        return [Factor(f"lap_{fn}", f"ca.{fn}({phase})", "1", f"{fn}(2 pi s/L)", f"the lap position ({fn})",
                       ("distance",)) for fn in ("cos", "sin")]


def default_library() -> Library:
    """The composition discovery uses (module docstring)."""
    bases = HeatFlows() + Quantities() + States() + Inputs() + LapPosition() + Constant()
    return bases * (Unity() + Linear() + Ramps() + Harmonics())


# ----------------------------------------------------------------- features
def to_feature(factor: Factor, group: str = "composed") -> Feature:
    """The Feature of a composed factor, its shape values named after it; ``factors`` holds its parts
    (so the sampler multiplies values it evaluated once per part)."""
    for sp in factor.shape:
        factor = factor.renamed(sp.name, f"{factor.name}_{sp.name}")
    parts = tuple(Feature(f"{factor.name}_part{i}", p.expr, p.unit, group, p.channels, p.shape)
                  for i, p in enumerate(factor.parts))
    return Feature(factor.name, factor.expr, factor.unit, group, factor.channels, factor.shape, note=factor.phrase,
                   symbol=factor.symbol, factors=parts if len(parts) > 1 else ())


def variable_stats(sampler: "FeatureSampler", variables: Sequence[Variable] = VARIABLES) -> dict:
    """Median, 5 % and 95 % quantiles and the ramps' start thresholds of each variable on the fit laps;
    a variable that does not vary there is left out."""
    feats = [Feature(f"var_{v.name}", v.expr, v.unit, "variable", v.channels) for v in variables]
    vals = sampler.values(feats)[sampler.ok]
    out = {}
    for v, col in zip(variables, vals.T):
        col = col[np.isfinite(col)]
        if col.size == 0:
            continue
        lo, med, hi = np.quantile(col, [0.05, 0.5, 0.95])
        if hi - lo <= MIN_SPREAD_SHARE * max(abs(med), abs(hi), abs(lo), 1e-12):
            continue
        starts = tuple(float(np.quantile(col, q)) for q in RAMP_QUANTILES)
        out[v.name] = (float(med), float(lo), float(hi), starts, float(np.quantile(col, FALLING_QUANTILE)))
    return out


def composed_library(sampler: "FeatureSampler", form: str = "term", library: Library | None = None
                     ) -> list[Feature]:
    """The composed features for ``sampler``'s corner and fit laps (``form``: "term" or "sensor")."""
    ctx = LibraryContext(sampler.base.model, form, variable_stats(sampler), sampler.tel.lap_length(),
                         f"discovered_{sampler.corner}")
    factors = (library or default_library()).factors(ctx)
    return [to_feature(f) for f in factors if f.name != "one"]


# ----------------------------------------------------------------- screen
@dataclass(frozen=True)
class Screen:
    """What the screen kept: the features and the counts generated and surviving."""

    kept: tuple[Feature, ...]
    generated: int
    surviving: int
    #: the kept features' lap-wise scores (sign-consistent mean correlation)
    scores: tuple[float, ...] = ()


def screen(sampler: "FeatureSampler", features: Sequence[Feature], keep: int = SCREEN_KEEP,
           chunk: int = 200) -> Screen:
    """The ``keep`` features most correlated with ``sampler``'s target, lap by lap.

    Absorbed directions are projected out of the target and of every feature; each feature's
    score is the mean over the fit laps of its correlation with the target on that lap, so a
    feature must correlate with one sign on every lap to score high.  A feature that correlates
    beyond ``SCREEN_DUPLICATE`` with one already kept is skipped.
    """
    target = project_out(sampler.absorbed, sampler.target[:, None])[:, 0]
    laps = sampler.laps
    masks = [laps == lp for lp in np.unique(laps)]
    yc = [target[m] - target[m].mean() for m in masks]
    yn = [np.linalg.norm(y) or 1.0 for y in yc]
    scores = np.zeros(len(features))
    #: every feature's projected, centred, unit column (float32: a few MB), for the duplicate test
    unit = np.zeros((target.size, len(features)), dtype=np.float32)
    for a in range(0, len(features), chunk):
        Phi = project_out(sampler.absorbed, sampler.evaluate(features[a:a + chunk]))
        per = []
        for m, y, n in zip(masks, yc, yn):
            P = Phi[m] - Phi[m].mean(axis=0)
            norm = np.linalg.norm(P, axis=0)
            per.append(np.where(norm > 0, (y @ P) / (np.where(norm > 0, norm, 1.0) * n), 0.0))
        scores[a:a + chunk] = np.abs(np.mean(per, axis=0))
        P = Phi - Phi.mean(axis=0)
        norm = np.linalg.norm(P, axis=0)
        unit[:, a:a + chunk] = np.where(norm > 0, P / np.where(norm > 0, norm, 1.0), 0.0)
    kept: list[int] = []
    for j in np.argsort(-scores):
        if len(kept) >= keep or scores[j] <= 0:
            break
        if kept and float(np.max(np.abs(unit[:, kept].T @ unit[:, j]))) > SCREEN_DUPLICATE:
            continue
        kept.append(int(j))
    return Screen(tuple(features[j] for j in kept), len(features), len(kept), tuple(float(scores[j]) for j in kept))
