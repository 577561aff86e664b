"""Residual statistics: whiteness, repeatability over the lap, driving phases, lags, block means."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st
from scipy.fft import next_fast_len
from scipy.signal import lfilter


def autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocorrelation at lags 0..max_lag (x is demeaned; FFT-based)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = x.size
    size = next_fast_len(2 * n - 1, real=True)  # any length >= 2n - 1 gives the linear correlation exactly
    f = np.fft.rfft(x, size)
    acf = np.fft.irfft(f * np.conj(f), size)[: max_lag + 1]
    return acf / acf[0] if acf[0] > 0 else np.zeros(max_lag + 1)


@dataclass(frozen=True)
class Blocks:
    """Consecutive samples averaged in blocks of ``length`` samples (the last block takes the remainder)."""

    length: int
    #: the block of each sample, the first sample of each block and each block's number of samples
    index: np.ndarray
    starts: np.ndarray
    size: np.ndarray

    @classmethod
    def of(cls, n: int, dt: float, scale: float, share: float, fewest: int) -> "Blocks":
        """Blocks ``share`` of the time scale ``scale`` long (samples ``dt`` apart), at least ``fewest`` of
        them; single samples without a time scale."""
        m = int(round(share * scale / dt)) if scale > 0 and dt > 0 else 1
        m = max(1, min(m, n // fewest))
        count = n // m
        starts = np.arange(count) * m
        return cls(m, np.minimum(np.arange(n) // m, count - 1), starts, np.diff(np.append(starts, n)))

    def mean(self, x: np.ndarray) -> np.ndarray:
        """Block means of a series or of a matrix's columns."""
        s = np.add.reduceat(x, self.starts, axis=0)
        return s / (self.size if s.ndim == 1 else self.size[:, None])

    def fractions(self, idx: np.ndarray, nb: int) -> np.ndarray:
        """Each block's share of samples in each of ``nb`` bins (block means of the bins' indicators)."""
        hits = np.bincount(self.index * nb + idx, minlength=self.size.size * nb).reshape(-1, nb)
        return hits / self.size[:, None]

    def lagged(self, F: np.ndarray, tau: float, dt: float, first: np.ndarray | None = None) -> np.ndarray:
        """Block means of the series whose block means are ``F`` (columns), through a unit-gain first-order
        lag of time constant ``tau`` started in steady state at ``first`` (the first sample's values; default
        the first block's means); exact for series constant over each block."""
        if not tau > 0:
            return F
        start = F[0] if first is None else np.asarray(first, dtype=float)
        phi = math.exp(-dt / tau)
        phi_m = phi**self.length
        # the lag's state at the end of each block, then the mean over a block from the previous end
        end = lfilter([1.0 - phi_m], [1.0, -phi_m], F, axis=0, zi=(phi_m * start)[None, :])[0]
        prev = np.vstack([start[None, :], end[:-1]])
        a = phi * (1.0 - phi_m) / (self.length * (1.0 - phi))
        return a * prev + (1.0 - a) * F


def ljung_box(x: np.ndarray, lags: int = 20) -> tuple[float, float]:
    """Ljung-Box statistic Q and its p-value over ``lags`` lags (H0: white)."""
    n = len(x)
    lags = int(min(lags, max(1, n // 5)))
    r = autocorrelation(x, lags)[1:]
    q = n * (n + 2) * np.sum(r**2 / (n - np.arange(1, lags + 1)))
    return float(q), float(_st.chi2.sf(q, lags))


def repeatability(resid: np.ndarray, distance: np.ndarray, lap_length: float, bins: int = 100) -> dict:
    """Share of residual variance explained by position on the lap.

    The lap is cut into ``bins`` equal sections; the share is the variance of
    the section means (weighted by samples) over the total variance, after
    subtracting the share white noise alone would give (``bins/n``), and
    clipped to [0, 1].  Also returns the section means for plots.
    """
    ok = np.isfinite(distance) & np.isfinite(resid)
    r = resid[ok] - np.mean(resid[ok])
    d = distance[ok]
    if r.size < 2 * bins or not np.isfinite(lap_length) or lap_length <= 0:
        return {"share": float("nan"), "edges": [], "mean": [], "count": []}
    edges = np.linspace(0.0, lap_length, bins + 1)
    idx = np.clip(np.digitize(d, edges) - 1, 0, bins - 1)
    count = np.bincount(idx, minlength=bins)
    sums = np.bincount(idx, weights=r, minlength=bins)
    mean = np.where(count > 0, sums / np.maximum(count, 1), np.nan)
    between = np.nansum(count * mean**2) / r.size
    total = np.mean(r**2)
    share = between / total if total > 0 else 0.0
    share = float(np.clip((share - bins / r.size) / (1 - bins / r.size), 0.0, 1.0))
    return {"share": share, "edges": edges.tolist(), "mean": mean.tolist(), "count": count.tolist()}


def worst_sections(rep: dict, top: int = 3, min_abs: float = 0.0) -> list[dict]:
    """The distance ranges with the largest mean residual (adjacent bins of one sign merged)."""
    if not rep.get("mean"):
        return []
    mean = np.asarray(rep["mean"], dtype=float)
    edges = np.asarray(rep["edges"])
    runs = []
    i = 0
    while i < mean.size:
        if not np.isfinite(mean[i]) or abs(mean[i]) <= min_abs:
            i += 1
            continue
        s = np.sign(mean[i])
        j = i
        while j + 1 < mean.size and np.isfinite(mean[j + 1]) and np.sign(mean[j + 1]) == s and abs(mean[j + 1]) > min_abs:
            j += 1
        seg = mean[i:j + 1]
        runs.append({"from_m": float(edges[i]), "to_m": float(edges[j + 1]), "mean_residual_C": float(np.mean(seg)),
                     "peak_residual_C": float(seg[np.argmax(np.abs(seg))]), "score": float(np.sum(np.abs(seg)))})
        i = j + 1
    runs.sort(key=lambda r: -r["score"])
    for r in runs:
        r.pop("score")
    return runs[:top]


PHASES = ("braking", "traction", "cornering", "straight")


def driving_phase(fx: np.ndarray, fy: np.ndarray, fz: np.ndarray) -> np.ndarray:
    """Phase per row from one wheel's forces: braking/traction when |Fx| > 0.25 Fz dominates,
    cornering when |Fy| > 0.3 Fz, else straight."""
    fzp = np.maximum(fz, 1.0)
    out = np.full(fx.shape, "straight", dtype=object)
    corner = np.abs(fy) > 0.3 * fzp
    out[corner] = "cornering"
    lon = np.abs(fx) > 0.25 * fzp
    dom = lon & (np.abs(fx) >= 0.6 * np.abs(fy))
    out[dom & (fx < 0)] = "braking"
    out[dom & (fx > 0)] = "traction"
    return out


def phase_table(resid: np.ndarray, phase: np.ndarray) -> dict:
    out = {}
    for ph in PHASES:
        sel = phase == ph
        if sel.sum() == 0:
            out[ph] = {"share": 0.0, "rmse_C": None, "bias_C": None}
            continue
        r = resid[sel]
        out[ph] = {"share": float(sel.mean()), "rmse_C": float(np.sqrt(np.mean(r**2))), "bias_C": float(np.mean(r))}
    return out


def cross_correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised cross-correlation corr(a[t], b[t - k]) for k in -max_lag..max_lag."""
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    n = a.size
    den = np.sqrt(np.sum(a**2) * np.sum(b**2))
    lags = np.arange(-max_lag, max_lag + 1)
    if den == 0:
        return lags, np.zeros(lags.size)
    size = next_fast_len(2 * n - 1, real=True)  # as in autocorrelation: exact for any length >= 2n - 1
    cc = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    return lags, cc[lags % size] / den


@dataclass(frozen=True)
class Thresholds:
    """Significance levels of the diagnostics (see the docs for the false-alarm odds).

    ``whiteness_alpha``: Ljung-Box p below this means the residual is structured.
    ``candidate_alpha``: Bonferroni-corrected p (over candidates and corners)
    below this makes a candidate significant.
    """

    whiteness_alpha: float = 1e-6
    candidate_alpha: float = 1e-4
    report_alpha: float = 0.01


def log10_chi2_sf(statistic: float, dof: int) -> float:
    """log10 of the chi-square survival function, finite where the p-value underflows to 0.

    Beyond scipy's range it uses the asymptotic expansion of the upper incomplete
    gamma function, ``Q(a, z) ~ z^(a-1) e^-z / Gamma(a) (1 + (a-1)/z + (a-1)(a-2)/z^2)``
    with ``a = dof/2``, ``z = statistic/2`` (relative error below 1e-6 there).
    """
    if not statistic > 0:
        return 0.0
    log_sf = float(_st.chi2.logsf(statistic, dof))
    if math.isfinite(log_sf):
        return log_sf / math.log(10.0)
    a, z = dof / 2.0, statistic / 2.0
    series = 1.0 + (a - 1.0) / z + (a - 1.0) * (a - 2.0) / z**2
    log_q = (a - 1.0) * math.log(z) - z - math.lgamma(a) + math.log(series)
    return log_q / math.log(10.0)
