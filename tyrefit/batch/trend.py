"""How the parameters move across a season: outliers and drifts, tested (:func:`trend`).

Each series is one parameter of one corner over the recordings that fitted it, with the fit's
standard errors ``s_i`` as weights ``w_i = 1 / s_i^2``.

* **Homogeneity**: Cochran's ``Q = sum w_i (x_i - m)^2`` against chi-square with n - 1 degrees of
  freedom (m the weighted mean).  The Birge ratio ``Q / (n - 1)`` says by how much the recordings
  scatter more than their standard errors allow (day-to-day variation the fit cannot see); it scales
  the errors below when it exceeds 1, so that a season's ordinary scatter is not an outlier.
* **Outliers**: each recording against the weighted mean of the *others* (leave one out, so an
  outlier cannot mask itself): ``z_i = (x_i - m_-i) / sqrt(phi_-i (s_i^2 + V_-i))``, with ``V_-i`` the
  variance of ``m_-i`` and ``phi_-i`` the others' Birge ratio (at least 1); flagged when the two-sided
  normal p-value is below ``alpha / n`` (Bonferroni over the series).
* **Drift**: the weighted least-squares line ``x = a + b t`` against the date (days; the recording
  order when the table has no dates) or a metadata column (``by``); the slope's standard error is
  scaled by the residual Birge ratio (at least 1) and tested with Student's t on n - 2 degrees of
  freedom; flagged when p < ``alpha``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ..exceptions import TyrefitError
from .table import check_table, parse_dates
from .task import PARAMETERS

UNKNOWN = "(unknown)"


@dataclass(frozen=True)
class Trend:
    """The trend of every corner's parameters across a batch (``to_dict()`` of plain types)."""

    source: str
    by: str | None
    alpha: float
    time_axis: str
    series: list[dict]
    groups: list[dict]
    #: what the table's check left out or counted once (:func:`~tyrefit.batch.table.check_table`)
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        outliers = [dict(p, corner=s["corner"], parameter=s["parameter"]) for s in self.series
                    for p in s["points"] if p["outlier"]]
        drifts = [{"corner": s["corner"], "parameter": s["parameter"], "against": d["against"], **d}
                  for s in self.series for d in (s["drift"], s.get("drift_by")) if d and d["flagged"]]
        return {"source": self.source, "by": self.by, "alpha": self.alpha, "time_axis": self.time_axis,
                "recordings": len({p["path"] for s in self.series for p in s["points"]}),
                "series": list(self.series), "groups": list(self.groups), "outliers": outliers, "drifts": drifts,
                "warnings": list(self.warnings)}


def _weighted_mean(x: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    """(mean, its variance, Cochran's Q)."""
    sw = w.sum()
    m = float((w * x).sum() / sw)
    return m, float(1.0 / sw), float((w * (x - m) ** 2).sum())


def _outliers(x: np.ndarray, s: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Leave-one-out standardized residuals and their Bonferroni flags (module doc)."""
    n = x.size
    z = np.full(n, np.nan)
    if n < 3:
        return z, np.zeros(n, dtype=bool)
    w = 1.0 / s ** 2
    for i in range(n):
        keep = np.arange(n) != i
        m, v, q = _weighted_mean(x[keep], w[keep])
        phi = max(1.0, q / (n - 2)) if n > 2 else 1.0
        z[i] = (x[i] - m) / math.sqrt(phi * (s[i] ** 2 + v))
    p = 2 * stats.norm.sf(np.abs(z))
    return z, p < alpha / n


def drift_test(t: np.ndarray, x: np.ndarray, s: np.ndarray, alpha: float, against: str) -> dict | None:
    """Weighted least-squares slope of ``x`` on ``t`` with its scaled standard error and t-test (module doc)."""
    ok = np.isfinite(t)
    t, x, s = t[ok], x[ok], s[ok]
    n = x.size
    if n < 3 or np.ptp(t) == 0:
        return None
    w = 1.0 / s ** 2
    A = np.column_stack([np.ones(n), t])
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, b = cov @ (A.T @ (w * x))
    q = float((w * (x - a - b * t) ** 2).sum())
    phi = max(1.0, q / (n - 2))
    se = math.sqrt(phi * cov[1, 1])
    p = float(2 * stats.t.sf(abs(b) / se, n - 2)) if se > 0 else 0.0
    return {"against": against, "slope": float(b), "intercept": float(a), "slope_stderr": se, "p_value": p,
            "birge_ratio": q / (n - 2), "n": n, "flagged": bool(p < alpha)}


def _time_axis(df: pd.DataFrame) -> tuple[np.ndarray, str]:
    """Days since the first recording's date, or the recording's position in the table."""
    order = {p: i for i, p in enumerate(dict.fromkeys(df["path"]))}
    if "date" in df.columns and df["date"].notna().all():
        when = parse_dates(df["date"])
        if when.notna().all():
            days = (when - when.min()).dt.total_seconds().to_numpy() / 86400.0
            return days, "days since the first recording"
    return df["path"].map(order).to_numpy(dtype=float), "recording order (the table has no dates, or not for every recording)"


def _by_axis(df: pd.DataFrame, by: str) -> np.ndarray:
    if by not in df.columns:
        cols = ", ".join(c for c in df.columns if c not in ("path", "error", "fit_message"))
        raise TyrefitError(f"--by {by!r}: no such column in the results table; columns: {cols}")
    values = pd.to_numeric(df[by], errors="coerce")
    if values.notna().sum() == 0:
        raise TyrefitError(f"--by {by!r}: the column holds no numbers (text columns such as track and compound are "
                           "tabulated per value in the report)")
    return values.to_numpy(dtype=float)


def _groups(ok: pd.DataFrame) -> list[dict]:
    """Weighted means per track x compound x corner x parameter (errors scaled by the group's Birge ratio)."""
    out = []
    keys = ok.assign(**{k: ok[k].astype(object).where(ok[k].notna(), UNKNOWN).astype(str)
                        for k in ("track", "compound")})
    for (track, compound, corner), g in keys.groupby(["track", "compound", "corner"], sort=True):
        for name in PARAMETERS:
            sub = g[[name, f"{name}_stderr"]].dropna()
            sub = sub[sub[f"{name}_stderr"] > 0]
            if sub.empty:
                continue
            x, s = sub[name].to_numpy(float), sub[f"{name}_stderr"].to_numpy(float)
            m, v, q = _weighted_mean(x, 1.0 / s ** 2)
            phi = max(1.0, q / (len(x) - 1)) if len(x) > 1 else 1.0
            out.append({"track": track, "compound": compound, "corner": corner, "parameter": name, "n": len(x),
                        "mean": m, "stderr": math.sqrt(phi * v), "spread": float(np.std(x, ddof=1)) if len(x) > 1
                        else None})
    return out


def trend(table: pd.DataFrame, *, by: str | None = None, alpha: float = 0.01, source: str = "") -> Trend:
    """Test every corner's p1-p3 across the recordings of a batch table (module doc)."""
    if not 0 < alpha < 1:
        raise TyrefitError(f"alpha {alpha}: give a level between 0 and 1, e.g. 0.01")
    df = table.reset_index(drop=True)
    for col in ("track", "compound", "date"):
        if col not in df.columns:
            df[col] = None
    if "recording" not in df.columns:
        df["recording"] = [Path(str(p)).name for p in df["path"]] if "path" in df.columns else None
    ok, warnings = check_table(df)
    if ok.empty:
        raise TyrefitError("the results table holds no fitted recording (every row failed or was skipped)")
    t_all, time_axis = _time_axis(ok)
    by_all = _by_axis(ok, by) if by else None
    series = []
    for corner in sorted(ok["corner"].unique()):
        for name in PARAMETERS:
            sel = (ok["corner"] == corner) & ok[name].notna() & (ok[f"{name}_stderr"] > 0)
            if not sel.any():
                continue
            sub = ok[sel]
            x, s = sub[name].to_numpy(float), sub[f"{name}_stderr"].to_numpy(float)
            m, v, q = _weighted_mean(x, 1.0 / s ** 2)
            n = x.size
            z, flags = _outliers(x, s, alpha)
            t = t_all[sel.to_numpy()]
            xb = None if by_all is None else by_all[sel.to_numpy()]
            points = [{"path": r["path"], "recording": r["recording"], "date": r["date"], "track": r["track"],
                       "compound": r["compound"], "t": float(t[k]), "by": None if xb is None else float(xb[k]),
                       "value": float(x[k]), "stderr": float(s[k]), "z": None if math.isnan(z[k]) else float(z[k]),
                       "outlier": bool(flags[k])} for k, (_, r) in enumerate(sub.iterrows())]
            series.append({
                "corner": corner, "parameter": name, "n": n, "weighted_mean": m,
                "mean_stderr": math.sqrt(max(1.0, q / (n - 1)) * v) if n > 1 else math.sqrt(v),
                "q": q, "p_homogeneity": float(stats.chi2.sf(q, n - 1)) if n > 1 else None,
                "birge_ratio": q / (n - 1) if n > 1 else None, "points": points,
                "drift": drift_test(t, x, s, alpha, "time"),
                "drift_by": None if xb is None else drift_test(xb, x, s, alpha, by)})
    if not series:
        raise TyrefitError("no fitted parameter in the results table has a standard error, so no series can be "
                           "tested (rerun tyrefit batch: it writes p1_stderr ... beside each parameter)")
    return Trend(source, by, alpha, time_axis, series, _groups(ok), tuple(warnings))
