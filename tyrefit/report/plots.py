"""Figures of fits and simulations (matplotlib, Agg-safe, labelled axes with units)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..fit import CornerFit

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
        ax_tr.plot(t[sel], res["residual"].to_numpy()[sel], "-", lw=0.6, color=COLORS["residual"])
    ax_t.set_ylabel("temperature [°C]")
    ax_t.legend(loc="best", fontsize=8, markerscale=6)
    ax_t.grid(alpha=0.3)
    ax_tr.axhline(0, color="k", lw=0.6)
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
            ax_dr.plot(dist[sel], res["residual"].to_numpy()[sel], "-", lw=0.6, color=cmap[lap])
        ax_d.legend(loc="best", fontsize=8, ncols=2, title="modelled (line), measured (dots)", title_fontsize=8)
    else:
        ax_d.text(0.5, 0.5, "no distance channel", transform=ax_d.transAxes, ha="center")
    ax_d.grid(alpha=0.3)
    ax_dr.axhline(0, color="k", lw=0.6)
    ax_dr.set_xlabel("lap distance [m]")
    ax_dr.grid(alpha=0.3)
    p = cf.params
    ptxt = ", ".join(f"{n} = {e.value:.4g}" for n, e in p.items())
    fig.suptitle(title or f"{cf.corner}: RMSE {cf.rmse:.2f} °C, bias {cf.bias:+.2f} °C ({ptxt})", fontsize=11)
    return fig


def _lap_colors(laps) -> dict:
    from matplotlib import colormaps

    cm = colormaps["viridis"]
    n = max(1, len(laps) - 1)
    return {lap: cm(0.9 * i / n) for i, lap in enumerate(laps)}


def save(fig: "Figure", path: str | Path, dpi: int = 110) -> Path:
    """Save a figure atomically (PNG by the suffix)."""
    import io
    import os
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "wb") as fh:
        fh.write(buf.getvalue())
    os.replace(tmp, path)
    return path
