"""Where the error lives: the residual and the missing tread heat binned against every variable.

For one corner, every variable ``v`` (the corner's input channels, ``|slip_angle|`` and
``|slip_ratio|`` as magnitudes, lap distance, time and lap; every modelled heat flow ``Q_<term>``;
derived quantities such as the sliding (friction) power and the conductances) is cut into
``N_BINS`` quantile bins at the tread sensor's samples.  The residual (modelled - measured) is
regressed on the bins' indicators two ways: as they are (the error is read with the variable, no
thermal lag: ``way = "sensor"``) and through a unit-gain first-order lag with the tread's time
constant (the error is the tread's answer to a heat that depends on the variable: ``way =
"tread"``).  The bins, their means and the ranges are the samples'; the regressions' tests run on
block means of ``BLOCK_SHARE`` tread time constants (about 0.2 s, at least ``MIN_BLOCKS`` blocks,
:class:`.stats.Blocks`), over which the residual hardly changes, so that they keep its structure
while the autocorrelation sums shrink with the block length.  As read, the levels are the bins'
means of the samples; through the lag, each block's shares of the bins pass through the lag
(exact for shares constant over a block) and are regressed on the blocks.  Per variable, the way
that explains more gives:

* ``share``: its explained variance (as read, the samples' between-bin variance; through the lag,
  the blocks'), less what noise alone would give (``bins - 1`` error variances of a block mean
  times the inflation below), over the structured variance ``rmse**2 - floor**2``
  (:mod:`.verdict`), clipped to [0, 1];
* ``p_value``: the regression's F-test against the null that the variable explains a negligible
  variance, ``NEGLIGIBLE_SHARE`` of the noise floor's (0.21 floor**2: no more than would lift an
  RMSE at the floor by the 10 % margin of a clean verdict), i.e. a noncentral F.  The explained
  mean square is divided by the variance inflation of autocorrelated series,
  ``1 + 2 sum_k rho_e(k) rho_f(k)`` (Bartlett; ``rho_e`` the autocorrelation of the regression's
  error, not of the residual, so that an effect does not inflate its own null, ``rho_f`` that of
  its fitted values, both of the block series; lags up to ``SLOW_FACTOR`` tread time constants,
  shorter than a lap).  The inflation reported, and clipped to [1, n / (2 bins)], is in samples:
  the blocks' times ``n / n_blocks`` and the ratio of the blocks' error variance to the samples'
  (so 1 for white noise, however long the blocks); the effective sample size ``n / inflation``
  sets the denominator's degrees of freedom.
  Bonferroni-corrected over the variables and the two ways;
* ``range``: the contiguous run of bins whose fitted level differs most from the rest's (largest
  ``n_in n_out / n (level_in - level_out)**2``); a one-sided run over more than half of the
  samples is replaced by its complement, so that the range names the unusual part of the span;
  a run that reaches an end of the span reads as a threshold (``|slip_angle| > 0.14 rad``).

``heat_share`` is the between-bin share of the variance of the missing tread heat
``m_t c_t de/dt + G e`` (:func:`.heat.missing_heat`).  Variables are ranked by ``share``.

Location (``missing_heat_location``), named only when the top regime's corrected p is below
``LOCATION_ALPHA`` (otherwise None):

* ``carcass`` when the top variable is ``time`` or ``lap`` (a slow drift), or when its way is
  ``tread`` and the residual's slow part (smoothed forwards and backwards over ``SLOW_FACTOR``
  tread time constants) holds at least ``SLOW_SHARE`` of the structured variance;
* otherwise the top regime's way: ``sensor`` or ``tread``.

The tread and carcass time constants are those of the fitted model linearised at the median
operating point (:meth:`~tyrefit.model.model.BuiltModel.time_constants`).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from scipy import stats as _st
from scipy.signal import filtfilt

from . import stats as S
from .heat import missing_heat
from .verdict import FLOOR_MARGIN

if TYPE_CHECKING:  # pragma: no cover
    from ..fitting import CornerFit
    from ..io.telemetry import Telemetry

#: quantile bins per variable
N_BINS = 12
#: regimes reported per corner (best first)
TOP = 8
#: the autocorrelations are summed over lags up to ``SLOW_FACTOR`` tread time constants, and at most
#: up to the series' length over this
FALLBACK_LAGS = 4
#: fewest samples the analysis runs on
MIN_SAMPLES = 200
#: the regressions run on means over blocks of consecutive samples this share of the tread's time constant
#: long ...
BLOCK_SHARE = 0.05
#: ... and on at least this many blocks
MIN_BLOCKS = 100
#: a variable explaining at most this share of the noise floor's variance explains nothing that matters:
#: it would lift an RMSE at the floor by no more than the margin of a clean verdict (10 %)
NEGLIGIBLE_SHARE = (1.0 + FLOOR_MARGIN) ** 2 - 1.0
#: the location is named only when the top regime is significant at this corrected level
LOCATION_ALPHA = 0.01
#: the residual's slow part is smoothed over this many tread time constants
SLOW_FACTOR = 10.0
#: a tread-like regime is put in the carcass balance when the slow part holds this share of the
#: structured variance
SLOW_SHARE = 0.5
#: variables that only order the samples in time: an error living there is a slow drift
SLOW_VARIABLES = ("time", "lap")
#: per-corner input channels, and the ones binned by their magnitude
CORNER_CHANNELS = ("speed", "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio")
MAGNITUDE = ("slip_angle", "slip_ratio")
#: global channels (not per corner)
GLOBAL_CHANNELS = ("distance", "ambient_temp", "track_temp")
#: derived quantities of the model binned alongside (when the model provides them)
QUANTITIES = ("sliding_power", "brake_power", "G_conv", "G_track", "h_forc", "A_cp", "c_l")
#: units shown in a regime's text
UNITS = {"speed": "m/s", "wheel_vx": "m/s", "fx": "N", "fy": "N", "fz": "N", "slip_angle": "rad",
         "slip_ratio": "", "distance": "m", "time": "s", "lap": "", "ambient_temp": "°C", "track_temp": "°C",
         "sliding_power": "W", "brake_power": "W", "G_conv": "W/K", "G_track": "W/K", "h_forc": "W/(m² K)",
         "A_cp": "m²", "c_l": "m"}
LOCATION_RULE = ("named when the top regime's corrected p < 0.01: carcass when its variable is time or lap, or "
                 "when it acts through the tread's lag and the residual's slow part holds >= 50 % of the "
                 "structured variance; otherwise its way: sensor (as read) or tread (through the tread's lag)")
SENSOR = "sensor"
TREAD = "tread"
CARCASS = "carcass"


@dataclass(frozen=True)
class Regime:
    """How much of the structured error one variable explains, and where in its span."""

    channel: str
    #: the variable's span where the fitted level differs most from the rest's: [lo, hi], None for an open end
    range: tuple[float | None, float | None]
    share: float
    p_value: float
    #: how the variable explains the residual best: ``sensor`` (as read) or ``tread`` (a heat through the
    #: tread's lag)
    way: str
    heat_share: float
    #: mean residual inside the range and outside it [degC]
    mean_in_C: float
    mean_out_C: float
    #: mean missing tread heat inside the range and outside it [W]
    heat_in_W: float
    heat_out_W: float
    #: share of the samples inside the range
    coverage: float
    inflation: float
    edges: tuple[float, ...]
    bin_mean_C: tuple[float, ...]
    bin_heat_W: tuple[float, ...]
    #: the regression's level per bin in the winning way, centred [degC]
    bin_level_C: tuple[float, ...]

    @property
    def text(self) -> str:
        """The range in words: ``|slip_angle| > 0.14 rad``."""
        name = f"|{self.channel}|" if self.channel in MAGNITUDE else self.channel
        unit = UNITS.get(self.channel, "W" if self.channel.startswith("Q_") else "")
        unit = f" {unit}" if unit else ""
        lo, hi = self.range
        if lo is None and hi is None:
            return f"all {name}"
        if lo is None:
            return f"{name} < {hi:.3g}{unit}"
        if hi is None:
            return f"{name} > {lo:.3g}{unit}"
        return f"{lo:.3g} < {name} < {hi:.3g}{unit}"

    def summary(self) -> dict:
        return {"channel": self.channel, "range": list(self.range), "share": self.share, "p_value": self.p_value,
                "text": self.text, "way": self.way, "heat_share": self.heat_share, "mean_in_C": self.mean_in_C,
                "mean_out_C": self.mean_out_C, "heat_in_W": self.heat_in_W, "heat_out_W": self.heat_out_W,
                "coverage": self.coverage, "inflation": self.inflation, "edges": list(self.edges),
                "bin_mean_C": list(self.bin_mean_C), "bin_heat_W": list(self.bin_heat_W),
                "bin_level_C": list(self.bin_level_C)}


@dataclass(frozen=True)
class RegimeAnalysis:
    """The regimes of one corner, best first, and where the missing heat sits."""

    regimes: list[Regime]
    location: str | None
    time_constants_s: dict[str, float]
    n_tested: int
    #: share of the structured variance in the residual's slow part (see ``SLOW_FACTOR``)
    slow_share: float = 0.0
    #: the length of the blocks the regressions average over [s] (see ``BLOCK_SHARE``)
    block_s: float = 0.0

    def summary(self) -> dict:
        top = self.regimes[0] if self.regimes else None
        return {"location": self.location, "channel": top.channel if top else None,
                "share": top.share if top else None, "p_value": top.p_value if top else None,
                "way": top.way if top else None, "slow_share": self.slow_share,
                "time_constants_s": dict(self.time_constants_s), "variables_tested": self.n_tested,
                "block_s": self.block_s,
                "rule": LOCATION_RULE}


EMPTY = RegimeAnalysis([], None, {}, 0)


def missing_heat_series(cf: "CornerFit", qv: dict[str, np.ndarray]) -> np.ndarray:
    """The heat the tread balance misses at each sensor sample [W] (:func:`.heat.missing_heat`)."""
    res = cf.residuals
    e = -res["residual"].to_numpy()
    dt = float(np.median(np.diff(res["time"].to_numpy())))
    return missing_heat(e, dt, cf.model.tread_heat_capacity(cf.corner), qv["G_tread"])


def _variables(tel: "Telemetry", corner: str, cf: "CornerFit", rows: np.ndarray, Q: np.ndarray,
               qv: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every variable the residual is binned against, at the sensor's samples."""
    out: dict[str, np.ndarray] = {}
    for name in CORNER_CHANNELS:
        if tel.has(name, corner):
            v = tel.channel(name, corner)[rows]
            out[name] = np.abs(v) if name in MAGNITUDE else v
    for name in GLOBAL_CHANNELS:
        if tel.has(name):
            out[name] = tel.channel(name)[rows]
    out["time"] = tel.time[rows]
    out["lap"] = tel.lap_index()[rows].astype(float)
    for j, term in enumerate(cf.model.terms):
        out[f"Q_{term.name}"] = Q[:, j]
    for name in QUANTITIES:
        if name in qv:
            out[name] = qv[name]
    return {k: v for k, v in out.items() if np.all(np.isfinite(v)) and np.ptp(v) > 0}


def _bins(v: np.ndarray, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Quantile bin index per sample and the bin edges (ties merge bins)."""
    edges = np.unique(np.quantile(v, np.linspace(0.0, 1.0, n_bins + 1)))
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, edges.size - 2)
    return idx, edges


def _best_range(mean: np.ndarray, count: np.ndarray) -> tuple[int, int]:
    """The contiguous run of bins [i, j] whose mean differs most from the rest's (weighted)."""
    n = count.sum()
    s = np.concatenate([[0.0], np.cumsum(mean * count)])
    c = np.concatenate([[0], np.cumsum(count)])
    best, at = -1.0, (0, mean.size - 1)
    for i in range(mean.size):
        for j in range(i, mean.size):
            n_in = c[j + 1] - c[i]
            n_out = n - n_in
            if n_in == 0 or n_out == 0:
                continue
            m_in = (s[j + 1] - s[i]) / n_in
            m_out = (s[-1] - (s[j + 1] - s[i])) / n_out
            score = n_in * n_out / n * (m_in - m_out) ** 2
            if score > best:
                best, at = score, (i, j)
    return at


def _fit_way(r: np.ndarray, X: np.ndarray, k_max: int,
             coef: np.ndarray | None = None) -> tuple[float, float, float, np.ndarray]:
    """The centred residual on centred regressors: (explained SS, error SS, inflation, coef).

    ``coef`` defaults to the least-squares solution.  The inflation is Bartlett's, ``1 + 2 sum_k
    rho_e(k) rho_f(k)`` over lags 1..k_max, with ``rho_e`` the regression error's autocorrelation (not
    the residual's, so that an effect does not inflate its own null) and ``rho_f`` the fitted values'."""
    Xc = X - X.mean(axis=0)
    if coef is None:
        # the normal equations, summed by einsum's own loops: BLAS threads only contend on matrices this small
        coef = np.linalg.lstsq(np.einsum("ij,ik->jk", Xc, Xc), np.einsum("ij,i->j", Xc, r), rcond=None)[0]
    fitted = np.einsum("ij,j->i", Xc, coef)
    err = r - fitted
    ss, ssw = float(np.sum(fitted**2)), float(np.sum(err**2))
    if not np.ptp(fitted) > 0:
        return 0.0, ssw, 1.0, coef
    acf_f = S.autocorrelation(fitted, k_max)
    acf_e = S.autocorrelation(err, k_max)
    return ss, ssw, 1.0 + 2.0 * float(np.sum(acf_e[1:] * acf_f[1:])), coef


@dataclass(frozen=True)
class _Corner:
    """What every variable's regime of one corner shares."""

    #: the residual and the missing tread heat, centred, and their means
    rc: np.ndarray
    hc: np.ndarray
    r_var: float
    heat_var: float
    r_mean: float
    heat_mean: float
    blocks: S.Blocks
    #: the centred residual's block means
    r_block: np.ndarray
    structured: float
    negligible: float
    n_tests: int
    dt: float
    taus: dict[str, float]
    k_max: int


def _p_value(explained: float, ssw: float, inflation: float, n_eff: float, nb: int, cx: _Corner) -> float:
    """The F-test of a way's explained variance (module docstring) on the blocks (``ssw`` their error sum of
    squares, ``inflation`` theirs; ``n_eff`` the effective sample size), before the Bonferroni correction."""
    nk, df1 = cx.r_block.size, nb - 1
    if df1 < 1 or ssw <= 0:
        return 1.0
    sigma2 = ssw / (nk - nb)
    f = (explained * nk / df1 / inflation) / sigma2
    # H0: the variable explains at most a negligible variance, a noncentral F with that noncentrality
    nc = nk * cx.negligible / (sigma2 * inflation)
    df2 = max(1.0, n_eff - nb)
    return float(_st.ncf.sf(f, df1, df2, nc) if nc > 0 else _st.f.sf(f, df1, df2))


def _regime(name: str, v: np.ndarray, cx: _Corner) -> Regime:
    """One variable's regime: the better of the two ways (as read, through the tread's lag)."""
    idx, edges = _bins(v, N_BINS)
    nb = edges.size - 1
    n = idx.size
    count = np.bincount(idx, minlength=nb).astype(float)
    r_sum = np.bincount(idx, weights=cx.rc, minlength=nb)
    h_sum = np.bincount(idx, weights=cx.hc, minlength=nb)
    mean = r_sum / np.maximum(count, 1)
    hmean = h_sum / np.maximum(count, 1)
    fractions = cx.blocks.fractions(idx, nb)
    # as read, the levels are the bins' means; through the lag, least squares on the blocks
    ways = {SENSOR: (fractions, mean)}
    if TREAD in cx.taus:
        ways[TREAD] = (cx.blocks.lagged(fractions, cx.taus[TREAD], cx.dt, np.eye(nb)[idx[0]]), None)
    nk = cx.r_block.size
    best: tuple | None = None
    for where, (Xw, levels) in ways.items():
        ss, ssw, inflation_blocks, coef = _fit_way(cx.r_block, Xw, cx.k_max, levels)
        # the explained variance: as read, of the samples themselves (block means would smooth a fast error)
        explained = ss / nk if levels is None else float(np.sum(count * mean**2)) / n
        # the blocks' inflation in samples: the variance of a mean of n samples over that of n independent ones
        error_var = cx.r_var - explained
        scale = n / nk * (ssw / nk / error_var if error_var > 0 else 1.0)
        inflation = float(np.clip(inflation_blocks * scale, 1.0, n / (2.0 * nb)))
        inflation_blocks = inflation / scale
        # the explained variance noise alone gives, (bins - 1) error variances inflated, is not explained
        chance = (nb - 1) * inflation_blocks * ssw / max(1.0, nk - nb) / nk
        if best is None or explained - chance > best[0]:
            best = (explained - chance, where, explained, ssw, inflation, inflation_blocks, coef)
    excess, where, explained, ssw, inflation, inflation_blocks, coef = best
    p = float(min(1.0, cx.n_tests * len(ways) * _p_value(explained, ssw, inflation_blocks, n / inflation, nb, cx)))
    share = float(np.clip(excess / cx.structured, 0.0, 1.0)) if cx.structured > 0 else 0.0
    heat_share = float(np.clip(np.sum(count * hmean**2) / n / cx.heat_var, 0.0, 1.0)) if cx.heat_var > 0 else 0.0
    level = coef - np.sum(coef * count) / n
    i, j = _best_range(level, count)
    if count[i:j + 1].sum() > 0.5 * n and (i == 0) != (j == nb - 1):
        # a one-sided range over most of the span: the regime is its complement
        i, j = (j + 1, nb - 1) if i == 0 else (0, i - 1)
    n_in = float(count[i:j + 1].sum())
    lo = None if i == 0 else float(edges[i])
    hi = None if j == nb - 1 else float(edges[j + 1])
    r_in, r_out = _split_means(r_sum, i, j, n_in, n)
    h_in, h_out = _split_means(h_sum, i, j, n_in, n)
    return Regime(name, (lo, hi), share, p, where, heat_share, r_in + cx.r_mean, r_out + cx.r_mean,
                  h_in + cx.heat_mean, h_out + cx.heat_mean, n_in / n, inflation,
                  tuple(float(e) for e in edges), tuple(float(m) for m in mean + cx.r_mean),
                  tuple(float(m) for m in hmean + cx.heat_mean), tuple(float(c) for c in level))


def _split_means(sums: np.ndarray, i: int, j: int, n_in: float, n: int) -> tuple[float, float]:
    """The mean inside bins i..j and outside them, from the bins' sums (NaN for an empty side)."""
    s_in = float(sums[i:j + 1].sum())
    s_out = float(sums.sum()) - s_in
    return (s_in / n_in if n_in > 0 else math.nan), (s_out / (n - n_in) if n > n_in else math.nan)


#: per built model, its flows and quantities in one function mapped over a number of rows
_EVALUATORS: "weakref.WeakKeyDictionary[object, dict[int, ca.Function]]" = weakref.WeakKeyDictionary()


def flows_and_quantities(built, X: np.ndarray, U: np.ndarray, p: np.ndarray, cvec: np.ndarray) -> np.ndarray:
    """The model's heat flows, then its quantities, at every row of states ``X`` and inputs ``U``: one
    evaluation through CasADi's buffers, with no conversion of the arrays."""
    n = X.shape[0]
    mapped = _EVALUATORS.setdefault(built, {})
    f = mapped.get(n)
    if f is None:
        args = [ca.SX.sym(name, built.flows.size1_in(i)) for i, name in enumerate(("x", "u", "p", "c"))]
        one = ca.Function("flows_quantities", args, [ca.vertcat(built.flows(*args), built.quantities(*args))])
        f = mapped[n] = one.map("flows_quantities_rows", "serial", n, [2, 3], [])
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (X, U, p, cvec)]
    out = np.empty((n, f.size1_out(0)))
    buf, run = f.buffer()
    for i, a in enumerate(arrays):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(out))
    run()
    return out


def regimes(tel: "Telemetry", corner: str, cf: "CornerFit", floor: float) -> RegimeAnalysis:
    """The regimes of one corner (see the module docstring); EMPTY with too few samples."""
    from ..model.simulate import model_inputs

    res = cf.residuals
    r = res["residual"].to_numpy()
    t = res["time"].to_numpy()
    if r.size < MIN_SAMPLES:
        return EMPTY
    built = cf.model
    rows = np.searchsorted(tel.time, t)
    U = model_inputs(built, tel, corner)[rows]
    params = built.default_parameters(corner)
    for name, est in cf.params.items():
        if name in params:
            params.set(name, value=est.value)
    p = built.param_vector(params)
    cvec = built.constants(corner)
    modelled = res["modelled"].to_numpy()
    X = np.column_stack([modelled, res["carcass"].to_numpy()] + [modelled] * (built.nx - 2))
    both = flows_and_quantities(built, X, U, p, cvec)
    Q, qa = both[:, :len(built.terms)], both[:, len(built.terms):]
    qv = {n: qa[:, i] for i, n in enumerate(built.quantity_names)}
    heat = missing_heat_series(cf, qv)
    variables = _variables(tel, corner, cf, rows, Q, qv)
    structured = cf.rmse**2 - floor**2 if math.isfinite(floor) else float(np.var(r))
    taus = _time_constants(cf, corner, U, p)
    dt = float(np.median(np.diff(t)))
    blocks = S.Blocks.of(r.size, dt, taus[TREAD] if TREAD in taus else 0.0, BLOCK_SHARE, MIN_BLOCKS)
    r_block = blocks.mean(r - r.mean())
    r_block -= r_block.mean()
    nk = r_block.size
    near = int(round(SLOW_FACTOR * taus[TREAD] / (dt * blocks.length))) if TREAD in taus else nk // FALLBACK_LAGS
    negligible = NEGLIGIBLE_SHARE * floor**2 if math.isfinite(floor) else 0.0
    cx = _Corner(r - r.mean(), heat - heat.mean(), float(np.var(r)), float(np.var(heat)), float(r.mean()),
                 float(heat.mean()), blocks, r_block, structured, negligible, len(variables), dt, taus,
                 int(np.clip(near, 1, nk // FALLBACK_LAGS)))
    found = [_regime(n, v, cx) for n, v in variables.items()]
    found.sort(key=lambda g: (-g.share, g.p_value))
    top = found[0] if found else None
    slow = _slow_share(r, dt, taus, structured)
    location = None
    if top is not None and top.p_value < LOCATION_ALPHA and top.share > 0:
        slow_tread = top.way == TREAD and slow >= SLOW_SHARE
        location = CARCASS if top.channel in SLOW_VARIABLES or slow_tread else top.way
    return RegimeAnalysis(found[:TOP], location, taus, len(variables), slow, blocks.length * dt)


def _slow_share(r: np.ndarray, dt: float, taus: dict[str, float], structured: float) -> float:
    """Share of the structured variance in the residual's slow part: smoothed forwards and backwards by a
    first-order lag of ``SLOW_FACTOR`` tread time constants."""
    if TREAD not in taus or not structured > 0:
        return 0.0
    phi = math.exp(-dt / (SLOW_FACTOR * taus[TREAD]))
    slow = filtfilt([1.0 - phi], [1.0, -phi], r - r.mean())
    return float(np.clip(np.mean(slow**2) / structured, 0.0, 1.0))


def _time_constants(cf: "CornerFit", corner: str, U: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """The carcass (slow) and tread (fast) time constants at the median operating point [s]."""
    built = cf.model
    med = {n: float(np.median(U[:, j])) for j, n in enumerate(built.input_names)}
    state = [float(np.median(cf.residuals["modelled"])), float(np.median(cf.residuals["carcass"]))]
    state += [state[0]] * (built.nx - 2)
    tc = built.time_constants(corner, med, p, state)
    tc = tc[np.isfinite(tc) & (tc > 0)]
    if tc.size < 2:
        return {}
    return {CARCASS: float(tc[0]), TREAD: float(tc[1])}
