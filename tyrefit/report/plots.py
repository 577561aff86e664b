"""Figures of fits and simulations (matplotlib, Agg-safe, labelled axes with units)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..fitting import CornerFit

COLORS = {"measured": "#1f77b4", "modelled": "#d62728", "carcass": "#2ca02c", "residual": "#555555"}


def _figure(nrows: int, ncols: int, **kw) -> "Figure":
    from matplotlib.figure import Figure

    return Figure(**kw)


def fit_figure(cf: "CornerFit", title: str | None = None) -> "Figure":
    """Measured vs modelled tread temperature (with modelled carcass) and the residual,
    over time (left) and over lap distance (right)."""
    from matplotlib.figure import Figure

    res = cf.residuals
    fig = Figure(figsize=(13, 6.5), layout="constrained")
    gs = fig.add_gridspec(2, 2, height_ratios=[3, 1.3])
    ax_t = fig.add_subplot(gs[0, 0])
    ax_tr = fig.add_subplot(gs[1, 0], sharex=ax_t)
    ax_d = fig.add_subplot(gs[0, 1], sharey=ax_t)
    ax_dr = fig.add_subplot(gs[1, 1], sharex=ax_d, sharey=ax_tr)
    t = res["time"].to_numpy()
    runs = res["run"].to_numpy()
    for r in np.unique(runs):
        sel = runs == r
        label = "" if r > 1 else None
        ax_t.plot(t[sel], res["measured"].to_numpy()[sel], ".", ms=1.5, color=COLORS["measured"],
                  label=label or "measured tread")
        ax_t.plot(t[sel], res["modelled"].to_numpy()[sel], "-", lw=1.0, color=COLORS["modelled"],
                  label=label or "modelled tread")
        ax_t.plot(t[sel], res["carcass"].to_numpy()[sel], "-", lw=1.4, color=COLORS["carcass"],
                  label=label or "modelled carcass")
        rr = res["residual"].to_numpy()[sel]
        ax_tr.plot(t[sel], rr, ".", ms=1.0, alpha=0.35, color=COLORS["residual"])
        ax_tr.plot(t[sel], _rolling(t[sel], rr), "-", lw=1.0, color="#d62728",
                   label=(label if label is not None else "1 s mean"))
    ax_t.set_ylabel("temperature [°C]")
    ax_t.legend(loc="best", fontsize=8, markerscale=6)
    ax_t.grid(alpha=0.3)
    ax_tr.axhline(0, color="k", lw=0.6)
    ax_tr.legend(loc="upper right", fontsize=8)
    ax_tr.set_ylabel("model − measured [°C]")
    ax_tr.set_xlabel("time [s]")
    ax_tr.grid(alpha=0.3)
    dist = res["distance"].to_numpy()
    laps = res["lap"].to_numpy()
    if np.isfinite(dist).any():
        cmap = _lap_colors(np.unique(laps))
        for lap in np.unique(laps):
            sel = laps == lap
            ax_d.plot(dist[sel], res["measured"].to_numpy()[sel], ".", ms=1.0, color=cmap[lap], alpha=0.5)
            ax_d.plot(dist[sel], res["modelled"].to_numpy()[sel], "-", lw=0.8, color=cmap[lap],
                      label=f"lap {lap}" if lap > 0 else "no lap")
            ax_dr.plot(dist[sel], _rolling(res["time"].to_numpy()[sel], res["residual"].to_numpy()[sel]), "-",
                       lw=0.9, color=cmap[lap])
        ax_d.legend(loc="best", fontsize=8, ncols=2, title="modelled (line), measured (dots)", title_fontsize=8)
    else:
        ax_d.text(0.5, 0.5, "no distance channel", transform=ax_d.transAxes, ha="center")
    ax_d.grid(alpha=0.3)
    ax_dr.axhline(0, color="k", lw=0.6)
    ax_dr.set_ylabel("1 s mean [°C]")
    ax_dr.set_xlabel("lap distance [m]")
    ax_dr.grid(alpha=0.3)
    p = cf.params
    ptxt = ", ".join(f"{n} = {e.value:.4g}" for n, e in p.items())
    fig.suptitle(title or f"{cf.corner}: RMSE {cf.rmse:.2f} °C, bias {cf.bias:+.2f} °C ({ptxt})", fontsize=11)
    return fig


def _rolling(t: np.ndarray, r: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """Centred moving mean over ``window_s`` seconds (for residuals on a near-uniform grid)."""
    if r.size < 3:
        return r
    dt = float(np.median(np.diff(t)))
    w = int(max(1, round(window_s / dt)))
    if w <= 1:
        return r
    k = np.ones(w) / w
    num = np.convolve(r, k, mode="same")
    den = np.convolve(np.ones_like(r), k, mode="same")
    return num / den


def _lap_colors(laps) -> dict:
    from matplotlib import colormaps

    cm = colormaps["viridis"]
    n = max(1, len(laps) - 1)
    return {lap: cm(0.9 * i / n) for i, lap in enumerate(laps)}


def save(fig: "Figure", path: str | Path, dpi: int = 110) -> Path:
    """Save a figure atomically (PNG by the suffix)."""
    import io

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    from ..outputs import atomic_write_bytes

    atomic_write_bytes(path, buf.getvalue())
    return path


def residual_by_position_figure(cd) -> "Figure":
    """Residual against lap distance, every lap overlaid, with the section means (repeatability)."""
    from matplotlib.figure import Figure

    res = cd.baseline.residuals
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    laps = res["lap"].to_numpy()
    colors = _lap_colors(np.unique(laps))
    for lap in np.unique(laps):
        sel = laps == lap
        ax.plot(res["distance"].to_numpy()[sel], res["residual"].to_numpy()[sel], ".", ms=1.2, alpha=0.5,
                color=colors[lap], label=f"lap {lap}")
    prof = cd.repeat_profile
    if prof.get("mean"):
        edges = np.asarray(prof["edges"])
        ax.step(edges[:-1], prof["mean"], where="post", color="k", lw=1.6, label="mean over laps (per section)")
    for w in cd.worst_sections:
        ax.axvspan(w["from_m"], w["to_m"], color="#ff7f0e", alpha=0.15)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("lap distance [m]")
    ax.set_ylabel("model − measured [°C]")
    share = cd.repeatability
    ax.set_title(f"{cd.corner}: residual by lap position — {100 * share:.0f} % of its variance repeats with position"
                 " (shaded: worst sections)", fontsize=10)
    ax.legend(fontsize=8, markerscale=6, ncols=4, loc="upper right")
    ax.grid(alpha=0.3)
    return fig


def heat_flow_figure(sim, distance: np.ndarray | None = None, lap_mask: np.ndarray | None = None) -> "Figure":
    """Every term's heat flow [kW] along (one lap of) a simulation, into the tread positive."""
    from matplotlib.figure import Figure

    hf = sim.heat_flows()
    x = sim.time if distance is None else distance
    sel = np.ones(len(x), bool) if lap_mask is None else lap_mask
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for t in sim.model.terms:
        sign = t.into.get("tread", 0) or t.into.get("carcass", 0)
        target = "tread" if "tread" in t.into else "carcass"
        ax.plot(x[sel], sign * hf[t.name].to_numpy()[sel] / 1000.0, lw=1.0,
                label=f"{t.symbol or t.name} → {target}")
    ax.plot(x[sel], hf["net_tread"].to_numpy()[sel] / 1000.0, "k-", lw=1.4, label="net into tread")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("lap distance [m]" if distance is not None else "time [s]")
    ax.set_ylabel("heat flow [kW] (positive heats)")
    ax.set_title(f"{sim.corner}: heat-flow breakdown", fontsize=10)
    ax.legend(fontsize=8, ncols=4, loc="upper right")
    ax.grid(alpha=0.3)
    return fig


def candidate_figure(cd, top: int = 10) -> "Figure":
    """Candidate effects: RMSE predicted by the score test (and after refitting), with p-values."""
    from matplotlib.figure import Figure

    cands = cd.candidates[:top]
    fig = Figure(figsize=(9, 0.45 * len(cands) + 1.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    y = np.arange(len(cands))[::-1]
    pred = [c.predicted_rmse_C for c in cands]
    colors = ["#d62728" if c.direction == "outside bounds" else
              "#2ca02c" if c.identifiable and c.p_value_corrected < 0.01 else "#999999" if c.absorbed else "#1f77b4"
              for c in cands]
    ax.barh(y, pred, color=colors, alpha=0.8, label="predicted (score test)")
    refit = [c.refit["rmse_C"] if c.refit and "rmse_C" in c.refit else np.nan for c in cands]
    ax.plot(refit, y, "kD", ms=6, label="after refitting")
    ax.axvline(cd.rmse_C, color="#d62728", lw=1.2, ls="--", label=f"baseline {cd.rmse_C:.3f} °C")
    floor = getattr(cd, "noise_floor_C", float("nan"))
    if np.isfinite(floor):
        ax.axvline(floor, color="#555555", lw=1.2, ls=":", label=f"noise floor {floor:.3f} °C")
    labels = []
    for c in cands:
        tag = (" (outside bounds)" if c.direction == "outside bounds" else " (absorbed)" if c.absorbed
               else "" if c.detectable else " (weak here)")
        ptxt = (f"χ²={c.statistic:.3g}" if c.p_value_corrected <= 0 else f"p={c.p_value_corrected:.1e}")
        labels.append(f"{c.name}{tag}\n{ptxt}")
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlabel("tread RMSE [°C]")
    lo = min([v for v in pred + refit + [floor] if np.isfinite(v)] + [cd.rmse_C])
    ax.set_xlim(max(0.0, 0.9 * lo), 1.02 * max(pred + [cd.rmse_C]))
    ax.set_title(f"{cd.corner}: candidate effects (green: significant and identifiable; grey: absorbed; "
                 "red: outside bounds, reachable error shown)",
                 fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    return fig


#: regimes whose residual profile is drawn next to the ranking
REGIME_PROFILES = 3


def regimes_figure(cd) -> "Figure | None":
    """Where the error lives: the share of the structured variance each variable explains (left) and,
    for the best few, the mean residual per bin with the telling range shaded."""
    from matplotlib.figure import Figure

    regs = list(getattr(cd, "regimes", []) or [])
    if not regs:
        return None
    shown = regs[:REGIME_PROFILES]
    fig = Figure(figsize=(4.2 * (len(shown) + 1), 3.4), layout="constrained")
    ax = fig.add_subplot(1, len(shown) + 1, 1)
    y = np.arange(len(regs))[::-1]
    colors = ["#d62728" if g.p_value < 0.01 else "#999999" for g in regs]
    ax.barh(y, [100 * g.share for g in regs], color=colors, alpha=0.85)
    ax.set_yticks(y, [f"{g.text}\np={g.p_value:.1g} ({g.way})" for g in regs], fontsize=7)
    ax.set_xlabel("share of the structured variance [%]")
    ax.set_xlim(0, 100)
    ax.grid(alpha=0.3, axis="x")
    where = getattr(cd, "missing_heat_location", None)
    ax.set_title(f"{cd.corner}: where the error lives (red: p < 0.01)"
                 + (f"\nmissing heat in the {where} balance" if where in ("tread", "carcass") else
                    "\nmissing signal in the sensor reading" if where == "sensor" else ""), fontsize=9)
    for k, g in enumerate(shown):
        a = fig.add_subplot(1, len(shown) + 1, k + 2)
        edges = np.asarray(g.edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        a.step(edges, np.r_[g.bin_mean_C, g.bin_mean_C[-1]], where="post", color=COLORS["residual"],
               label="mean residual")
        a.plot(mid, g.bin_mean_C, "o", color=COLORS["residual"], ms=3)
        lo, hi = g.range
        a.axvspan(edges[0] if lo is None else lo, edges[-1] if hi is None else hi, color="#d62728", alpha=0.15,
                  label=g.text)
        a.axhline(0.0, color="k", lw=0.6)
        a.set_xlabel(g.channel if g.channel not in ("slip_angle", "slip_ratio") else f"|{g.channel}|")
        a.set_ylabel("modelled − measured [°C]")
        a.set_title(f"{100 * g.share:.0f} % of the structured variance", fontsize=9)
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    return fig


def stability_figure(cd) -> "Figure | None":
    """Each free parameter refitted lap by lap, with its standard error."""
    from matplotlib.figure import Figure

    if not cd.stability:
        return None
    names = list(cd.stability[0].values)
    fig = Figure(figsize=(4 * len(names), 3.2), layout="constrained")
    for i, n in enumerate(names):
        ax = fig.add_subplot(1, len(names), i + 1)
        laps = [r.lap for r in cd.stability]
        v = [r.values[n] for r in cd.stability]
        e = [r.stderr[n] or 0.0 for r in cd.stability]
        ax.errorbar(laps, v, yerr=e, fmt="o-", capsize=3)
        base = cd.baseline.params.get(n)
        if base is not None:
            ax.axhline(base.value, color="#d62728", lw=1, ls="--", label="fit over all laps")
        p = cd.drift.get(n, {}).get("p_value")
        ax.set_title(f"{n}" + (f" (drift p = {p:.2g})" if p is not None else ""), fontsize=9)
        ax.set_xlabel("lap")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{cd.corner}: parameters refitted per lap", fontsize=10)
    return fig


def compare_figure(corner: str, series: list[tuple[str, "object"]]) -> "Figure":
    """Residuals of several models over time, overlaid (rolling 1 s means)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for label, res in series:
        t = res["time"].to_numpy()
        r = res["residual"].to_numpy()
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        w = max(1, int(round(1.0 / dt)))
        smooth = np.convolve(r, np.ones(w) / w, mode="same")
        ax.plot(t, smooth, lw=1.0, label=f"{label} (RMSE {np.sqrt(np.mean(r ** 2)):.3f} °C)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("model − measured, 1 s mean [°C]")
    ax.set_title(f"{corner}: residuals compared", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def holdout_figure(disc) -> "Figure | None":
    """The held-out laps' residual without and with a discovered effect (rolling 1 s means); None without one."""
    series = getattr(disc, "holdout_series", None) or {}
    if not series:
        return None
    import pandas as pd

    labels = {"baseline": "baseline", "discovered": "with the discovered effect"}
    frames = [(labels[k], pd.DataFrame(v)) for k, v in series.items() if v.get("time")]
    if not frames:
        return None
    fig = compare_figure(disc.corner, frames)
    fig.axes[0].set_title(f"{disc.corner}: held-out lap(s) {', '.join(map(str, disc.holdout_laps))}, before and "
                          "after the discovered effect", fontsize=10)
    return fig
